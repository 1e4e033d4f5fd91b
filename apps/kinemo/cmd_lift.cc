// kinemo lift RECORDING_DIR OUT: 2D keypoints + depth -> 3D joints in the recording's
// world frame (docs/DEPTH.md).
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/depth/lifting.h"

namespace kinemo::cli {
namespace {

struct LiftArgs {
  std::string recording;
  std::string out;
  bool no_surface_offset = false;
  double sample_radius_m = depth::LiftOptions{}.sample_radius_m;
  std::string json_summary;
  InputOptions input;
};

int RunLift(const LiftArgs& args) {
  const io::ReadOptions read = ToReadOptions(args.input);
  const depth::Recording recording = depth::Recording::Open(args.recording, read);
  depth::RecordingLiftOptions options;
  options.person = read.person;
  options.lift.compensate_surface_offset = !args.no_surface_offset;
  options.lift.sample_radius_m = args.sample_radius_m;
  depth::RecordingLiftSummary summary;
  const Motion motion = depth::LiftRecording(recording, options, &summary);
  io::WriteMotion(motion, args.out);
  fmt::print("lifted {} frames ({} layout) in {:.3f} s: {}\n", summary.frames, motion.layout().id(),
             summary.seconds, summary.keypoints.BriefReport());
  fmt::print("wrote {}\n", args.out);
  if (!args.json_summary.empty()) {
    const auto& k = summary.keypoints;
    const nlohmann::json j = {{"frames", summary.frames},       {"seconds", summary.seconds},
                              {"keypoints", k.keypoints},      {"lifted", k.lifted},
                              {"filled", k.filled},            {"not_detected", k.not_detected},
                              {"outside_image", k.outside_image}, {"no_depth", k.no_depth},
                              {"background_only", k.background_only}};
    std::ofstream(args.json_summary) << j.dump(2) << "\n";
  }
  return kExitOk;
}

const CommandRegistration kLiftRegistration(40, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<LiftArgs>();
  auto* cmd = app.add_subcommand("lift", "lift a recording folder's 2D keypoints to 3D with its depth images");
  cmd->add_option("RECORDING_DIR", args->recording, "kinemo recording folder (docs/FORMATS.md)")->required();
  cmd->add_option("OUT", args->out, "output motion file (format from the extension, e.g. .csv)")->required();
  cmd->add_flag("--no-surface-offset", args->no_surface_offset,
                "keep lifted points on the body surface (default: pushed to the joint centre)");
  cmd->add_option("--sample-radius", args->sample_radius_m, "depth sampling radius at the body, metres")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--json-summary", args->json_summary, "write the lifting summary as JSON");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunLift(*args); };
});

}  // namespace
}  // namespace kinemo::cli
