// The Fig. 4 optimiser comparison (see comparison.h for the protocol).
#include "kinemo/optim/comparison.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <thread>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "kinemo/core/error.h"
#include "kinemo/optim/hybrid.h"

namespace kinemo::optim {
namespace {

// Curves are kept up to this many iterations (the longest budget: 20 rounds of 20
// generations + 100 LM iterations = 2400).
constexpr long long kMaxCurveIterations = 2400;
// Medians below this are drawn at it on log plots (an exact 0 has no logarithm).
constexpr double kCurveFloor = 1e-18;
// Start points use a seed stream separate from the methods' own seeds.
constexpr std::uint64_t kStartSeedOffset = 1000003;

struct RunRecord {
  bool success = false;
  double final_value = 0.0;
  long long iterations = 0;
  long long evaluations = 0;
  double seconds = 0.0;
  std::vector<std::pair<long long, double>> curve;  // (iteration, best f so far)
};

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const std::size_t mid = values.size() / 2;
  return values.size() % 2 == 1 ? values[mid] : 0.5 * (values[mid - 1] + values[mid]);
}

RunRecord RunOne(const TestFunction& f, ComparisonMethod method, int seed,
                 const ComparisonOptions& options) {
  RandomSource start_random(kStartSeedOffset + static_cast<std::uint64_t>(seed));
  Eigen::VectorXd x(f.dimension());
  for (int i = 0; i < f.dimension(); ++i) x[i] = start_random.Uniform(f.lower(), f.upper());
  // Success is f < threshold; the engines stop at <= target, so target is just below it.
  const double target = std::nextafter(options.success_threshold, 0.0);
  auto objective = [&f](const Eigen::VectorXd& p) { return f.Value(p); };
  RunRecord record;
  const auto start_time = std::chrono::steady_clock::now();
  if (method == ComparisonMethod::kPso || method == ComparisonMethod::kMea) {
    const SearchSpace space{f.bounds().lower, f.bounds().upper, {}};
    PopulationStopping stopping;
    stopping.max_generations = std::numeric_limits<int>::max();
    stopping.max_evaluations = options.population_evaluation_budget;
    stopping.target_value = target;
    auto callback = [&record](const GenerationSummary& g) {
      record.curve.emplace_back(g.generation, g.best_value);
      return true;
    };
    GlobalSearchSummary summary;
    if (method == ComparisonMethod::kPso) {
      PsoOptions pso;
      pso.seed = static_cast<std::uint64_t>(seed);
      pso.stopping = stopping;
      pso.iteration_callback = callback;
      summary = MinimizePso(objective, space, pso, &x);
    } else {
      MeaOptions mea;
      mea.seed = static_cast<std::uint64_t>(seed);
      mea.stopping = stopping;
      mea.iteration_callback = callback;
      summary = MinimizeMea(objective, space, mea, &x);
    }
    record.curve.insert(record.curve.begin(), {0, summary.initial_value});
    record.iterations = summary.generations;
    record.evaluations = summary.evaluations;
    record.final_value = summary.final_value;
  } else {
    HybridOptions hybrid;
    hybrid.global_stage = method == ComparisonMethod::kLm             ? GlobalStage::kNone
                          : method == ComparisonMethod::kMultistartLm ? GlobalStage::kRandomStart
                          : method == ComparisonMethod::kLmPso        ? GlobalStage::kPso
                                                                      : GlobalStage::kMea;
    hybrid.seed = static_cast<std::uint64_t>(seed);
    hybrid.max_rounds = options.max_rounds;
    hybrid.max_stalled_rounds = 0;  // use the round budget; stop only on success
    hybrid.target_value = target;
    hybrid.pso.stopping.max_generations = options.global_generations_per_round;
    hybrid.pso.stopping.target_value = target;
    hybrid.mea.stopping.max_generations = options.global_generations_per_round;
    hybrid.mea.stopping.target_value = target;
    hybrid.lm.max_iterations = options.lm_max_iterations;
    hybrid.lm.absolute_cost_tolerance = f.CostFromValue(target);
    hybrid.cost_to_objective = [&f](double cost) { return f.ValueFromCost(cost); };
    hybrid.progress_callback = [&record](const HybridProgress& p) {
      record.curve.emplace_back(p.iterations, p.best_value);
    };
    const HybridSummary summary = SolveHybrid(f, objective, f.bounds(), hybrid, &x);
    record.iterations = summary.iterations;
    record.evaluations = summary.evaluations;
    record.final_value = summary.final_value;
  }
  record.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  record.success = record.final_value < options.success_threshold;
  return record;
}

// Best f after k iterations for k = 0..length-1 (the last value carried forward).
std::vector<double> OnGrid(const RunRecord& record, long long length) {
  std::vector<double> grid(static_cast<std::size_t>(length),
                           std::numeric_limits<double>::quiet_NaN());
  double best = std::numeric_limits<double>::infinity();
  std::size_t next = 0;
  for (long long k = 0; k < length; ++k) {
    while (next < record.curve.size() && record.curve[next].first <= k) {
      best = std::min(best, record.curve[next].second);
      ++next;
    }
    grid[static_cast<std::size_t>(k)] = best;
  }
  return grid;
}

std::vector<TestFunction> FunctionsOf(const ComparisonOptions& options, int dimension) {
  std::vector<TestFunction> functions;
  if (options.functions.empty()) {
    for (TestFunctionId id : AllTestFunctions()) {
      functions.emplace_back(id, dimension);
      if (id == TestFunctionId::kRosenbrock)
        functions.emplace_back(id, dimension, -5.0, 10.0);  // the other usual box
    }
  } else {
    for (TestFunctionId id : options.functions) functions.emplace_back(id, dimension);
  }
  return functions;
}

}  // namespace

const char* ToString(ComparisonMethod method) {
  switch (method) {
    case ComparisonMethod::kLm: return "LM";
    case ComparisonMethod::kMultistartLm: return "multistart LM";
    case ComparisonMethod::kLmPso: return "LM-PSO";
    case ComparisonMethod::kLmMea: return "LM-MEA";
    case ComparisonMethod::kPso: return "PSO";
    case ComparisonMethod::kMea: return "MEA";
  }
  return "unknown";
}

std::vector<ComparisonMethod> AllComparisonMethods() {
  return {ComparisonMethod::kLm,  ComparisonMethod::kMultistartLm, ComparisonMethod::kLmPso,
          ComparisonMethod::kLmMea, ComparisonMethod::kPso,       ComparisonMethod::kMea};
}

bool ComparisonOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (num_seeds < 1) return fail("num_seeds must be >= 1");
  if (dimensions.empty()) return fail("dimensions is empty");
  for (int d : dimensions)
    if (d < 2) return fail("every dimension must be >= 2");
  if (!(success_threshold > 0.0)) return fail("success_threshold must be > 0");
  if (population_evaluation_budget < 1) return fail("population_evaluation_budget must be >= 1");
  if (global_generations_per_round < 1) return fail("global_generations_per_round must be >= 1");
  if (max_rounds < 1) return fail("max_rounds must be >= 1");
  if (lm_max_iterations < 1) return fail("lm_max_iterations must be >= 1");
  if (threads < 0) return fail("threads must be >= 0");
  return true;
}

ComparisonResult RunOptimizerComparison(const ComparisonOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("optimizer comparison: " + error);
  const auto start_time = std::chrono::steady_clock::now();
  ComparisonResult result;
  result.options = options;
  const std::vector<ComparisonMethod> methods =
      options.methods.empty() ? AllComparisonMethods() : options.methods;

  struct CellJob {
    TestFunction function;
    ComparisonMethod method;
  };
  std::vector<CellJob> cells;
  for (int dimension : options.dimensions)
    for (const TestFunction& f : FunctionsOf(options, dimension))
      for (ComparisonMethod m : methods) cells.push_back({f, m});
  const std::size_t seeds = static_cast<std::size_t>(options.num_seeds);
  std::vector<RunRecord> records(cells.size() * seeds);
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t job = next++; job < records.size(); job = next++) {
      const CellJob& cell = cells[job / seeds];
      records[job] = RunOne(cell.function, cell.method, static_cast<int>(job % seeds) + 1, options);
    }
  };
  const unsigned threads =
      options.threads > 0 ? static_cast<unsigned>(options.threads)
                          : std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();

  for (std::size_t c = 0; c < cells.size(); ++c) {
    ComparisonCell cell;
    cell.function = cells[c].function.name();
    cell.function_id = cells[c].function.id();
    cell.dimension = cells[c].function.dimension();
    cell.method = cells[c].method;
    cell.runs = options.num_seeds;
    std::vector<double> iterations, evaluations, finals;
    double seconds = 0.0;
    long long longest = 1;
    for (std::size_t s = 0; s < seeds; ++s) {
      const RunRecord& run = records[c * seeds + s];
      finals.push_back(run.final_value);
      seconds += run.seconds;
      longest = std::max(longest, run.iterations + 1);
      if (run.success) {
        ++cell.successes;
        iterations.push_back(static_cast<double>(run.iterations));
        evaluations.push_back(static_cast<double>(run.evaluations));
      }
    }
    cell.median_iterations_to_success = Median(iterations);
    cell.median_evaluations_to_success = Median(evaluations);
    cell.median_final_value = Median(finals);
    cell.mean_seconds = seconds / options.num_seeds;
    longest = std::min(longest, kMaxCurveIterations + 1);
    std::vector<std::vector<double>> grids;
    for (std::size_t s = 0; s < seeds; ++s) grids.push_back(OnGrid(records[c * seeds + s], longest));
    cell.median_curve.resize(static_cast<std::size_t>(longest));
    for (long long k = 0; k < longest; ++k) {
      std::vector<double> column;
      for (const auto& grid : grids) column.push_back(grid[static_cast<std::size_t>(k)]);
      cell.median_curve[static_cast<std::size_t>(k)] = std::max(Median(column), kCurveFloor);
    }
    result.cells.push_back(std::move(cell));
  }
  result.total_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return result;
}

std::string PaperIterations(TestFunctionId function, ComparisonMethod method) {
  // METHOD.md section 3 (Fig. 4): iterations to the global optimum, read off the figure.
  if (function == TestFunctionId::kSphere) {
    if (method == ComparisonMethod::kLmPso) return "~30";
    if (method == ComparisonMethod::kLmMea) return "~80";
    if (method == ComparisonMethod::kLm) return "~150";
  }
  if (function == TestFunctionId::kRosenbrock) {
    if (method == ComparisonMethod::kLmPso) return "~130";
    if (method == ComparisonMethod::kLmMea) return "~175";
    if (method == ComparisonMethod::kLm) return "~230 (may not reach)";
  }
  if (function == TestFunctionId::kGriewank && method == ComparisonMethod::kLmPso) return "~50";
  return "";
}

namespace {

std::string FormatCount(double value) {
  return std::isnan(value) ? std::string("-") : fmt::format("{:.0f}", value);
}

const ComparisonCell* Find(const ComparisonResult& result, const std::string& function,
                           int dimension, ComparisonMethod method) {
  for (const ComparisonCell& cell : result.cells)
    if (cell.function == function && cell.dimension == dimension && cell.method == method)
      return &cell;
  return nullptr;
}

}  // namespace

std::string ComparisonMarkdown(const ComparisonResult& result,
                               const std::vector<std::string>& plot_paths) {
  const ComparisonOptions& o = result.options;
  std::string md;
  md += "# Optimiser comparison (paper Fig. 4)\n\n";
  md += fmt::format(
      "Generated by `kinemo experiment optimizers --seeds {}` ({:.1f} s on this machine). "
      "Every number below comes from that run; rerun it to reproduce.\n\n",
      o.num_seeds, result.total_seconds);
  md += "## Protocol\n\n";
  md += fmt::format(
      "- Test functions in residual form for LM and scalar form for PSO/MEA "
      "(`include/kinemo/optim/test_functions.h`); standard boxes; dimensions {}.\n"
      "- {} seeds; the start point is uniform in the box and the same for every method of a "
      "seed. Success: best f < {:g}. Methods stop on success.\n"
      "- **Iteration** = LM: one step attempt (one damped linear solve, accepted or "
      "rejected); PSO: one swarm move (50 evaluations); MEA: one generation "
      "(similartaxis in 10 groups of 10, 90 evaluations, + dissimilation); hybrids: "
      "global-stage generations + LM iterations, summed over rounds.\n"
      "- **Evaluation** = one objective call (PSO/MEA) or one residual(+Jacobian) call (LM).\n"
      "- Budgets: PSO and MEA alone {} evaluations; LM one run of <= {} iterations; "
      "multistart LM <= {} LM runs (restart uniform in the box); LM-PSO and LM-MEA <= {} "
      "rounds of {} global generations then LM (the paper's Fig. 1 loop: the best point "
      "seeds the next round's population).\n\n",
      fmt::join(o.dimensions, " and "), o.num_seeds, o.success_threshold,
      o.population_evaluation_budget, o.lm_max_iterations, o.max_rounds, o.max_rounds,
      o.global_generations_per_round);
  md += "## Results\n\n";
  md += fmt::format(
      "| function | dim | method | success / {} | median iterations to success | median "
      "evaluations to success | median final f | mean time per run (ms) | paper's "
      "iterations |\n|---|---|---|---|---|---|---|---|---|\n",
      o.num_seeds);
  for (const ComparisonCell& cell : result.cells) {
    md += fmt::format("| {} | {} | {} | {} | {} | {} | {:.3g} | {:.2f} | {} |\n", cell.function,
                      cell.dimension, ToString(cell.method), cell.successes,
                      FormatCount(cell.median_iterations_to_success),
                      FormatCount(cell.median_evaluations_to_success), cell.median_final_value,
                      1e3 * cell.mean_seconds,
                      cell.function.find('[') == std::string::npos
                          ? PaperIterations(cell.function_id, cell.method)
                          : std::string());
  }
  if (!plot_paths.empty()) {
    md += "\nConvergence curves (median over seeds of the best f after k iterations, log "
          "scale; a median of exactly 0 is drawn at 1e-18):\n\n";
    for (const std::string& path : plot_paths) md += fmt::format("![{0}]({0})\n", path);
  }
  md += "\n## What the numbers say\n\n";
  for (int dimension : o.dimensions) {
    const ComparisonCell* lm = Find(result, "sphere", dimension, ComparisonMethod::kLm);
    const ComparisonCell* lm_pso = Find(result, "sphere", dimension, ComparisonMethod::kLmPso);
    if (lm != nullptr && lm_pso != nullptr)
      md += fmt::format(
          "- Sphere, {}-D: plain LM succeeds in {}/{} runs with a median of {} iterations "
          "(paper: ~150); LM-PSO needs {} (paper: ~30). In residual form Sphere is a linear "
          "least-squares problem (r = x), which Gauss-Newton solves in one step; only the "
          "damping keeps LM from doing so, so the paper's ~150 LM iterations cannot be "
          "plain residual-form LM. Its counting or formulation is not stated.\n",
          dimension, lm->successes, lm->runs, FormatCount(lm->median_iterations_to_success),
          FormatCount(lm_pso->median_iterations_to_success));
    for (const char* name : {"rosenbrock", "griewank", "rastrigin", "ackley"}) {
      const ComparisonCell* plain = Find(result, name, dimension, ComparisonMethod::kLm);
      const ComparisonCell* pso = Find(result, name, dimension, ComparisonMethod::kLmPso);
      const ComparisonCell* mea = Find(result, name, dimension, ComparisonMethod::kLmMea);
      const ComparisonCell* multi = Find(result, name, dimension, ComparisonMethod::kMultistartLm);
      if (plain == nullptr || pso == nullptr || mea == nullptr || multi == nullptr) continue;
      std::string verdict;
      if (pso->successes > multi->successes && pso->successes > plain->successes)
        verdict = "PSO seeding beats both plain and multistart LM here";
      else if (pso->successes > plain->successes)
        verdict = "PSO seeding beats plain LM, but random restarts (multistart LM) do at least "
                  "as well at no PSO cost";
      else
        verdict = "PSO seeding does not raise the success rate over plain LM here";
      md += fmt::format(
          "- {}, {}-D: success LM {}/{}, multistart LM {}, LM-PSO {}, LM-MEA {}: {}.\n", name,
          dimension, plain->successes, plain->runs, multi->successes, pso->successes,
          mea->successes, verdict);
    }
  }
  md += "- The paper gives no dimensions, boxes, population sizes or iteration counting for "
        "Fig. 4, so its curves cannot be matched number for number; the table puts its "
        "read-off values beside ours for orientation only.\n";
  return md;
}

}  // namespace kinemo::optim
