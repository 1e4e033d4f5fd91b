kinemo_add_module(io
  SOURCES text.cc format_registry.cc layout_file.cc native_csv.cc native_json.cc uiprmd.cc
          delimited_text.cc keraal.cc mediapipe_csv.cc openpose.cc bvh.cc c3d.cc trc.cc
          angle_table.cc
  DEPS kinemo::core
  PRIVATE_DEPS nlohmann_json::nlohmann_json ZLIB::ZLIB)
