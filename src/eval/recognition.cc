#include "kinemo/eval/recognition.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"

namespace kinemo::eval {
namespace {

dtw::DtwOptions RecognitionOptionsFor(const MotionTemplate& t) {
  dtw::DtwOptions o = internal::SpecDtwOptions(t.spec, false);
  o.dimension_weights.resize(t.num_angles());
  for (int a = 0; a < t.num_angles(); ++a) {
    const double band = t.band_deg.col(a).mean();
    o.dimension_weights[a] = 1.0 / (band * band * t.num_angles());
  }
  return o;
}

}  // namespace

double RecognitionDistance(const MotionTemplate& t, const PreparedSeries& series) {
  const PreparedSeries s = internal::SelectAngles(series, t.angles);
  return dtw::Dtw(internal::ApplyOffset(t.spec, s.degrees, t.mean_deg), t.mean_deg, RecognitionOptionsFor(t))
      .normalized_distance;
}

bool RecognitionOptions::IsValid(std::string* error) const {
  if (!std::isfinite(rejection_factor)) {
    if (error) *error = "rejection_factor must be finite";
    return false;
  }
  return true;
}

RecognitionResult Recognize(const std::vector<MotionTemplate>& library, const Motion& motion,
                            const RecognitionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("recognize: " + error);
  if (library.empty()) throw InvalidArgument("recognize: the template library is empty");
  std::vector<int> order(library.size());
  std::iota(order.begin(), order.end(), 0);
  const double n = motion.num_frames();
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return std::abs(library[a].typical_frames - n) < std::abs(library[b].typical_frames - n);
  });
  RecognitionResult result;
  double best = std::numeric_limits<double>::infinity();
  for (int idx : order) {
    const MotionTemplate& t = library[idx];
    const PreparedSeries s = PrepareSeries(motion, t.spec, t.angles);
    dtw::DtwOptions o = RecognitionOptionsFor(t);
    // D/K >= D / (n + m - 1) since K <= n + m - 1: abandoning above best * (n + m - 1)
    // never drops a template that could be nearer.
    if (std::isfinite(best)) o.abandon_above = best * (s.num_frames() + t.num_frames() - 1);
    const auto r = dtw::Dtw(internal::ApplyOffset(t.spec, s.degrees, t.mean_deg), t.mean_deg, o);
    RecognitionCandidate c;
    c.template_index = idx;
    c.action = t.spec.id;
    c.threshold = t.recognition_threshold * options.rejection_factor;
    c.abandoned = r.abandoned;
    c.distance = r.abandoned ? std::numeric_limits<double>::infinity() : r.normalized_distance;
    if (r.abandoned) ++result.dtw_abandoned;
    if (c.distance < best) best = c.distance;
    result.candidates.push_back(c);
  }
  std::sort(result.candidates.begin(), result.candidates.end(),
            [](const auto& a, const auto& b) { return a.distance < b.distance; });
  const auto& nearest = result.candidates.front();
  result.distance = nearest.distance;
  const bool rejected = options.rejection_factor > 0 && nearest.threshold > 0 && nearest.distance > nearest.threshold;
  if (!rejected) {
    result.best = nearest.template_index;
    result.action = nearest.action;
  }
  return result;
}

}  // namespace kinemo::eval

namespace kinemo::eval {

bool ExemplarOptions::IsValid(std::string* error) const {
  // LB_Keogh and the band need a few frames; below 8 a repetition's shape is gone.
  constexpr int kMinResampledFrames = 8;
  if (resampled_frames < kMinResampledFrames) {
    if (error) *error = fmt::format("resampled_frames must be >= {}, got {}", kMinResampledFrames, resampled_frames);
    return false;
  }
  if (!(band_fraction > 0 && band_fraction <= 1)) {
    if (error) *error = fmt::format("band_fraction must be in (0, 1], got {}", band_fraction);
    return false;
  }
  if (!std::isfinite(rejection_factor)) {
    if (error) *error = "rejection_factor must be finite";
    return false;
  }
  if (!(min_scale_deg > 0) || !std::isfinite(min_scale_deg)) {
    if (error) *error = "min_scale_deg must be positive and finite";
    return false;
  }
  for (const auto& a : angles)
    if (!IsKnownAngle(a)) {
      if (error) *error = fmt::format("unknown angle '{}'", a);
      return false;
    }
  return true;
}

namespace {

// Linear resampling of the rows of x onto `frames` evenly spaced points spanning it.
Eigen::MatrixXd ResampleRows(const Eigen::MatrixXd& x, int frames) {
  Eigen::MatrixXd out(frames, x.cols());
  const int n = static_cast<int>(x.rows());
  for (int f = 0; f < frames; ++f) {
    const double pos = n == 1 ? 0.0 : static_cast<double>(f) * (n - 1) / (frames - 1);
    const int i = std::min(static_cast<int>(pos), n - 1);
    const int j = std::min(i + 1, n - 1);
    const double w = pos - i;
    out.row(f) = (1.0 - w) * x.row(i) + w * x.row(j);
  }
  return out;
}

}  // namespace

Eigen::MatrixXd ExemplarRecognizer::Unscaled(const Motion& motion, bool to_active_side) const {
  ActionSpec spec = ActionSpec::Generic();  // default filter and rate; the angles are ours
  spec.mirror_to_active_side = to_active_side;
  return ResampleRows(PrepareSeries(motion, spec, angles_).degrees, options_.resampled_frames);
}

Eigen::MatrixXd ExemplarRecognizer::Describe(const Motion& motion, bool to_active_side) const {
  return Unscaled(motion, to_active_side).array().rowwise() * inverse_scale_.array();
}

ExemplarRecognizer::ExemplarRecognizer(const std::vector<LabelledRecording>& exemplars,
                                       const ExemplarOptions& options)
    : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("exemplar recognition: " + error);
  if (exemplars.empty()) throw InvalidArgument("exemplar recognition: no exemplar recordings");
  angles_ = options.angles.empty() ? AngleCatalogueNames() : options.angles;
  std::vector<Eigen::MatrixXd> series;
  for (const auto& e : exemplars) {
    if (e.motion == nullptr) throw InvalidArgument("exemplar recognition: null motion for label '" + e.label + "'");
    series.push_back(Unscaled(*e.motion, e.mirror_to_active_side));
    labels_.push_back(e.label);
  }
  // Pooled standard deviation per angle over every exemplar frame.
  const int d = static_cast<int>(angles_.size());
  Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(d), sq = Eigen::RowVectorXd::Zero(d);
  double count = 0;
  for (const auto& s : series) {
    sum += s.colwise().sum();
    sq += s.array().square().colwise().sum().matrix();
    count += static_cast<double>(s.rows());
  }
  inverse_scale_.resize(d);
  for (int a = 0; a < d; ++a) {
    const double mean = sum[a] / count;
    const double sd = std::sqrt(std::max(0.0, sq[a] / count - mean * mean));
    inverse_scale_[a] = 1.0 / std::max(sd, options.min_scale_deg);
  }
  for (auto& s : series) s = s.array().rowwise() * inverse_scale_.array();
  if (options.calibrate_rejection) CalibrateRejection(exemplars, series);
  std::array<std::vector<Eigen::MatrixXd>, 2> parts;
  for (size_t e = 0; e < series.size(); ++e) {
    const int k = exemplars[e].mirror_to_active_side ? 1 : 0;
    parts[k].push_back(std::move(series[e]));
    members_[k].push_back(static_cast<int>(e));
  }
  for (int k = 0; k < 2; ++k)
    if (!parts[k].empty()) libraries_[k] = std::make_unique<const dtw::TemplateLibrary>(std::move(parts[k]));
}

dtw::DtwOptions ExemplarRecognizer::DtwSettings() const {
  dtw::DtwOptions o;
  o.distance = dtw::LocalDistance::kEuclidean;
  o.window = dtw::WindowKind::kSakoeChiba;
  o.band_fraction = options_.band_fraction;
  return o;
}

void ExemplarRecognizer::CalibrateRejection(const std::vector<LabelledRecording>& exemplars,
                                            const std::vector<Eigen::MatrixXd>& series) {
  const dtw::DtwOptions o = DtwSettings();
  std::map<std::string, std::vector<double>> nearest;  // per label
  for (size_t a = 0; a < series.size(); ++a) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t b = 0; b < series.size(); ++b) {
      if (b == a || labels_[b] != labels_[a]) continue;
      if (!exemplars[a].group.empty() && exemplars[b].group == exemplars[a].group) continue;
      best = std::min(best, dtw::DtwDistance(series[a], series[b], o));
    }
    if (std::isfinite(best)) nearest[labels_[a]].push_back(best);
  }
  // The rule of MotionTemplate::recognition_threshold (template.cc): median + 3 x 1.4826
  // MAD. Fewer than 3 distances give no usable spread: that label is never rejected.
  constexpr double kSigma = 3.0, kMadToSigma = 1.4826;
  constexpr size_t kMinDistances = 3;
  for (auto& [label, d] : nearest) {
    if (d.size() < kMinDistances) continue;
    const double med = internal::Median(d);
    std::vector<double> dev;
    for (double v : d) dev.push_back(std::abs(v - med));
    thresholds_[label] = med + kSigma * internal::Median(dev) * kMadToSigma;
  }
}

double ExemplarRecognizer::Threshold(const std::string& label) const {
  const auto it = thresholds_.find(label);
  return it == thresholds_.end() ? std::numeric_limits<double>::infinity() : it->second;
}

ExemplarMatch ExemplarRecognizer::Recognize(const Motion& motion) const {
  dtw::SearchOptions o;
  o.dtw.distance = dtw::LocalDistance::kEuclidean;
  o.dtw.window = dtw::WindowKind::kSakoeChiba;
  o.dtw.band_fraction = options_.band_fraction;
  o.k = 1;
  ExemplarMatch m;
  // The query as recorded against the two-sided exemplars and turned to its active side
  // against the one-sided ones; both sums D are over the same scaled angles and length,
  // so the nearer of the two is the nearest exemplar.
  for (int k = 0; k < 2; ++k) {
    if (!libraries_[k]) continue;
    const dtw::SearchResult r = libraries_[k]->Search(Describe(motion, k == 1), o);
    m.search.num_templates += r.summary.num_templates;
    m.search.pruned_by_lb_kim += r.summary.pruned_by_lb_kim;
    m.search.pruned_by_lb_keogh += r.summary.pruned_by_lb_keogh;
    m.search.abandoned_dtw += r.summary.abandoned_dtw;
    m.search.full_dtw += r.summary.full_dtw;
    if (r.neighbors.empty()) continue;
    if (m.best < 0 || r.neighbors.front().distance < m.distance) {
      m.best = members_[k][r.neighbors.front().index];
      m.distance = r.neighbors.front().distance;
    }
  }
  if (m.best < 0) return m;
  m.nearest_label = labels_[m.best];
  m.threshold = Threshold(m.nearest_label);
  m.rejected = options_.rejection_factor > 0 && m.distance > m.threshold * options_.rejection_factor;
  m.label = m.rejected ? "" : m.nearest_label;
  return m;
}

}  // namespace kinemo::eval
