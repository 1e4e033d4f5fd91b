kinemo_add_module(io
  SOURCES text.cc format_registry.cc layout_file.cc native_csv.cc uiprmd.cc
  DEPS kinemo::core
  PRIVATE_DEPS nlohmann_json::nlohmann_json ZLIB::ZLIB)
