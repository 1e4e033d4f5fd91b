kinemo_add_module(optim
  SOURCES types.cc levenberg_marquardt.cc population.cc hybrid.cc test_functions.cc comparison.cc
  DEPS Eigen3::Eigen kinemo::core
  PRIVATE_DEPS fmt::fmt)
