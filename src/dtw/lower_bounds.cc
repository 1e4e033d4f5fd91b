// LB_Kim and (multivariate, window-aware) LB_Keogh (lower_bounds.h).
#include <cmath>
#include <deque>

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

double LbKim(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  const Eigen::VectorXd w = options.dimension_weights.size() ? options.dimension_weights
                                                              : Eigen::VectorXd::Ones(a.cols());
  auto cost = [&](Eigen::Index i, Eigen::Index j) {
    return Finish((a.row(i) - b.row(j)).array().square().matrix().dot(w), options.distance);
  };
  const Eigen::Index n = a.rows(), m = b.rows();
  if (n == 1 && m == 1) return cost(0, 0);
  return cost(0, 0) + cost(n - 1, m - 1);
}

Envelope ComputeEnvelope(const SequenceRef& candidate, const WarpingWindow& window) {
  ValidateSequence(candidate, "envelope candidate");
  if (window.cols != candidate.rows() || window.rows < 1)
    throw InvalidArgument(fmt::format(
        "ComputeEnvelope: window has {} columns but the candidate has {} frames", window.cols,
        candidate.rows()));
  const int n = window.rows;
  const Eigen::Index d = candidate.cols();
  Envelope env;
  env.lower.resize(n, d);
  env.upper.resize(n, d);
  // Lemire, "Streaming maximum-minimum filter using no more than three comparisons per
  // element" (2006): monotone deques over a window whose both ends only move forward.
  std::deque<int> max_q, min_q;
  for (Eigen::Index k = 0; k < d; ++k) {
    max_q.clear();
    min_q.clear();
    int next = 0;  // next candidate frame to enter
    for (int i = 0; i < n; ++i) {
      const int lo = window.row_begin[i], hi = window.row_end[i];
      for (; next <= hi; ++next) {
        const double v = candidate(next, k);
        while (!max_q.empty() && candidate(max_q.back(), k) <= v) max_q.pop_back();
        max_q.push_back(next);
        while (!min_q.empty() && candidate(min_q.back(), k) >= v) min_q.pop_back();
        min_q.push_back(next);
      }
      while (max_q.front() < lo) max_q.pop_front();
      while (min_q.front() < lo) min_q.pop_front();
      env.upper(i, k) = candidate(max_q.front(), k);
      env.lower(i, k) = candidate(min_q.front(), k);
    }
  }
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
  const bool weighted = options.dimension_weights.size() != 0;
  if (weighted && options.dimension_weights.size() != a.cols())
    throw InvalidArgument("LbKeogh: dimension_weights size differs from the query's columns");
  double bound = 0.0;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    double sum = 0.0;
    for (Eigen::Index k = 0; k < a.cols(); ++k) {
      const double v = a(i, k);
      const double excess = v > envelope.upper(i, k)   ? v - envelope.upper(i, k)
                            : v < envelope.lower(i, k) ? envelope.lower(i, k) - v
                                                       : 0.0;
      sum += (weighted ? options.dimension_weights[k] : 1.0) * excess * excess;
    }
    bound += Finish(sum, options.distance);
  }
  return bound;
}

double LbKeoghSymmetric(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  const WarpingWindow window = ComputeWindow(static_cast<int>(a.rows()), static_cast<int>(b.rows()), options);
  const double forward = LbKeogh(a, ComputeEnvelope(b, window), options);
  const double backward = LbKeogh(b, ComputeEnvelope(a, internal::TransposeWindow(window)), options);
  return std::max(forward, backward);
}

}  // namespace kinemo::dtw
