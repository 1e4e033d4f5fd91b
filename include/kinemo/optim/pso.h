// Global-best particle swarm optimisation (METHOD.md section 1 step 3, paper eqs. 5-6;
// Kennedy & Eberhart 1995, inertia form of Shi & Eberhart 1998):
//
//     v_i <- w v_i + c1 r1 .* (p_i - x_i) + c2 r2 .* (g - x_i),   x_i <- x_i + v_i,
//
// r1, r2 uniform in [0, 1)^k drawn per particle, per dimension, per generation; p_i the
// particle's best position, g the swarm's best (updated once per generation, after all
// particles moved: the synchronous form of eqs. 5-6). Velocities are clamped to
// +-velocity_clamp_fraction (u - l); positions leaving the box are handled by
// `boundary_handling`.
//
// An ITERATION (generation) is one move of the whole swarm: swarm_size objective
// evaluations. The initial swarm is generation 0 (swarm_size evaluations, counted).
//
// Deterministic: the same seed, options, objective and start give the same run.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "kinemo/optim/search_space.h"
#include "kinemo/optim/types.h"

namespace kinemo::optim {

enum class BoundaryHandling {
  // Clamp the position to the box and zero that velocity component ("absorbing walls",
  // Robinson & Rahmat-Samii 2004, IEEE Trans. Antennas Propag. 52(2)).
  kAbsorb,
  // Mirror the position back into the box and reverse that velocity component
  // ("reflecting walls", same source).
  kReflect,
};
const char* ToString(BoundaryHandling type);
bool FromString(std::string_view text, BoundaryHandling* type);

struct PsoOptions {
  // 50 particles: Bratton & Kennedy 2007, "Defining a standard for particle swarm
  // optimization" (IEEE SIS), section III.
  int swarm_size = 50;
  // Constriction coefficients of Clerc & Kennedy 2002 ("The particle swarm - explosion,
  // stability, and convergence in a multidimensional complex space", IEEE TEC 6(1)):
  // chi = 0.7298 with phi = 4.1 gives w = chi and c1 = c2 = chi * 2.05 = 1.49618.
  double inertia = 0.7298;
  double cognitive = 1.49618;  // c1
  double social = 1.49618;     // c2
  // |v_d| <= fraction * (u_d - l_d). 0.5 = Vmax equal to the half-range Xmax of a
  // symmetric box, the setting Eberhart & Shi 2000 recommend with constriction.
  double velocity_clamp_fraction = 0.5;
  BoundaryHandling boundary_handling = BoundaryHandling::kAbsorb;
  // When true, the caller's start point (its active variables) is particle 0 of the
  // initial swarm, so PSO never returns worse than it (the hybrid's "result seeds the next
  // round", paper Fig. 1).
  bool include_start_point = true;
  std::uint64_t seed = 1;
  PopulationStopping stopping = {};
  // Called after every generation; returning false stops (kUserStopped).
  std::function<bool(const GenerationSummary&)> iteration_callback = nullptr;

  bool IsValid(std::string* error) const;
};

// Minimises `objective` (callable as double(const Eigen::VectorXd&), full-size argument;
// NaN counts as +infinity) over `space`. *x: in, the base point (inactive variables are
// held at it) and optional start particle; out, the best point found. Templated on the
// objective so the call inlines (bench/optim_benchmark: no cost over a hand-written loop).
template <typename Objective>
GlobalSearchSummary MinimizePso(Objective&& objective, const SearchSpace& space,
                                const PsoOptions& options, Eigen::VectorXd* x);

// ---------------------------------------------------------------------------------------
// Implementation.

namespace internal {

// Shared by PSO and MEA: evaluates candidates written into the active entries of a full
// scratch vector, counts evaluations and checks the budget.
template <typename Objective>
class ActiveEvaluator {
 public:
  ActiveEvaluator(Objective& objective, const Eigen::VectorXd& base, std::vector<int> active,
                  long long max_evaluations)
      : objective_(objective), scratch_(base), active_(std::move(active)),
        max_evaluations_(max_evaluations) {
    all_active_ = static_cast<Eigen::Index>(active_.size()) == base.size();
    for (std::size_t k = 0; all_active_ && k < active_.size(); ++k)
      all_active_ = active_[k] == static_cast<int>(k);
  }

  // f at the base point with the active variables replaced by `values`. When every
  // variable is active the values are passed straight through (no copy).
  double operator()(const Eigen::VectorXd& values) {
    ++evaluations_;
    double value;
    if (all_active_) {
      value = objective_(values);
    } else {
      for (std::size_t k = 0; k < active_.size(); ++k) scratch_[active_[k]] = values[k];
      value = objective_(static_cast<const Eigen::VectorXd&>(scratch_));
    }
    return value == value ? value : std::numeric_limits<double>::infinity();
  }
  bool BudgetLeft() const { return max_evaluations_ <= 0 || evaluations_ < max_evaluations_; }
  long long evaluations() const { return evaluations_; }
  const std::vector<int>& active() const { return active_; }
  // Writes the active values into *x (the other entries are already the base point).
  template <typename Values>
  void Store(const Values& values, Eigen::VectorXd* x) const {
    for (std::size_t k = 0; k < active_.size(); ++k) (*x)[active_[k]] = values[k];
  }

 private:
  Objective& objective_;
  Eigen::VectorXd scratch_;
  bool all_active_ = false;
  std::vector<int> active_;
  long long max_evaluations_;
  long long evaluations_ = 0;
};

// Tracks stall and target; returns the termination reason or nullopt-like false.
bool CheckPopulationStop(const PopulationStopping& stopping, int generation,
                         const std::vector<double>& best_history, TerminationType* type,
                         const char** message);

double SecondsSince(std::chrono::steady_clock::time_point start);

}  // namespace internal

template <typename Objective>
GlobalSearchSummary MinimizePso(Objective&& objective, const SearchSpace& space,
                                const PsoOptions& options, Eigen::VectorXd* x) {
  const auto start_time = std::chrono::steady_clock::now();
  GlobalSearchSummary summary;
  std::string error;
  if (!options.IsValid(&error)) {
    summary.message = "invalid PsoOptions: " + error;
    return summary;
  }
  const int n = static_cast<int>(x->size());
  if (!space.IsValid(n, &error)) {
    summary.message = "invalid SearchSpace: " + error;
    return summary;
  }
  std::vector<int> active = space.ActiveIndices(n);
  const int k = static_cast<int>(active.size());
  const int swarm = options.swarm_size;
  Eigen::VectorXd lower(k), upper(k);
  for (int d = 0; d < k; ++d) {
    lower[d] = space.lower[active[d]];
    upper[d] = space.upper[active[d]];
  }
  const Eigen::VectorXd max_speed = options.velocity_clamp_fraction * (upper - lower);
  internal::ActiveEvaluator<std::remove_reference_t<Objective>> evaluate(
      objective, *x, active, options.stopping.max_evaluations);
  RandomSource random(options.seed);

  // One vector per particle, so the objective can read it without a copy.
  std::vector<Eigen::VectorXd> position(swarm, Eigen::VectorXd(k));
  Eigen::MatrixXd velocity(k, swarm);
  Eigen::VectorXd personal_value(swarm);
  for (int i = 0; i < swarm; ++i) {
    for (int d = 0; d < k; ++d) {
      const double start = (i == 0 && options.include_start_point)
                               ? std::clamp((*x)[active[d]], lower[d], upper[d])
                               : random.Uniform(lower[d], upper[d]);
      position[i][d] = start;
      // "Half-diff" initial velocity (SPSO 2011, Clerc 2012): (U(l, u) - x) / 2.
      velocity(d, i) = 0.5 * (random.Uniform(lower[d], upper[d]) - start);
    }
  }
  int best_particle = 0;
  int evaluated = 0;
  for (int i = 0; i < swarm && evaluate.BudgetLeft(); ++i, ++evaluated) {
    personal_value[i] = evaluate(position[i]);
    if (personal_value[i] < personal_value[best_particle]) best_particle = i;
  }
  for (int i = evaluated; i < swarm; ++i)
    personal_value[i] = std::numeric_limits<double>::infinity();
  std::vector<Eigen::VectorXd> personal_best = position;
  Eigen::VectorXd global_best = personal_best[best_particle];
  double global_value = personal_value[best_particle];
  summary.initial_value = global_value;
  std::vector<double> best_history{global_value};

  TerminationType termination = TerminationType::kMaxIterations;
  const char* message = "max_generations reached";
  bool stopped = false;
  if (global_value <= options.stopping.target_value) {
    termination = TerminationType::kTargetReached;
    message = "target_value reached";
    stopped = true;
  }
  while (!stopped && summary.generations < options.stopping.max_generations) {
    if (!evaluate.BudgetLeft()) {
      termination = TerminationType::kMaxEvaluations;
      message = "max_evaluations reached";
      break;
    }
    ++summary.generations;
    int generation_best = -1;
    for (int i = 0; i < swarm && evaluate.BudgetLeft(); ++i) {
      auto v = velocity.col(i);
      Eigen::VectorXd& p = position[i];
      const Eigen::VectorXd& own_best = personal_best[i];
      for (int d = 0; d < k; ++d) {
        const double r1 = random.Uniform();
        const double r2 = random.Uniform();
        double speed = options.inertia * v[d] +
                       options.cognitive * r1 * (own_best[d] - p[d]) +
                       options.social * r2 * (global_best[d] - p[d]);
        speed = std::clamp(speed, -max_speed[d], max_speed[d]);
        double next = p[d] + speed;
        if (next < lower[d] || next > upper[d]) {
          if (options.boundary_handling == BoundaryHandling::kAbsorb) {
            next = std::clamp(next, lower[d], upper[d]);
            speed = 0.0;
          } else {
            next = next < lower[d] ? 2.0 * lower[d] - next : 2.0 * upper[d] - next;
            next = std::clamp(next, lower[d], upper[d]);  // a jump longer than the box
            speed = -speed;
          }
        }
        v[d] = speed;
        p[d] = next;
      }
      const double value = evaluate(p);
      if (value < personal_value[i]) {
        personal_value[i] = value;
        personal_best[i] = p;
        if (value < global_value &&
            (generation_best < 0 || value < personal_value[generation_best]))
          generation_best = i;
      }
    }
    if (generation_best >= 0) {
      global_value = personal_value[generation_best];
      global_best = personal_best[generation_best];
    }
    best_history.push_back(global_value);
    GenerationSummary progress{summary.generations, evaluate.evaluations(), global_value};
    if (internal::CheckPopulationStop(options.stopping, summary.generations, best_history,
                                      &termination, &message))
      stopped = true;
    if (options.iteration_callback && !options.iteration_callback(progress) && !stopped) {
      termination = TerminationType::kUserStopped;
      message = "stopped by the iteration callback";
      stopped = true;
    }
  }
  evaluate.Store(global_best, x);
  summary.termination_type = termination;
  summary.message = message;
  summary.evaluations = evaluate.evaluations();
  summary.final_value = global_value;
  summary.total_time_in_seconds = internal::SecondsSince(start_time);
  return summary;
}

}  // namespace kinemo::optim
