# The HTTP server (cpp-httplib from Debian's libcpp-httplib-dev). Built only when
# KINEMO_WITH_SERVER is on and cpp-httplib is found; KINEMO_HAVE_SERVER tells
# kinemo/config.h (and so the CLI's `kinemo serve`) whether it exists.
set(KINEMO_HAVE_SERVER OFF CACHE INTERNAL "kinemo is built with the HTTP server")
if(KINEMO_WITH_SERVER)
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    # Debian ships httplib as a compiled library whose pkg-config flags
    # (-DCPPHTTPLIB_OPENSSL_SUPPORT ...) must match how it was built: they change the
    # layout of its classes, so they are taken from pkg-config, never guessed.
    pkg_check_modules(CPP_HTTPLIB QUIET IMPORTED_TARGET GLOBAL cpp-httplib)
  endif()
endif()
if(KINEMO_WITH_SERVER AND CPP_HTTPLIB_FOUND)
  set(KINEMO_HAVE_SERVER ON CACHE INTERNAL "kinemo is built with the HTTP server")
  kinemo_add_module(server
    SOURCES server.cc action_library.cc json_codec.cc push_channel.cc session_registry.cc
            static_files.cc load_test.cc
    DEPS kinemo::stream kinemo::eval kinemo::io
    PRIVATE_DEPS PkgConfig::CPP_HTTPLIB nlohmann_json::nlohmann_json fmt::fmt Threads::Threads)
else()
  # Keeps the umbrella target kinemo::kinemo valid without the server.
  add_library(kinemo_server INTERFACE)
  add_library(kinemo::server ALIAS kinemo_server)
endif()
add_feature_info(server KINEMO_HAVE_SERVER "HTTP server and web coach (cpp-httplib)")
