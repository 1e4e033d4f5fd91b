kinemo_add_module(core
  SOURCES error.cc layout.cc motion.cc svg_plot.cc
  DEPS Eigen3::Eigen fmt::fmt)
