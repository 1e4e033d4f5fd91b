// Internal helpers of the dtw module (not installed, not part of the API).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw::internal {

void ValidateOptionsOrThrow(const DtwOptions& options);
// Options, both sequences, equal dimensions, weight count. Throws InvalidArgument.
void ValidatePair(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options,
                  std::string_view name_a, std::string_view name_b);

// The window of the transposed problem (rows <-> columns); the cell set is transposed.
WarpingWindow TransposeWindow(const WarpingWindow& window);

// sqrt(w_k) per dimension, or empty when unweighted. Weighted distances are plain
// distances between columns scaled by these (see DtwOptions::dimension_weights).
Eigen::VectorXd SqrtWeights(const DtwOptions& options);
Eigen::VectorXd SqrtWeights(const Eigen::VectorXd& weights);
// `sequence` with column k multiplied by sqrt_weights[k] (a copy; unchanged when empty).
Eigen::MatrixXd ScaleColumns(const SequenceRef& sequence, const Eigen::VectorXd& sqrt_weights);

// Local distance between two (already scaled) frames.
inline double LocalCost(const double* a, Eigen::Index a_stride, const double* b,
                        Eigen::Index b_stride, Eigen::Index dims, LocalDistance distance) {
  double sum = 0.0;
  for (Eigen::Index k = 0; k < dims; ++k) {
    const double diff = a[k * a_stride] - b[k * b_stride];
    sum += diff * diff;
  }
  return distance == LocalDistance::kEuclidean ? std::sqrt(sum) : sum;
}
template <typename RowA, typename RowB>
double LocalCostRows(const RowA& a, const RowB& b, LocalDistance distance) {
  const double sum = (a - b).squaredNorm();
  return distance == LocalDistance::kEuclidean ? std::sqrt(sum) : sum;
}

// Lower bounds without input validation (lower_bounds.cc), for the search's inner loop.
double LbKimUnchecked(const SequenceRef& a, const SequenceRef& b, const Eigen::VectorXd& weights,
                      LocalDistance distance);
// Stops summing once the bound exceeds `stop_above` (the result is then still a valid
// lower bound, just not the tightest).
double LbKeoghUnchecked(const SequenceRef& a, const Eigen::MatrixXd& lower,
                        const Eigen::MatrixXd& upper, const Eigen::VectorXd& weights,
                        LocalDistance distance, double stop_above);
void ComputeEnvelopeUnchecked(const SequenceRef& candidate, const WarpingWindow& window,
                              Eigen::MatrixXd* lower, Eigen::MatrixXd* upper);

// ---- The wavefront kernel (kernel.cc) ----------------------------------------------------
// Rows of the DP are processed in strips of kStripRows; inside a strip the cells of one
// anti-diagonal (one per row) are computed together in SIMD lanes, so the left/up/diagonal
// dependencies of a cell are the previous two anti-diagonals and the loop has no
// loop-carried scalar chain and no branches.
inline constexpr int kStripRows = 16;

inline constexpr double kInf = std::numeric_limits<double>::infinity();

struct KernelInput {
  int rows = 0, cols = 0, dims = 0;
  // Row sequence, dimension-major (column k of a col-major rows x dims matrix at
  // row_data + k * rows), already scaled by sqrt(weights).
  const double* row_data = nullptr;
  // Column sequence likewise (cols x dims, col-major).
  const double* col_data = nullptr;
  LocalDistance distance = LocalDistance::kEuclidean;
  const WarpingWindow* window = nullptr;  // rows x cols
  double abandon_above = INFINITY;
  bool track_length = false;  // also compute K of the optimal path
  bool store_matrix = false;  // keep every cell for backtracking (StoredMatrix)
};

// The cumulative cost matrix, skewed per strip (only when store_matrix).
struct StoredMatrix {
  std::vector<double> values;
  std::vector<std::int64_t> strip_offset;  // index of (t = strip_t_begin, lane 0)
  std::vector<int> strip_t_begin;
  const WarpingWindow* window = nullptr;
  double at(int i, int j) const {
    if (i < 0 || j < 0 || !window->Contains(i, j)) return (i == -1 && j == -1) ? 0.0 : INFINITY;
    const int s = i / kStripRows, h = i % kStripRows;
    return values[strip_offset[s] + static_cast<std::int64_t>(j + h - strip_t_begin[s]) * kStripRows + h];
  }
};

struct KernelOutput {
  double distance = INFINITY;
  int path_length = 0;  // when track_length
  bool abandoned = false;
};

KernelOutput RunWavefrontKernel(const KernelInput& input, StoredMatrix* stored);

// Dtw() after validation; want_length: also compute K when no path is requested.
DtwResult RunDtw(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options,
                 bool want_length);

}  // namespace kinemo::dtw::internal
