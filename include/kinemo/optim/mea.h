// Mind evolutionary algorithm (MEA; Sun Chengyi, Sun Yan & Wei Lijun, "Mind-evolution-based
// machine learning: framework and the implementation of optimization", Proc. IEEE Int.
// Conf. on Intelligent Engineering Systems (INES'98), 1998, pp. 355-359; the paper's
// LM-MEA baseline, METHOD.md section 3).
//
// The formulation followed (Sun et al. 1998; also Jie, Sun & Zeng, "Convergence analysis
// of mind evolutionary algorithm", 2004):
//   - Initialisation: (superior + temporary) * subpopulation_size individuals uniform in
//     the box (the caller's start point among them); the best `superior_subpopulations`
//     become centres of the superior groups, the next `temporary_subpopulations` centres of
//     the temporary groups.
//   - Similartaxis (local competition): in every group, subpopulation_size - 1 new
//     individuals are sampled around the centre, c + sigma * (u - l) .* N(0, I), clipped
//     to the box; the best of the group (centre included) becomes the new centre.
//   - Dissimilation (global competition, on the "global billboard"): a temporary group
//     whose centre beats the worst superior group's takes its place (the superior group is
//     discarded); temporary groups that have matured and every discarded group are
//     replaced by fresh random temporary groups, so exploration continues.
//   - A group is MATURE when it has not improved for maturity_generations generations.
// Our addition (documented, not in the 1998 paper, which keeps sigma fixed): a group's
// spread sigma is multiplied by spread_contraction after every generation without
// improvement, so superior groups can refine to high accuracy instead of stalling at the
// sampling scale.
//
// An ITERATION (generation) is one similartaxis step of every group followed by one
// dissimilation step: (superior + temporary) * (subpopulation_size - 1) evaluations.
// The initial population is generation 0 (counted in the evaluations).
#pragma once

#include <algorithm>
#include <chrono>
#include <numeric>
#include <vector>

#include "kinemo/optim/pso.h"  // internal::ActiveEvaluator, CheckPopulationStop
#include "kinemo/optim/search_space.h"

namespace kinemo::optim {

struct MeaOptions {
  // Group counts and size: 5 + 5 groups of 10 (the values used in most MEA applications,
  // e.g. the MATLAB MEA-BP examples derived from Sun et al.; the 1998 paper leaves them
  // free).
  int superior_subpopulations = 5;
  int temporary_subpopulations = 5;
  int subpopulation_size = 10;
  // Initial spread sigma as a fraction of the box width per variable.
  double initial_spread_fraction = 0.1;
  // sigma <- sigma * contraction after a generation without improvement (our addition,
  // see above); 0.5 halves the search radius, 1 reproduces fixed-sigma MEA.
  double spread_contraction = 0.5;
  // A group is mature after this many generations without improvement.
  int maturity_generations = 10;
  bool include_start_point = true;
  std::uint64_t seed = 1;
  PopulationStopping stopping = {};
  std::function<bool(const GenerationSummary&)> iteration_callback = nullptr;

  bool IsValid(std::string* error) const;
};

// Same contract as MinimizePso (search_space.h): minimises objective over space, *x is
// the base / start point in and the best point out.
template <typename Objective>
GlobalSearchSummary MinimizeMea(Objective&& objective, const SearchSpace& space,
                                const MeaOptions& options, Eigen::VectorXd* x);

// ---------------------------------------------------------------------------------------
// Implementation.

template <typename Objective>
GlobalSearchSummary MinimizeMea(Objective&& objective, const SearchSpace& space,
                                const MeaOptions& options, Eigen::VectorXd* x) {
  const auto start_time = std::chrono::steady_clock::now();
  GlobalSearchSummary summary;
  std::string error;
  if (!options.IsValid(&error)) {
    summary.message = "invalid MeaOptions: " + error;
    return summary;
  }
  const int n = static_cast<int>(x->size());
  if (!space.IsValid(n, &error)) {
    summary.message = "invalid SearchSpace: " + error;
    return summary;
  }
  const std::vector<int> active = space.ActiveIndices(n);
  const int k = static_cast<int>(active.size());
  Eigen::VectorXd lower(k), upper(k);
  for (int d = 0; d < k; ++d) {
    lower[d] = space.lower[active[d]];
    upper[d] = space.upper[active[d]];
  }
  const Eigen::VectorXd width = upper - lower;
  internal::ActiveEvaluator<std::remove_reference_t<Objective>> evaluate(
      objective, *x, active, options.stopping.max_evaluations);
  RandomSource random(options.seed);
  const double kInfinity = std::numeric_limits<double>::infinity();

  struct Group {
    Eigen::VectorXd centre;
    double value;
    double spread;  // sigma, fraction of the box width
    int stagnant_generations;
  };
  const int superior_count = options.superior_subpopulations;
  const int temporary_count = options.temporary_subpopulations;
  const int group_count = superior_count + temporary_count;
  const int size = options.subpopulation_size;

  Eigen::VectorXd candidate(k);
  auto random_point = [&](Eigen::VectorXd* point) {
    for (int d = 0; d < k; ++d) (*point)[d] = random.Uniform(lower[d], upper[d]);
  };
  // Initial population; the first `group_count` best individuals become centres.
  const int initial_count = group_count * size;
  Eigen::MatrixXd initial(k, initial_count);
  std::vector<double> initial_value(initial_count, kInfinity);
  for (int i = 0; i < initial_count; ++i) {
    if (i == 0 && options.include_start_point) {
      for (int d = 0; d < k; ++d) candidate[d] = std::clamp((*x)[active[d]], lower[d], upper[d]);
    } else {
      random_point(&candidate);
    }
    initial.col(i) = candidate;
    if (evaluate.BudgetLeft()) initial_value[i] = evaluate(candidate);
  }
  std::vector<int> order(initial_count);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return initial_value[a] < initial_value[b]; });
  // groups[0 .. superior_count) superior, the rest temporary.
  std::vector<Group> groups(group_count);
  for (int g = 0; g < group_count; ++g)
    groups[g] = {initial.col(order[g]), initial_value[order[g]], options.initial_spread_fraction,
                 0};
  Eigen::VectorXd best_point = groups[0].centre;
  double best_value = groups[0].value;
  summary.initial_value = best_value;
  std::vector<double> best_history{best_value};

  auto fresh_temporary = [&](Group* group) {
    random_point(&group->centre);
    group->value = evaluate.BudgetLeft() ? evaluate(group->centre) : kInfinity;
    group->spread = options.initial_spread_fraction;
    group->stagnant_generations = 0;
  };

  TerminationType termination = TerminationType::kMaxIterations;
  const char* message = "max_generations reached";
  bool stopped = best_value <= options.stopping.target_value;
  if (stopped) {
    termination = TerminationType::kTargetReached;
    message = "target_value reached";
  }
  while (!stopped && summary.generations < options.stopping.max_generations) {
    if (!evaluate.BudgetLeft()) {
      termination = TerminationType::kMaxEvaluations;
      message = "max_evaluations reached";
      break;
    }
    ++summary.generations;
    // Similartaxis in every group.
    for (Group& group : groups) {
      bool improved = false;
      for (int s = 1; s < size && evaluate.BudgetLeft(); ++s) {
        for (int d = 0; d < k; ++d)
          candidate[d] = std::clamp(group.centre[d] + group.spread * width[d] * random.Normal(),
                                    lower[d], upper[d]);
        const double value = evaluate(candidate);
        if (value < group.value) {
          group.value = value;
          group.centre = candidate;
          improved = true;
        }
      }
      if (improved) {
        group.stagnant_generations = 0;
      } else {
        ++group.stagnant_generations;
        group.spread *= options.spread_contraction;
      }
    }
    // Dissimilation: the best temporary groups replace worse superior groups.
    for (int t = superior_count; t < group_count; ++t) {
      int worst = 0;
      for (int s = 1; s < superior_count; ++s)
        if (groups[s].value > groups[worst].value) worst = s;
      if (groups[t].value < groups[worst].value) {
        std::swap(groups[t], groups[worst]);
        fresh_temporary(&groups[t]);  // the displaced superior group is discarded
      } else if (groups[t].stagnant_generations >= options.maturity_generations) {
        fresh_temporary(&groups[t]);  // a mature temporary group has nothing left to offer
      }
    }
    for (const Group& group : groups) {
      if (group.value < best_value) {
        best_value = group.value;
        best_point = group.centre;
      }
    }
    best_history.push_back(best_value);
    GenerationSummary progress{summary.generations, evaluate.evaluations(), best_value};
    if (internal::CheckPopulationStop(options.stopping, summary.generations, best_history,
                                      &termination, &message))
      stopped = true;
    if (options.iteration_callback && !options.iteration_callback(progress) && !stopped) {
      termination = TerminationType::kUserStopped;
      message = "stopped by the iteration callback";
      stopped = true;
    }
  }
  evaluate.Store(best_point, x);
  summary.termination_type = termination;
  summary.message = message;
  summary.evaluations = evaluate.evaluations();
  summary.final_value = best_value;
  summary.total_time_in_seconds = internal::SecondsSince(start_time);
  return summary;
}

}  // namespace kinemo::optim
