# One Google Benchmark program per module: <build>/bench/<module>_benchmark.
foreach(module IN LISTS KINEMO_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}_benchmark.cc AND TARGET kinemo_${module})
    kinemo_add_benchmark(${module} SOURCES ${module}_benchmark.cc DEPS kinemo::kinemo)
  endif()
endforeach()
