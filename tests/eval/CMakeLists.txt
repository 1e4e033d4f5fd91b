kinemo_add_test(eval_test
  SOURCES features_test.cc template_test.cc real_data_test.cc
  DEPS kinemo::eval kinemo::io fmt::fmt)
