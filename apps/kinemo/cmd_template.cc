// kinemo template build --action SPEC|--generic --out T.json FILES... [--incorrect FILES...]
// kinemo template personalize T.json FILES... --out P.json [--subject NAME]
// Templates (METHOD.md step 6) with their score model; see include/kinemo/eval/template.h.
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/core/error.h"
#include "kinemo/eval/action_spec.h"
#include "kinemo/eval/template.h"

namespace kinemo::cli {
namespace {

struct BuildArgs {
  std::string action;
  bool generic = false;
  std::string out;
  std::vector<std::string> files, incorrect;
  bool json = false;
  InputOptions input;
};

struct PersonalizeArgs {
  std::string template_file, out, subject;
  std::vector<std::string> files;
  bool json = false;
  InputOptions input;
};

int RunBuild(const BuildArgs& args) {
  if (args.generic == !args.action.empty()) throw InvalidArgument("give exactly one of --action SPEC or --generic");
  const eval::ActionSpec spec = args.generic ? eval::ActionSpec::Generic() : eval::LoadActionSpec(args.action);
  std::vector<std::string> angles;
  for (const auto& a : spec.angles) angles.push_back(a.name);
  std::vector<eval::TrainingRecording> recordings;
  auto add = [&](const std::string& file, bool forced_incorrect) {
    const Motion m = io::ReadMotion(file, ToReadOptions(args.input));
    // A file's own label (e.g. UI-PRMD's _inc suffix) counts; --incorrect forces it.
    const bool correct = !forced_incorrect && m.metadata.label != "incorrect";
    recordings.push_back({eval::PrepareSeries(m, spec, angles), correct,
                          m.metadata.subject.empty() ? file : m.metadata.subject, m.metadata.repetition, file});
  };
  for (const auto& f : args.files) add(f, false);
  for (const auto& f : args.incorrect) add(f, true);
  eval::TemplateBuildSummary summary;
  const eval::MotionTemplate t = eval::BuildTemplate(recordings, spec, &summary);
  eval::SaveTemplate(t, args.out);
  if (args.json) {
    nlohmann::json j = {{"out", args.out},
                        {"action", spec.id},
                        {"accepted", summary.accepted},
                        {"rejected", summary.rejected},
                        {"rejected_files", summary.rejected_sources},
                        {"incorrect_used", t.incorrect_used},
                        {"template_frames", t.num_frames()},
                        {"angles", t.angles},
                        {"score_features", t.model.feature_names},
                        {"omega", t.model.omega},
                        {"calibration", t.model.calibration},
                        {"training_balanced_accuracy", t.model.training_balanced_accuracy},
                        {"personal_model", !t.personal_model.empty()}};
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("template {} -> {}\n", spec.id, args.out);
    fmt::print("  {}\n", summary.message);
    fmt::print("  {} frames, {} angles; score uses {} components; omega {:.3f}\n", t.num_frames(), t.num_angles(),
               t.model.feature_names.size(), t.model.omega);
    for (const auto& r : summary.rejected_sources) fmt::print("  rejected as outlier: {}\n", r);
  }
  return kExitOk;
}

int RunPersonalize(const PersonalizeArgs& args) {
  const eval::MotionTemplate population = eval::LoadTemplate(args.template_file);
  if (population.personal_model.empty())
    throw InvalidArgument(fmt::format("'{}' has no personal score model (build it from several subjects with correct "
                                      "and incorrect recordings)",
                                      args.template_file));
  std::vector<eval::PreparedSeries> personal;
  std::string subject = args.subject;
  for (const auto& f : args.files) {
    const Motion m = io::ReadMotion(f, ToReadOptions(args.input));
    if (subject.empty()) subject = m.metadata.subject;
    personal.push_back(eval::PrepareSeries(m, population.spec, population.angles));
  }
  const eval::MotionTemplate t = eval::Personalize(population, personal, subject);
  eval::SaveTemplate(t, args.out);
  if (args.json)
    fmt::print("{}\n", nlohmann::json{{"out", args.out}, {"subject", subject}, {"recordings", personal.size()},
                                      {"omega", t.personal_model.omega}}
                           .dump(2));
  else
    fmt::print("personal template for '{}' from {} recordings -> {}\n", subject, personal.size(), args.out);
  return kExitOk;
}

const CommandRegistration kBuild("template", 10, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<BuildArgs>();
  auto* cmd = app.add_subcommand("build", "build a template (and calibrate its score) from recordings");
  cmd->add_option("--action", args->action, "action spec JSON (actions/*.json)");
  cmd->add_flag("--generic", args->generic, "use the generic spec (any movement)");
  cmd->add_option("--out", args->out, "template JSON to write")->required();
  cmd->add_option("FILES", args->files, "recordings (labelled incorrect ones calibrate the threshold)")->required();
  cmd->add_option("--incorrect", args->incorrect, "recordings known to be incorrect executions");
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunBuild(*args); };
});

const CommandRegistration kPersonalize("template", 20, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<PersonalizeArgs>();
  auto* cmd = app.add_subcommand("personalize", "adapt a template to one person's supervised correct recordings");
  cmd->add_option("TEMPLATE", args->template_file, "population template JSON")->required();
  cmd->add_option("FILES", args->files, "the person's correct recordings")->required();
  cmd->add_option("--out", args->out, "personal template JSON to write")->required();
  cmd->add_option("--subject", args->subject, "name of the person (default: from the files)");
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunPersonalize(*args); };
});

}  // namespace
}  // namespace kinemo::cli
