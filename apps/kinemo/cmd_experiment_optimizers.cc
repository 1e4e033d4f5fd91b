// kinemo experiment optimizers [--json] [--out DIR] [--seeds N]: the paper's Fig. 4
// optimiser comparison (LM, multistart LM, LM-PSO, LM-MEA, PSO, MEA on the test functions),
// written as a Markdown report (DIR/optimizers.md) and SVG convergence plots.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/core/error.h"
#include "kinemo/core/svg_plot.h"
#include "kinemo/optim/comparison.h"

namespace kinemo::cli {
namespace {

struct OptimizersArgs {
  bool json = false;
  std::string out_dir = "optimizer-results";
  int seeds = 30;
  int threads = 0;
  std::vector<int> dimensions = {10, 30};
};

void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream file(path, std::ios::binary);
  file << text;
  if (!file) throw IoError(fmt::format("cannot write {}", path.string()));
}

int RunOptimizers(const OptimizersArgs& args) {
  optim::ComparisonOptions options;
  options.num_seeds = args.seeds;
  options.threads = args.threads;
  options.dimensions = args.dimensions;
  const optim::ComparisonResult result = optim::RunOptimizerComparison(options);

  const std::filesystem::path out(args.out_dir);
  std::error_code error;
  std::filesystem::create_directories(out, error);
  if (error) throw IoError(fmt::format("cannot create {}: {}", out.string(), error.message()));
  // One plot per function and dimension, one line per method.
  std::vector<std::string> plots;
  std::map<std::pair<std::string, int>, std::vector<const optim::ComparisonCell*>> groups;
  std::vector<std::pair<std::string, int>> order;
  for (const auto& cell : result.cells) {
    const auto key = std::make_pair(cell.function, cell.dimension);
    if (groups[key].empty()) order.push_back(key);
    groups[key].push_back(&cell);
  }
  for (const auto& key : order) {
    std::vector<PlotSeries> series;
    for (const optim::ComparisonCell* cell : groups[key]) {
      PlotSeries s;
      s.label = fmt::format("{} ({}/{})", optim::ToString(cell->method), cell->successes,
                            cell->runs);
      for (std::size_t k = 0; k < cell->median_curve.size(); ++k) {
        s.x.push_back(static_cast<double>(k));
        s.y.push_back(cell->median_curve[k]);
      }
      s.dashed = cell->method == optim::ComparisonMethod::kPso ||
                 cell->method == optim::ComparisonMethod::kMea;
      series.push_back(std::move(s));
    }
    LinePlotOptions plot;
    plot.title = fmt::format("{} {}-D: median best f over {} seeds", key.first, key.second,
                             result.options.num_seeds);
    plot.x_label = "iteration (see protocol)";
    plot.y_label = "best f";
    plot.log_y = true;
    std::string file_name = fmt::format("optimizers_{}_{}d.svg", key.first, key.second);
    for (char& c : file_name)
      if (c == '[' || c == ']' || c == ',') c = '_';
    WriteFile(out / file_name, RenderLinePlotSvg(series, plot));
    plots.push_back(file_name);
  }
  const std::string markdown = optim::ComparisonMarkdown(result, plots);
  WriteFile(out / "optimizers.md", markdown);

  if (args.json) {
    nlohmann::json j;
    j["seeds"] = result.options.num_seeds;
    j["success_threshold"] = result.options.success_threshold;
    j["total_seconds"] = result.total_seconds;
    j["cells"] = nlohmann::json::array();
    for (const auto& cell : result.cells) {
      auto nan_to_null = [](double v) { return std::isnan(v) ? nlohmann::json() : nlohmann::json(v); };
      j["cells"].push_back({{"function", cell.function},
                            {"dimension", cell.dimension},
                            {"method", optim::ToString(cell.method)},
                            {"runs", cell.runs},
                            {"successes", cell.successes},
                            {"median_iterations_to_success", nan_to_null(cell.median_iterations_to_success)},
                            {"median_evaluations_to_success", nan_to_null(cell.median_evaluations_to_success)},
                            {"median_final_value", cell.median_final_value},
                            {"mean_seconds", cell.mean_seconds},
                            {"paper_iterations", optim::PaperIterations(cell.function_id, cell.method)}});
    }
    j["report"] = (out / "optimizers.md").string();
    j["plots"] = plots;
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}", markdown);
    fmt::print("\nwrote {} and {} plots\n", (out / "optimizers.md").string(), plots.size());
  }
  return kExitOk;
}

const CommandRegistration kExperimentOptimizersRegistration("experiment", 20, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<OptimizersArgs>();
  auto* cmd = app.add_subcommand(
      "optimizers", "paper Fig. 4: LM, multistart LM, LM-PSO, LM-MEA, PSO, MEA on test functions");
  cmd->add_flag("--json", args->json, "print a JSON summary instead of the Markdown report");
  cmd->add_option("--out", args->out_dir, "directory for optimizers.md and the SVG plots")
      ->capture_default_str();
  cmd->add_option("--seeds", args->seeds, "runs per function, dimension and method")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_option("--dims", args->dimensions, "dimensions to run")->capture_default_str();
  return [args] { return RunOptimizers(*args); };
});

}  // namespace
}  // namespace kinemo::cli
