#include "internal.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::eval::internal {

dtw::DtwOptions SpecDtwOptions(const ActionSpec& spec, bool with_path) {
  dtw::DtwOptions o;
  o.distance = dtw::LocalDistance::kEuclidean;
  o.window = dtw::WindowKind::kSakoeChiba;
  o.band_fraction = spec.band_fraction;
  o.compute_path = with_path;
  return o;
}

Eigen::MatrixXd MapOntoTemplateAxis(const Eigen::MatrixXd& execution, const dtw::WarpingPath& path,
                                    int template_frames) {
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(template_frames, execution.cols());
  Eigen::VectorXd count = Eigen::VectorXd::Zero(template_frames);
  for (const auto& step : path) {
    KINEMO_CHECK(step.j >= 0 && step.j < template_frames && step.i >= 0 && step.i < execution.rows());
    sum.row(step.j) += execution.row(step.i);
    count[step.j] += 1.0;
  }
  for (int j = 0; j < template_frames; ++j) {
    KINEMO_CHECK_MSG(count[j] > 0, "a continuous warping path visits every template frame");
    sum.row(j) /= count[j];
  }
  return sum;
}

namespace {
double ColumnMedian(const Eigen::MatrixXd& x, int c) {
  std::vector<double> v(x.col(c).data(), x.col(c).data() + x.rows());
  return v.empty() ? 0.0 : Median(std::move(v));
}
}  // namespace

Eigen::MatrixXd AlignBranchesTo(const Eigen::MatrixXd& execution, const Eigen::RowVectorXd& reference_deg) {
  KINEMO_CHECK(reference_deg.size() == execution.cols());
  Eigen::MatrixXd out = execution;
  for (int c = 0; c < out.cols(); ++c) {
    const double turns = std::round((reference_deg[c] - ColumnMedian(execution, c)) / 360.0);
    if (turns != 0.0) out.col(c).array() += 360.0 * turns;
  }
  return out;
}

Eigen::MatrixXd AlignBranches(const Eigen::MatrixXd& execution, const Eigen::MatrixXd& template_mean) {
  Eigen::RowVectorXd reference(template_mean.cols());
  for (int c = 0; c < template_mean.cols(); ++c) reference[c] = ColumnMedian(template_mean, c);
  return AlignBranchesTo(execution, reference);
}

Eigen::RowVectorXd CircularMeanOfMedians(const std::vector<const Eigen::MatrixXd*>& recordings) {
  KINEMO_CHECK(!recordings.empty());
  const int cols = static_cast<int>(recordings.front()->cols());
  constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
  Eigen::RowVectorXd out(cols);
  for (int c = 0; c < cols; ++c) {
    double s = 0, co = 0;
    for (const auto* x : recordings) {
      const double m = ColumnMedian(*x, c) * kDegToRad;
      s += std::sin(m);
      co += std::cos(m);
    }
    out[c] = std::atan2(s, co) / kDegToRad;
  }
  return out;
}

Eigen::MatrixXd ApplyOffset(const ActionSpec& spec, const Eigen::MatrixXd& execution_in,
                            const Eigen::MatrixXd& template_mean) {
  return ApplyStartOffset(spec, AlignBranches(execution_in, template_mean), template_mean);
}

Eigen::MatrixXd ApplyStartOffset(const ActionSpec& spec, const Eigen::MatrixXd& execution,
                                 const Eigen::MatrixXd& template_mean) {
  if (spec.offset == OffsetMode::kNone) return execution;
  // The starting pose: the first frames (0.1 s at 30 Hz) of both.
  constexpr int kPoseFrames = 3;
  const int ne = std::min<int>(kPoseFrames, static_cast<int>(execution.rows()));
  const int nt = std::min<int>(kPoseFrames, static_cast<int>(template_mean.rows()));
  const Eigen::RowVectorXd shift =
      template_mean.topRows(nt).colwise().mean() - execution.topRows(ne).colwise().mean();
  return execution.rowwise() + shift;
}

Eigen::VectorXd RangeOfMotion(const Eigen::MatrixXd& x) {
  Eigen::VectorXd rom(x.cols());
  std::vector<double> v;
  for (int c = 0; c < x.cols(); ++c) {
    if (x.rows() == 0) {
      rom[c] = 0.0;
      continue;
    }
    v.assign(x.col(c).data(), x.col(c).data() + x.rows());
    // Two order statistics by selection (O(n)) rather than a full sort: this runs on
    // every evaluation (bench/eval_benchmark) and a sort was ~8% of it.
    const auto rank = [&](double q) { return static_cast<size_t>(std::lround(q * (v.size() - 1))); };
    const size_t lo = rank(0.05), hi = rank(0.95);
    std::nth_element(v.begin(), v.begin() + hi, v.end());
    const double high = v[hi];
    // After the first selection every element before `hi` is <= v[hi], so the low
    // percentile lies in that prefix.
    std::nth_element(v.begin(), v.begin() + lo, v.begin() + hi + 1);
    rom[c] = high - v[lo];
  }
  return rom;
}

double Auc(const std::vector<double>& scores, const std::vector<bool>& positive) {
  std::vector<int> idx(scores.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return scores[a] < scores[b]; });
  // Mann-Whitney U with average ranks for ties.
  double rank_sum = 0;
  size_t n_pos = 0;
  for (size_t k = 0; k < idx.size();) {
    size_t e = k;
    while (e + 1 < idx.size() && scores[idx[e + 1]] == scores[idx[k]]) ++e;
    const double avg_rank = 0.5 * (k + e) + 1.0;
    for (size_t t = k; t <= e; ++t)
      if (positive[idx[t]]) {
        rank_sum += avg_rank;
        ++n_pos;
      }
    k = e + 1;
  }
  const size_t n_neg = scores.size() - n_pos;
  if (n_pos == 0 || n_neg == 0) return 0.5;
  return (rank_sum - n_pos * (n_pos + 1) / 2.0) / (static_cast<double>(n_pos) * n_neg);
}

Eigen::VectorXd FitLogistic(const Eigen::MatrixXd& x, const std::vector<bool>& positive, double l2,
                            double* bias) {
  const int n = static_cast<int>(x.rows()), p = static_cast<int>(x.cols());
  const double n_pos = static_cast<double>(std::count(positive.begin(), positive.end(), true));
  const double n_neg = n - n_pos;
  Eigen::MatrixXd xa(n, p + 1);
  xa << x, Eigen::VectorXd::Ones(n);
  Eigen::VectorXd y(n), sw(n);
  for (int i = 0; i < n; ++i) {
    y[i] = positive[i] ? 1.0 : 0.0;
    // Class-balanced weights: each class carries half the total weight.
    sw[i] = positive[i] ? 0.5 * n / std::max(n_pos, 1.0) : 0.5 * n / std::max(n_neg, 1.0);
  }
  Eigen::VectorXd beta = Eigen::VectorXd::Zero(p + 1);
  Eigen::MatrixXd penalty = l2 * Eigen::MatrixXd::Identity(p + 1, p + 1);
  penalty(p, p) = 1e-8;  // the bias is not shrunk
  constexpr int kMaxNewtonIterations = 50;
  constexpr double kNewtonTolerance = 1e-10;
  for (int it = 0; it < kMaxNewtonIterations; ++it) {
    const Eigen::VectorXd eta = xa * beta;
    Eigen::VectorXd mu(n), s(n);
    for (int i = 0; i < n; ++i) {
      mu[i] = 1.0 / (1.0 + std::exp(-eta[i]));
      s[i] = sw[i] * mu[i] * (1 - mu[i]);
    }
    const Eigen::VectorXd grad = xa.transpose() * (sw.cwiseProduct(mu - y)) + penalty * beta;
    const Eigen::MatrixXd hess = xa.transpose() * s.asDiagonal() * xa + penalty;
    const Eigen::VectorXd step = hess.ldlt().solve(grad);
    beta -= step;
    if (step.norm() < kNewtonTolerance) break;
  }
  *bias = beta[p];
  return beta.head(p);
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
  return m;
}

PreparedSeries SelectAngles(const PreparedSeries& s, const std::vector<std::string>& names) {
  PreparedSeries out;
  out.names = names;
  out.degrees.resize(s.degrees.rows(), static_cast<Eigen::Index>(names.size()));
  out.missing_fraction.resize(static_cast<Eigen::Index>(names.size()));
  out.mean_confidence.resize(static_cast<Eigen::Index>(names.size()));
  for (size_t k = 0; k < names.size(); ++k) {
    auto it = std::find(s.names.begin(), s.names.end(), names[k]);
    if (it == s.names.end()) throw InvalidArgument(fmt::format("prepared series has no angle '{}'", names[k]));
    const auto c = static_cast<Eigen::Index>(it - s.names.begin());
    out.degrees.col(static_cast<Eigen::Index>(k)) = s.degrees.col(c);
    out.missing_fraction[static_cast<Eigen::Index>(k)] = s.missing_fraction[c];
    out.mean_confidence[static_cast<Eigen::Index>(k)] = s.mean_confidence[c];
  }
  return out;
}

}  // namespace kinemo::eval::internal
