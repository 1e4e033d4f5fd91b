kinemo_add_module(core
  SOURCES error.cc layout.cc motion.cc
  DEPS Eigen3::Eigen fmt::fmt)
