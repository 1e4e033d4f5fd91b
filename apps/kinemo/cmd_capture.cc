// kinemo capture --out RECORDING_DIR: record colour + depth from an OpenNI2 device or an
// .oni file into a recording folder (docs/DEPTH.md "Running with a device").
#include <atomic>
#include <csignal>

#include <fmt/format.h>

#include "command.h"
#include "kinemo/config.h"
#include "kinemo/depth/capture.h"
#if KINEMO_HAVE_OPENNI2
#include "kinemo/depth/openni2_source.h"
#endif

namespace kinemo::cli {
namespace {

struct CaptureArgs {
  std::string out;
  std::string device;
  int frames = 0;
  bool no_color = false;
  bool software_registration = false;
  bool force = false;
  std::string color_format = "png";
};

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop = true; }

int RunCapture(const CaptureArgs& args) {
#if KINEMO_HAVE_OPENNI2
  depth::OpenNI2SourceOptions source_options;
  source_options.uri = args.device;
  source_options.color = !args.no_color;
  source_options.hardware_registration = !args.software_registration;
  depth::OpenNI2Source source(source_options);
  depth::CaptureOptions options;
  options.max_frames = args.frames;
  options.writer.overwrite = args.force;
  options.writer.color_extension = args.color_format;
  std::signal(SIGINT, OnSignal);
  fmt::print("capturing to {} ({}); Ctrl-C stops\n", args.out, args.device.empty() ? "first device" : args.device);
  const depth::CaptureSummary summary = depth::CaptureRecording(source, args.out, options, [] { return !g_stop.load(); });
  std::signal(SIGINT, SIG_DFL);
  fmt::print("captured {} frames ({} with colour, {} colour frames dropped for timestamp skew) in {:.1f} s\n",
             summary.frames, summary.color_frames, summary.color_dropped_for_skew, summary.seconds);
  fmt::print("next: run a 2D detector on {}/color (e.g. OpenPose --image_dir color --write_json keypoints), "
             "then `kinemo lift {} OUT.csv`\n", args.out, args.out);
  return kExitOk;
#else
  (void)args;
  throw InvalidArgument(
      "kinemo capture: this build has no OpenNI2 support. Install Debian's libopenni2-dev and reconfigure with "
      "-DKINEMO_WITH_OPENNI2=ON (docs/DEPTH.md, \"Running with a device\")");
#endif
}

const CommandRegistration kCaptureRegistration(42, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<CaptureArgs>();
  auto* cmd = app.add_subcommand("capture", "record colour + depth from an OpenNI2 device or .oni file");
  cmd->add_option("--out", args->out, "recording folder to write")->required();
  cmd->add_option("--device", args->device, "OpenNI device URI or .oni file (default: the first device)");
  cmd->add_option("--frames", args->frames, "stop after N frames (default: until Ctrl-C or end of file)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--no-color", args->no_color, "depth only");
  cmd->add_flag("--software-registration", args->software_registration,
                "do not ask the device to register depth to colour (kinemo registers in software)");
  cmd->add_option("--color-format", args->color_format, "colour image format: png or jpg")
      ->check(CLI::IsMember({"png", "jpg"}));
  cmd->add_flag("--force", args->force, "replace an existing recording at --out");
  return [args] { return RunCapture(*args); };
});

}  // namespace
}  // namespace kinemo::cli
