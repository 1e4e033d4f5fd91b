kinemo_add_test(signal_test SOURCES filters_test.cc DEPS kinemo::signal)
