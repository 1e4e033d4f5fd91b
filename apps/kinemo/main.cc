#include <cstdio>
#include <map>

#include <fmt/format.h>

#include "command.h"
#include "kinemo/config.h"
#include "kinemo/core/error.h"

namespace kinemo::cli {
namespace {
std::multimap<int, CommandSetup>& Commands() {
  static std::multimap<int, CommandSetup> commands;
  return commands;
}
}  // namespace

CommandRegistration::CommandRegistration(int order, CommandSetup setup) {
  Commands().emplace(order, std::move(setup));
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
}

io::ReadOptions ToReadOptions(const InputOptions& options) {
  io::ReadOptions read;
  if (!options.layout_id.empty()) read.layout = GetLayout(options.layout_id);
  if (!options.layout_file.empty()) read.layout = io::LoadLayoutFile(options.layout_file);
  read.rate_hz = options.rate_hz;
  read.person = io::PersonSelectionFromString(options.person);
  return read;
}

}  // namespace kinemo::cli

int main(int argc, char** argv) {
  using namespace kinemo::cli;
  CLI::App app{"kinemo: human motion capture and motion evaluation"};
  app.set_version_flag("--version", KINEMO_VERSION);
  app.require_subcommand(1);
  std::vector<std::pair<CLI::App*, CommandRunner>> runners;
  for (auto& [order, setup] : Commands()) {
    const std::size_t before = app.get_subcommands({}).size();
    CommandRunner run = setup(app);
    const auto subs = app.get_subcommands({});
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
