// kinemo recognize FILE --templates T1.json T2.json ... [--reject-factor F] [--json]
// kinemo recognize FILE --exemplars LABEL=PATH ... [--reject-factor F] [--json]
//   PATH: a motion file or a directory of them (every regular file in it); LABEL: the
//   action it shows. 1-nearest-neighbour over the recordings (eval::ExemplarRecognizer),
//   with the rejection threshold calibrated on the exemplars.
#include <algorithm>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/core/error.h"
#include "kinemo/eval/recognition.h"

namespace kinemo::cli {
namespace {

struct RecognizeArgs {
  std::string file;
  std::vector<std::string> templates;
  std::vector<std::string> exemplars;  // LABEL=PATH
  double reject_factor = 1.0;
  bool json = false;
  InputOptions input;
};

int RunTemplates(const RecognizeArgs& args, const Motion& motion) {
  std::vector<eval::MotionTemplate> library;
  for (const auto& f : args.templates) library.push_back(eval::LoadTemplate(f));
  eval::RecognitionOptions o;
  o.rejection_factor = args.reject_factor;
  const eval::RecognitionResult r = eval::Recognize(library, motion, o);
  if (args.json) {
    nlohmann::json c = nlohmann::json::array();
    for (const auto& k : r.candidates)
      c.push_back({{"template", args.templates[k.template_index]}, {"action", k.action},
                   {"distance", k.abandoned ? nlohmann::json(nullptr) : nlohmann::json(k.distance)},
                   {"threshold", k.threshold}, {"abandoned", k.abandoned}});
    fmt::print("{}\n", nlohmann::json{{"file", args.file}, {"method", "templates"},
                                      {"recognized", r.best >= 0 ? r.action : "none"},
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

// LABEL=PATH -> (label, files); a directory expands to its regular files, sorted.
std::vector<std::pair<std::string, std::string>> ExpandExemplars(const std::vector<std::string>& specs) {
  namespace fs = std::filesystem;
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& spec : specs) {
    const size_t eq = spec.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size())
      throw InvalidArgument(fmt::format("--exemplars: expected LABEL=PATH, got '{}'", spec));
    const std::string label = spec.substr(0, eq);
    const fs::path path = spec.substr(eq + 1);
    if (fs::is_directory(path)) {
      std::vector<std::string> files;
      for (const auto& e : fs::directory_iterator(path))
        if (e.is_regular_file()) files.push_back(e.path().string());
      if (files.empty()) throw InvalidArgument(fmt::format("--exemplars: directory '{}' has no files", path.string()));
      std::sort(files.begin(), files.end());
      for (auto& f : files) out.push_back({label, std::move(f)});
    } else {
      if (!fs::exists(path)) throw IoError(fmt::format("--exemplars: cannot open '{}'", path.string()));
      out.push_back({label, path.string()});
    }
  }
  return out;
}

int RunExemplars(const RecognizeArgs& args, const Motion& motion) {
  const auto files = ExpandExemplars(args.exemplars);
  std::vector<Motion> motions;
  motions.reserve(files.size());  // LabelledRecording points into it
  for (const auto& [label, f] : files) motions.push_back(io::ReadMotion(f, ToReadOptions(args.input)));
  std::vector<eval::LabelledRecording> exemplars;
  for (size_t k = 0; k < files.size(); ++k) exemplars.push_back({files[k].first, &motions[k], ""});
  eval::ExemplarOptions o;
  o.calibrate_rejection = true;
  o.rejection_factor = args.reject_factor;
  const eval::ExemplarRecognizer recognizer(exemplars, o);
  const eval::ExemplarMatch m = recognizer.Recognize(motion);
  const std::string nearest_file = m.best >= 0 ? files[m.best].second : "";
  const auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  if (args.json) {
    fmt::print("{}\n", nlohmann::json{{"file", args.file}, {"method", "exemplars"},
                                      {"recognized", m.rejected || m.best < 0 ? "none" : m.label},
                                      {"rejected", m.rejected}, {"nearest_label", m.nearest_label},
                                      {"nearest_file", nearest_file}, {"distance", m.distance},
                                      {"threshold", finite_or_null(m.threshold)},
                                      {"exemplars", recognizer.size()},
                                      {"full_dtw", m.search.full_dtw}}
                           .dump(2));
  } else {
    fmt::print("{}: {}\n", args.file, m.rejected ? "none of these (rejected)" : m.label);
    fmt::print("  nearest {} ({}), distance {:.3f}, threshold {}\n", m.nearest_label, nearest_file, m.distance,
               std::isfinite(m.threshold) ? fmt::format("{:.3f}", m.threshold) : std::string("none (too few exemplars)"));
  }
  return kExitOk;
}

int RunRecognize(const RecognizeArgs& args) {
  if (args.templates.empty() == args.exemplars.empty())
    throw InvalidArgument("recognize: give either --templates or --exemplars");
  const Motion motion = io::ReadMotion(args.file, ToReadOptions(args.input));
  return args.templates.empty() ? RunExemplars(args, motion) : RunTemplates(args, motion);
}

const CommandRegistration kRecognizeRegistration(41, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<RecognizeArgs>();
  auto* cmd = app.add_subcommand("recognize", "which action of a template library (or of labelled recordings) a recording is");
  cmd->add_option("FILE", args->file, "motion file")->required();
  cmd->add_option("--templates", args->templates, "template JSON files (one template per action)");
  cmd->add_option("--exemplars", args->exemplars,
                  "LABEL=PATH, repeatable: labelled training recordings (a file or a directory of files); "
                  "the nearest recording decides (1-NN)");
  cmd->add_option("--reject-factor", args->reject_factor,
                  "reject when the nearest distance exceeds its threshold times this (0 = never)");
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunRecognize(*args); };
});

}  // namespace
}  // namespace kinemo::cli
