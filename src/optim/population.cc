// Non-template parts of PSO and MEA: option checks, stopping rules, reports.
#include <cmath>
#include <cstdio>

#include "kinemo/optim/mea.h"
#include "kinemo/optim/pso.h"
#include "kinemo/optim/search_space.h"

namespace kinemo::optim {
namespace {

bool Fail(std::string* error, std::string message) {
  if (error != nullptr) *error = std::move(message);
  return false;
}

}  // namespace

std::vector<int> SearchSpace::ActiveIndices(int dimension) const {
  if (!active_variables.empty()) return active_variables;
  std::vector<int> all(dimension);
  for (int i = 0; i < dimension; ++i) all[i] = i;
  return all;
}

bool SearchSpace::IsValid(int dimension, std::string* error) const {
  if (dimension <= 0) return Fail(error, "the point has no variables");
  if (lower.size() != dimension || upper.size() != dimension)
    return Fail(error, "lower/upper have " + std::to_string(lower.size()) + "/" +
                           std::to_string(upper.size()) + " entries, expected " +
                           std::to_string(dimension));
  std::vector<bool> seen(dimension, false);
  for (int index : ActiveIndices(dimension)) {
    if (index < 0 || index >= dimension)
      return Fail(error, "active variable " + std::to_string(index) + " is outside [0, " +
                             std::to_string(dimension) + ")");
    if (seen[index]) return Fail(error, "active variable " + std::to_string(index) + " repeated");
    seen[index] = true;
    if (!std::isfinite(lower[index]) || !std::isfinite(upper[index]) ||
        !(lower[index] < upper[index]))
      return Fail(error, "variable " + std::to_string(index) +
                             " needs finite bounds with lower < upper");
  }
  return true;
}

bool PopulationStopping::IsValid(std::string* error) const {
  if (max_generations < 0) return Fail(error, "max_generations must be >= 0");
  if (max_evaluations < 0) return Fail(error, "max_evaluations must be >= 0 (0: no cap)");
  if (std::isnan(target_value)) return Fail(error, "target_value is NaN");
  if (stall_generations < 0) return Fail(error, "stall_generations must be >= 0");
  if (!(stall_tolerance >= 0.0)) return Fail(error, "stall_tolerance must be >= 0");
  return true;
}

const char* ToString(BoundaryHandling type) {
  return type == BoundaryHandling::kAbsorb ? "absorb" : "reflect";
}

bool FromString(std::string_view text, BoundaryHandling* type) {
  if (text == "absorb") *type = BoundaryHandling::kAbsorb;
  else if (text == "reflect") *type = BoundaryHandling::kReflect;
  else return false;
  return true;
}

bool PsoOptions::IsValid(std::string* error) const {
  if (swarm_size < 2) return Fail(error, "swarm_size must be >= 2");
  if (!std::isfinite(inertia) || inertia < 0.0 || inertia >= 1.0)
    return Fail(error, "inertia must be in [0, 1) (w >= 1 lets velocities grow without bound)");
  if (!std::isfinite(cognitive) || cognitive < 0.0) return Fail(error, "cognitive must be >= 0");
  if (!std::isfinite(social) || social < 0.0) return Fail(error, "social must be >= 0");
  if (!(velocity_clamp_fraction > 0.0) || !std::isfinite(velocity_clamp_fraction))
    return Fail(error, "velocity_clamp_fraction must be finite and > 0");
  return stopping.IsValid(error);
}

bool MeaOptions::IsValid(std::string* error) const {
  if (superior_subpopulations < 1) return Fail(error, "superior_subpopulations must be >= 1");
  if (temporary_subpopulations < 0) return Fail(error, "temporary_subpopulations must be >= 0");
  if (subpopulation_size < 2) return Fail(error, "subpopulation_size must be >= 2");
  if (!(initial_spread_fraction > 0.0) || !std::isfinite(initial_spread_fraction))
    return Fail(error, "initial_spread_fraction must be finite and > 0");
  if (!(spread_contraction > 0.0 && spread_contraction <= 1.0))
    return Fail(error, "spread_contraction must be in (0, 1]");
  if (maturity_generations < 1) return Fail(error, "maturity_generations must be >= 1");
  return stopping.IsValid(error);
}

std::string GlobalSearchSummary::BriefReport() const {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer, "%s: %d generations, %lld evaluations, best %.6g -> %.6g, %.3g s",
                ToString(termination_type), generations, evaluations, initial_value, final_value,
                total_time_in_seconds);
  return buffer;
}

namespace internal {

bool CheckPopulationStop(const PopulationStopping& stopping, int generation,
                         const std::vector<double>& best_history, TerminationType* type,
                         const char** message) {
  const double best = best_history.back();
  if (best <= stopping.target_value) {
    *type = TerminationType::kTargetReached;
    *message = "target_value reached";
    return true;
  }
  if (stopping.stall_generations > 0 && generation >= stopping.stall_generations) {
    const double earlier = best_history[best_history.size() - 1 - stopping.stall_generations];
    if (earlier - best <= stopping.stall_tolerance * std::max(std::abs(best), 1e-300)) {
      *type = TerminationType::kFunctionTolerance;
      *message = "best value stalled for stall_generations";
      return true;
    }
  }
  return false;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace internal
}  // namespace kinemo::optim
