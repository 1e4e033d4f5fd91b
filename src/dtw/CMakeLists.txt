kinemo_add_module(dtw
  SOURCES options.cc window.cc kernel.cc dtw.cc grouped.cc subsequence.cc lower_bounds.cc
          search.cc averaging.cc sequence_input.cc
  DEPS kinemo::core
  PRIVATE_DEPS Threads::Threads fmt::fmt)
# The DP kernels are the hot loop of every comparison (docs/ARCHITECTURE.md, dtw section):
# -O3 for the vectoriser, and -fno-math-errno so that sqrt() of a vector of squared
# distances vectorises (we never read errno). Portable across x86-64 levels: the kernel
# uses function multiversioning (target_clones), not -march.
target_compile_options(kinemo_dtw PRIVATE -O3 -fno-math-errno)
