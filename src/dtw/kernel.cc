// The wavefront DP kernel (see internal.h). Why it is shaped like this:
//  - Cells of one anti-diagonal are independent, so a strip of kStripRows rows is swept
//    diagonal by diagonal with one SIMD lane per row: lane h of diagonal t is cell
//    (r0 + h, t - h). Its left neighbour is lane h of diagonal t-1, its upper neighbour
//    lane h-1 of diagonal t-1 and its upper-left neighbour lane h-1 of diagonal t-2 (lane
//    0 reads the previous strip's last row), so a step is: shift two vectors by one lane,
//    two mins, one add - no branches, no scalar dependency chain (a row-by-row loop is
//    bound by the latency of min + add per cell).
//  - The column sequence is stored reversed, so the frames t - h for h = 0..15 are
//    contiguous and one unaligned load fetches them.
//  - Cells outside the window (and outside the matrix) are forced to +inf by a lane mask,
//    which also makes the strip's first and last diagonals correct without special cases.
//  - Only the previous strip's last row (O(cols) doubles) is kept between strips, unless
//    the full matrix is requested for backtracking.
//  - GCC vector extensions give portable SIMD; target_clones compiles the kernel for
//    x86-64-v4 (AVX-512), x86-64-v3 (AVX2 + FMA) and baseline x86-64 and picks one at load
//    time, so the binary runs on any x86-64 and uses what the CPU has.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "internal.h"
#include "kinemo/core/error.h"

// The vector helpers are always inlined, so the vector-argument ABI note does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace kinemo::dtw::internal {
namespace {

constexpr int kLanes = 8;
using Vec = double __attribute__((vector_size(kLanes * sizeof(double))));
constexpr int kVectors = kStripRows / kLanes;
static_assert(kStripRows % kLanes == 0);

[[gnu::always_inline]] inline Vec Load(const double* p) {
  Vec v;
  std::memcpy(&v, p, sizeof(Vec));
  return v;
}
[[gnu::always_inline]] inline void Store(double* p, Vec v) { std::memcpy(p, &v, sizeof(Vec)); }
[[gnu::always_inline]] inline Vec Broadcast(double x) { return Vec{} + x; }
[[gnu::always_inline]] inline Vec Min(Vec a, Vec b) { return a < b ? a : b; }
// [first, v0, v1, ..., v6]: the vector shifted up by one lane with `first` entering lane 0.
[[gnu::always_inline]] inline Vec ShiftIn(Vec v, Vec previous_vector) {
  return __builtin_shufflevector(previous_vector, v, 7, 8, 9, 10, 11, 12, 13, 14);
}
[[gnu::always_inline]] inline Vec ShiftInScalar(Vec v, double first) {
  return ShiftIn(v, Broadcast(first));
}

struct Workspace {
  std::vector<double> reversed_cols;  // dims x (cols + 2 * kStripRows), +inf padded
  std::vector<double> top;            // previous row: top[kStripRows + j + 1] = U(r0-1, j)
  std::vector<double> top_length;     // K of the same cells
  std::vector<double> strip_rows;     // dims x kStripRows values of the strip's rows
  std::vector<double> tile;           // local costs of a block of diagonals, skewed
};
Workspace& ThreadWorkspace() {
  thread_local Workspace workspace;
  return workspace;
}

// Diagonals per cost tile: 64 x 16 doubles = 8 KiB, so the tile stays in L1 between the
// cost pass and the DP pass.
constexpr int kBlockDiagonals = 64;

// Local costs of diagonals [t_first, t_last] of a strip into tile[(t - t_first) * H + h]
// (cell (r0 + h, t - h)), +inf outside the window. The loops over h are plain contiguous
// arrays, which GCC vectorises (including sqrt with -fno-math-errno) in every clone.
template <bool kUnivariate, bool kSqrt, bool kSquare>
[[gnu::always_inline]] inline void FillCostTile(const double* strip_rows, const double* reversed,
                                                std::int64_t stride, int dims, int m, int t_first,
                                                int t_last, const int* lane_lo, const int* lane_hi,
                                                double* tile) {
  constexpr int H = kStripRows;
  const double* base = reversed + H + (m - 1);  // base - t + h: column frame t - h
  int t = t_first;
  if constexpr (!kUnivariate) {
    // Four diagonals at a time: each row value a[h] is loaded once for four columns
    // (column frame t+1-h is b[h-1] of diagonal t), which lifts the load-port bound of the
    // d-dimensional difference loop. Differences, not |a|^2+|b|^2-2ab: exact zero for
    // equal frames, no cancellation.
    for (; t + 3 <= t_last; t += 4) {
      double acc0[H] = {}, acc1[H] = {}, acc2[H] = {}, acc3[H] = {};
      const double* col = base - t;
      for (int k = 0; k < dims; ++k) {
        const double* a = strip_rows + k * H;
        const double* b = col + k * stride;
        for (int h = 0; h < H; ++h) {
          const double av = a[h];
          const double d0 = av - b[h], d1 = av - b[h - 1], d2 = av - b[h - 2], d3 = av - b[h - 3];
          acc0[h] += d0 * d0;
          acc1[h] += d1 * d1;
          acc2[h] += d2 * d2;
          acc3[h] += d3 * d3;
        }
      }
      double* out = tile + static_cast<std::int64_t>(t - t_first) * H;
      for (int h = 0; h < H; ++h) {
        out[h] = acc0[h];
        out[H + h] = acc1[h];
        out[2 * H + h] = acc2[h];
        out[3 * H + h] = acc3[h];
      }
    }
  }
  for (; t <= t_last; ++t) {
    double* out = tile + static_cast<std::int64_t>(t - t_first) * H;
    const double* col = base - t;
    if constexpr (kUnivariate) {
      for (int h = 0; h < H; ++h) {
        const double diff = strip_rows[h] - col[h];
        out[h] = kSquare ? diff * diff : std::fabs(diff);
      }
    } else {
      double acc[H] = {};
      for (int k = 0; k < dims; ++k) {
        const double* a = strip_rows + k * H;
        const double* b = col + k * stride;
        for (int h = 0; h < H; ++h) {
          const double diff = a[h] - b[h];
          acc[h] += diff * diff;
        }
      }
      for (int h = 0; h < H; ++h) out[h] = acc[h];
    }
  }
  if constexpr (kSqrt) {
    // One contiguous pass: vectorises to packed sqrt (a per-lane sqrt inside the blocks
    // above does not).
    const std::int64_t count = static_cast<std::int64_t>(t_last - t_first + 1) * H;
    for (std::int64_t i = 0; i < count; ++i) tile[i] = std::sqrt(tile[i]);
  }
  // Window mask: lane h is inside for t in [lane_lo[h] + h, lane_hi[h] + h]. Only the few
  // cells at the two ends of each lane are written.
  constexpr double kInf = INFINITY;
  for (int h = 0; h < H; ++h) {
    const int inside_first = lane_lo[h] + h, inside_last = lane_hi[h] + h;
    for (int t = t_first; t <= std::min(t_last, inside_first - 1); ++t)
      tile[static_cast<std::int64_t>(t - t_first) * H + h] = kInf;
    for (int t = std::max(t_first, inside_last + 1); t <= t_last; ++t)
      tile[static_cast<std::int64_t>(t - t_first) * H + h] = kInf;
  }
}

template <bool kUnivariate, bool kSqrt, bool kSquare, bool kTrackLength, bool kStore>
[[gnu::always_inline]] inline KernelOutput Sweep(const KernelInput& in, StoredMatrix* stored) {
  const int n = in.rows, m = in.cols, d = in.dims;
  const WarpingWindow& window = *in.window;
  constexpr double kInf = INFINITY;
  constexpr int H = kStripRows;
  Workspace& ws = ThreadWorkspace();

  // Reversed, padded column sequence: reversed[k * stride + H + (m - 1 - j)] = col(j, k).
  const std::int64_t stride = m + 2 * H;
  ws.reversed_cols.assign(static_cast<std::size_t>(stride) * d, kInf);
  for (int k = 0; k < d; ++k) {
    const double* src = in.col_data + static_cast<std::int64_t>(k) * m;
    double* dst = ws.reversed_cols.data() + k * stride + H;
    for (int j = 0; j < m; ++j) dst[m - 1 - j] = src[j];
  }
  ws.top.assign(m + 2 * H + 2, kInf);
  double* top = ws.top.data() + H;  // top[j + 1] = U(r0 - 1, j); top[0] = U(r0 - 1, -1)
  top[0] = 0.0;                     // U(-1, -1) = 0 (eq. 10 boundary)
  double* top_length = nullptr;
  if constexpr (kTrackLength) {
    ws.top_length.assign(m + 2 * H + 2, 0.0);
    top_length = ws.top_length.data() + H;
  }
  ws.strip_rows.assign(static_cast<std::size_t>(d) * H, 0.0);
  ws.tile.resize(static_cast<std::size_t>(kBlockDiagonals) * H);
  double* tile = ws.tile.data();

  const int num_strips = (n + H - 1) / H;
  if constexpr (kStore) {
    stored->strip_offset.resize(num_strips);
    stored->strip_t_begin.resize(num_strips);
    std::int64_t total = 0;
    for (int s = 0; s < num_strips; ++s) {
      const int r0 = s * H, last = std::min(n, r0 + H) - 1;
      const int t_begin = window.row_begin[r0], t_end = window.row_end[last] + (last - r0);
      stored->strip_offset[s] = total;
      stored->strip_t_begin[s] = t_begin;
      total += static_cast<std::int64_t>(t_end - t_begin + 1) * H;
    }
    stored->values.resize(total);
    stored->window = &window;
  }

  KernelOutput out;
  int lane_lo[H], lane_hi[H];
  for (int s = 0; s < num_strips; ++s) {
    const int r0 = s * H;
    const int valid_rows = std::min(H, n - r0);
    const int last = r0 + valid_rows - 1;
    // Lanes past the last row get an empty range (always +inf).
    for (int h = 0; h < H; ++h) {
      lane_lo[h] = h < valid_rows ? window.row_begin[r0 + h] : 1;
      lane_hi[h] = h < valid_rows ? window.row_end[r0 + h] : 0;
    }
    for (int k = 0; k < d; ++k)
      for (int h = 0; h < H; ++h)
        ws.strip_rows[k * H + h] =
            h < valid_rows ? in.row_data[static_cast<std::int64_t>(k) * n + r0 + h] : 0.0;

    const int t_begin = window.row_begin[r0];
    const int t_end = window.row_end[last] + (last - r0);
    Vec prev[kVectors], prev2[kVectors], len_prev[kVectors], len_prev2[kVectors];
    for (int v = 0; v < kVectors; ++v) {
      prev[v] = prev2[v] = Broadcast(kInf);
      len_prev[v] = len_prev2[v] = Broadcast(0.0);
    }
    double* store_ptr = kStore ? stored->values.data() + stored->strip_offset[s] : nullptr;

    for (int t_block = t_begin; t_block <= t_end; t_block += kBlockDiagonals) {
      const int t_block_end = std::min(t_end, t_block + kBlockDiagonals - 1);
      FillCostTile<kUnivariate, kSqrt, kSquare>(ws.strip_rows.data(), ws.reversed_cols.data(),
                                                stride, d, m, t_block, t_block_end, lane_lo,
                                                lane_hi, tile);
      const double* cost_row = tile;
      for (int t = t_block; t <= t_block_end; ++t, cost_row += H) {
        Vec value[kVectors], length[kVectors];
#pragma GCC unroll 8
        for (int v = 0; v < kVectors; ++v) {
          const Vec cost = Load(cost_row + v * kLanes);
          const Vec left = prev[v];
          const Vec up = v == 0 ? ShiftInScalar(prev[0], top[t + 1]) : ShiftIn(prev[v], prev[v - 1]);
          const Vec diag = v == 0 ? ShiftInScalar(prev2[0], top[t]) : ShiftIn(prev2[v], prev2[v - 1]);
          if constexpr (kTrackLength) {
            const Vec len_left = len_prev[v];
            const Vec len_up = v == 0 ? ShiftInScalar(len_prev[0], top_length[t + 1])
                                      : ShiftIn(len_prev[v], len_prev[v - 1]);
            const Vec len_diag = v == 0 ? ShiftInScalar(len_prev2[0], top_length[t])
                                        : ShiftIn(len_prev2[v], len_prev2[v - 1]);
            // Tie order: diagonal, then up, then left (dtw.h).
            const Vec best_ul = up <= left ? up : left;
            const Vec len_ul = up <= left ? len_up : len_left;
            length[v] = (diag <= best_ul ? len_diag : len_ul) + 1.0;
            value[v] = cost + (diag <= best_ul ? diag : best_ul);
          } else {
            value[v] = cost + Min(up, Min(left, diag));
          }
        }
        // Lane H-1 is row r0 + H - 1, column t - H + 1: the next strip's top row.
        top[t - H + 2] = value[kVectors - 1][kLanes - 1];
        if constexpr (kTrackLength) top_length[t - H + 2] = length[kVectors - 1][kLanes - 1];
#pragma GCC unroll 8
        for (int v = 0; v < kVectors; ++v) {
          prev2[v] = prev[v];
          prev[v] = value[v];
          if constexpr (kTrackLength) {
            len_prev2[v] = len_prev[v];
            len_prev[v] = length[v];
          }
          if constexpr (kStore)
            Store(store_ptr + static_cast<std::int64_t>(t - t_begin) * H + v * kLanes, value[v]);
        }
      }
    }
    if (s + 1 == num_strips) {
      const int h = last - r0;
      out.distance = prev[h / kLanes][h % kLanes];
      if constexpr (kTrackLength) out.path_length = static_cast<int>(len_prev[h / kLanes][h % kLanes]);
    } else if (in.abandon_above < kInf) {
      // Every path crosses every row with non-decreasing cost, so the minimum of this
      // strip's last row bounds the final distance from below.
      double row_min = kInf;
      for (int j = window.row_begin[last]; j <= window.row_end[last]; ++j)
        row_min = std::min(row_min, top[j + 1]);
      if (row_min > in.abandon_above) {
        out.abandoned = true;
        out.distance = kInf;
        return out;
      }
    }
  }
  return out;
}

template <bool kUnivariate, bool kSqrt, bool kSquare>
[[gnu::always_inline]] inline KernelOutput DispatchMode(const KernelInput& in, StoredMatrix* stored) {
  if (in.store_matrix) return Sweep<kUnivariate, kSqrt, kSquare, false, true>(in, stored);
  if (in.track_length) return Sweep<kUnivariate, kSqrt, kSquare, true, false>(in, stored);
  return Sweep<kUnivariate, kSqrt, kSquare, false, false>(in, stored);
}

__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
KernelOutput RunKernelMultiversioned(const KernelInput& in, StoredMatrix* stored) {
  const bool euclidean = in.distance == LocalDistance::kEuclidean;
  if (in.dims == 1) {
    if (euclidean) return DispatchMode<true, false, false>(in, stored);
    return DispatchMode<true, false, true>(in, stored);
  }
  if (euclidean) return DispatchMode<false, true, false>(in, stored);
  return DispatchMode<false, false, false>(in, stored);
}

}  // namespace

KernelOutput RunWavefrontKernel(const KernelInput& input, StoredMatrix* stored) {
  KINEMO_CHECK(input.rows >= 1 && input.cols >= 1 && input.dims >= 1);
  KINEMO_CHECK(input.window != nullptr && input.window->rows == input.rows &&
               input.window->cols == input.cols);
  KINEMO_CHECK(!input.store_matrix || stored != nullptr);
  return RunKernelMultiversioned(input, stored);
}

}  // namespace kinemo::dtw::internal
