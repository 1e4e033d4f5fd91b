kinemo_add_module(signal
  SOURCES filters.cc
  DEPS kinemo::core)
