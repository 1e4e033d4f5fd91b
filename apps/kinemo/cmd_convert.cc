// kinemo convert IN OUT: any readable format to any writable one.
#include <fmt/format.h>

#include "command.h"
#include "kinemo/core/motion.h"

namespace kinemo::cli {
namespace {

struct ConvertArgs {
  std::string input;
  std::string output;
  InputOptions options;
};

const CommandRegistration kConvertRegistration(11, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<ConvertArgs>();
  auto* cmd = app.add_subcommand("convert", "convert a motion file to another format");
  cmd->add_option("IN", args->input, "input motion file or folder")->required();
  cmd->add_option("OUT", args->output, "output file; its extension chooses the format")->required();
  AddInputOptions(cmd, &args->options);
  return [args] {
    const Motion motion = io::ReadMotion(args->input, ToReadOptions(args->options));
    io::WriteMotion(motion, args->output);
    fmt::print("wrote {} ({} frames, {} joints, layout {})\n", args->output, motion.num_frames(),
               motion.num_joints(), motion.layout().id());
    return kExitOk;
  };
});

}  // namespace
}  // namespace kinemo::cli
