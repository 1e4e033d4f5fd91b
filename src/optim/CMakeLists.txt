kinemo_add_module(optim
  SOURCES types.cc levenberg_marquardt.cc
  DEPS Eigen3::Eigen)
