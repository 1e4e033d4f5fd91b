// Repetitions: segmenting a continuous recording into repetitions of a template's
// movement, counting and scoring each.
//
// Method: the main angle's cycles (eval::MainAngle, template.h: the largest range of motion in
// band units among the angles that drive the warping path). A repetition is a peak of the main angle that
// rises at least `enter_share` of the main angle's range of motion over every training
// repetition, correct or not (MotionTemplate::repetition_rom_deg), above its *local* rest
// level (prominence, FindCycles) and is separated from the next by a return to within
// `exit_share` of rest (hysteresis, so a wobble at the top does not count twice); its
// bounds are where the angle reaches the foot of the slopes around the peak. Each segment
// is then evaluated against the template (evaluate.h).
//
// Alternative (RepetitionMethod::kSubsequenceDtw): subsequence DTW of the whole template
// against the recording (dtw/subsequence.h, k best non-overlapping matches), every angle
// in units of the template's tolerance band; a match counts when its D/K is below the
// template's recognition threshold (RecognitionDistance scale) times
// `match_threshold_factor`. It does not depend on one angle returning to a common rest
// level, which is where the cycle detector merges adjacent repetitions of people whose
// rest posture differs. `kinemo experiment uiprmd` measures both on concatenated real
// recordings.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/motion.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval {

enum class RepetitionMethod {
  kCycles,          // main-angle hysteresis cycles
  kSubsequenceDtw,  // template matches by subsequence DTW
};
std::string_view ToString(RepetitionMethod method);              // "cycles", "subsequence_dtw"
RepetitionMethod RepetitionMethodFromString(std::string_view name);  // throws InvalidArgument

struct RepetitionOptions {
  RepetitionMethod method = RepetitionMethod::kCycles;
  // Hysteresis levels as shares of the main angle's range of motion over the training
  // repetitions, correct and incorrect (MotionTemplate::repetition_rom_deg), above the
  // local rest level (FindCycles). 0.5 / 0.25: a repetition must reach at least half of
  // that range; a partial movement below that is not counted. A single rest level
  // for the whole recording (its 5th percentile, before) merged adjacent repetitions of
  // people whose rest postures differ (tests/eval/real_data_test.cc).
  double enter_share = 0.5;
  double exit_share = 0.25;
  // Segments shorter than this share of the template's typical length are ignored
  // (a twitch, not a repetition).
  double min_length_share = 0.3;
  // kSubsequenceDtw: a match is a repetition when its D/K <= recognition_threshold times
  // this. 1.5: the recognition threshold is mean + 3 sd of whole correct recordings with
  // their starting pose aligned (ApplyOffset); a match inside a continuous recording gets
  // no such alignment, so it is allowed half as much again.
  double match_threshold_factor = 1.5;
  EvaluateOptions evaluate;
  bool IsValid(std::string* error) const;
};

struct Repetition {
  int begin_frame = 0, end_frame = 0;  // frames of the input motion, inclusive
  double begin_s = 0, end_s = 0;
  double score = 0, threshold = 0;
  bool standard = false;
  // This repetition was done with the left side of a one-sided movement and judged as its
  // mirror image (Evaluation::mirrored); its feedback names the recording's own side.
  bool mirrored = false;
  std::vector<std::string> feedback;
};

struct RepetitionResult {
  std::vector<Repetition> repetitions;
  RepetitionMethod method = RepetitionMethod::kCycles;
  std::string main_angle;  // the cycles method's angle; empty for kSubsequenceDtw
  // For a one-sided movement (ActionSpec::mirror_to_active_side): the main angle's
  // other-side partner, followed too (frame by frame the higher of the two); else empty.
  std::string main_angle_partner;
  int count() const { return static_cast<int>(repetitions.size()); }
};

// The cycles of one angle series `y` (degrees, oriented so the movement raises it) whose
// repetitions span about `range_deg`: per repetition (first, last) frame, inclusive, in
// time order. A peak is a repetition when its topographic prominence (height above the
// higher of the lowest points towards the nearest higher peak on either side: a local
// rest level) is at least enter_share * range_deg; two peaks without a return to within
// exit_share * range_deg of rest between them are one repetition (hysteresis). Segments
// shorter than `min_frames` are dropped. Used by SegmentRepetitions (kCycles); public so
// it can be tested on known signals. Throws InvalidArgument on invalid options, a
// non-positive range or non-finite values.
std::vector<std::pair<int, int>> FindCycles(const Eigen::VectorXd& y, double range_deg,
                                            const RepetitionOptions& options, int min_frames);

// Throws InvalidArgument on invalid options or an empty motion.
RepetitionResult SegmentRepetitions(const MotionTemplate& t, const Motion& motion,
                                    const RepetitionOptions& options = {});

}  // namespace kinemo::eval
