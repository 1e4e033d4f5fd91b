// Global path constraints: Sakoe-Chiba band (correct for n != m) and Itakura parallelogram,
// as per-row column ranges (see WarpingWindow in dtw.h).
#include <algorithm>
#include <cmath>
#include <cstdint>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"

namespace kinemo::dtw {
namespace {

std::int64_t FloorDiv(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}
std::int64_t CeilDiv(std::int64_t a, std::int64_t b) { return -FloorDiv(-a, b); }

// Tolerance for the Itakura boundary lines: a cell exactly on a line is inside, whatever
// the rounding of (m-1)/(n-1).
constexpr double kItakuraBoundaryTolerance = 1e-9;

WarpingWindow FullWindow(int n, int m) {
  WarpingWindow w;
  w.rows = n;
  w.cols = m;
  w.row_begin.assign(n, 0);
  w.row_end.assign(n, m - 1);
  return w;
}

void CountCells(WarpingWindow* w) {
  w->num_cells = 0;
  for (int i = 0; i < w->rows; ++i) w->num_cells += w->row_end[i] - w->row_begin[i] + 1;
}

// A monotone continuous path from (0,0) to (n-1,m-1) exists inside the rows.
bool AdmitsPath(const WarpingWindow& w) {
  if (w.row_begin[0] != 0 || w.row_end[w.rows - 1] != w.cols - 1) return false;
  for (int i = 0; i < w.rows; ++i) {
    if (w.row_begin[i] > w.row_end[i]) return false;
    if (i + 1 < w.rows && w.row_begin[i + 1] > w.row_end[i] + 1) return false;
  }
  return true;
}

// Band |i (m-1) - j (n-1)| <= scaled_radius, rows clipped to the matrix.
WarpingWindow BandWindow(int n, int m, std::int64_t scaled_radius) {
  WarpingWindow w = FullWindow(n, m);
  const std::int64_t row_step = m - 1, col_step = n - 1;
  for (int i = 0; i < n; ++i) {
    const std::int64_t centre = static_cast<std::int64_t>(i) * row_step;
    const std::int64_t lo = CeilDiv(centre - scaled_radius, col_step);
    const std::int64_t hi = FloorDiv(centre + scaled_radius, col_step);
    w.row_begin[i] = static_cast<int>(std::clamp<std::int64_t>(lo, 0, m - 1));
    w.row_end[i] = static_cast<int>(std::clamp<std::int64_t>(hi, 0, m - 1));
    if (lo > m - 1) w.row_begin[i] = m;  // empty row, rejected by AdmitsPath
    if (hi < 0) w.row_end[i] = -1;
  }
  return w;
}

WarpingWindow SakoeChibaWindow(int n, int m, std::int64_t radius_frames) {
  if (n == 1 || m == 1) return FullWindow(n, m);  // a single path exists
  const std::int64_t scale = std::min(n, m) - 1;
  std::int64_t low = radius_frames * scale;
  WarpingWindow w = BandWindow(n, m, low);
  if (AdmitsPath(w)) return w;
  // Too thin for these lengths: the smallest radius that admits a path. The predicate and
  // the connectivity test are symmetric in (n, m), so Dtw(a, b) == Dtw(b, a) still holds.
  std::int64_t high = static_cast<std::int64_t>(n - 1) * (m - 1);  // every cell
  while (high - low > 1) {
    const std::int64_t mid = low + (high - low) / 2;
    if (AdmitsPath(BandWindow(n, m, mid))) high = mid; else low = mid;
  }
  return BandWindow(n, m, high);
}

// Makes rows monotone, non-empty and touching (each change only widens the window).
void RepairWindow(WarpingWindow* w) {
  const int n = w->rows, m = w->cols;
  for (int i = 0; i < n; ++i) {
    w->row_begin[i] = std::clamp(w->row_begin[i], 0, m - 1);
    w->row_end[i] = std::clamp(w->row_end[i], 0, m - 1);
  }
  w->row_begin[0] = 0;
  w->row_end[n - 1] = m - 1;
  for (int i = n - 2; i >= 0; --i) w->row_begin[i] = std::min(w->row_begin[i], w->row_begin[i + 1]);
  for (int i = 0; i < n; ++i) {
    int hi = std::max(w->row_end[i], w->row_begin[i]);
    if (i > 0) hi = std::max(hi, w->row_end[i - 1]);
    w->row_end[i] = hi;
  }
  for (int i = 0; i + 1 < n; ++i)
    if (w->row_begin[i + 1] > w->row_end[i] + 1) w->row_end[i] = w->row_begin[i + 1] - 1;
}

WarpingWindow ItakuraWindow(int n, int m, double slope) {
  if (n == 1 || m == 1) return FullWindow(n, m);
  WarpingWindow w = FullWindow(n, m);
  // Normalised coordinates x = i/(n-1), y = j/(m-1): y <= s x, y >= x / s,
  // 1 - y <= s (1 - x), 1 - y >= (1 - x) / s.
  const double n1 = n - 1, m1 = m - 1;
  for (int i = 0; i < n; ++i) {
    const double x = i / n1;
    const double y_lo = std::max(x / slope, 1.0 - slope * (1.0 - x));
    const double y_hi = std::min(slope * x, 1.0 - (1.0 - x) / slope);
    w.row_begin[i] = static_cast<int>(std::ceil(y_lo * m1 - kItakuraBoundaryTolerance));
    w.row_end[i] = static_cast<int>(std::floor(y_hi * m1 + kItakuraBoundaryTolerance));
  }
  RepairWindow(&w);
  return w;
}

}  // namespace

WarpingWindow ComputeWindow(int n, int m, const DtwOptions& options) {
  if (n < 1 || m < 1)
    throw InvalidArgument(fmt::format("DTW window: lengths {} x {} (expected >= 1 each)", n, m));
  internal::ValidateOptionsOrThrow(options);
  WarpingWindow w;
  switch (options.window) {
    case WindowKind::kNone: w = FullWindow(n, m); break;
    case WindowKind::kSakoeChiba: {
      std::int64_t radius = options.band_radius_frames;
      if (options.band_fraction >= 0.0) {
        // A tolerance so that 0.1 * 1000 gives 100, not 101, after rounding noise.
        constexpr double kFractionTolerance = 1e-9;
        radius = static_cast<std::int64_t>(
            std::ceil(options.band_fraction * std::max(n, m) - kFractionTolerance));
        radius = std::max<std::int64_t>(radius, 0);
      }
      radius = std::min<std::int64_t>(radius, std::max(n, m));
      w = SakoeChibaWindow(n, m, radius);
      break;
    }
    case WindowKind::kItakura: w = ItakuraWindow(n, m, options.itakura_max_slope); break;
  }
  CountCells(&w);
  KINEMO_CHECK(AdmitsPath(w));
  return w;
}

namespace internal {

WarpingWindow TransposeWindow(const WarpingWindow& window) {
  WarpingWindow t;
  t.rows = window.cols;
  t.cols = window.rows;
  t.row_begin.resize(t.rows);
  t.row_end.resize(t.rows);
  // Rows containing column j form the contiguous range [first i with row_end >= j,
  // last i with row_begin <= j] because both bounds are non-decreasing.
  int first = 0, last = 0;
  for (int j = 0; j < t.rows; ++j) {
    while (window.row_end[first] < j) ++first;
    while (last + 1 < window.rows && window.row_begin[last + 1] <= j) ++last;
    t.row_begin[j] = first;
    t.row_end[j] = last;
  }
  t.num_cells = window.num_cells;
  return t;
}

Eigen::VectorXd SqrtWeights(const Eigen::VectorXd& weights) {
  return weights.size() == 0 ? Eigen::VectorXd() : Eigen::VectorXd(weights.cwiseSqrt());
}
Eigen::VectorXd SqrtWeights(const DtwOptions& options) {
  return SqrtWeights(options.dimension_weights);
}

Eigen::MatrixXd ScaleColumns(const SequenceRef& sequence, const Eigen::VectorXd& sqrt_weights) {
  Eigen::MatrixXd scaled = sequence;
  if (sqrt_weights.size() != 0) scaled *= sqrt_weights.asDiagonal();
  return scaled;
}

}  // namespace internal
}  // namespace kinemo::dtw
