kinemo_add_module(stream
  SOURCES session.cc
  DEPS kinemo::core kinemo::eval kinemo::fit kinemo::signal kinemo::dtw kinemo::depth
  PRIVATE_DEPS fmt::fmt)
