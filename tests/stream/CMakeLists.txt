kinemo_add_test(stream_test
  SOURCES session_test.cc
  DEPS kinemo::stream kinemo::io kinemo::eval fmt::fmt)
