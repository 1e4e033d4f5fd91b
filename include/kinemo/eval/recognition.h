// Recognition: which action of a template library a recording is (nearest template),
// with a rejection option ("none of these").
#pragma once

#include <string>
#include <vector>

#include "kinemo/core/motion.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval {

// Distance of a prepared recording (the template's angles) to a template: the
// path-normalised DTW distance D/K (paper eq. 13 style) of the dependent warping over all
// the template's angles, each in units of its typical tolerance band and divided by
// sqrt(number of angles), so templates with different angle sets are comparable (an RMS
// z-score per angle).
double RecognitionDistance(const MotionTemplate& t, const PreparedSeries& series);

struct RecognitionOptions {
  // Reject ("none of these") when the nearest template's distance exceeds its
  // recognition_threshold times this factor. <= 0 disables rejection.
  double rejection_factor = 1.0;
  bool IsValid(std::string* error) const;
};

struct RecognitionCandidate {
  int template_index = -1;
  std::string action;  // the template's spec id
  double distance = 0;
  double threshold = 0;
  bool abandoned = false;  // early-abandoned: provably farther than the best
};

struct RecognitionResult {
  int best = -1;        // index into the library, -1 = rejected (none of these)
  std::string action;   // "" when rejected
  double distance = 0;  // of the nearest template
  std::vector<RecognitionCandidate> candidates;  // nearest first
  int dtw_abandoned = 0;  // templates pruned by early abandoning
};

// Nearest template by RecognitionDistance. Templates are tried shortest length gap first
// and DTW is abandoned as soon as it provably exceeds the best so far (dtw::DtwOptions::
// abandon_above with the bound D/K >= D/(n+m-1)); the answer equals brute force.
// Throws InvalidArgument for an empty library.
RecognitionResult Recognize(const std::vector<MotionTemplate>& library, const Motion& motion,
                            const RecognitionOptions& options = {});

}  // namespace kinemo::eval
