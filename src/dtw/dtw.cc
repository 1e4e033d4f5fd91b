// Dtw(): input checks, orientation, the wavefront kernel, backtracking (paper eqs. 7-10).
#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw {
namespace {

// Paths need every cell of the window in memory; refuse beyond this many (2 GiB of
// doubles) with a message instead of failing inside the allocator. A band keeps long
// sequences under it.
constexpr std::int64_t kMaxStoredCells = std::int64_t{1} << 28;

// Backtracks from (n-1, m-1) with the tie order of dtw.h (diagonal, up, left).
WarpingPath Backtrack(const internal::StoredMatrix& matrix, int n, int m) {
  WarpingPath path;
  path.reserve(n + m);
  int i = n - 1, j = m - 1;
  path.push_back({i, j});
  while (i > 0 || j > 0) {
    const double diag = matrix.at(i - 1, j - 1);
    const double up = matrix.at(i - 1, j);
    const double left = matrix.at(i, j - 1);
    const double best_ul = up <= left ? up : left;
    if (diag <= best_ul) {
      --i;
      --j;
    } else if (up <= left) {
      --i;
    } else {
      --j;
    }
    path.push_back({i, j});
  }
  std::reverse(path.begin(), path.end());
  return path;
}

}  // namespace

namespace internal {

// The shared implementation of Dtw/DtwDistance; `a`, `b` already validated.
DtwResult RunDtw(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options,
                 bool want_length) {
  const int n = static_cast<int>(a.rows()), m = static_cast<int>(b.rows());
  const WarpingWindow window = ComputeWindow(n, m, options);
  if (options.compute_path && window.num_cells > kMaxStoredCells)
    throw InvalidArgument(fmt::format(
        "DTW: a warping path for {} x {} frames needs {} cells in memory (limit {}); use a "
        "Sakoe-Chiba band or compute the distance only",
        n, m, window.num_cells, kMaxStoredCells));
  // Rows = the longer sequence, so the rolling row is the shorter one: O(min(n, m)) memory.
  const bool swap = m > n;
  const WarpingWindow transposed = swap ? TransposeWindow(window) : WarpingWindow{};
  const Eigen::VectorXd sqrt_weights = SqrtWeights(options);
  // Col-major copies (scaled when weighted): contiguous columns for the kernel.
  const Eigen::MatrixXd row_seq = ScaleColumns(swap ? b : a, sqrt_weights);
  const Eigen::MatrixXd col_seq = ScaleColumns(swap ? a : b, sqrt_weights);

  KernelInput input;
  input.rows = static_cast<int>(row_seq.rows());
  input.cols = static_cast<int>(col_seq.rows());
  input.dims = static_cast<int>(row_seq.cols());
  input.row_data = row_seq.data();
  input.col_data = col_seq.data();
  input.distance = options.distance;
  input.window = swap ? &transposed : &window;
  input.abandon_above = options.abandon_above;
  input.track_length = want_length && !options.compute_path;
  input.store_matrix = options.compute_path;
  StoredMatrix stored;
  const KernelOutput out = RunWavefrontKernel(input, options.compute_path ? &stored : nullptr);

  DtwResult result;
  result.num_cells = window.num_cells;
  result.abandoned = out.abandoned;
  result.distance = out.distance;
  if (out.abandoned) {
    result.normalized_distance = std::numeric_limits<double>::infinity();
    return result;
  }
  if (options.compute_path) {
    result.path = Backtrack(stored, input.rows, input.cols);
    if (swap)
      for (PathStep& step : result.path) std::swap(step.i, step.j);
    result.path_length = static_cast<int>(result.path.size());
  } else {
    result.path_length = out.path_length;
  }
  if (want_length || options.compute_path)
    result.normalized_distance = result.distance / result.path_length;
  if (options.compute_path && result.distance > options.abandon_above) {
    result.abandoned = true;  // the full matrix was needed anyway; report consistently
    result.distance = result.normalized_distance = std::numeric_limits<double>::infinity();
    result.path.clear();
    result.path_length = 0;
  }
  return result;
}

}  // namespace internal

DtwResult Dtw(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  return internal::RunDtw(a, b, options, /*want_length=*/true);
}

double DtwDistance(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  DtwOptions distance_only = options;
  distance_only.compute_path = false;
  return internal::RunDtw(a, b, distance_only, /*want_length=*/false).distance;
}

}  // namespace kinemo::dtw
