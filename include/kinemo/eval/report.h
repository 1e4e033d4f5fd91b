// A self-contained HTML report of one evaluation: verdict, score vs threshold, per-angle
// contributions, feedback, and inline SVG plots (each angle of the execution mapped onto
// the template's time axis against the template and its tolerance band; the warping path).
#pragma once

#include <string>

#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval {

struct ReportOptions {
  std::string title = "kinemo evaluation";
  std::string source;       // the evaluated file, shown in the header
  int max_angle_plots = 6;  // plots for the angles with the largest contributions
};

std::string RenderEvaluationHtml(const MotionTemplate& t, const Evaluation& e, const ReportOptions& options = {});

}  // namespace kinemo::eval
