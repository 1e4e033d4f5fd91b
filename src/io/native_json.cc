#include "kinemo/io/native_json.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <nlohmann/json.hpp>

#include "io_internal.h"

namespace kinemo::io {
namespace {

using nlohmann::json;
using internal::kNaN;

[[noreturn]] void Fail(const std::string& source, const std::string& what) {
  throw ParseError(source, {}, what);
}

std::string GetString(const json& object, const char* key, const std::string& source,
                      const std::string& where) {
  if (!object.contains(key)) return {};
  const auto& v = object[key];
  if (!v.is_string()) Fail(source, fmt::format("{}.{} must be a string", where, key));
  return v.get<std::string>();
}

// Nesting depth, computed without recursion (a hostile file may nest thousands deep).
int MaxDepth(const json& root) {
  int deepest = 0;
  std::vector<std::pair<const json*, int>> stack = {{&root, 1}};
  while (!stack.empty()) {
    const auto [node, depth] = stack.back();
    stack.pop_back();
    deepest = std::max(deepest, depth);
    if (node->is_structured())
      for (const auto& child : *node) stack.emplace_back(&child, depth + 1);
  }
  return deepest;
}

// {"id", "joints": [..], "parents": [..], "rest_offsets_m": [[x, y, z]], "core": {k: [a, b]}}
constexpr int kMaxLayoutJsonDepth = 4;  // object > array > [x, y, z] > number

LayoutPtr LayoutFromJson(const json& j, const std::string& source) {
  if (!j.is_object()) Fail(source, "\"layout\" must be an object {\"id\", \"joints\", \"parents\"}");
  if (MaxDepth(j) > kMaxLayoutJsonDepth)
    Fail(source, "\"layout\" is nested too deeply (expected id, joints, parents, rest_offsets_m, core)");
  LayoutPtr parsed = ParseLayoutJson(j.dump(), source + " (layout)");
  // A registered id with the registered tree is the registered layout (same core mapping,
  // shared pointer); anything else stays a custom layout.
  if (LayoutPtr registered = FindLayout(parsed->id())) {
    if (registered->joint_names() == parsed->joint_names() &&
        registered->parents() == parsed->parents())
      return registered;
  }
  return parsed;
}

}  // namespace

Motion ParseNativeJson(std::string_view text, const std::string& source_name,
                       const ReadOptions& options) {
  json root = internal::ParseJsonOrThrow(text, source_name);
  if (!root.is_object()) Fail(source_name, "expected a JSON object with \"format\": \"kinemo-motion\"");
  if (!root.contains("format") || root["format"] != kNativeJsonFormatName)
    Fail(source_name, fmt::format("\"format\" must be \"{}\"", kNativeJsonFormatName));
  if (!root.contains("version") || !root["version"].is_number_integer())
    Fail(source_name, "\"version\" must be an integer");
  if (root["version"].get<std::int64_t>() != kNativeJsonVersion)
    Fail(source_name, fmt::format("unsupported version {} (this reader reads version {})",
                                  root["version"].dump(), kNativeJsonVersion));
  if (!root.contains("layout")) Fail(source_name, "missing \"layout\"");
  LayoutPtr layout = LayoutFromJson(root["layout"], source_name);
  if (options.layout) {
    if (options.layout->joint_names().size() != layout->joint_names().size())
      throw InvalidArgument(fmt::format("{}: the file's layout '{}' has {} joints, --layout '{}' has {}",
                                        source_name, layout->id(), layout->num_joints(),
                                        options.layout->id(), options.layout->num_joints()));
    for (int j = 0; j < layout->num_joints(); ++j)
      if (!options.layout->FindJoint(layout->joint_name(j)) ||
          *options.layout->FindJoint(layout->joint_name(j)) != j)
        throw InvalidArgument(fmt::format("{}: joint {} '{}' of the file is not joint {} of layout '{}'",
                                          source_name, j, layout->joint_name(j), j,
                                          options.layout->id()));
    layout = options.layout;
  }
  double rate = 0.0;
  if (root.contains("rate_hz")) {
    if (!root["rate_hz"].is_number() || !std::isfinite(root["rate_hz"].get<double>()) ||
        root["rate_hz"].get<double>() < 0.0)
      Fail(source_name, "\"rate_hz\" must be a number >= 0");
    rate = root["rate_hz"].get<double>();
  }
  if (options.rate_hz > 0.0) rate = options.rate_hz;
  Motion motion(layout, rate);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "json";
  if (root.contains("metadata")) {
    const json& md = root["metadata"];
    if (!md.is_object()) Fail(source_name, "\"metadata\" must be an object");
    auto& m = motion.metadata;
    m.subject = GetString(md, "subject", source_name, "metadata");
    m.action = GetString(md, "action", source_name, "metadata");
    m.repetition = GetString(md, "repetition", source_name, "metadata");
    m.label = GetString(md, "label", source_name, "metadata");
    if (md.contains("extra")) {
      if (!md["extra"].is_object()) Fail(source_name, "metadata.extra must be an object");
      for (const auto& [key, value] : md["extra"].items()) {
        if (!value.is_string())
          Fail(source_name, fmt::format("metadata.extra.{} must be a string", key));
        m.extra[key] = value.get<std::string>();
      }
    }
    // source_file/format describe the file just read; where the data came from before it
    // was written as JSON is kept in extra (origin_source_file, origin_source_format).
    const std::string origin_file = GetString(md, "source_file", source_name, "metadata");
    const std::string origin_format = GetString(md, "source_format", source_name, "metadata");
    if (!origin_file.empty()) m.extra.try_emplace("origin_source_file", origin_file);
    if (!origin_format.empty() && origin_format != "json")
      m.extra.try_emplace("origin_source_format", origin_format);
  }
  if (!root.contains("frames") || !root["frames"].is_array())
    Fail(source_name, "\"frames\" must be an array");
  const json& frames = root["frames"];
  const int n = layout->num_joints();
  Motion::Frame positions(3, n);
  Eigen::VectorXd confidences(n);
  motion.Reserve(static_cast<int>(frames.size()));
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const json& frame = frames[f];
    const std::string where = fmt::format("frames[{}]", f);
    if (!frame.is_object() || !frame.contains("joints") || !frame["joints"].is_array())
      Fail(source_name, fmt::format("{} must be an object with \"t\" and \"joints\"", where));
    double t = -1.0;
    if (frame.contains("t")) {
      if (!frame["t"].is_number() || !std::isfinite(frame["t"].get<double>()))
        Fail(source_name, fmt::format("{}.t must be a finite number", where));
      t = frame["t"].get<double>();
      if (t < 0.0) Fail(source_name, fmt::format("{}.t must be >= 0", where));
    }
    const json& joints = frame["joints"];
    if (static_cast<int>(joints.size()) != n)
      Fail(source_name, fmt::format("{}.joints has {} entries, layout '{}' has {} joints", where,
                                    joints.size(), layout->id(), n));
    for (int j = 0; j < n; ++j) {
      const json& v = joints[j];
      const std::string jw = fmt::format("{}.joints[{}]", where, j);
      if (!v.is_array() || (v.size() != 3 && v.size() != 4))
        Fail(source_name, fmt::format("{} must be [x, y, z, c] or [x, y, z]", jw));
      if (v[0].is_null() || v[1].is_null() || v[2].is_null()) {
        if (!(v[0].is_null() && v[1].is_null() && v[2].is_null()))
          Fail(source_name, fmt::format("{} has only some of x, y, z", jw));
        positions.col(j).setConstant(kNaN);
        confidences[j] = 0.0;
        continue;
      }
      for (int a = 0; a < 3; ++a) {
        if (!v[a].is_number()) Fail(source_name, fmt::format("{}[{}] must be a number or null", jw, a));
        const double x = v[a].get<double>();
        if (!std::isfinite(x) || std::abs(x) > internal::kMaxCoordinateMagnitudeM)
          Fail(source_name, fmt::format("{}[{}] = {} is not a plausible coordinate in metres", jw, a, x));
        positions(a, j) = x;
      }
      double c = 1.0;
      if (v.size() == 4) {
        if (!v[3].is_number() || v[3].get<double>() < 0.0 || v[3].get<double>() > 1.0)
          Fail(source_name, fmt::format("{}[3] must be a confidence in [0, 1]", jw));
        c = v[3].get<double>();
      }
      confidences[j] = c;
    }
    try {
      motion.AppendFrame(positions, confidences, t);
    } catch (const InvalidArgument& e) {
      Fail(source_name, fmt::format("{}: {}", where, e.what()));
    }
  }
  if (root.contains("frame_labels")) {
    const json& labels = root["frame_labels"];
    if (!labels.is_array() || labels.size() != frames.size())
      Fail(source_name, fmt::format("\"frame_labels\" must be an array of {} strings (one per frame)",
                                    frames.size()));
    for (const auto& l : labels) {
      if (!l.is_string()) Fail(source_name, "\"frame_labels\" must contain only strings");
      motion.metadata.frame_labels.push_back(l.get<std::string>());
    }
  }
  return motion;
}

std::string FormatNativeJson(const Motion& motion, const WriteOptions& /*options*/) {
  // Coordinates are written with the shortest representation that reads back to the same
  // double (nlohmann's default), so the format round-trips exactly.
  const auto& layout = motion.layout();
  json root;
  root["format"] = kNativeJsonFormatName;
  root["version"] = kNativeJsonVersion;
  json jl;
  jl["id"] = layout.id();
  jl["joints"] = layout.joint_names();
  jl["parents"] = layout.parents();
  if (!layout.rest_offsets().empty()) {
    json offsets = json::array();
    for (const auto& o : layout.rest_offsets()) offsets.push_back({o.x(), o.y(), o.z()});
    jl["rest_offsets_m"] = offsets;
  }
  if (!FindLayout(layout.id())) {
    // Custom layouts carry their core mapping so that it survives the trip.
    json core = json::object();
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto& s = layout.core(static_cast<CoreJoint>(c));
      if (!s.available()) continue;
      const std::string key(ToString(static_cast<CoreJoint>(c)));
      if (s.is_midpoint())
        core[key] = {layout.joint_name(s.joint_a), layout.joint_name(s.joint_b)};
      else
        core[key] = layout.joint_name(s.joint_a);
    }
    jl["core"] = core;
  }
  root["layout"] = jl;
  root["rate_hz"] = motion.rate_hz();
  const auto& md = motion.metadata;
  root["metadata"] = {{"subject", md.subject},         {"action", md.action},
                      {"repetition", md.repetition},   {"label", md.label},
                      {"source_file", md.source_file}, {"source_format", md.source_format},
                      {"extra", md.extra}};
  if (!md.frame_labels.empty() && static_cast<int>(md.frame_labels.size()) == motion.num_frames())
    root["frame_labels"] = md.frame_labels;
  json frames = json::array();
  for (int f = 0; f < motion.num_frames(); ++f) {
    json joints = json::array();
    for (int j = 0; j < layout.num_joints(); ++j) {
      if (motion.is_missing(f, j)) {
        joints.push_back({nullptr, nullptr, nullptr, 0});
      } else {
        const auto p = motion.position(f, j);
        joints.push_back({p.x(), p.y(), p.z(), motion.confidence(f, j)});
      }
    }
    frames.push_back({{"t", motion.time_s(f)}, {"joints", std::move(joints)}});
  }
  root["frames"] = std::move(frames);
  return root.dump() + "\n";
}

}  // namespace kinemo::io
