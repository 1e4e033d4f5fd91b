// LB_Kim and (multivariate, window-aware) LB_Keogh (lower_bounds.h).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/lower_bounds.h"

namespace kinemo::dtw {
namespace {

double Finish(double squared_sum, LocalDistance distance) {
  return distance == LocalDistance::kEuclidean ? std::sqrt(squared_sum) : squared_sum;
}

}  // namespace

namespace internal {

double LbKimUnchecked(const SequenceRef& a, const SequenceRef& b, const Eigen::VectorXd& weights,
                      LocalDistance distance) {
  auto cost = [&](Eigen::Index i, Eigen::Index j) {
    double sum = 0.0;
    for (Eigen::Index k = 0; k < a.cols(); ++k) {
      const double diff = a(i, k) - b(j, k);
      sum += (weights.size() ? weights[k] : 1.0) * diff * diff;
    }
    return Finish(sum, distance);
  };
  const Eigen::Index n = a.rows(), m = b.rows();
  if (n == 1 && m == 1) return cost(0, 0);
  return cost(0, 0) + cost(n - 1, m - 1);
}

double LbKeoghUnchecked(const SequenceRef& a, const Eigen::MatrixXd& lower,
                        const Eigen::MatrixXd& upper, const Eigen::VectorXd& weights,
                        LocalDistance distance, double stop_above) {
  // Blocks of rows as Eigen array expressions (vectorised), so the early stop is checked
  // once per block. excess = max(v - upper, lower - v, 0): at most one term is positive.
  constexpr Eigen::Index kBlockRows = 32;
  const Eigen::Index n = a.rows();
  double bound = 0.0;
  Eigen::ArrayXXd excess;
  for (Eigen::Index i0 = 0; i0 < n && bound <= stop_above; i0 += kBlockRows) {
    const Eigen::Index rows = std::min(kBlockRows, n - i0);
    const auto v = a.middleRows(i0, rows).array();
    excess = (v - upper.middleRows(i0, rows).array())
                 .max(lower.middleRows(i0, rows).array() - v)
                 .max(0.0)
                 .square();
    if (weights.size() != 0) excess.rowwise() *= weights.transpose().array();
    if (distance == LocalDistance::kEuclidean) {
      bound += excess.rowwise().sum().sqrt().sum();
    } else {
      bound += excess.sum();
    }
  }
  return bound;
}

void ComputeEnvelopeUnchecked(const SequenceRef& candidate, const WarpingWindow& window,
                              Eigen::MatrixXd* lower, Eigen::MatrixXd* upper) {
  const int n = window.rows;
  const Eigen::Index d = candidate.cols();
  lower->resize(n, d);
  upper->resize(n, d);
  // Lemire, "Streaming maximum-minimum filter using no more than three comparisons per
  // element" (2006): monotone queues over a window whose both ends only move forward.
  std::vector<int> max_q(candidate.rows()), min_q(candidate.rows());
  for (Eigen::Index k = 0; k < d; ++k) {
    int max_head = 0, max_tail = 0, min_head = 0, min_tail = 0;  // [head, tail)
    int next = 0;  // next candidate frame to enter
    for (int i = 0; i < n; ++i) {
      const int lo = window.row_begin[i], hi = window.row_end[i];
      for (; next <= hi; ++next) {
        const double v = candidate(next, k);
        while (max_tail > max_head && candidate(max_q[max_tail - 1], k) <= v) --max_tail;
        max_q[max_tail++] = next;
        while (min_tail > min_head && candidate(min_q[min_tail - 1], k) >= v) --min_tail;
        min_q[min_tail++] = next;
      }
      while (max_q[max_head] < lo) ++max_head;
      while (min_q[min_head] < lo) ++min_head;
      (*upper)(i, k) = candidate(max_q[max_head], k);
      (*lower)(i, k) = candidate(min_q[min_head], k);
    }
  }
}

}  // namespace internal

double LbKim(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  return internal::LbKimUnchecked(a, b, options.dimension_weights, options.distance);
}

Envelope ComputeEnvelope(const SequenceRef& candidate, const WarpingWindow& window) {
  ValidateSequence(candidate, "envelope candidate");
  if (window.cols != candidate.rows() || window.rows < 1 ||
      static_cast<int>(window.row_begin.size()) != window.rows ||
      static_cast<int>(window.row_end.size()) != window.rows)
    throw InvalidArgument(fmt::format(
        "ComputeEnvelope: window has {} columns but the candidate has {} frames", window.cols,
        candidate.rows()));
  Envelope env;
  internal::ComputeEnvelopeUnchecked(candidate, window, &env.lower, &env.upper);
  return env;
}

double LbKeogh(const SequenceRef& a, const Envelope& envelope, const DtwOptions& options) {
  internal::ValidateOptionsOrThrow(options);
  ValidateSequence(a, "LB_Keogh query");
  if (envelope.lower.rows() != a.rows() || envelope.lower.cols() != a.cols() ||
      envelope.upper.rows() != a.rows() || envelope.upper.cols() != a.cols())
    throw InvalidArgument(fmt::format(
        "LbKeogh: envelope is {} x {} but the query is {} x {} (compute the envelope with the "
        "query's window)",
        envelope.lower.rows(), envelope.lower.cols(), a.rows(), a.cols()));
  if (options.dimension_weights.size() != 0 && options.dimension_weights.size() != a.cols())
    throw InvalidArgument("LbKeogh: dimension_weights size differs from the query's columns");
  return internal::LbKeoghUnchecked(a, envelope.lower, envelope.upper, options.dimension_weights,
                                    options.distance, std::numeric_limits<double>::infinity());
}

double LbKeoghSymmetric(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  const WarpingWindow window =
      ComputeWindow(static_cast<int>(a.rows()), static_cast<int>(b.rows()), options);
  const double forward = LbKeogh(a, ComputeEnvelope(b, window), options);
  const double backward =
      LbKeogh(b, ComputeEnvelope(a, internal::TransposeWindow(window)), options);
  return std::max(forward, backward);
}

}  // namespace kinemo::dtw
