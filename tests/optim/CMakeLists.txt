kinemo_add_test(optim_test
  SOURCES levenberg_marquardt_test.cc
  DEPS kinemo::optim)
