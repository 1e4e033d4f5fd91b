// Helpers shared by the eval sources (not installed).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"
#include "kinemo/eval/action_spec.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval::internal {

// A template tolerance band wider than a quarter turn means correct executions disagree
// about where the angle is at that point: a planar angle near its undefined pose (e.g.
// shoulder flexion while the arm passes through the frontal plane, where the sagittal
// projection is nearly zero and atan2 turns either way, or lands on the other branch).
// Such an angle is not used where its value must be trusted frame by frame (feedback
// messages, repetition matching). 90 deg: a quarter turn, far above the 20-40 deg bands
// of well-defined angles in the shipped templates.
inline constexpr double kMaxMeaningfulBandDeg = 90.0;

// DTW options of a spec: Euclidean (the paper's), Sakoe-Chiba band.
dtw::DtwOptions SpecDtwOptions(const ActionSpec& spec, bool with_path);

// The execution's frames mapped onto the template's time axis along `path`
// (path steps are (execution frame i, template frame j)): for each template frame the
// mean of the execution frames matched to it (METHOD.md section 2).
Eigen::MatrixXd MapOntoTemplateAxis(const Eigen::MatrixXd& execution, const dtw::WarpingPath& path,
                                    int template_frames);

// Planar angles (atan2, features.h) are circular: +179 and -181 are one direction, and
// which of the two an unwrapped series lands on depends on how it passed the +-180 seam
// (an angle hovering near +-180 lands on either branch per recording). Before an
// execution is compared with a template, each column is shifted by the multiple of 360
// deg that brings its median within 180 deg of the template column's median. Angles
// between two bones lie in [0, 180], so their shift is always 0.
Eigen::MatrixXd AlignBranches(const Eigen::MatrixXd& execution, const Eigen::MatrixXd& template_mean);
// The same with per-column reference values (deg) instead of a template.
Eigen::MatrixXd AlignBranchesTo(const Eigen::MatrixXd& execution, const Eigen::RowVectorXd& reference_deg);
// Per column, the circular mean (deg) of the columns' medians over several recordings: the
// reference that puts every training recording on one branch.
Eigen::RowVectorXd CircularMeanOfMedians(const std::vector<const Eigen::MatrixXd*>& recordings);

// Applies the spec's offset mode to an execution against a template (both degrees),
// after AlignBranches.
Eigen::MatrixXd ApplyOffset(const ActionSpec& spec, const Eigen::MatrixXd& execution,
                            const Eigen::MatrixXd& template_mean);
// Only the offset part of ApplyOffset, for an execution already on the template's
// branches (AlignBranches), so a caller that needs both does not align twice.
Eigen::MatrixXd ApplyStartOffset(const ActionSpec& spec, const Eigen::MatrixXd& execution_on_branch,
                                 const Eigen::MatrixXd& template_mean);

// Range of motion per column: 95th minus 5th percentile (robust to single-frame spikes).
Eigen::VectorXd RangeOfMotion(const Eigen::MatrixXd& x);

// Area under the ROC curve of `scores` for positives (label true) vs negatives.
double Auc(const std::vector<double>& scores, const std::vector<bool>& positive);

// L2-regularised logistic regression by Newton's method on standardised features, with
// class-balanced sample weights. Returns weights (p) and the bias in `bias`.
Eigen::VectorXd FitLogistic(const Eigen::MatrixXd& x, const std::vector<bool>& positive, double l2,
                            double* bias);

double Median(std::vector<double> v);

// Selects columns `names` of a prepared series (throws InvalidArgument when absent).
PreparedSeries SelectAngles(const PreparedSeries& s, const std::vector<std::string>& names);

}  // namespace kinemo::eval::internal
