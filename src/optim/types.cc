#include "kinemo/optim/types.h"

#include <cmath>
#include <numbers>

namespace kinemo::optim {
namespace {

struct TerminationName {
  TerminationType type;
  const char* name;
};

constexpr TerminationName kTerminationNames[] = {
    {TerminationType::kGradientTolerance, "gradient_tolerance"},
    {TerminationType::kParameterTolerance, "parameter_tolerance"},
    {TerminationType::kFunctionTolerance, "function_tolerance"},
    {TerminationType::kTargetReached, "target_reached"},
    {TerminationType::kMaxIterations, "max_iterations"},
    {TerminationType::kMaxEvaluations, "max_evaluations"},
    {TerminationType::kNoProgress, "no_progress"},
    {TerminationType::kUserStopped, "user_stopped"},
    {TerminationType::kEvaluationFailed, "evaluation_failed"},
    {TerminationType::kNumericalFailure, "numerical_failure"},
    {TerminationType::kInvalidOptions, "invalid_options"},
};

}  // namespace

const char* ToString(TerminationType type) {
  for (const auto& entry : kTerminationNames)
    if (entry.type == type) return entry.name;
  return "unknown";
}

bool FromString(std::string_view text, TerminationType* type) {
  for (const auto& entry : kTerminationNames) {
    if (text == entry.name) {
      *type = entry.type;
      return true;
    }
  }
  return false;
}

bool IsConvergence(TerminationType type) {
  switch (type) {
    case TerminationType::kGradientTolerance:
    case TerminationType::kParameterTolerance:
    case TerminationType::kFunctionTolerance:
    case TerminationType::kTargetReached:
      return true;
    default:
      return false;
  }
}

double RandomSource::Normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // 1 - U is in (0, 1], so the logarithm is finite.
  const double radius = std::sqrt(-2.0 * std::log(1.0 - Uniform()));
  const double angle = 2.0 * std::numbers::pi * Uniform();
  spare_ = radius * std::sin(angle);
  has_spare_ = true;
  return radius * std::cos(angle);
}

}  // namespace kinemo::optim
