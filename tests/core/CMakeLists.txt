kinemo_add_test(core_test
  SOURCES layout_test.cc motion_test.cc
  DEPS kinemo::io)
