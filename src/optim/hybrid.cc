// Non-template parts of the hybrid driver.
#include "kinemo/optim/hybrid.h"

#include <cstdio>

namespace kinemo::optim {

const char* ToString(GlobalStage stage) {
  switch (stage) {
    case GlobalStage::kNone: return "none";
    case GlobalStage::kPso: return "pso";
    case GlobalStage::kMea: return "mea";
    case GlobalStage::kRandomStart: return "random_start";
  }
  return "unknown";
}

bool FromString(std::string_view text, GlobalStage* stage) {
  for (GlobalStage candidate :
       {GlobalStage::kNone, GlobalStage::kPso, GlobalStage::kMea, GlobalStage::kRandomStart}) {
    if (text == ToString(candidate)) {
      *stage = candidate;
      return true;
    }
  }
  return false;
}

bool HybridOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string message) {
    if (error != nullptr) *error = std::move(message);
    return false;
  };
  if (max_rounds < 1) return fail("max_rounds must be >= 1");
  if (!(round_tolerance >= 0.0)) return fail("round_tolerance must be >= 0");
  if (max_stalled_rounds < 0) return fail("max_stalled_rounds must be >= 0 (0: never stop)");
  if (std::isnan(target_value)) return fail("target_value is NaN");
  std::string inner;
  if (global_stage == GlobalStage::kPso && !pso.IsValid(&inner)) return fail("pso: " + inner);
  if (global_stage == GlobalStage::kMea && !mea.IsValid(&inner)) return fail("mea: " + inner);
  if (!lm.IsValid(&inner)) return fail("lm: " + inner);
  return true;
}

std::string HybridSummary::BriefReport() const {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer,
                "%s: %d rounds, %lld iterations, %lld evaluations, best %.6g -> %.6g, %.3g s",
                ToString(termination_type), rounds, iterations, evaluations, initial_value,
                final_value, total_time_in_seconds);
  return buffer;
}

}  // namespace kinemo::optim
