// The kinemo CLI: argument parsing and printing only; all work is library code.
// Each subcommand lives in its own cmd_<name>.cc and registers itself here, so adding a
// command touches no shared file.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "kinemo/io/motion_io.h"

namespace kinemo::cli {

// Exit codes (README.md): 0 success, 1 the job ran but a check failed (e.g. a verdict was
// asked to be enforced), 2 usage error, 3 unreadable input.
inline constexpr int kExitOk = 0;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitBadInput = 3;

// Registers a subcommand: `setup` adds it to the app and returns the function to run.
using CommandRunner = std::function<int()>;
using CommandSetup = std::function<CommandRunner(CLI::App& app)>;

struct CommandRegistration {
  // A top-level command (`kinemo info`): `setup` receives the root app.
  CommandRegistration(int order, CommandSetup setup);
  // A command inside a group (`kinemo experiment optimizers`, `kinemo template build`):
  // `setup` receives the group's app, which is created on first use. Groups and their
  // descriptions are listed in main.cc.
  CommandRegistration(std::string group, int order, CommandSetup setup);
};

// --layout / --layout-file / --rate options shared by every command that reads motion.
struct InputOptions {
  std::string layout_id;
  std::string layout_file;
  double rate_hz = 0.0;
  std::string person = "tracked";
  double unit_scale_to_m = 0.0;     // --unit-scale (0 = the format's unit / BVH guess)
  bool allow_truncated = false;     // --allow-truncated (C3D partial read)
  std::string vertical_axis;        // --vertical-axis (C3D, default +Z)
  std::string text_orientation = "frame";  // --text-orientation (generic text)
  int values_per_joint = 0;         // --values-per-joint (generic text)
};
void AddInputOptions(CLI::App* command, InputOptions* options);
io::ReadOptions ToReadOptions(const InputOptions& options);

}  // namespace kinemo::cli
