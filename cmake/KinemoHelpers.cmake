# Shared build settings for kinemo targets.

function(kinemo_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(KINEMO_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    # GCC 12 reports impossible overlaps in std::string's memcpy at -O2/-O3 (-Wrestrict false
    # positive, GCC bug 105329, fixed in 13).
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(CMAKE_UNITY_BUILD AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # In a unity build every source is an #include of the generated unity file, so GCC's
    # -Wsubobject-linkage ("type uses the anonymous namespace" outside the main file) fires
    # on each pimpl that holds a file-local type; it is only meaningful for real headers.
    target_compile_options(${target} PRIVATE -Wno-subobject-linkage)
  endif()
  if(KINEMO_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12's -Wmaybe-uninitialized gives false positives inside libstdc++ (std::function,
    # std::regex, std::optional) once ASan instrumentation is on (GCC bug 105562 and kin);
    # the release build keeps the warning as an error.
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
endfunction()

function(kinemo_apply_sanitizers target)
  if(KINEMO_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  endif()
  if(KINEMO_BUILD_FUZZERS)
    # Coverage instrumentation for libFuzzer in the libraries the fuzzers call.
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link,address,undefined)
  endif()
endfunction()

# kinemo_add_module(NAME SOURCES ... DEPS ...): a module library kinemo_<name>, alias
# kinemo::<name>, public headers under include/kinemo/<name>/.
function(kinemo_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(kinemo_${name} STATIC ${ARG_SOURCES})
  add_library(kinemo::${name} ALIAS kinemo_${name})
  target_include_directories(kinemo_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>)
  target_link_libraries(kinemo_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_features(kinemo_${name} PUBLIC cxx_std_20)
  set_target_properties(kinemo_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  kinemo_set_warnings(kinemo_${name})
  kinemo_apply_sanitizers(kinemo_${name})
endfunction()

# kinemo_add_test(NAME SOURCES ... DEPS ... [COST seconds]): a GoogleTest executable
# registered with CTest. COST is a test's expected run time: ctest -j starts the costliest
# tests first, so a long test does not start last and hold up the whole suite on a clean
# clone (which has no timing history); give it for tests that take tens of seconds.
function(kinemo_add_test name)
  cmake_parse_arguments(ARG "" "COST" "SOURCES;DEPS" ${ARGN})
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE
    KINEMO_TEST_DATA_DIR="${KINEMO_DATA_DIR}"
    KINEMO_BINARY_DIR="${PROJECT_BINARY_DIR}")
  # Test sources build at -O2 in Release: -O3 took 13-65% more CPU time per test unity batch,
  # measured back to back (io_test 33.4 s against 20.2 s, optim_test 39.9 / 34.6, server_test
  # 19.2 / 16.5, eval_test 16.4 / 14.2), and tests check results, not speed; the libraries
  # they link, the benchmarks and the CLI keep the build type's -O3.
  target_compile_options(${name} PRIVATE $<$<CONFIG:Release>:-O2>)
  kinemo_set_warnings(${name})
  kinemo_apply_sanitizers(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 COST ${ARG_COST})
endfunction()

# kinemo_add_benchmark(MODULE SOURCES ... DEPS ...): <build>/bench/<module>_benchmark.
function(kinemo_add_benchmark module)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  set(target ${module}_benchmark)
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  target_compile_definitions(${target} PRIVATE KINEMO_TEST_DATA_DIR="${KINEMO_DATA_DIR}")
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  kinemo_set_warnings(${target})
endfunction()

# kinemo_add_fuzzer(NAME SOURCES ... DEPS ...): a libFuzzer target (clang only).
function(kinemo_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endfunction()
