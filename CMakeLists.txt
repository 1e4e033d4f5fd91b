cmake_minimum_required(VERSION 3.25)
project(kinemo VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(KINEMO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(KINEMO_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(KINEMO_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
option(KINEMO_WERROR "Treat warnings as errors" OFF)
option(KINEMO_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(KINEMO_WITH_OPENNI2 "OpenNI2 live capture (when libopenni2-dev is found)" ON)
option(KINEMO_WITH_OPENCV "OpenCV image I/O for the depth module" ON)
option(KINEMO_WITH_SERVER "HTTP server (cpp-httplib)" ON)
option(KINEMO_USE_LLD "Link with lld when the compiler accepts -fuse-ld=lld" ON)

find_program(KINEMO_CCACHE ccache)
if(KINEMO_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${KINEMO_CCACHE})
endif()

# lld links the ~40 executables (tests, benchmarks, CLI, fuzzers) much faster than GNU ld,
# most of all the sanitizer build's large binaries; GNU ld stays the fallback.
if(KINEMO_USE_LLD)
  include(CheckLinkerFlag)
  check_linker_flag(CXX "-fuse-ld=lld" KINEMO_HAVE_LLD)
  if(KINEMO_HAVE_LLD)
    add_link_options(-fuse-ld=lld)
  endif()
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(KinemoHelpers)
include(FeatureSummary)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(ZLIB REQUIRED)
find_package(CLI11 CONFIG QUIET)
find_package(Threads REQUIRED)

set(KINEMO_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# Modules in dependency order (see docs/ARCHITECTURE.md). Each owns one concern.
set(KINEMO_MODULES core io signal optim fit depth dtw eval stream server experiment)
set(KINEMO_MODULE_TARGETS "")
foreach(module IN LISTS KINEMO_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/${module}/CMakeLists.txt)
    add_subdirectory(src/${module})
    list(APPEND KINEMO_MODULE_TARGETS kinemo_${module})
  endif()
endforeach()

add_library(kinemo INTERFACE)
add_library(kinemo::kinemo ALIAS kinemo)
target_link_libraries(kinemo INTERFACE ${KINEMO_MODULE_TARGETS})

configure_file(cmake/config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/kinemo/config.h)

if(NOT KINEMO_BUILD_FUZZERS)
  add_subdirectory(apps/kinemo)
endif()

if(KINEMO_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  foreach(module IN LISTS KINEMO_MODULES)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/${module}/CMakeLists.txt)
      add_subdirectory(tests/${module})
    endif()
  endforeach()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/apps/CMakeLists.txt)
    add_subdirectory(tests/apps)
  endif()
endif()

if(KINEMO_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

if(KINEMO_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

feature_summary(WHAT ALL)
