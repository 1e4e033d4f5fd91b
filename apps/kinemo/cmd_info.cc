// kinemo info FILE [--json]: what a motion file holds.
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/core/motion.h"

namespace kinemo::cli {
namespace {

struct InfoArgs {
  std::string file;
  bool json = false;
  InputOptions input;
};

int RunInfo(const InfoArgs& args) {
  const Motion motion = io::ReadMotion(args.file, ToReadOptions(args.input));
  const auto& layout = motion.layout();
  const auto missing = motion.MissingPerJoint();
  const auto bones = ComputeBoneLengthStats(motion);
  // 2D keypoints are image coordinates, not metres (docs/CONVENTIONS.md).
  const auto extra_or = [&](const char* key, const char* fallback) {
    const auto it = motion.metadata.extra.find(key);
    return it == motion.metadata.extra.end() ? std::string(fallback) : it->second;
  };
  const std::string dimensions = extra_or("dimensions", "3");
  const std::string coordinates = extra_or("coordinates", "world_m");
  const bool image_space = coordinates != "world_m";
  const std::string length_unit = coordinates == "image_pixels" ? "px"
                                  : coordinates == "image_normalised" ? "(image units)"
                                                                      : "m";
  if (args.json) {
    nlohmann::json j;
    j["dimensions"] = std::stoi(dimensions);
    j["coordinates"] = coordinates;
    j["frame_labels"] = motion.metadata.frame_labels.size();
    if (auto it = motion.metadata.extra.find("truncated"); it != motion.metadata.extra.end())
      j["truncated"] = it->second;
    j["format"] = motion.metadata.source_format;
    j["layout"] = layout.id();
    j["joints"] = layout.num_joints();
    j["frames"] = motion.num_frames();
    j["rate_hz"] = motion.EstimatedRateHz();
    j["duration_s"] = motion.duration_s();
    j["missing"] = motion.CountMissing();
    j["missing_per_joint"] = nlohmann::json::object();
    for (int i = 0; i < layout.num_joints(); ++i)
      if (missing[i] > 0) j["missing_per_joint"][layout.joint_name(i)] = missing[i];
    j["bones"] = nlohmann::json::array();
    for (const auto& b : bones)
      j["bones"].push_back({{"parent", layout.joint_name(b.bone.parent)},
                            {"child", layout.joint_name(b.bone.child)},
                            {"mean_m", b.mean_m},
                            {"cv", b.coefficient_of_variation},
                            {"samples", b.samples}});
    const auto& md = motion.metadata;
    j["metadata"] = {{"subject", md.subject}, {"action", md.action}, {"repetition", md.repetition},
                     {"label", md.label}, {"source_file", md.source_file}};
    fmt::print("{}\n", j.dump(2));
    return kExitOk;
  }
  fmt::print("file:      {}\n", args.file);
  fmt::print("format:    {}\n", motion.metadata.source_format);
  fmt::print("layout:    {} ({} joints)\n", layout.id(), layout.num_joints());
  fmt::print("coords:    {}D, {}{}\n", dimensions, coordinates,
             image_space ? " (image space: u right, v down; not metres)" : " (metres, +Y up)");
  if (auto it = motion.metadata.extra.find("truncated"); it != motion.metadata.extra.end())
    fmt::print("TRUNCATED: {}\n", it->second);
  if (!motion.metadata.frame_labels.empty()) {
    std::map<std::string, int> counts;
    for (const auto& l : motion.metadata.frame_labels) ++counts[l];
    std::string summary;
    for (const auto& [label, count] : counts) summary += fmt::format("{}{} x{}", summary.empty() ? "" : ", ", label, count);
    fmt::print("labels:    per-frame: {}\n", summary);
  }
  if (auto it = motion.metadata.extra.find("rate_assumed"); it != motion.metadata.extra.end())
    fmt::print("note:      the file states no rate; assumed (pass --rate)\n");
  fmt::print("frames:    {}\n", motion.num_frames());
  fmt::print("rate:      {:.3f} Hz\n", motion.EstimatedRateHz());
  fmt::print("duration:  {:.3f} s\n", motion.duration_s());
  fmt::print("missing:   {} of {} joint samples\n", motion.CountMissing(),
             motion.num_frames() * layout.num_joints());
  for (int i = 0; i < layout.num_joints(); ++i)
    if (missing[i] > 0) fmt::print("  {:<20} {} frames missing\n", layout.joint_name(i), missing[i]);
  const auto& md = motion.metadata;
  if (!md.subject.empty() || !md.action.empty())
    fmt::print("metadata:  subject={} action={} repetition={} label={}\n", md.subject, md.action,
               md.repetition, md.label);
  fmt::print("bones (parent -> child: mean length, coefficient of variation):\n");
  for (const auto& b : bones)
    fmt::print("  {:>18} -> {:<18} {:8.4f} {}  cv {:.4f}\n", layout.joint_name(b.bone.parent),
               layout.joint_name(b.bone.child), b.mean_m, length_unit, b.coefficient_of_variation);
  return kExitOk;
}

const CommandRegistration kInfoRegistration(10, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<InfoArgs>();
  auto* cmd = app.add_subcommand("info", "describe a motion file: format, layout, frames, bones");
  cmd->add_option("FILE", args->file, "motion file or folder")->required();
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunInfo(*args); };
});

}  // namespace
}  // namespace kinemo::cli
