// kinemo recognize FILE --templates T1.json T2.json ... [--reject-factor F] [--json]
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/eval/recognition.h"

namespace kinemo::cli {
namespace {

struct RecognizeArgs {
  std::string file;
  std::vector<std::string> templates;
  double reject_factor = 1.0;
  bool json = false;
  InputOptions input;
};

int RunRecognize(const RecognizeArgs& args) {
  std::vector<eval::MotionTemplate> library;
  for (const auto& f : args.templates) library.push_back(eval::LoadTemplate(f));
  const Motion motion = io::ReadMotion(args.file, ToReadOptions(args.input));
  eval::RecognitionOptions o;
  o.rejection_factor = args.reject_factor;
  const eval::RecognitionResult r = eval::Recognize(library, motion, o);
  if (args.json) {
    nlohmann::json c = nlohmann::json::array();
    for (const auto& k : r.candidates)
      c.push_back({{"template", args.templates[k.template_index]}, {"action", k.action},
                   {"distance", k.abandoned ? nlohmann::json(nullptr) : nlohmann::json(k.distance)},
                   {"threshold", k.threshold}, {"abandoned", k.abandoned}});
    fmt::print("{}\n", nlohmann::json{{"file", args.file}, {"recognized", r.best >= 0 ? r.action : "none"},
                                      {"rejected", r.best < 0}, {"distance", r.distance}, {"candidates", c},
                                      {"dtw_abandoned", r.dtw_abandoned}}
                           .dump(2));
  } else {
    fmt::print("{}: {}\n", args.file, r.best >= 0 ? r.action : "none of these (rejected)");
    for (const auto& k : r.candidates)
      fmt::print("  {:<36} distance {} (threshold {:.3f})\n", k.action,
                 k.abandoned ? std::string("> best (abandoned)") : fmt::format("{:.3f}", k.distance), k.threshold);
  }
  return kExitOk;
}

const CommandRegistration kRegistration(41, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<RecognizeArgs>();
  auto* cmd = app.add_subcommand("recognize", "which action of a template library a recording is");
  cmd->add_option("FILE", args->file, "motion file")->required();
  cmd->add_option("--templates", args->templates, "template JSON files")->required();
  cmd->add_option("--reject-factor", args->reject_factor,
                  "reject when the nearest distance exceeds its template's threshold times this (0 = never)");
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunRecognize(*args); };
});

}  // namespace
}  // namespace kinemo::cli
