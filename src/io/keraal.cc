#include "kinemo/io/keraal.h"

#include <algorithm>
#include <cmath>
#include <regex>

#include <nlohmann/json.hpp>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;
constexpr int kKinectJoints = 25;
constexpr int kViconTargets = 17;
constexpr double kMillimetresToMetres = 0.001;

// Parses KERAAL's "one frame per line, targets x 7 values" tables.
std::vector<std::vector<double>> ParseTargetTable(std::string_view text, const std::string& source,
                                                  int targets, const char* what) {
  std::vector<std::vector<double>> rows;
  const auto lines = SplitLines(text);
  const std::size_t expected = static_cast<std::size_t>(targets) * kKeraalValuesPerTarget;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (Trim(lines[i]).empty()) continue;
    const auto line_no = static_cast<std::int64_t>(i + 1);
    const auto fields = SplitFields(lines[i], " \t", true);
    if (fields.size() != expected)
      throw ParseError(source, {line_no, -1},
                       fmt::format("{} values, expected {} ({} {} x (x y z qx qy qz qw))",
                                   fields.size(), expected, targets, what));
    auto& row = rows.emplace_back(expected);
    for (std::size_t k = 0; k < expected; ++k)
      if (!ParseDouble(fields[k], &row[k], false))
        throw ParseError(source, {line_no, -1},
                         fmt::format("value {} '{}' is not a finite number", k + 1, Trim(fields[k])));
  }
  if (rows.empty()) throw ParseError(source, {}, "no frames (empty file)");
  return rows;
}

void CheckMagnitude(const Eigen::Vector3d& p, const std::string& source, std::size_t frame) {
  if (p.cwiseAbs().maxCoeff() > internal::kMaxCoordinateMagnitudeM)
    throw ParseError(source, {static_cast<std::int64_t>(frame) + 1, -1},
                     fmt::format("coordinate {} m is beyond the plausible range", p.cwiseAbs().maxCoeff()));
}

}  // namespace

int CountValuesOnFirstLine(std::string_view head) {
  const auto lines = SplitLines(head);
  for (auto line : lines) {
    if (Trim(line).empty()) continue;
    const auto fields = SplitFields(line, " \t", true);
    double v;
    for (auto f : fields)
      if (!ParseDouble(f, &v, true)) return 0;
    return static_cast<int>(fields.size());
  }
  return 0;
}

void FillKeraalMetadataFromName(const std::filesystem::path& path, MotionMetadata* metadata) {
  // e.g. G3-Kinect-CTK-P1T1-Unknown-C-0.txt
  static const std::regex pattern(
      R"((G\w+)-(\w+)-([A-Z]+)-(P\d+)(T\d+)-(\w+)-(\w+)-(\d+)\.\w+)");
  std::smatch m;
  const std::string name = path.filename().string();
  if (!std::regex_match(name, m, pattern)) return;
  metadata->action = m[3];
  metadata->subject = m[4];
  metadata->repetition = m[8];
  metadata->extra["keraal_group"] = m[1];
  metadata->extra["keraal_trial"] = m[5];
  metadata->extra["keraal_error"] = m[6];
  metadata->extra["keraal_label"] = m[7];
  // Inferred: group 3's label field is "C" for a correct execution (docs/FORMATS.md).
  if (m[7] == "C") metadata->label = "correct";
}

Motion ParseKeraalKinect(std::string_view text, const std::string& source_name,
                         const ReadOptions& options) {
  internal::RequireLayout(options, "kinect_v2", source_name, "KERAAL Kinect");
  const auto rows = ParseTargetTable(text, source_name, kKinectJoints, "Kinect joints");
  Motion motion(GetLayout("kinect_v2"),
                internal::ChooseRate(options, kKeraalKinectRateHz, kKeraalKinectRateHz, nullptr));
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "keraal_kinect";
  motion.Reserve(static_cast<int>(rows.size()));
  Motion::Frame frame(3, kKinectJoints);
  for (std::size_t f = 0; f < rows.size(); ++f) {
    for (int j = 0; j < kKinectJoints; ++j) {
      const double* v = &rows[f][static_cast<std::size_t>(j) * kKeraalValuesPerTarget];
      Eigen::Vector3d p(v[0], v[1], v[2]);
      CheckMagnitude(p, source_name, f);
      if (p.isZero(0.0)) p.setConstant(kNaN);
      frame.col(j) = p;
    }
    motion.AppendFrame(frame);
  }
  return motion;
}

Motion ParseKeraalVicon(std::string_view text, const std::string& source_name,
                        const ReadOptions& options) {
  internal::RequireLayout(options, "keraal_vicon17", source_name, "KERAAL Vicon");
  const auto rows = ParseTargetTable(text, source_name, kViconTargets, "Vicon targets");
  Motion motion(GetLayout("keraal_vicon17"), 0.0);
  motion.set_rate_hz(internal::ChooseRate(options, 0.0, kKeraalViconInferredRateHz, nullptr));
  if (options.rate_hz <= 0.0) motion.metadata.extra["rate_inferred"] = "60 Hz, from the Kinect/Vicon frame-count ratio";
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "keraal_vicon";
  motion.Reserve(static_cast<int>(rows.size()));
  Motion::Frame frame(3, kViconTargets);
  for (std::size_t f = 0; f < rows.size(); ++f) {
    for (int j = 0; j < kViconTargets; ++j) {
      const double* v = &rows[f][static_cast<std::size_t>(j) * kKeraalValuesPerTarget];
      // Z up (mm) -> +Y up (m), a rotation of -90 degrees about X (right-handed kept).
      Eigen::Vector3d p(v[0], v[2], -v[1]);
      p *= kMillimetresToMetres;
      CheckMagnitude(p, source_name, f);
      if (p.isZero(0.0)) p.setConstant(kNaN);
      frame.col(j) = p;
    }
    motion.AppendFrame(frame);
  }
  return motion;
}

Motion ParseKeraalKeypointJson(std::string_view text, const std::string& source_name,
                               const ReadOptions& options) {
  using nlohmann::json;
  json root = internal::ParseJsonOrThrow(text, source_name);
  auto fail = [&](const std::string& what) { throw ParseError(source_name, {}, what); };
  if (!root.is_object() || !root.contains("positions") || !root["positions"].is_object())
    fail("expected {\"positions\": {\"<frame>\": {\"<joint>\": [x, y(, z)]}}}");
  const json& frames = root["positions"];
  if (frames.empty()) fail("no frames (\"positions\" is empty)");
  // Frames by number (keys are "1.0", "2.0", ... or "0", "1", ...).
  std::vector<std::pair<double, const json*>> ordered;
  for (const auto& [key, value] : frames.items()) {
    double number = 0.0;
    if (!ParseDouble(key, &number, false) || number < 0.0 || number > 1e9)
      fail(fmt::format("frame key '{}' is not a frame number", key));
    if (!value.is_object()) fail(fmt::format("positions.\"{}\" must map joint names to [x, y]", key));
    ordered.emplace_back(number, &value);
  }
  std::sort(ordered.begin(), ordered.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t i = 1; i < ordered.size(); ++i)
    if (ordered[i].first == ordered[i - 1].first)
      fail(fmt::format("frame {} appears twice", ordered[i].first));
  // The layout: the caller's, else by joint keys (numeric -> AlphaPose COCO-17).
  LayoutPtr layout = options.layout;
  bool numeric_keys = true;
  for (const auto& [name, v] : ordered.front().second->items()) {
    double d;
    numeric_keys &= ParseDouble(name, &d, false);
  }
  if (!layout) {
    if (numeric_keys) {
      layout = GetLayout("coco17");
    } else {
      for (const char* id : {"coco18", "mediapipe33"}) {
        LayoutPtr candidate = GetLayout(id);
        bool all = true;
        for (const auto& [o, frame] : ordered)
          for (const auto& [name, v] : frame->items()) all &= candidate->FindJoint(name).has_value();
        if (all) {
          layout = candidate;
          break;
        }
      }
      if (!layout)
        fail("joint names match neither COCO-18 (OpenPose) nor MediaPipe-33 (BlazePose); pass "
             "--layout");
    }
  }
  const int n = layout->num_joints();
  Motion motion(layout, internal::ChooseRate(options, 0.0, internal::kAssumedVideoRateHz, nullptr));
  if (options.rate_hz <= 0.0) motion.metadata.extra["rate_assumed"] = "true";
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "keraal_json";
  int dimensions = 0;
  Motion::Frame frame(3, n);
  const double first = ordered.front().first;
  for (const auto& [number, joints] : ordered) {
    frame.setConstant(kNaN);
    for (const auto& [name, v] : joints->items()) {
      int j = -1;
      if (numeric_keys) {
        double d = -1;
        ParseDouble(name, &d, false);
        if (d != std::floor(d) || d < 0 || d >= n)
          fail(fmt::format("frame {}: joint index '{}' outside layout '{}' ({} joints)", number,
                           name, layout->id(), n));
        j = static_cast<int>(d);
      } else {
        const auto found = layout->FindJoint(name);
        if (!found) fail(fmt::format("frame {}: joint '{}' is not in layout '{}'", number, name, layout->id()));
        j = *found;
      }
      if (!v.is_array() || (v.size() != 2 && v.size() != 3))
        fail(fmt::format("frame {}: joint '{}' must be [x, y] or [x, y, z]", number, name));
      const int dims = static_cast<int>(v.size());
      if (dimensions == 0) dimensions = dims;
      if (dims != dimensions)
        fail(fmt::format("frame {}: joint '{}' has {} values, earlier joints had {}", number, name,
                         dims, dimensions));
      for (int a = 0; a < dims; ++a) {
        if (!v[a].is_number() || !std::isfinite(v[a].get<double>()) ||
            std::abs(v[a].get<double>()) > internal::kMaxCoordinateMagnitudeM)
          fail(fmt::format("frame {}: joint '{}' value {} is not a finite number", number, name, a + 1));
        frame(a, j) = v[a].get<double>();
      }
      if (dims == 2) frame(2, j) = 0.0;
    }
    try {
      motion.AppendFrame(frame, {}, (number - first) / motion.rate_hz());
    } catch (const InvalidArgument& e) {
      fail(e.what());
    }
  }
  internal::MarkImageSpace(&motion.metadata, dimensions == 0 ? 2 : dimensions,
                           internal::kImageNormalised);
  return motion;
}

}  // namespace kinemo::io
