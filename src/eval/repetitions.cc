#include "kinemo/eval/repetitions.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/subsequence.h"

namespace kinemo::eval {

std::string_view ToString(RepetitionMethod method) {
  switch (method) {
    case RepetitionMethod::kCycles: return "cycles";
    case RepetitionMethod::kSubsequenceDtw: return "subsequence_dtw";
  }
  return "?";
}

RepetitionMethod RepetitionMethodFromString(std::string_view name) {
  if (name == "cycles") return RepetitionMethod::kCycles;
  if (name == "subsequence_dtw") return RepetitionMethod::kSubsequenceDtw;
  throw InvalidArgument(fmt::format("unknown repetition method '{}' (known: cycles, subsequence_dtw)", name));
}

bool RepetitionOptions::IsValid(std::string* error) const {
  if (!(match_threshold_factor > 0) || !std::isfinite(match_threshold_factor)) {
    if (error) *error = "match_threshold_factor must be positive and finite";
    return false;
  }
  if (!(exit_share >= 0 && exit_share < enter_share && enter_share <= 1.5)) {
    if (error) *error = fmt::format("need 0 <= exit_share < enter_share <= 1.5, got {} and {}", exit_share, enter_share);
    return false;
  }
  if (!(min_length_share >= 0)) {
    if (error) *error = "min_length_share must be >= 0";
    return false;
  }
  return true;
}

namespace {

// Evaluates each segment (frames of the prepared series) of `motion` against the template.
void ScoreSegments(const MotionTemplate& t, const Motion& motion, const PreparedSeries& s,
                   const std::vector<std::pair<int, int>>& segments, const RepetitionOptions& options,
                   RepetitionResult* result) {
  const int n = s.num_frames();
  const double scale = static_cast<double>(motion.num_frames() - 1) / std::max(1, n - 1);
  for (const auto& [begin, end] : segments) {
    Repetition r;
    r.begin_frame = static_cast<int>(std::lround(begin * scale));
    r.end_frame = std::min(motion.num_frames() - 1, static_cast<int>(std::lround(end * scale)));
    r.begin_s = motion.time_s(r.begin_frame);
    r.end_s = motion.time_s(r.end_frame);
    const Evaluation e = Evaluate(t, motion.Slice(r.begin_frame, r.end_frame + 1), options.evaluate);
    r.score = e.score;
    r.threshold = e.threshold;
    r.standard = e.standard;
    r.mirrored = e.mirrored;
    r.feedback = e.feedback;
    result->repetitions.push_back(std::move(r));
  }
}

// Subsequence-DTW segmentation: the k best non-overlapping template matches below the
// threshold, in time order.
std::vector<std::pair<int, int>> TemplateMatches(const MotionTemplate& t, const PreparedSeries& s,
                                                 const RepetitionOptions& options) {
  dtw::SubsequenceOptions o;
  o.distance = dtw::LocalDistance::kEuclidean;
  // The weights of RecognitionDistance (recognition.cc): each angle in units of its
  // typical band, divided by the number of angles, so D/K is on the recognition scale.
  // An angle whose band exceeds internal::kMaxMeaningfulBandDeg anywhere is left out:
  // near its undefined pose it jumps by up to 360 deg between branches within one
  // continuous recording (UI-PRMD m07 right shoulder flexion), and one such jump outweighs
  // every other angle. With no angle left, all are kept.
  o.dimension_weights.resize(t.num_angles());
  int trusted = 0;
  for (int a = 0; a < t.num_angles(); ++a) trusted += t.band_deg.col(a).maxCoeff() <= internal::kMaxMeaningfulBandDeg;
  for (int a = 0; a < t.num_angles(); ++a) {
    const double band = t.band_deg.col(a).mean();
    const bool use = trusted == 0 || t.band_deg.col(a).maxCoeff() <= internal::kMaxMeaningfulBandDeg;
    o.dimension_weights[a] = use ? 1.0 / (band * band * t.num_angles()) : 0.0;
  }
  // Ranked by the DP's own sum D, not D/K: stretching a match through the rest frames
  // between two repetitions adds cheap steps that lower D/K, so ranking by D/K picks
  // matches straddling two repetitions; D only grows with every extra step. The D/K
  // threshold is applied afterwards.
  o.ranking = dtw::MatchRanking::kDistance;
  const int min_frames = std::max(3, static_cast<int>(options.min_length_share * t.typical_frames));
  o.min_match_frames = min_frames;
  o.max_matches = std::max(1, s.num_frames() / min_frames);
  KINEMO_CHECK_MSG(t.recognition_threshold > 0, "a built template has a positive recognition threshold");
  const double max_normalized = t.recognition_threshold * options.match_threshold_factor;
  // On the template's branch of every circular angle (internal::AlignBranches): the
  // whole recording was unwrapped as one series, so its branch is its own.
  std::vector<Eigen::MatrixXd> candidates = {internal::AlignBranches(s.degrees, t.mean_deg)};
  // A one-sided movement (ActionSpec::mirror_to_active_side) may be done with either side
  // within one continuous recording (PrepareSeries can turn a whole recording over, not a
  // part of it): the mirrored recording is matched as well, and the best matches of
  // either kept when they do not overlap.
  if (t.spec.mirror_to_active_side) {
    Eigen::MatrixXd mirrored(s.degrees.rows(), s.degrees.cols());
    for (int a = 0; a < t.num_angles(); ++a) {
      double sign = 1;
      const auto it = std::find(t.angles.begin(), t.angles.end(), MirrorAngleName(t.angles[a], &sign));
      mirrored.col(a) = sign * s.degrees.col(it == t.angles.end() ? a : it - t.angles.begin());
    }
    candidates.push_back(internal::AlignBranches(mirrored, t.mean_deg));
  }
  o.compute_path = true;
  const int last = t.num_frames() - 1;
  std::vector<dtw::SubsequenceMatch> matches;
  for (const auto& x : candidates)
    for (auto& m : dtw::FindSubsequenceMatches(t.mean_deg, x, o))
      if (m.normalized_distance <= max_normalized) matches.push_back(std::move(m));
  std::sort(matches.begin(), matches.end(), [](const auto& a, const auto& b) { return a.distance < b.distance; });
  std::vector<std::pair<int, int>> segments;
  for (const auto& m : matches) {
    // Boundary trimming: the open begin lets the match stay on the template's first
    // frame (its starting rest pose) across any number of rest frames before the
    // movement, which at a recording boundary are the previous person's last frames
    // (the placement test in tests/eval/real_data_test.cc failed by up to 7 frames);
    // likewise at the end. The repetition starts at the last frame matched to the
    // template's first frame and ends at the first frame matched to its last.
    int begin = m.begin, end = m.end;
    for (const auto& step : m.path) {
      if (step.i == 0) begin = std::max(begin, step.j);
      if (step.i == last) end = std::min(end, step.j);
    }
    if (end <= begin) begin = m.begin, end = m.end;  // a one-frame template: keep the match
    // Two repetitions may share their boundary frame (the rest pose that ends one begins
    // the next, as FindCycles' segments do); more than that is one movement matched
    // twice. (The original and the mirrored recording are matched separately, so their
    // matches are not kept apart by the DP: UI-PRMD m07 s09 e02's match ended on the
    // frame where the mirrored s10 e01's began and was dropped.)
    bool overlaps = false;
    for (const auto& [b, e] : segments) overlaps = overlaps || !(end <= b || begin >= e);
    if (!overlaps) segments.push_back({begin, end});
  }
  std::sort(segments.begin(), segments.end());
  return segments;
}

}  // namespace

std::vector<std::pair<int, int>> FindCycles(const Eigen::VectorXd& y, double range_deg,
                                            const RepetitionOptions& options, int min_frames) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("repetitions: " + error);
  if (!(range_deg > 0) || !std::isfinite(range_deg))
    throw InvalidArgument(fmt::format("repetitions: the range of motion must be positive, got {}", range_deg));
  if (!y.allFinite()) throw InvalidArgument("repetitions: the main angle has non-finite values");
  const int n = static_cast<int>(y.size());
  std::vector<std::pair<int, int>> segments;
  if (n < 2) return segments;
  const double enter = options.enter_share * range_deg, leave = options.exit_share * range_deg;
  // Candidate peaks: local maxima (the first frame of a plateau), the two ends included
  // so that a recording cut at the top of a repetition still counts it.
  struct Peak {
    int frame;
    double base;  // the higher of the two lowest points towards a higher peak (prominence base)
  };
  std::vector<Peak> kept;
  constexpr double kLowest = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const double left = i == 0 ? kLowest : y[i - 1], right = i == n - 1 ? kLowest : y[i + 1];
    if (!(y[i] > left && y[i] >= right)) continue;
    // Topographic prominence: walk each way until the angle rises above this peak (to the
    // left also at an equal one, so of two equal humps only the first keeps the outer
    // base); the lowest point on the way is that side's base, and the higher base is
    // where this peak's own rest lies. A local base, not one rest level for the whole
    // recording: people's (and one person's successive) rest postures differ.
    double left_base = y[i], right_base = y[i];
    for (int k = i - 1; k >= 0 && y[k] < y[i]; --k) left_base = std::min(left_base, y[k]);
    for (int k = i + 1; k < n && y[k] <= y[i]; ++k) right_base = std::min(right_base, y[k]);
    const double base = std::max(left_base, right_base);
    if (y[i] - base < enter) continue;
    // Hysteresis: a second peak is a new repetition only if the angle went back down to
    // within `leave` of the higher of the two peaks' rest levels in between; otherwise
    // the two are one repetition. (Against the lower one, UI-PRMD m01 s02's third squat
    // merged with its second: one rest level far below the other.)
    if (!kept.empty()) {
      const int previous = kept.back().frame;
      const double dip = y.segment(previous, i - previous + 1).minCoeff();
      if (dip > std::max(base, kept.back().base) + leave) {
        if (y[i] > y[previous]) kept.back().frame = i;
        kept.back().base = std::min(kept.back().base, base);
        continue;
      }
    }
    kept.push_back({i, base});
  }
  // Bounds: from the peak outwards to where the angle is back within `leave` of the
  // lowest point between this repetition and its neighbour, then on down the slope to
  // its foot (the rest frames beyond belong to neither repetition).
  int previous_end = 0;
  for (size_t c = 0; c < kept.size(); ++c) {
    const int peak = kept[c].frame;
    const int next_peak = c + 1 < kept.size() ? kept[c + 1].frame : n - 1;
    const int left_limit = c == 0 ? 0 : kept[c - 1].frame;
    const double left_rest = y.segment(left_limit, peak - left_limit + 1).minCoeff();
    const double right_rest = y.segment(peak, next_peak - peak + 1).minCoeff();
    int begin = peak;
    while (begin > left_limit && y[begin] > left_rest + leave) --begin;
    while (begin > left_limit && y[begin - 1] < y[begin]) --begin;
    begin = std::max(begin, previous_end);
    int end = peak;
    while (end < next_peak && y[end] > right_rest + leave) ++end;
    while (end < next_peak && y[end + 1] < y[end]) ++end;
    if (end - begin + 1 < min_frames) continue;
    segments.push_back({begin, end});
    previous_end = end;
  }
  return segments;
}

RepetitionResult SegmentRepetitions(const MotionTemplate& t, const Motion& motion, const RepetitionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("repetitions: " + error);
  const PreparedSeries s = PrepareSeries(motion, t.spec, t.angles);
  if (options.method == RepetitionMethod::kSubsequenceDtw) {
    RepetitionResult result;
    result.method = RepetitionMethod::kSubsequenceDtw;
    if (t.recognition_threshold <= 0)
      throw InvalidArgument("repetitions: the template has no recognition threshold (built by an older version?); "
                            "rebuild it or use the cycles method");
    ScoreSegments(t, motion, s, TemplateMatches(t, s, options), options, &result);
    return result;
  }
  const int main = MainAngle(t);
  RepetitionResult result;
  result.main_angle = t.angles[main];
  const bool rises = AngleRises(t, main);
  Eigen::VectorXd y = s.degrees.col(main);
  if (!rises) y = -y;
  // One-sided movement: a repetition done with the other side counts too (the partner
  // angle, same orientation, frame by frame the one that is further up).
  if (t.spec.mirror_to_active_side) {
    double sign = 1;
    const auto it = std::find(t.angles.begin(), t.angles.end(), MirrorAngleName(t.angles[main], &sign));
    if (it != t.angles.end() && it - t.angles.begin() != main) {
      result.main_angle_partner = *it;
      Eigen::VectorXd other = sign * s.degrees.col(it - t.angles.begin());
      if (!rises) other = -other;
      y = y.cwiseMax(other);
    }
  }
  // The range of every training repetition, correct or not (MotionTemplate::
  // repetition_rom_deg): a poor repetition is still one. rom_mean_deg (correct ones only)
  // put UI-PRMD m07's enter level at 74 deg above rest, above the 70 deg that an
  // incorrect s08 execution reaches.
  const double range = RepetitionRangeDeg(t, main);
  const int min_length = std::max(3, static_cast<int>(options.min_length_share * t.typical_frames));
  ScoreSegments(t, motion, s, FindCycles(y, range, options, min_length),
                options, &result);
  return result;
}

}  // namespace kinemo::eval
