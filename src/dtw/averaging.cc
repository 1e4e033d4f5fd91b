// Template averaging along warping paths: the paper's 0.8/0.2 update and DBA
// (averaging.h; METHOD.md step 6 and section 2; Petitjean et al. 2011).
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/averaging.h"
#include "kinemo/dtw/search.h"

namespace kinemo::dtw {
namespace {

void ValidateSet(const std::vector<Eigen::MatrixXd>& sequences, const DtwOptions& options,
                 const char* what) {
  if (sequences.empty()) throw InvalidArgument(fmt::format("{}: no sequences given", what));
  for (std::size_t s = 0; s < sequences.size(); ++s)
    internal::ValidatePair(sequences[s], sequences[0], options,
                           fmt::format("{}: sequence {}", what, s), "sequence 0");
}

// Sum and count of the frames of `recording` matched to each frame of the template by
// `path` (steps (template frame, recording frame)).
void AccumulateAlongPath(const WarpingPath& path, const SequenceRef& recording,
                         Eigen::MatrixXd* sums, Eigen::VectorXd* counts) {
  for (const PathStep& step : path) {
    sums->row(step.i) += recording.row(step.j);
    (*counts)[step.i] += 1.0;
  }
}

}  // namespace

bool TemplateUpdateOptions::IsValid(std::string* error) const {
  if (!dtw.IsValid(error)) return false;
  if (!(template_weight >= 0.0 && template_weight <= 1.0)) {
    if (error) *error = fmt::format("template_weight = {} (expected in [0, 1])", template_weight);
    return false;
  }
  return true;
}

Eigen::MatrixXd UpdateTemplateAlongPath(const SequenceRef& current_template,
                                        const SequenceRef& recording,
                                        const TemplateUpdateOptions& options,
                                        DtwResult* alignment) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("template update options: " + error);
  internal::ValidatePair(current_template, recording, options.dtw, "template", "recording");
  DtwOptions dtw = options.dtw;
  dtw.compute_path = true;
  dtw.abandon_above = std::numeric_limits<double>::infinity();
  DtwResult result = internal::RunDtw(current_template, recording, dtw, true);
  Eigen::MatrixXd sums = Eigen::MatrixXd::Zero(current_template.rows(), current_template.cols());
  Eigen::VectorXd counts = Eigen::VectorXd::Zero(current_template.rows());
  AccumulateAlongPath(result.path, recording, &sums, &counts);
  // The path is continuous, so every template frame has at least one match.
  Eigen::MatrixXd updated = options.template_weight * current_template +
                            (1.0 - options.template_weight) * (counts.cwiseInverse().asDiagonal() * sums);
  if (alignment) *alignment = std::move(result);
  return updated;
}

bool IterativeTemplateOptions::IsValid(std::string* error) const {
  if (!update.IsValid(error)) return false;
  if (std::isnan(max_distance)) {
    if (error) *error = "max_distance is NaN";
    return false;
  }
  return true;
}

IterativeTemplateResult BuildTemplateIteratively(const std::vector<Eigen::MatrixXd>& recordings,
                                                 const IterativeTemplateOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("iterative template options: " + error);
  ValidateSet(recordings, options.update.dtw, "BuildTemplateIteratively");
  IterativeTemplateResult result;
  result.template_sequence = recordings[0];
  result.accepted.push_back(0);
  result.distances.push_back(0.0);
  for (std::size_t r = 1; r < recordings.size(); ++r) {
    DtwResult alignment;
    Eigen::MatrixXd updated =
        UpdateTemplateAlongPath(result.template_sequence, recordings[r], options.update, &alignment);
    const double distance =
        options.threshold_on_normalized ? alignment.normalized_distance : alignment.distance;
    result.distances.push_back(distance);
    if (distance > options.max_distance) {
      result.rejected.push_back(static_cast<int>(r));
      continue;
    }
    result.template_sequence = std::move(updated);
    result.accepted.push_back(static_cast<int>(r));
  }
  return result;
}

bool DbaOptions::IsValid(std::string* error) const {
  if (!dtw.IsValid(error)) return false;
  if (max_iterations < 1) {
    if (error) *error = fmt::format("max_iterations = {} (expected >= 1)", max_iterations);
    return false;
  }
  if (!(relative_tolerance >= 0.0)) {
    if (error) *error = fmt::format("relative_tolerance = {} (expected >= 0)", relative_tolerance);
    return false;
  }
  return true;
}

DbaResult DbaAverage(const std::vector<Eigen::MatrixXd>& sequences, const DbaOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("DBA options: " + error);
  ValidateSet(sequences, options.dtw, "DbaAverage");
  DtwOptions dtw = options.dtw;
  dtw.abandon_above = std::numeric_limits<double>::infinity();
  DbaResult result;
  if (options.initialization == DbaInitialization::kMedoid && sequences.size() > 1) {
    AllPairsOptions pairs;
    pairs.dtw = dtw;
    const Eigen::MatrixXd d = AllPairsDtw(sequences, pairs).distance;
    d.rowwise().sum().minCoeff(&result.initial_index);
  }
  result.average = sequences[result.initial_index];
  dtw.compute_path = true;
  const Eigen::Index length = result.average.rows(), dims = result.average.cols();
  for (int iteration = 0;; ++iteration) {
    Eigen::MatrixXd sums = Eigen::MatrixXd::Zero(length, dims);
    Eigen::VectorXd counts = Eigen::VectorXd::Zero(length);
    double cost = 0.0;
    for (const Eigen::MatrixXd& sequence : sequences) {
      const DtwResult r = internal::RunDtw(result.average, sequence, dtw, true);
      cost += r.distance;
      AccumulateAlongPath(r.path, sequence, &sums, &counts);
    }
    result.total_cost.push_back(cost);
    if (iteration > 0) {
      const double previous = result.total_cost[iteration - 1];
      if (previous - cost <= options.relative_tolerance * previous) {
        result.converged = true;
        break;
      }
    }
    if (iteration == options.max_iterations) break;
    // Barycenter update: each average frame becomes the mean of its associated frames.
    result.average = counts.cwiseInverse().asDiagonal() * sums;
    ++result.iterations;
  }
  return result;
}

}  // namespace kinemo::dtw
