kinemo_add_test(fit_test
  SOURCES kinematic_model_test.cc fitter_test.cc export_test.cc test_util.cc
  DEPS kinemo::fit kinemo::io)
