// kinemo reps FILE --template T.json [--method cycles|subsequence_dtw] [--json]: count
// repetitions and score each.
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "template_input.h"
#include "kinemo/eval/repetitions.h"

namespace kinemo::cli {
namespace {

struct RepsArgs : TemplateInputArgs {
  std::string method = "cycles";
};

int RunReps(const RepsArgs& args) {
  const TemplateInput in = LoadTemplateInput(args);
  const eval::MotionTemplate& t = in.t;
  eval::RepetitionOptions options;
  options.method = eval::RepetitionMethodFromString(args.method);
  const eval::RepetitionResult r = eval::SegmentRepetitions(t, in.motion, options);
  if (args.json) {
    nlohmann::json reps = nlohmann::json::array();
    for (const auto& p : r.repetitions)
      reps.push_back({{"start_frame", p.begin_frame}, {"end_frame", p.end_frame}, {"start_s", p.begin_s},
                      {"end_s", p.end_s}, {"score", p.score}, {"threshold", p.threshold},
                      {"verdict", p.standard ? "standard" : "not standard"}, {"mirrored", p.mirrored},
                      {"feedback", p.feedback}});
    fmt::print("{}\n", nlohmann::json{{"file", args.file}, {"action", t.spec.id}, {"method", eval::ToString(r.method)},
                                      {"main_angle", r.main_angle}, {"main_angle_partner", r.main_angle_partner},
                                      {"count", r.count()}, {"repetitions", reps}}
                           .dump(2));
  } else {
    const std::string followed = r.main_angle_partner.empty()
                                     ? r.main_angle
                                     : fmt::format("{} or {}, either side", r.main_angle, r.main_angle_partner);
    fmt::print("{}: {} repetitions of {} ({})\n", args.file, r.count(), t.spec.name,
               r.main_angle.empty() ? std::string("subsequence DTW against the template") : "cycles of " + followed);
    int k = 1;
    for (const auto& p : r.repetitions)
      fmt::print("  #{:<2} {:6.2f}-{:6.2f} s  score {:+.3f} / {:+.3f}  {}{}{}\n", k++, p.begin_s, p.end_s, p.score,
                 p.threshold, p.standard ? "standard" : "NOT standard", p.mirrored ? " (left side, mirrored)" : "",
                 p.standard || p.feedback.empty() ? "" : ": " + p.feedback.front());
  }
  return kExitOk;
}

const CommandRegistration kRepsRegistration(42, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<RepsArgs>();
  auto* cmd = app.add_subcommand("reps", "segment a continuous recording into repetitions, count and score each");
  AddTemplateInputArgs(cmd, args.get());
  cmd->add_option("--method", args->method, "cycles (main-angle cycles) or subsequence_dtw (template matches)")
      ->check(CLI::IsMember({"cycles", "subsequence_dtw"}));
  return [args] { return RunReps(*args); };
});

}  // namespace
}  // namespace kinemo::cli
