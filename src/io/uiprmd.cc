#include "kinemo/io/uiprmd.h"

#include <cmath>
#include <regex>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

constexpr int kUiPrmdJoints = 22;
constexpr int kValuesPerLine = kUiPrmdJoints * 3;
constexpr double kCentimetresToMetres = 0.01;
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
// Positions (cm) and angles (degrees) beyond this are a corrupt file: 1e8 cm = 1000 km.
constexpr double kMaxAbsoluteValue = 1e8;

std::vector<std::array<double, kValuesPerLine>> ParseTable(std::string_view text,
                                                           const std::string& source) {
  std::vector<std::array<double, kValuesPerLine>> rows;
  const auto lines = SplitLines(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (Trim(lines[i]).empty()) continue;
    const auto line_no = static_cast<std::int64_t>(i + 1);
    const auto fields = SplitFields(lines[i], ",", false);
    if (fields.size() != kValuesPerLine)
      throw ParseError(source, {line_no, -1},
                       fmt::format("{} values, expected {} (22 joints x 3)", fields.size(),
                                   kValuesPerLine));
    auto& row = rows.emplace_back();
    for (int k = 0; k < kValuesPerLine; ++k) {
      if (!ParseDouble(fields[k], &row[k], false))
        throw ParseError(source, {line_no, -1},
                         fmt::format("value {} '{}' is not a finite number", k + 1, Trim(fields[k])));
      if (std::abs(row[k]) > kMaxAbsoluteValue)
        throw ParseError(source, {line_no, -1},
                         fmt::format("value {} = {} is beyond the plausible range (|v| <= {:g})", k + 1,
                                     row[k], kMaxAbsoluteValue));
    }
  }
  if (rows.empty()) throw ParseError(source, {}, "no frames (empty file)");
  return rows;
}

// Local rotation of a UI-PRMD joint from its (x, y, z) Euler angles in degrees: Rz*Rx*Ry.
Eigen::Matrix3d LocalRotation(double x_deg, double y_deg, double z_deg) {
  return (Eigen::AngleAxisd(z_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(x_deg * kDegToRad, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(y_deg * kDegToRad, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

std::filesystem::path AnglesPathFor(const std::filesystem::path& positions_path) {
  std::string name = positions_path.filename().string();
  const auto at = name.find("_positions");
  if (at == std::string::npos) return {};
  name.replace(at, std::string("_positions").size(), "_angles");
  const auto dir = positions_path.parent_path();
  for (const auto& candidate : {dir.parent_path() / "Angles" / name, dir / name})
    if (std::filesystem::exists(candidate)) return candidate;
  return dir.parent_path() / "Angles" / name;
}

}  // namespace

bool LooksLikeUiPrmdPositions(const std::filesystem::path& path) {
  static const std::regex pattern(R"(m\d+_s\d+_e\d+_positions(_inc)?\.txt(\.gz)?)");
  return std::regex_match(path.filename().string(), pattern);
}

Motion ReconstructUiPrmd(std::string_view positions_text, std::string_view angles_text,
                         const std::string& source_name) {
  const auto positions = ParseTable(positions_text, source_name);
  const auto angles = ParseTable(angles_text, source_name + " (angles)");
  if (positions.size() != angles.size())
    throw ParseError(source_name, {},
                     fmt::format("{} position frames but {} angle frames", positions.size(),
                                 angles.size()));
  const LayoutPtr layout = GetLayout("uiprmd22");
  Motion motion(layout, kUiPrmdKinectRateHz);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "uiprmd";
  motion.Reserve(static_cast<int>(positions.size()));
  Motion::Frame frame(3, kUiPrmdJoints);
  std::array<Eigen::Matrix3d, kUiPrmdJoints> world_rotation;
  for (std::size_t f = 0; f < positions.size(); ++f) {
    const auto& p = positions[f];
    const auto& a = angles[f];
    for (int j : layout->topological_order()) {
      const Eigen::Matrix3d local = LocalRotation(a[3 * j], a[3 * j + 1], a[3 * j + 2]);
      const Eigen::Vector3d value(p[3 * j], p[3 * j + 1], p[3 * j + 2]);
      const int parent = layout->parent(j);
      if (parent < 0) {
        world_rotation[j] = local;
        frame.col(j) = value;
      } else {
        world_rotation[j] = world_rotation[parent] * local;
        frame.col(j) = frame.col(parent) + world_rotation[parent] * value;
      }
    }
    motion.AppendFrame(frame * kCentimetresToMetres);
  }
  return motion;
}

Motion ReadUiPrmdKinect(const std::filesystem::path& positions_path, const ReadOptions& options) {
  if (options.layout && options.layout->id() != "uiprmd22")
    throw InvalidArgument(fmt::format("{}: UI-PRMD Kinect files have the uiprmd22 layout, not '{}'",
                                      positions_path.string(), options.layout->id()));
  const auto angles_path = AnglesPathFor(positions_path);
  if (angles_path.empty() || !std::filesystem::exists(angles_path))
    throw IoError(fmt::format(
        "{}: UI-PRMD positions need their angles file for forward kinematics; expected {}",
        positions_path.string(), angles_path.string()));
  Motion motion = ReconstructUiPrmd(ReadFileBytes(positions_path), ReadFileBytes(angles_path),
                                    positions_path.string());
  if (options.rate_hz > 0.0) {
    Motion retimed(motion.layout_ptr(), options.rate_hz);
    for (int f = 0; f < motion.num_frames(); ++f) retimed.AppendFrame(motion.frame(f));
    retimed.metadata = motion.metadata;
    motion = std::move(retimed);
  }
  static const std::regex pattern(R"((m\d+)_(s\d+)_(e\d+)_positions(_inc)?\.txt(\.gz)?)");
  std::smatch m;
  const std::string name = positions_path.filename().string();
  if (std::regex_match(name, m, pattern)) {
    motion.metadata.action = m[1];
    motion.metadata.subject = m[2];
    motion.metadata.repetition = m[3];
    motion.metadata.label = m[4].matched ? "incorrect" : "correct";
  }
  return motion;
}

}  // namespace kinemo::io
