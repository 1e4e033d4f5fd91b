if(NOT KINEMO_HAVE_SERVER)
  message(STATUS "server tests skipped: the server is not built (KINEMO_WITH_SERVER / cpp-httplib)")
  return()
endif()
kinemo_add_test(server_test
  SOURCES server_test.cc
  DEPS kinemo::server kinemo::stream kinemo::eval kinemo::io PkgConfig::CPP_HTTPLIB
       nlohmann_json::nlohmann_json fmt::fmt)
kinemo_add_test(serve_command_test
  SOURCES serve_command_test.cc
  DEPS PkgConfig::CPP_HTTPLIB)
add_dependencies(serve_command_test kinemo_cli)
