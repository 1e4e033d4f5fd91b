// The optimiser comparison of the paper's Fig. 4 (METHOD.md section 3), reproduced and
// extended: LM, multistart LM, LM-PSO, LM-MEA, PSO and MEA on the test functions over a
// number of seeds. The CLI (`kinemo experiment optimizers`) prints and plots the result;
// docs/results/optimizers.md is generated from it.
//
// Protocol (ComparisonOptions defaults):
//   - Start point: uniform in the function's box, drawn from the seed; the same start for
//     every method of that seed. Seeds 1..num_seeds.
//   - Success: the best f found < success_threshold (1e-8). Every method stops as soon as
//     it succeeds, so "iterations / evaluations to success" are its counts at the end.
//   - Iterations: LM = step attempts (one linear solve each, accepted or not); PSO = swarm
//     moves (generations); MEA = generations (similartaxis of every group + dissimilation);
//     hybrids = global-stage generations + LM iterations summed over rounds.
//   - Evaluations: objective calls for PSO/MEA, problem calls for LM (a call that also
//     returns the Jacobian counts as one), their sum for hybrids.
//   - Budgets: PSO and MEA alone get population_evaluation_budget objective calls; hybrids
//     run global_generations_per_round generations then LM (lm_max_iterations), for up to
//     max_rounds rounds; multistart LM up to max_rounds LM runs; LM one run.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "kinemo/optim/test_functions.h"

namespace kinemo::optim {

enum class ComparisonMethod { kLm, kMultistartLm, kLmPso, kLmMea, kPso, kMea };
const char* ToString(ComparisonMethod method);  // "LM", "multistart LM", "LM-PSO", ...
std::vector<ComparisonMethod> AllComparisonMethods();

struct ComparisonOptions {
  // Default: Sphere, Rosenbrock on [-30, 30] and [-5, 10], Griewank, Rastrigin, Ackley.
  std::vector<TestFunctionId> functions = {};
  std::vector<int> dimensions = {10, 30};
  std::vector<ComparisonMethod> methods = {};  // empty: all
  int num_seeds = 30;
  // The usual success threshold of the benchmark literature (e.g. CEC 2005 uses 1e-8).
  double success_threshold = 1e-8;
  // 50,000 calls: 1000 generations of a 50-particle swarm.
  long long population_evaluation_budget = 50000;
  int global_generations_per_round = 20;
  int max_rounds = 20;
  int lm_max_iterations = 100;
  // Worker threads over runs (0: hardware concurrency). Results do not depend on it;
  // wall times per run do (runs share the cores).
  int threads = 0;

  bool IsValid(std::string* error) const;
};

// One function x dimension x method cell over all seeds.
struct ComparisonCell {
  std::string function;  // TestFunction::name()
  TestFunctionId function_id = TestFunctionId::kSphere;
  int dimension = 0;
  ComparisonMethod method = ComparisonMethod::kLm;
  int runs = 0;
  int successes = 0;
  // Over successful runs (NaN when there are none).
  double median_iterations_to_success = 0.0;
  double median_evaluations_to_success = 0.0;
  // Over all runs.
  double median_final_value = 0.0;
  double mean_seconds = 0.0;
  // Median over seeds of the best f after k iterations, k = 0 .. curve.size() - 1 (a run
  // that ended keeps its final value).
  std::vector<double> median_curve;
};

struct ComparisonResult {
  ComparisonOptions options;
  std::vector<ComparisonCell> cells;
  double total_seconds = 0.0;
};

// Runs the protocol above. Throws kinemo::InvalidArgument for invalid options.
ComparisonResult RunOptimizerComparison(const ComparisonOptions& options);

// The paper's Fig. 4 numbers (METHOD.md section 3) for a function and method, or an empty
// string when the paper states none.
std::string PaperIterations(TestFunctionId function, ComparisonMethod method);

// Markdown report: protocol, table with the paper's numbers beside ours, commentary
// derived from the numbers. `plot_paths` (optional) are linked under the table.
std::string ComparisonMarkdown(const ComparisonResult& result,
                               const std::vector<std::string>& plot_paths);

}  // namespace kinemo::optim
