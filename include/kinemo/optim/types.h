// Types shared by every optim engine: why a run stopped, box bounds, a portable seeded
// random source. The optim module depends on Eigen only (docs/ARCHITECTURE.md).
#pragma once

#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <string_view>

#include <Eigen/Core>

namespace kinemo::optim {

// Why an engine stopped. Shared by LM, PSO, MEA and the hybrid driver so callers can treat
// every Summary alike. The names follow Ceres' termination reasons where one exists.
enum class TerminationType {
  kGradientTolerance,   // LM: max-norm of the (projected) gradient below gradient_tolerance
  kParameterTolerance,  // LM: step norm below parameter_tolerance * (|x| + parameter_tolerance)
  kFunctionTolerance,   // relative cost decrease below function_tolerance (LM), or a stall
                        // of the best value over stall_generations (PSO, MEA, hybrids)
  kTargetReached,       // cost/value at or below the caller's target (absolute_cost_tolerance
                        // for LM, target_value for the population methods)
  kMaxIterations,       // iteration / generation / round cap hit before convergence
  kMaxEvaluations,      // evaluation budget exhausted
  kNoProgress,          // LM: damping grew past max_damping without an acceptable step
  kUserStopped,         // an iteration callback returned false
  kEvaluationFailed,    // the problem returned false or a non-finite value at the start point
  kNumericalFailure,    // the damped normal equations could not be factorised at any damping
  kInvalidOptions,      // Options::IsValid or the problem's sizes/bounds rejected the call
};

// Stable lower-case identifiers ("gradient_tolerance", ...) for the CLI, JSON and HTTP.
const char* ToString(TerminationType type);
// Parses the output of ToString; false (and *type untouched) for unknown text.
bool FromString(std::string_view text, TerminationType* type);
// True for the outcomes that mean "the engine believes it converged" (tolerances met or
// the target reached), false for budgets, failures and user stops.
bool IsConvergence(TerminationType type);

// Box bounds l <= x <= u; entries may be +-infinity. Sized like the parameter vector.
template <int kSize = Eigen::Dynamic>
struct BoxBounds {
  Eigen::Matrix<double, kSize, 1> lower;
  Eigen::Matrix<double, kSize, 1> upper;
};

// Deterministic random source shared by the population methods. std::mt19937_64 is fully
// specified by the C++ standard; the distributions below are written out (instead of
// std::uniform_real_distribution, whose algorithm is implementation-defined) so a seed
// gives the same run on every standard library.
class RandomSource {
 public:
  explicit RandomSource(std::uint64_t seed) : engine_(seed) {}
  // Uniform in [0, 1): the top 53 bits of one 64-bit draw.
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double Uniform(double low, double high) { return low + (high - low) * Uniform(); }
  // Standard normal by the Box-Muller transform (one value per call, the sine partner is
  // kept for the next call).
  double Normal();
  // Uniform integer in [0, n).
  int UniformInt(int n) { return static_cast<int>(Uniform() * n); }
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace kinemo::optim
