// The paper's experiments (METHOD.md section 3) reproduced on real data, side by side with
// the paper's numbers, in one run: `kinemo experiment paper --data DIR --out DIR`.
//
// Sections (issue 9):
//  1. optimisers (Fig. 4)              optim::RunOptimizerComparison
//  2. accuracy per action (Fig. 6a)    eval::RunUiPrmdExperiment, leave-one-subject-out
//  3. test time (Fig. 6b)              file -> fit -> verdict, wall time per recording
//  4. distance and angle (Fig. 7)      camera simulator -> lift -> fit -> verdict
//  5. ablation (Table 1)               raw / LM / PSO / LM-PSO fits before the same evaluation
//  6. beyond the paper                 DBA vs 0.8/0.2, generic vs hand-written specs,
//                                      filters, feature sets
// Everything is seeded and deterministic (wall times aside). This module sits on top of
// every other one; nothing depends on it but the CLI.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace kinemo::experiment {

struct PaperExperimentOptions {
  // A folder laid out like ../shared/data: ui-prmd/ (required) is used by sections 2-6.
  std::filesystem::path data_dir;
  // Action specs (actions/*.json of the repository).
  std::filesystem::path actions_dir = "actions";
  // Reduced run for tests: 3 optimiser seeds in 10 dimensions, one test subject and three
  // conditions for the simulator, the first and last ablation rows, three comparison rows.
  bool reduced = false;
  // Seeds of the optimiser comparison (the paper's figure is over unstated runs; 30 is the
  // usual count in the benchmark literature, e.g. CEC 2005).
  int optimizer_seeds = 30;
  std::uint64_t seed = 1;
  // Worker threads for the sections that run many independent fits (distance/angle). Each
  // recording has its own seed and output slot, so the results do not depend on it; 2 =
  // the cores of the machine the default run is budgeted on (issue 9).
  int threads = 2;
  // Sections to run (ids "optimizers", "accuracy", "time", "distance", "ablation",
  // "beyond"); empty = all.
  std::vector<std::string> sections;
  bool IsValid(std::string* error) const;
};

struct SectionResult {
  std::string id{};
  std::string title{};
  std::string markdown{};  // the section's body (tables, commentary)
  std::string json{};      // machine-readable results (a JSON object, as text)
  // Plots: file name (e.g. "fig4_sphere.svg") and SVG document.
  std::vector<std::pair<std::string, std::string>> plots{};
  double seconds = 0.0;      // wall time
  double cpu_seconds = 0.0;  // CPU time of the process (all threads) during the section
};

struct PaperExperimentResult {
  std::vector<SectionResult> sections;
  double total_seconds = 0.0;      // wall time
  double total_cpu_seconds = 0.0;  // CPU time of the process, all threads
  std::string command;  // how to rerun (filled by the caller)
  // The conditions the wall times were measured under: threads used, cores seen, and the
  // 1-minute load average (/proc/loadavg; negative when unavailable) at start and end.
  int threads = 1;
  unsigned cores = 0;
  double load_at_start = -1.0, load_at_end = -1.0;
};

// `fraction` in [0, 1] of the whole run, `message` what is being done.
using PaperProgress = std::function<void(double fraction, const std::string& message)>;

// Runs the selected sections. Throws InvalidArgument for invalid options and IoError when
// the data folder lacks what a section needs.
PaperExperimentResult RunPaperExperiments(const PaperExperimentOptions& options,
                                          const PaperProgress& progress = {});

// Writes out_dir/RESULTS.md, out_dir/report.html (self-contained, plots inline),
// out_dir/results.json and the plots as out_dir/plots/*.svg.
void WritePaperReport(const PaperExperimentResult& result, const std::filesystem::path& out_dir);

std::string PaperResultsMarkdown(const PaperExperimentResult& result);
std::string PaperReportHtml(const PaperExperimentResult& result);
std::string PaperResultsJson(const PaperExperimentResult& result);

}  // namespace kinemo::experiment
