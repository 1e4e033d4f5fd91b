kinemo_add_test(dtw_test
  SOURCES dtw_reference_test.cc dtw_examples_test.cc dtw_features_test.cc
  DEPS kinemo::dtw)
