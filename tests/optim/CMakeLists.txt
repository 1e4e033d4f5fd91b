kinemo_add_test(optim_test
  SOURCES levenberg_marquardt_test.cc test_functions_test.cc population_test.cc hybrid_test.cc
  DEPS kinemo::optim)

# Allocation check: Eigen's runtime no-malloc guard must be defined for the whole
# executable (it changes inline Eigen functions), so it is a binary of its own.
kinemo_add_test(optim_no_malloc_test
  SOURCES no_malloc_test.cc
  DEPS kinemo::optim)

# Ceres is the reference solver: linked by the tests only, never by the library.
find_package(Ceres REQUIRED)
kinemo_add_test(optim_ceres_test
  SOURCES ceres_reference_test.cc
  DEPS kinemo::optim Ceres::ceres)
