# One Google Benchmark program per module: <build>/bench/<module>_benchmark.
foreach(module IN LISTS KINEMO_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}_benchmark.cc AND TARGET kinemo_${module})
    kinemo_add_benchmark(${module} SOURCES ${module}_benchmark.cc DEPS kinemo::kinemo)
  endif()
endforeach()

# optim_benchmark also times pagmo2's PSO when Debian's libpagmo-dev is installed (optional).
if(TARGET optim_benchmark)
  find_package(pagmo CONFIG QUIET)
  set(KINEMO_PAGMO_BENCHMARK OFF)
  if(TARGET Pagmo::pagmo)
    target_link_libraries(optim_benchmark PRIVATE Pagmo::pagmo)
    target_compile_definitions(optim_benchmark PRIVATE KINEMO_HAVE_PAGMO=1)
    set(KINEMO_PAGMO_BENCHMARK ON)
  endif()
  add_feature_info(pagmo_benchmark KINEMO_PAGMO_BENCHMARK "PSO benchmark against pagmo2")
endif()
