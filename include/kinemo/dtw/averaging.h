// Template averaging along DTW warping paths.
//  - The paper's iterative update (METHOD.md step 6 and section 2): the first recording is
//    the initial template; each next recording within a distance threshold is aligned to
//    the template and blended 0.8 (template) / 0.2 (recording). The template keeps its own
//    time axis: for every template frame, the recording frames the path matches to it are
//    averaged first, then blended (METHOD.md section 2, "Keep the template's own time
//    axis").
//  - DTW Barycenter Averaging (Petitjean, Ketterlin, Gancarski, "A global averaging method
//    for dynamic time warping", Pattern Recognition 44(3), 2011): iterate "align every
//    sequence to the average, replace each average frame by the mean of all frames
//    aligned to it" until the total cost stops decreasing.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw {

struct TemplateUpdateOptions {
  DtwOptions dtw;  // how the recording is aligned to the template (compute_path is forced)
  // Weight of the current template in the blend; the recording gets 1 - template_weight.
  // 0.8 is the paper's (METHOD.md step 6).
  double template_weight = 0.8;
  bool IsValid(std::string* error) const;
};

// One update: returns a matrix of the template's size. `alignment`, if not null, receives
// the DTW result (with path) of recording vs template.
Eigen::MatrixXd UpdateTemplateAlongPath(const SequenceRef& current_template,
                                        const SequenceRef& recording,
                                        const TemplateUpdateOptions& options = {},
                                        DtwResult* alignment = nullptr);

struct IterativeTemplateOptions {
  TemplateUpdateOptions update;
  // Recordings farther than this from the current template are discarded (the paper's
  // "preset threshold", value not given; calibrate per action). Compared with the
  // normalized distance D/K when threshold_on_normalized, else with D. +inf keeps all.
  double max_distance = std::numeric_limits<double>::infinity();
  bool threshold_on_normalized = true;
  bool IsValid(std::string* error) const;
};

struct IterativeTemplateResult {
  Eigen::MatrixXd template_sequence;  // the final template (length of recordings[0])
  std::vector<int> accepted;          // indices blended in (recordings[0] is the start)
  std::vector<int> rejected;          // indices discarded by the threshold
  std::vector<double> distances;      // per recording: distance to the template at its turn
                                      // (D/K or D per threshold_on_normalized; 0 for [0])
};
// The paper's procedure over recordings in the given order. Throws InvalidArgument on an
// empty list or inconsistent dimensions.
IterativeTemplateResult BuildTemplateIteratively(const std::vector<Eigen::MatrixXd>& recordings,
                                                 const IterativeTemplateOptions& options = {});

enum class DbaInitialization {
  kMedoid,  // the sequence with the smallest sum of DTW distances to the others
            // (Petitjean et al. 2011 recommend a medoid-like start)
  kFirst,   // sequences[0]
};

// DtwOptions with squared Euclidean local distance (DBA's natural cost, see DbaOptions).
inline DtwOptions SquaredEuclideanDtwOptions() {
  DtwOptions options;
  options.distance = LocalDistance::kSquaredEuclidean;
  return options;
}

struct DbaOptions {
  // Alignment. DBA minimises the sum of squared-Euclidean DTW costs (the mean is the
  // barycenter of squared distances), so squared Euclidean is the default here.
  DtwOptions dtw = SquaredEuclideanDtwOptions();
  DbaInitialization initialization = DbaInitialization::kMedoid;
  // Length of the average = length of the initial sequence.
  int max_iterations = 10;  // Petitjean et al. report convergence within ~10 iterations
  // Stop when the total cost decreases by less than this fraction of itself.
  double relative_tolerance = 1e-5;
  bool IsValid(std::string* error) const;
};

struct DbaResult {
  Eigen::MatrixXd average;
  int initial_index = 0;              // which sequence started the average
  int iterations = 0;                 // updates performed
  std::vector<double> total_cost;     // sum of DTW distances to the average, before each
                                      // update and after the last (iterations + 1 values)
  bool converged = false;             // relative_tolerance reached before max_iterations
};
DbaResult DbaAverage(const std::vector<Eigen::MatrixXd>& sequences,
                     const DbaOptions& options = {});

}  // namespace kinemo::dtw
