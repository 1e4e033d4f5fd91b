// Repetitions: segmenting a continuous recording into repetitions of a template's
// movement, counting and scoring each.
//
// Method: the main angle's cycles (the template angle with the largest range of motion
// among those that drive the warping path). A repetition starts where the main angle
// leaves its rest level, peaks beyond `enter_share` of the template's range of motion and
// returns below `exit_share` of it (hysteresis, so noise near a threshold does not count
// twice); its bounds are the local rest minima around the peak. Each segment is then
// evaluated against the template (evaluate.h).
#pragma once

#include <string>
#include <vector>

#include "kinemo/core/motion.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval {

struct RepetitionOptions {
  // Hysteresis levels as shares of the template's main-angle range of motion above the
  // recording's rest level (its 5th percentile). 0.5 / 0.25: a repetition must reach at
  // least half the template's range; a partial movement below that is not counted.
  double enter_share = 0.5;
  double exit_share = 0.25;
  // Segments shorter than this share of the template's typical length are ignored
  // (a twitch, not a repetition).
  double min_length_share = 0.3;
  EvaluateOptions evaluate;
  bool IsValid(std::string* error) const;
};

struct Repetition {
  int begin_frame = 0, end_frame = 0;  // frames of the input motion, inclusive
  double begin_s = 0, end_s = 0;
  double score = 0, threshold = 0;
  bool standard = false;
  std::vector<std::string> feedback;
};

struct RepetitionResult {
  std::vector<Repetition> repetitions;
  std::string main_angle;
  int count() const { return static_cast<int>(repetitions.size()); }
};

// Throws InvalidArgument on invalid options or an empty motion.
RepetitionResult SegmentRepetitions(const MotionTemplate& t, const Motion& motion,
                                    const RepetitionOptions& options = {});

}  // namespace kinemo::eval
