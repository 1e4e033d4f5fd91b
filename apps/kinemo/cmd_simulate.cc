// kinemo simulate IN --distance M --angle DEG --out RECORDING_DIR: render a 3D motion
// through the virtual structured-light camera into a recording folder (docs/DEPTH.md).
#include <fmt/format.h>

#include "command.h"
#include "kinemo/core/error.h"
#include "kinemo/depth/simulator.h"

namespace kinemo::cli {
namespace {

struct SimulateArgs {
  std::string in;
  std::string out;
  int frames = 0;
  bool force = false;
  std::string body = "anatomical";
  depth::SimulatorOptions options;
  InputOptions input;
};

int RunSimulate(SimulateArgs& args) {
  args.options.body = depth::ParseBodyModel(args.body);
  std::string error;
  if (!args.options.IsValid(&error)) throw InvalidArgument(error);
  Motion motion = io::ReadMotion(args.in, ToReadOptions(args.input));
  if (args.frames > 0 && args.frames < motion.num_frames()) motion = motion.Slice(0, args.frames);
  depth::RecordingWriterOptions writer;
  writer.overwrite = args.force;
  depth::SimulationSummary summary;
  depth::SimulateRecording(motion, args.options, args.out, writer, &summary);
  fmt::print("rendered {} frames of {} at {:.2f} m, {:.0f} deg ({} body x{:.3f}) in {:.2f} s\n",
             summary.frames, args.in, args.options.distance_m, args.options.angle_deg, args.body, summary.build_scale,
             summary.seconds);
  fmt::print("depth valid {:.1f}% of pixels; keypoints: {} occluded, {} out of view, {} missed of {}\n",
             100.0 * summary.valid_depth_fraction, summary.occluded_keypoints, summary.out_of_view_keypoints,
             summary.missed_keypoints, summary.keypoints);
  fmt::print("wrote {}\n", args.out);
  return kExitOk;
}

const CommandRegistration kSimulateRegistration(41, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<SimulateArgs>();
  auto& o = args->options;
  auto* cmd = app.add_subcommand("simulate", "render a 3D motion through a virtual depth camera into a recording");
  cmd->add_option("IN", args->in, "3D motion file (any format kinemo reads)")->required();
  cmd->add_option("--out", args->out, "recording folder to write")->required();
  cmd->add_option("--distance", o.distance_m, "camera distance from the hip centre, metres")->capture_default_str();
  cmd->add_option("--angle", o.angle_deg, "viewing angle about the vertical, degrees (0 = front)")
      ->capture_default_str();
  cmd->add_option("--camera-height", o.camera_height_m, "camera height above the floor, metres")
      ->capture_default_str();
  cmd->add_option("--seed", o.seed, "random seed (noise, keypoints, body build)")->capture_default_str();
  cmd->add_option("--build-scale", o.build_scale,
                  "body size factor; 0 = random per seed (anatomical: N(1, 0.09) truncated to +-2 sd per subject; "
                  "capsules: uniform in [0.85, 1.2])")
      ->capture_default_str();
  cmd->add_option("--body", args->body, "simulated body: anatomical (tapered limbs and an elliptic trunk sized from ANSUR II) or capsules (the earlier "
                  "model: one radius per bone)")
      ->check(CLI::IsMember({"anatomical", "capsules"}))
      ->capture_default_str();
  cmd->add_flag("--color-camera", o.color_camera, "keypoints from a colour camera beside the depth camera");
  cmd->add_option("--frames", args->frames, "render only the first N frames (0 = all)");
  cmd->add_flag("--force", args->force, "replace an existing recording at --out");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunSimulate(*args); };
});

}  // namespace
}  // namespace kinemo::cli
