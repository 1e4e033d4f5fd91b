// What the population methods (PSO, MEA) search over, and what they report.
//
// A population method minimises a scalar objective `double f(const Eigen::VectorXd& x)`
// over a box, optionally over a SUBSET of the variables: the others stay at the caller's
// base point. The skeleton fitter uses this to run PSO over the 3 root-rotation variables
// of a 54-variable pose (issue 4: PSO over all 54 seeded LM worse than the zero pose).
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/optim/types.h"

namespace kinemo::optim {

struct SearchSpace {
  // Full-size box (one entry per variable of x). Entries of active variables must be
  // finite (particles are initialised uniformly in it); the others are ignored.
  Eigen::VectorXd lower = {};
  Eigen::VectorXd upper = {};
  // Indices of the variables searched, each in [0, n) once; empty means all.
  std::vector<int> active_variables = {};

  // The indices actually searched (active_variables, or 0..n-1).
  std::vector<int> ActiveIndices(int dimension) const;
  // Checks sizes, finiteness, lower < upper and the index list against a dimension.
  bool IsValid(int dimension, std::string* error) const;
};

// Progress after one generation of a population method.
struct GenerationSummary {
  int generation = 0;          // 1-based
  long long evaluations = 0;   // objective calls so far, including the initial population
  double best_value = 0.0;     // best objective value found so far
};

struct GlobalSearchSummary {
  TerminationType termination_type = TerminationType::kInvalidOptions;
  std::string message = "not run";
  int generations = 0;            // the method's iterations (see each method's header)
  long long evaluations = 0;      // objective calls
  double initial_value = std::numeric_limits<double>::quiet_NaN();  // best of generation 0
  double final_value = std::numeric_limits<double>::quiet_NaN();    // best found
  double total_time_in_seconds = 0.0;

  std::string BriefReport() const;
};

// Budgets and stopping rules shared by PSO and MEA.
struct PopulationStopping {
  // Generation cap. 1000: the budget usually quoted for 30-D benchmark runs (e.g. Clerc &
  // Kennedy 2002 report up to 10^4 for hard functions; the experiment sets its own).
  int max_generations = 1000;
  // Evaluation cap; 0 means no cap. Checked between evaluations, so it is exact.
  long long max_evaluations = 0;
  // Stop when the best value is <= this (the test functions' success threshold 1e-8 when
  // measuring evaluations to success). -infinity disables.
  double target_value = -std::numeric_limits<double>::infinity();
  // Stop when the best value has improved by less than stall_tolerance * max(|best|, 1e-300)
  // over this many generations; 0 disables.
  int stall_generations = 0;
  double stall_tolerance = 0.0;

  bool IsValid(std::string* error) const;
};

}  // namespace kinemo::optim
