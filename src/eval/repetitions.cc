#include "kinemo/eval/repetitions.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"

namespace kinemo::eval {

bool RepetitionOptions::IsValid(std::string* error) const {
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

RepetitionResult SegmentRepetitions(const MotionTemplate& t, const Motion& motion, const RepetitionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("repetitions: " + error);
  const PreparedSeries s = PrepareSeries(motion, t.spec, t.angles);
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
  const double scale = static_cast<double>(motion.num_frames() - 1) / std::max(1, n - 1);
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
    result.repetitions.push_back(std::move(r));
  }
  return result;
}

}  // namespace kinemo::eval
