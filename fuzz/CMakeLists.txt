# libFuzzer targets, one per reader: fuzz/<name>_fuzzer.cc -> <build>/fuzz/<name>_fuzzer.
# Built only with the `fuzz` preset (clang); the libraries are instrumented too. Every reader
# lives in kinemo::io, so the fuzzers link only that (and build without the other modules).
file(GLOB fuzzer_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cc)
foreach(source IN LISTS fuzzer_sources)
  get_filename_component(name ${source} NAME_WE)
  kinemo_add_fuzzer(${name} SOURCES ${source} DEPS kinemo::io)
endforeach()
