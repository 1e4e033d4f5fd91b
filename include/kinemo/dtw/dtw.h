// Dynamic time warping between two multivariate sequences (METHOD.md step 7, paper eqs.
// 7-10) and the per-joint variant behind the paper's weighted score (eq. 13).
//
// Sequences are Eigen matrices with one ROW PER FRAME (time) and one COLUMN PER DIMENSION
// (e.g. one joint angle, or x/y/z of every joint flattened). Any Eigen matrix expression
// converts to `SequenceRef`; a row-major argument is copied once. Both sequences of a call
// must have the same number of columns d >= 1 and at least one row; every value must be
// finite (missing values are handled before DTW, see motion_sequence.h). Violations throw
// kinemo::InvalidArgument with a message naming the argument, the row and the column.
//
// Recursion (eq. 10), 0-based: U(i, j) = u(i, j) + min(U(i-1, j-1), U(i-1, j), U(i, j-1)),
// U(-1, -1) = 0 and U outside the matrix or outside the warping window = +inf. The path
// satisfies the paper's constraints: boundary ((0,0) to (n-1,m-1)), monotonic, continuous.
// Local distance u(i, j) between frame a_i and b_j (eq. 9):
//   kEuclidean         sqrt(sum_k w_k (a_ik - b_jk)^2)   (the paper's)
//   kSquaredEuclidean  sum_k w_k (a_ik - b_jk)^2
// with per-dimension weights w_k >= 0 (all 1 by default). For d = 1 Euclidean is |a - b|.
//
// The DTW value is symmetric: Dtw(a, b) == Dtw(b, a) (the path transposed) without a
// window and with a Sakoe-Chiba band (its definition and its widening are symmetric in
// n, m); the Itakura window is symmetric up to the discrete widening of ComputeWindow.
// Performance (bench/dtw_benchmark.cc, docs/ARCHITECTURE.md): one SIMD wavefront kernel
// for every variant; distance-only calls are the fastest, tracking K costs ~1.5x, the
// path needs O(window cells) memory.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace kinemo::dtw {

// Frames x dimensions, see the file comment.
using SequenceRef = Eigen::Ref<const Eigen::MatrixXd>;

enum class LocalDistance {
  kEuclidean,         // the paper's (eq. 9)
  kSquaredEuclidean,  // common in the DTW literature (UCR suite, DBA)
};
std::string_view ToString(LocalDistance distance);          // "euclidean", "sqeuclidean"
LocalDistance LocalDistanceFromString(std::string_view name);  // throws InvalidArgument

// Global path constraints (Sakoe & Chiba 1978; Itakura 1975).
enum class WindowKind {
  kNone,        // every cell allowed (the paper's)
  kSakoeChiba,  // a band of radius r frames around the straight line (0,0)-(n-1,m-1)
  kItakura,     // a parallelogram with slopes between 1/s and s
};
std::string_view ToString(WindowKind window);          // "none", "sakoe_chiba", "itakura"
WindowKind WindowKindFromString(std::string_view name);  // throws InvalidArgument

struct DtwOptions {
  LocalDistance distance = LocalDistance::kEuclidean;
  // Per-dimension weights w_k >= 0, size d, or empty for all 1. Weighted Euclidean equals
  // plain Euclidean on columns scaled by sqrt(w_k).
  Eigen::VectorXd dimension_weights;

  WindowKind window = WindowKind::kNone;
  // Sakoe-Chiba radius in frames of the LONGER sequence: cell (i, j) is allowed when
  // |i (m-1) - j (n-1)| <= r (min(n, m) - 1), i.e. |i - j| <= r for n == m, and a band
  // around the diagonal line, measured along the longer axis, for n != m. Used when
  // window == kSakoeChiba and band_fraction < 0.
  int band_radius_frames = 0;
  // When >= 0 (and window == kSakoeChiba): r = ceil(band_fraction * max(n, m)), the usual
  // "10% band" is 0.1.
  double band_fraction = -1.0;
  // Itakura parallelogram: the largest local slope s > 1 (2 is Itakura's and the common
  // choice).
  double itakura_max_slope = 2.0;
  // A window that admits no continuous path (a thin band with very different lengths, or
  // Itakura with lengths more than s apart) is widened minimally: the band radius is
  // raised to the smallest one that admits a path; Itakura rows are extended. See
  // ComputeWindow.

  // Compute the warping path (O(cells) memory). Off: distance only, O(min(n, m) * 16)
  // memory.
  bool compute_path = false;

  // Early abandoning (nearest-neighbour search): once every path provably costs more than
  // this, stop and report abandoned = true, distance = +inf. +inf = never abandon.
  double abandon_above = std::numeric_limits<double>::infinity();

  bool IsValid(std::string* error) const;
};

// The cells a path may use: row i (frame i of the first sequence) may use columns
// [row_begin[i], row_end[i]] (inclusive); both bounds are non-decreasing in i, row 0
// starts at 0, the last row ends at m-1, and consecutive rows overlap or touch so that a
// continuous path always exists.
struct WarpingWindow {
  int rows = 0, cols = 0;
  std::vector<int> row_begin, row_end;
  std::int64_t num_cells = 0;  // sum of row lengths: the number of DP cells computed
  bool Contains(int i, int j) const {
    return i >= 0 && i < rows && j >= row_begin[i] && j <= row_end[i];
  }
};
// The window of `options` for an n x m problem. Throws InvalidArgument for n, m < 1 or
// invalid options.
WarpingWindow ComputeWindow(int n, int m, const DtwOptions& options);

struct PathStep {
  int i = 0;  // frame of the first sequence
  int j = 0;  // frame of the second sequence
  bool operator==(const PathStep&) const = default;
};
using WarpingPath = std::vector<PathStep>;

// Result and summary of one DTW run.
struct DtwResult {
  double distance = 0.0;             // D = U(n-1, m-1); +inf when abandoned
  int path_length = 0;               // K, the number of path cells (n, m <= K <= n+m-1)
  double normalized_distance = 0.0;  // D / K, the paper's path-normalised distance (eq. 13)
  WarpingPath path;                  // (0,0) ... (n-1,m-1) when compute_path, else empty
  bool abandoned = false;            // stopped early because of abandon_above
  std::int64_t num_cells = 0;        // DP cells evaluated (the window's cell count)
};
// K is known without the path: the kernel tracks the length of the optimal path (ties
// between predecessors are broken diagonal, then (i-1, j), then (i, j-1), both when
// tracking K and when backtracking the path, so K == path.size()).

// DTW between a (n x d) and b (m x d). Throws InvalidArgument on bad input or options.
DtwResult Dtw(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options = {});
// Only the distance (compute_path is ignored).
double DtwDistance(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options = {});

// ---------------------------------------------------------------------------------------
// Per-dimension-group DTW (paper eq. 13): each group of columns (e.g. one joint angle, or
// the three coordinates of one joint) is warped SEPARATELY, giving its own D_j and K_j;
// the paper's DTW value is sum_j W_j D_j / K_j. The "dependent" variant - one path for all
// dimensions - is plain Dtw() on the whole matrix.
struct DimensionGroup {
  std::string name;          // for reports, e.g. "left_elbow"; may be empty
  std::vector<int> columns;  // column indices into both sequences, non-empty, distinct
};
// One group per column, named "0", "1", ...
std::vector<DimensionGroup> OneGroupPerColumn(int num_columns);

struct GroupedDtwResult {
  std::vector<DtwResult> groups;  // in the order of the groups argument
  // sum_j weight_j * groups[j].normalized_distance with the weights passed (eq. 13).
  double weighted_normalized_sum = 0.0;
};
// options.dimension_weights, if given, has size d (of the full matrix) and is applied
// inside each group. `group_weights` (W_j of eq. 13) is empty (all 1) or one per group.
GroupedDtwResult DtwPerGroup(const SequenceRef& a, const SequenceRef& b,
                             const std::vector<DimensionGroup>& groups,
                             const DtwOptions& options = {},
                             const std::vector<double>& group_weights = {});

// Validates a sequence for DTW: >= 1 row, >= 1 column, all finite. `name` appears in the
// message ("template row 12, column 3 is NaN"). Throws InvalidArgument.
void ValidateSequence(const SequenceRef& sequence, std::string_view name);

}  // namespace kinemo::dtw
