// Obviously-correct O(n m) references the optimised dtw module is tested against: the
// full (n+1) x (m+1) matrix of eq. 10, filled row by row, costs computed directly.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <initializer_list>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"
#include "kinemo/dtw/subsequence.h"

namespace kinemo::dtw::testing {

// A one-column series from a list of values (the worked examples' scalar sequences).
inline Eigen::MatrixXd Column(std::initializer_list<double> values) {
  Eigen::MatrixXd m(values.size(), 1);
  int i = 0;
  for (double v : values) m(i++, 0) = v;
  return m;
}


constexpr double kInf = std::numeric_limits<double>::infinity();

// Relative tolerance between two summation orders of the same costs (one place for all).
constexpr double kRelativeTolerance = 1e-9;
inline bool Near(double x, double y) {
  if (std::isinf(x) || std::isinf(y)) return x == y;
  return std::abs(x - y) <= kRelativeTolerance * std::max({1.0, std::abs(x), std::abs(y)});
}

// Fewer random cases under sanitizers (same seeds, a prefix of the same sequence).
#if defined(__SANITIZE_ADDRESS__)
constexpr int kCaseScale = 4;
#else
constexpr int kCaseScale = 1;
#endif

inline double RefCost(const Eigen::MatrixXd& a, int i, const Eigen::MatrixXd& b, int j,
                      const DtwOptions& options) {
  double sum = 0.0;
  for (int k = 0; k < a.cols(); ++k) {
    const double w = options.dimension_weights.size() ? options.dimension_weights[k] : 1.0;
    sum += w * (a(i, k) - b(j, k)) * (a(i, k) - b(j, k));
  }
  return options.distance == LocalDistance::kEuclidean ? std::sqrt(sum) : sum;
}

// Sakoe-Chiba membership straight from the definition in dtw.h.
inline bool InBand(long i, long j, long n, long m, long scaled_radius) {
  return std::labs(i * (m - 1) - j * (n - 1)) <= scaled_radius;
}

// The reference cell predicate: none -> all; Sakoe-Chiba -> the band of the definition,
// widened by increasing the radius ONE STEP AT A TIME until the reference DP reaches the
// end (independent of the binary search in window.cc); Itakura -> ComputeWindow (its row
// construction is checked separately in the window tests).
struct RefWindow {
  int n, m;
  std::vector<std::vector<char>> allowed;
};

inline bool Reachable(const RefWindow& w) {
  std::vector<std::vector<char>> r(w.n, std::vector<char>(w.m, 0));
  for (int i = 0; i < w.n; ++i)
    for (int j = 0; j < w.m; ++j) {
      if (!w.allowed[i][j]) continue;
      if (i == 0 && j == 0) r[i][j] = 1;
      else
        r[i][j] = (i > 0 && j > 0 && r[i - 1][j - 1]) || (i > 0 && r[i - 1][j]) || (j > 0 && r[i][j - 1]);
    }
  return r[w.n - 1][w.m - 1];
}

inline RefWindow MakeRefWindow(int n, int m, const DtwOptions& options) {
  RefWindow w{n, m, std::vector<std::vector<char>>(n, std::vector<char>(m, 1))};
  if (options.window == WindowKind::kItakura) {
    const WarpingWindow cw = ComputeWindow(n, m, options);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) w.allowed[i][j] = cw.Contains(i, j);
  } else if (options.window == WindowKind::kSakoeChiba && n > 1 && m > 1) {
    long r = options.band_fraction >= 0
                 ? static_cast<long>(std::ceil(options.band_fraction * std::max(n, m) - 1e-9))
                 : options.band_radius_frames;
    r = std::min<long>(r, std::max(n, m));
    long scaled = r * (std::min(n, m) - 1);
    for (;; ++scaled) {
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) w.allowed[i][j] = InBand(i, j, n, m, scaled);
      if (Reachable(w)) break;
    }
  }
  return w;
}

struct RefResult {
  double distance = 0;
  int path_length = 0;
  WarpingPath path;
  long num_cells = 0;
};

inline RefResult ReferenceDtw(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                              const DtwOptions& options) {
  const int n = static_cast<int>(a.rows()), m = static_cast<int>(b.rows());
  const RefWindow w = MakeRefWindow(n, m, options);
  // U and K with a border: index (i+1, j+1).
  std::vector<std::vector<double>> U(n + 1, std::vector<double>(m + 1, kInf));
  std::vector<std::vector<int>> K(n + 1, std::vector<int>(m + 1, 0));
  U[0][0] = 0;
  RefResult result;
  for (int i = 1; i <= n; ++i)
    for (int j = 1; j <= m; ++j) {
      if (!w.allowed[i - 1][j - 1]) continue;
      ++result.num_cells;
      const double diag = U[i - 1][j - 1], up = U[i - 1][j], left = U[i][j - 1];
      double best;
      int k;
      if (diag <= up && diag <= left) best = diag, k = K[i - 1][j - 1];
      else if (up <= left) best = up, k = K[i - 1][j];
      else best = left, k = K[i][j - 1];
      U[i][j] = RefCost(a, i - 1, b, j - 1, options) + best;
      K[i][j] = k + 1;
    }
  result.distance = U[n][m];
  result.path_length = K[n][m];
  int i = n, j = m;
  while (i >= 1 && j >= 1) {
    result.path.push_back({i - 1, j - 1});
    if (i == 1 && j == 1) break;
    const double diag = U[i - 1][j - 1], up = U[i - 1][j], left = U[i][j - 1];
    if (diag <= up && diag <= left) --i, --j;
    else if (up <= left) --i;
    else --j;
  }
  std::reverse(result.path.begin(), result.path.end());
  return result;
}

// Subsequence reference: U(0, j) = u(0, j); per end column the best cost, start, length.
inline SubsequenceProfile ReferenceSubsequence(const Eigen::MatrixXd& q, const Eigen::MatrixXd& s,
                                               const DtwOptions& options) {
  const int m = static_cast<int>(q.rows()), n = static_cast<int>(s.rows());
  std::vector<std::vector<double>> U(m, std::vector<double>(n, kInf));
  std::vector<std::vector<int>> B(m, std::vector<int>(n, 0)), K(m, std::vector<int>(n, 0));
  for (int j = 0; j < n; ++j) {
    U[0][j] = RefCost(q, 0, s, j, options);
    B[0][j] = j;
    K[0][j] = 1;
    for (int i = 1; i < m; ++i) {
      const double diag = j > 0 ? U[i - 1][j - 1] : kInf, up = U[i - 1][j], left = j > 0 ? U[i][j - 1] : kInf;
      int bi, bj;
      if (diag <= up && diag <= left) bi = i - 1, bj = j - 1;
      else if (up <= left) bi = i - 1, bj = j;
      else bi = i, bj = j - 1;
      const double best = (bj < 0) ? kInf : U[bi][bj];
      U[i][j] = RefCost(q, i, s, j, options) + best;
      if (bj >= 0) B[i][j] = B[bi][bj], K[i][j] = K[bi][bj] + 1;
    }
  }
  SubsequenceProfile p;
  p.distance.resize(n);
  p.begin.resize(n);
  p.path_length.resize(n);
  for (int j = 0; j < n; ++j) {
    p.distance[j] = U[m - 1][j];
    p.begin[j] = B[m - 1][j];
    p.path_length[j] = K[m - 1][j];
  }
  return p;
}

inline Eigen::MatrixXd RandomSequence(std::mt19937& rng, int rows, int cols) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd s(rows, cols);
  // A random walk: smooth like motion data, so warping matters.
  for (int k = 0; k < cols; ++k) {
    double x = normal(rng);
    for (int i = 0; i < rows; ++i) s(i, k) = (x += 0.3 * normal(rng));
  }
  return s;
}

// Checks the paper's path constraints and that the cost along the path is `distance`.
inline ::testing::AssertionResult ValidPath(const WarpingPath& path, const Eigen::MatrixXd& a,
                                            const Eigen::MatrixXd& b, const DtwOptions& options,
                                            double distance) {
  const int n = static_cast<int>(a.rows()), m = static_cast<int>(b.rows());
  if (path.empty()) return ::testing::AssertionFailure() << "empty path";
  if (!(path.front() == PathStep{0, 0})) return ::testing::AssertionFailure() << "does not start at (0,0)";
  if (!(path.back() == PathStep{n - 1, m - 1}))
    return ::testing::AssertionFailure() << "does not end at (n-1,m-1)";
  const WarpingWindow window = ComputeWindow(n, m, options);
  double cost = 0;
  for (std::size_t s = 0; s < path.size(); ++s) {
    if (!window.Contains(path[s].i, path[s].j))
      return ::testing::AssertionFailure() << "step " << s << " leaves the window";
    if (s > 0) {
      const int di = path[s].i - path[s - 1].i, dj = path[s].j - path[s - 1].j;
      if (di < 0 || dj < 0 || di > 1 || dj > 1 || (di == 0 && dj == 0))
        return ::testing::AssertionFailure() << "step " << s << " is not monotone and continuous";
    }
    cost += RefCost(a, path[s].i, b, path[s].j, options);
  }
  if (!Near(cost, distance))
    return ::testing::AssertionFailure() << "cost along path " << cost << " != distance " << distance;
  return ::testing::AssertionSuccess();
}

}  // namespace kinemo::dtw::testing
