#include <cstdio>
#include <map>

#include <fmt/format.h>

#include "command.h"
#include "kinemo/config.h"
#include "kinemo/core/error.h"

namespace kinemo::cli {
namespace {

struct Registered {
  std::string group;  // empty: top level
  CommandSetup setup;
};

std::multimap<int, Registered>& Commands() {
  static std::multimap<int, Registered> commands;
  return commands;
}

// Command groups: name, description, order among the top-level commands.
struct GroupInfo {
  const char* name;
  const char* description;
};
constexpr GroupInfo kGroups[] = {
    {"template", "build and adapt standard-action templates"},
    {"experiment", "reproducible experiments on real data (results for docs/RESULTS.md)"},
};

}  // namespace

CommandRegistration::CommandRegistration(int order, CommandSetup setup) {
  Commands().emplace(order, Registered{"", std::move(setup)});
}

CommandRegistration::CommandRegistration(std::string group, int order, CommandSetup setup) {
  Commands().emplace(order, Registered{std::move(group), std::move(setup)});
}

void AddInputOptions(CLI::App* command, InputOptions* options) {
  auto* layout = command->add_option("--layout", options->layout_id,
                                     "skeleton layout id (overrides the file's)");
  command->add_option("--layout-file", options->layout_file, "custom layout JSON file")
      ->excludes(layout);
  command->add_option("--rate", options->rate_hz, "frame rate in Hz (overrides the file's)")
      ->check(CLI::NonNegativeNumber);
  command->add_option("--person", options->person,
                      "person selection in multi-person files: tracked|largest|most_confident");
  command->add_option("--unit-scale", options->unit_scale_to_m,
                      "multiply file values by this to get metres (default: the format's unit; "
                      "BVH: guessed from the skeleton's size)")
      ->check(CLI::NonNegativeNumber);
  command->add_flag("--allow-truncated", options->allow_truncated,
                    "C3D: read the complete frames of a truncated file instead of failing");
  command->add_option("--vertical-axis", options->vertical_axis,
                      "C3D: the file's up axis (+Z default, +Y, +X, -Z, ...)");
  command->add_option("--text-orientation", options->text_orientation,
                      "generic text: frame (one frame per line) or joint (one joint per line)")
      ->check(CLI::IsMember({"frame", "joint"}));
  command->add_option("--values-per-joint", options->values_per_joint,
                      "generic text: 3 (x y z) or 4 (x y z confidence); 0 = infer")
      ->check(CLI::IsMember({0, 3, 4}));
}

io::ReadOptions ToReadOptions(const InputOptions& options) {
  io::ReadOptions read;
  if (!options.layout_id.empty()) read.layout = GetLayout(options.layout_id);
  if (!options.layout_file.empty()) read.layout = io::LoadLayoutFile(options.layout_file);
  read.rate_hz = options.rate_hz;
  read.person = io::PersonSelectionFromString(options.person);
  read.unit_scale_to_m = options.unit_scale_to_m;
  read.allow_truncated = options.allow_truncated;
  read.vertical_axis = options.vertical_axis;
  read.text_orientation = options.text_orientation;
  read.values_per_joint = options.values_per_joint;
  return read;
}

}  // namespace kinemo::cli

int main(int argc, char** argv) {
  using namespace kinemo::cli;
  CLI::App app{"kinemo: human motion capture and motion evaluation"};
  app.set_version_flag("--version", KINEMO_VERSION);
  app.require_subcommand(1);
  std::vector<std::pair<CLI::App*, CommandRunner>> runners;
  std::map<std::string, CLI::App*> groups;
  for (auto& [order, registered] : Commands()) {
    CLI::App* parent = &app;
    if (!registered.group.empty()) {
      auto it = groups.find(registered.group);
      if (it == groups.end()) {
        const char* description = "";
        for (const auto& g : kGroups)
          if (registered.group == g.name) description = g.description;
        CLI::App* group = app.add_subcommand(registered.group, description);
        group->require_subcommand(1);
        it = groups.emplace(registered.group, group).first;
      }
      parent = it->second;
    }
    const std::size_t before = parent->get_subcommands({}).size();
    CommandRunner run = registered.setup(*parent);
    const auto subs = parent->get_subcommands({});
    if (subs.size() > before) runners.emplace_back(subs.back(), std::move(run));
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }
  try {
    for (auto& [sub, run] : runners)
      if (sub->parsed()) return run();
  } catch (const kinemo::InvalidArgument& e) {
    fmt::print(stderr, "kinemo: error: {}\n", e.what());
    return kExitUsage;
  } catch (const kinemo::Error& e) {
    fmt::print(stderr, "kinemo: error: {}\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    fmt::print(stderr, "kinemo: error: {}\n", e.what());
    return kExitBadInput;
  }
  return kExitUsage;
}
