// kinemo experiment paper --data DIR --out DIR: every experiment of the paper, side by side
// with its numbers (issue 9). A progress bar on the terminal (stderr) while it runs.
#include <unistd.h>

#include <cstdio>

#include <fmt/format.h>

#include "command.h"
#include "kinemo/experiment/paper.h"

namespace kinemo::cli {
namespace {

struct PaperArgs {
  std::string data_dir;
  std::string out_dir = "out/paper";
  std::string actions_dir = "actions";
  bool reduced = false;
  int seeds = 30;
  int threads = 2;
  std::vector<std::string> sections;
};

void DrawProgress(double fraction, const std::string& message) {
  constexpr int kBarWidth = 30;
  const int filled = static_cast<int>(fraction * kBarWidth + 0.5);
  const std::string bar = std::string(filled, '#') + std::string(kBarWidth - filled, '-');
  if (isatty(fileno(stderr)))
    fmt::print(stderr, "\r[{}] {:3.0f}% {:<60.60}", bar, 100.0 * fraction, message);
  else
    fmt::print(stderr, "[{}] {:3.0f}% {}\n", bar, 100.0 * fraction, message);
  std::fflush(stderr);
}

const CommandRegistration kExperimentPaperRegistration("experiment", 90, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<PaperArgs>();
  auto* cmd = app.add_subcommand("paper", "reproduce the paper's experiments (RESULTS.md, report.html, results.json)");
  cmd->add_option("--data", args->data_dir, "data folder laid out like ../shared/data")->required();
  cmd->add_option("--out", args->out_dir, "output folder")->capture_default_str();
  cmd->add_option("--actions", args->actions_dir, "action specs folder")->capture_default_str();
  cmd->add_flag("--reduced", args->reduced, "reduced run (few seeds, subjects, conditions) for tests");
  cmd->add_option("--seeds", args->seeds, "optimiser seeds")->capture_default_str();
  cmd->add_option("--threads", args->threads, "worker threads (results do not depend on it)")
      ->capture_default_str();
  cmd->add_option("--sections", args->sections,
                  "sections to run: optimizers accuracy time distance ablation beyond (default all)");
  return [args] {
    experiment::PaperExperimentOptions o;
    o.data_dir = args->data_dir;
    o.actions_dir = args->actions_dir;
    o.reduced = args->reduced;
    o.optimizer_seeds = args->seeds;
    o.sections = args->sections;
    o.threads = args->threads;
    experiment::PaperExperimentResult r = experiment::RunPaperExperiments(o, DrawProgress);
    if (isatty(fileno(stderr))) fmt::print(stderr, "\n");
    r.command = fmt::format("kinemo experiment paper --data {} --out {}{}", args->data_dir, args->out_dir,
                            args->reduced ? " --reduced" : "");
    experiment::WritePaperReport(r, args->out_dir);
    fmt::print("wrote {0}/RESULTS.md, {0}/report.html, {0}/results.json ({1:.0f} s)\n", args->out_dir,
               r.total_seconds);
    return kExitOk;
  };
});

}  // namespace
}  // namespace kinemo::cli
