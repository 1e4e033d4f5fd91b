#include "kinemo/eval/repetitions.h"

#include <algorithm>
#include <cmath>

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
  o.dimension_weights.resize(t.num_angles());
  for (int a = 0; a < t.num_angles(); ++a) {
    const double band = t.band_deg.col(a).mean();
    o.dimension_weights[a] = 1.0 / (band * band * t.num_angles());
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
  std::vector<std::pair<int, int>> segments;
  // On the template's branch of every circular angle (internal::AlignBranches): the
  // whole recording was unwrapped as one series, so its branch is its own.
  const Eigen::MatrixXd x = internal::AlignBranches(s.degrees, t.mean_deg);
  for (const auto& m : dtw::FindSubsequenceMatches(t.mean_deg, x, o))
    if (m.normalized_distance <= max_normalized) segments.push_back({m.begin, m.end});
  std::sort(segments.begin(), segments.end());
  return segments;
}

}  // namespace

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
  // Main angle: largest template range among the angles driving the path.
  Eigen::VectorXd rom = internal::RangeOfMotion(t.mean_deg);
  for (int a = 0; a < rom.size(); ++a)
    if (t.alignment_weights[a] <= 0) rom[a] = -1;
  int main = 0;
  rom.maxCoeff(&main);
  RepetitionResult result;
  result.main_angle = t.angles[main];
  const auto tcol = t.mean_deg.col(main);
  const bool rises = std::abs(tcol.maxCoeff() - tcol[0]) >= std::abs(tcol[0] - tcol.minCoeff());
  const int n = s.num_frames();
  Eigen::VectorXd y = s.degrees.col(main);
  if (!rises) y = -y;
  std::vector<double> sorted(y.data(), y.data() + n);
  std::sort(sorted.begin(), sorted.end());
  const double rest = sorted[static_cast<size_t>(0.05 * (n - 1))];
  const double range = t.rom_mean_deg[main];
  const double enter = rest + options.enter_share * range, leave = rest + options.exit_share * range;
  const int min_length = static_cast<int>(options.min_length_share * t.typical_frames);
  // Hysteresis crossings: up at `enter`, down at `leave`.
  std::vector<std::pair<int, int>> cycles;  // (up crossing, down crossing)
  bool inside = false;
  int up = 0;
  for (int i = 0; i < n; ++i) {
    if (!inside && y[i] > enter) {
      inside = true;
      up = i;
    } else if (inside && y[i] < leave) {
      inside = false;
      cycles.push_back({up, i});
    }
  }
  if (inside) cycles.push_back({up, n - 1});  // the recording ends inside a repetition
  std::vector<std::pair<int, int>> segments;  // prepared frames, inclusive
  int previous_end = 0;
  for (size_t c = 0; c < cycles.size(); ++c) {
    // Bounds: the lowest point between the previous repetition and this up crossing,
    // and between this down crossing and the next up crossing.
    int begin = cycles[c].first;
    for (int i = cycles[c].first; i >= previous_end; --i)
      if (y[i] <= y[begin]) begin = i;
    const int next_up = c + 1 < cycles.size() ? cycles[c + 1].first : n - 1;
    int end = cycles[c].second;
    for (int i = cycles[c].second; i <= next_up; ++i) {
      if (y[i] < y[end]) end = i;
      if (y[i] > leave && i > cycles[c].second) break;  // rising again: stop at the minimum so far
    }
    previous_end = end;
    if (end - begin + 1 < std::max(min_length, 3)) continue;
    segments.push_back({begin, end});
  }
  ScoreSegments(t, motion, s, segments, options, &result);
  return result;
}

}  // namespace kinemo::eval
