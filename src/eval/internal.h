// Helpers shared by the eval sources (not installed).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"
#include "kinemo/eval/action_spec.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval::internal {

// DTW options of a spec: Euclidean (the paper's), Sakoe-Chiba band.
dtw::DtwOptions SpecDtwOptions(const ActionSpec& spec, bool with_path);

// The execution's frames mapped onto the template's time axis along `path`
// (path steps are (execution frame i, template frame j)): for each template frame the
// mean of the execution frames matched to it (METHOD.md section 2).
Eigen::MatrixXd MapOntoTemplateAxis(const Eigen::MatrixXd& execution, const dtw::WarpingPath& path,
                                    int template_frames);

// Applies the spec's offset mode to an execution against a template (both degrees).
Eigen::MatrixXd ApplyOffset(const ActionSpec& spec, const Eigen::MatrixXd& execution,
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
