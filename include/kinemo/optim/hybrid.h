// Hybrid global-local minimisation: the paper's LM-PSO (METHOD.md section 1 step 3, Fig. 1),
// the LM-MEA baseline, multistart LM and plain LM, all through one driver.
//
// Round r (1-based) of the driver:
//   1. Global stage over the chosen variable subset, with the other variables held at the
//      best point so far and that point included in the initial population:
//        kPso  - PSO (pso.h), kMea - MEA (mea.h),
//        kRandomStart - round 1 starts from the caller's x, later rounds from a uniform
//                       random point of the box (multistart LM),
//        kNone - no global stage (plain LM; one round).
//   2. LM (levenberg_marquardt.h) on all variables from the global stage's best point.
//   3. The LM result, if better than the best so far, becomes the best; it seeds round
//      r + 1 ("the result seeds the next round", Fig. 1).
//   Stop when the best objective is <= target_value, after max_stalled_rounds rounds in a
//   row that improve the best by <= round_tolerance * |best| (converged), or after
//   max_rounds.
//
// ITERATIONS reported (and on the curves) = global-stage generations + LM iterations (step
// attempts), summed over rounds; EVALUATIONS = objective calls of the global stage + LM
// problem calls (each LM call also computes the residuals the objective is made of).
#pragma once

#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/optim/levenberg_marquardt.h"
#include "kinemo/optim/mea.h"
#include "kinemo/optim/pso.h"

namespace kinemo::optim {

enum class GlobalStage { kNone, kPso, kMea, kRandomStart };
const char* ToString(GlobalStage stage);  // "none", "pso", "mea", "random_start"
bool FromString(std::string_view text, GlobalStage* stage);

// One step of progress for convergence curves: after every PSO/MEA generation and every
// LM iteration.
struct HybridProgress {
  int round = 0;
  bool in_local_stage = false;     // false: global stage, true: LM
  long long iterations = 0;        // cumulative, counted as in the file comment
  long long evaluations = 0;       // cumulative
  double best_value = 0.0;         // best objective value found so far
};

struct HybridRound {
  int round = 0;
  GlobalSearchSummary global;      // termination kInvalidOptions and 0 counts for kNone
  LmSummary local;
  double value_after_global = 0.0;
  double value_after_local = 0.0;
  double best_value = 0.0;
};

struct HybridOptions {
  GlobalStage global_stage = GlobalStage::kPso;
  // Variables the global stage searches (empty: all). The fitter searches only the root
  // rotation (issue 4: PSO over all 54 skeleton variables seeded LM worse than zero pose).
  std::vector<int> global_variables = {};
  // Round cap. 10: on the test functions the rounds either succeed or stop improving
  // within a few (kinemo experiment optimizers); kNone always runs one round.
  int max_rounds = 10;
  // A round "stalls" when it improves the best by <= round_tolerance * |best|; the run
  // ends after max_stalled_rounds consecutive stalled rounds (0: never, so the run uses
  // its whole round budget unless the target is reached - the right choice for
  // multistart, whose restarts often do not improve).
  double round_tolerance = 1e-12;
  int max_stalled_rounds = 1;
  // Stop as soon as the best objective is <= this (-infinity: never).
  double target_value = -std::numeric_limits<double>::infinity();
  // Whether LM is confined to the box too (the global stage always is).
  bool bound_local_stage = true;
  PsoOptions pso = {};
  MeaOptions mea = {};
  LmOptions lm = {};
  // Round r uses seed + r for its global stage, so runs are reproducible and rounds differ.
  std::uint64_t seed = 1;
  // Converts an LM cost to the objective's units for progress reports (default identity,
  // right when the objective is the LM cost; a test function's f is 2 * cost).
  std::function<double(double)> cost_to_objective = nullptr;
  // Progress after every inner iteration (for curves). Not used to stop.
  std::function<void(const HybridProgress&)> progress_callback = nullptr;

  bool IsValid(std::string* error) const;
};

struct HybridSummary {
  TerminationType termination_type = TerminationType::kInvalidOptions;
  std::string message = "not run";
  int rounds = 0;
  long long iterations = 0;
  long long evaluations = 0;
  double initial_value = std::numeric_limits<double>::quiet_NaN();
  double final_value = std::numeric_limits<double>::quiet_NaN();
  double total_time_in_seconds = 0.0;
  std::vector<HybridRound> round_summaries;

  std::string BriefReport() const;
};

// Minimises over the box: `problem` is an LM problem on dynamic sizes (see
// levenberg_marquardt.h), `objective` a double(const Eigen::VectorXd&) whose minimisers are
// the problem's (e.g. the LM cost itself, or a test function's f). *x is the start point in
// and the best point out.
template <typename Problem, typename Objective>
HybridSummary SolveHybrid(Problem&& problem, Objective&& objective, const BoxBounds<>& bounds,
                          const HybridOptions& options, Eigen::VectorXd* x);

// ---------------------------------------------------------------------------------------
// Implementation.

template <typename Problem, typename Objective>
HybridSummary SolveHybrid(Problem&& problem, Objective&& objective, const BoxBounds<>& bounds,
                          const HybridOptions& options, Eigen::VectorXd* x) {
  const auto start_time = std::chrono::steady_clock::now();
  HybridSummary summary;
  std::string error;
  if (!options.IsValid(&error)) {
    summary.message = "invalid HybridOptions: " + error;
    return summary;
  }
  const int n = static_cast<int>(x->size());
  SearchSpace space{bounds.lower, bounds.upper, options.global_variables};
  if (!space.IsValid(n, &error)) {
    summary.message = "invalid bounds or global_variables: " + error;
    return summary;
  }
  *x = x->cwiseMax(bounds.lower).cwiseMin(bounds.upper);
  Eigen::VectorXd best = *x;
  double best_value = objective(static_cast<const Eigen::VectorXd&>(best));
  if (best_value != best_value) best_value = std::numeric_limits<double>::infinity();
  summary.initial_value = best_value;
  summary.evaluations = 1;
  const auto to_objective = [&](double cost) {
    return options.cost_to_objective ? options.cost_to_objective(cost) : cost;
  };
  const auto report = [&](int round, bool local, long long iterations, long long evaluations,
                          double value) {
    if (options.progress_callback)
      options.progress_callback({round, local, iterations, evaluations, value});
  };
  report(0, false, 0, summary.evaluations, best_value);

  LevenbergMarquardt<> lm(options.lm);
  RandomSource restart_random(options.seed);
  const std::vector<int> active = space.ActiveIndices(n);
  const int max_rounds = options.global_stage == GlobalStage::kNone ? 1 : options.max_rounds;
  summary.termination_type = TerminationType::kMaxIterations;
  summary.message = "max_rounds reached";
  int stalled_rounds = 0;
  for (int round = 1; round <= max_rounds; ++round) {
    HybridRound record;
    record.round = round;
    Eigen::VectorXd start = best;
    const long long iterations_before = summary.iterations;
    const long long evaluations_before = summary.evaluations;
    const auto global_progress = [&](const GenerationSummary& generation) {
      report(round, false, iterations_before + generation.generation,
             evaluations_before + generation.evaluations,
             std::min(best_value, generation.best_value));
      return true;
    };
    switch (options.global_stage) {
      case GlobalStage::kPso: {
        PsoOptions pso = options.pso;
        pso.seed = options.seed + static_cast<std::uint64_t>(round);
        pso.iteration_callback = global_progress;
        record.global = MinimizePso(objective, space, pso, &start);
        break;
      }
      case GlobalStage::kMea: {
        MeaOptions mea = options.mea;
        mea.seed = options.seed + static_cast<std::uint64_t>(round);
        mea.iteration_callback = global_progress;
        record.global = MinimizeMea(objective, space, mea, &start);
        break;
      }
      case GlobalStage::kRandomStart:
        if (round > 1)
          for (int index : active)
            start[index] = restart_random.Uniform(bounds.lower[index], bounds.upper[index]);
        break;
      case GlobalStage::kNone:
        break;
    }
    summary.iterations += record.global.generations;
    summary.evaluations += record.global.evaluations;
    if (record.global.termination_type == TerminationType::kInvalidOptions &&
        (options.global_stage == GlobalStage::kPso || options.global_stage == GlobalStage::kMea)) {
      summary.termination_type = TerminationType::kInvalidOptions;
      summary.message = "global stage: " + record.global.message;
      break;
    }
    record.value_after_global = options.global_stage == GlobalStage::kPso ||
                                        options.global_stage == GlobalStage::kMea
                                    ? record.global.final_value
                                    : objective(static_cast<const Eigen::VectorXd&>(start));

    const long long local_iterations_before = summary.iterations;
    const long long local_evaluations_before = summary.evaluations;
    lm.options().iteration_callback = [&](const LmIterationSummary& iteration) {
      report(round, true, local_iterations_before + iteration.iteration,
             local_evaluations_before + iteration.residual_evaluations,
             std::min(best_value, to_objective(iteration.cost)));
      return true;
    };
    record.local = lm.Solve(problem, &start, options.bound_local_stage ? &bounds : nullptr);
    summary.iterations += record.local.iterations;
    summary.evaluations += record.local.residual_evaluations;
    record.value_after_local = record.local.IsSolutionUsable()
                                   ? objective(static_cast<const Eigen::VectorXd&>(start))
                                   : std::numeric_limits<double>::infinity();
    if (record.value_after_local != record.value_after_local)
      record.value_after_local = std::numeric_limits<double>::infinity();
    const double previous_best = best_value;
    if (record.value_after_local < best_value) {
      best_value = record.value_after_local;
      best = start;
    }
    record.best_value = best_value;
    summary.round_summaries.push_back(record);
    summary.rounds = round;
    if (best_value <= options.target_value) {
      summary.termination_type = TerminationType::kTargetReached;
      summary.message = "target_value reached";
      break;
    }
    if (options.global_stage == GlobalStage::kNone) {
      summary.termination_type = record.local.termination_type;
      summary.message = "LM: " + record.local.message;
      break;
    }
    if (round > 1 && previous_best - best_value <= options.round_tolerance * std::abs(best_value))
      ++stalled_rounds;
    else
      stalled_rounds = 0;
    if (options.max_stalled_rounds > 0 && stalled_rounds >= options.max_stalled_rounds) {
      summary.termination_type = TerminationType::kFunctionTolerance;
      summary.message = "max_stalled_rounds rounds did not improve the best value";
      break;
    }
  }
  *x = best;
  summary.final_value = best_value;
  summary.total_time_in_seconds = internal::SecondsSince(start_time);
  return summary;
}

}  // namespace kinemo::optim
