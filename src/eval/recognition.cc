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
