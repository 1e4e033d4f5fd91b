#include "kinemo/io/trc.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;

}  // namespace

Motion ParseTrc(std::string_view text, const std::string& source_name, const ReadOptions& options) {
  const auto lines = SplitLines(text);
  auto fail = [&](std::size_t line_index, const std::string& what) {
    throw ParseError(source_name, {static_cast<std::int64_t>(line_index + 1), -1}, what);
  };
  if (lines.size() < 5) fail(lines.size() ? lines.size() - 1 : 0, "a TRC file needs 5 header lines");
  if (!Trim(lines[0]).starts_with("PathFileType")) fail(0, "expected 'PathFileType' (not a TRC file)");
  const auto keys = SplitFields(lines[1], "\t", false);
  const auto values = SplitFields(lines[2], "\t", false);
  double rate = 0.0, num_frames = -1.0, num_markers = -1.0;
  std::string units = "m";
  for (std::size_t i = 0; i < keys.size() && i < values.size(); ++i) {
    const auto key = Trim(keys[i]);
    const auto value = Trim(values[i]);
    double v = 0.0;
    if (key == "Units") {
      units = std::string(value);
    } else if (key == "DataRate" || key == "NumFrames" || key == "NumMarkers") {
      if (!ParseDouble(value, &v, false) || v < 0.0)
        fail(2, fmt::format("{} '{}' is not a number >= 0", key, value));
      (key == "DataRate" ? rate : key == "NumFrames" ? num_frames : num_markers) = v;
    }
  }
  // Same bound as C3D: layout validation is quadratic in the marker count.
  if (num_markers < 1 || num_markers != std::floor(num_markers) || num_markers > 4096)
    fail(2, fmt::format("NumMarkers {} must be a positive integer", num_markers));
  double scale = 1.0;
  const std::string lu = internal::AsciiLower(units);
  if (lu == "m") scale = 1.0;
  else if (lu == "mm") scale = 0.001;
  else if (lu == "cm") scale = 0.01;
  else if (options.unit_scale_to_m <= 0.0)
    fail(2, fmt::format("Units '{}' is not m, cm or mm", units));
  if (options.unit_scale_to_m > 0.0) scale = options.unit_scale_to_m;
  // Marker names: line 4, after Frame# and Time, one name then two empty fields.
  const auto name_fields = SplitFields(lines[3], "\t", false);
  if (name_fields.size() < 3 || Trim(name_fields[0]) != "Frame#")
    fail(3, "expected 'Frame#\\tTime\\t<marker>...'");
  std::vector<std::string> names;
  for (std::size_t i = 2; i < name_fields.size(); ++i) {
    const auto n = Trim(name_fields[i]);
    if (!n.empty()) names.emplace_back(n);
  }
  const int markers = static_cast<int>(num_markers);
  if (static_cast<int>(names.size()) != markers)
    fail(3, fmt::format("{} marker names, NumMarkers says {}", names.size(), markers));
  LayoutPtr layout = options.layout;
  if (layout) {
    if (layout->num_joints() != markers)
      throw InvalidArgument(fmt::format("{}: {} markers, layout '{}' has {} joints", source_name, markers,
                                        layout->id(), layout->num_joints()));
  } else {
    layout = DetectLayout(names);
  }
  if (!layout) {
    std::vector<int> parents(markers, 0);
    parents[0] = -1;
    const std::string stem = std::filesystem::path(source_name).stem().string();
    try {
      layout = std::make_shared<const SkeletonLayout>("trc:" + (stem.empty() ? "markers" : stem), names,
                                                      parents);
    } catch (const InvalidArgument& e) {
      fail(3, e.what());
    }
  }
  Motion motion(layout, options.rate_hz > 0.0 ? options.rate_hz : rate);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "trc";
  motion.metadata.extra["trc_units"] = units;
  motion.metadata.extra["markers"] = "true";
  const std::size_t expected_fields = 2 + 3 * static_cast<std::size_t>(markers);
  Motion::Frame frame(3, markers);
  std::size_t first_data = 5;
  for (std::size_t li = first_data; li < lines.size(); ++li) {
    if (Trim(lines[li]).empty()) continue;
    auto fields = SplitFields(lines[li], "\t", false);
    // Writers disagree on a trailing tab; an extra empty last field is tolerated.
    while (fields.size() > expected_fields && Trim(fields.back()).empty()) fields.pop_back();
    if (fields.size() < expected_fields) {
      // Trailing missing markers may be cut off entirely; the padding is bounded by
      // the motion size limit.
      internal::CheckMotionSize(motion.num_frames() + 1, markers, source_name);
      fields.resize(expected_fields, std::string_view());
    }
    if (fields.size() != expected_fields)
      fail(li, fmt::format("{} fields, expected {} (Frame#, Time, {} markers x 3)", fields.size(),
                           expected_fields, markers));
    double time_s = 0.0;
    if (!ParseDouble(fields[1], &time_s, false))
      fail(li, fmt::format("Time '{}' is not a finite number", Trim(fields[1])));
    for (int m = 0; m < markers; ++m) {
      Eigen::Vector3d p;
      int empty = 0;
      for (int a = 0; a < 3; ++a) {
        const auto f = Trim(fields[2 + 3 * m + a]);
        if (f.empty()) {
          p[a] = kNaN;
          ++empty;
        } else if (!ParseDouble(f, &p[a], true) || std::isinf(p[a])) {
          fail(li, fmt::format("marker '{}' {}: '{}' is not a number", names[m], "XYZ"[a], f));
        }
      }
      if (empty != 0 && empty != 3) fail(li, fmt::format("marker '{}' has only some of X, Y, Z", names[m]));
      p *= scale;
      if (p.allFinite() && p.cwiseAbs().maxCoeff() > internal::kMaxCoordinateMagnitudeM)
        fail(li, fmt::format("marker '{}' is {} m from the origin; wrong units?", names[m], p.norm()));
      frame.col(m) = p;
    }
    try {
      motion.AppendFrame(frame, {}, time_s);
    } catch (const InvalidArgument& e) {
      fail(li, e.what());
    }
  }
  if (motion.empty()) fail(lines.size() - 1, "no frames after the header");
  if (num_frames >= 0 && static_cast<int>(num_frames) != motion.num_frames())
    motion.metadata.extra["trc_num_frames_header"] = fmt::format("{}", num_frames);
  return motion;
}

std::string FormatTrc(const Motion& motion, const std::string& file_name, const WriteOptions& options) {
  const auto& layout = motion.layout();
  const int n = layout.num_joints();
  const double rate = motion.EstimatedRateHz() > 0.0 ? motion.EstimatedRateHz() : 30.0;
  std::string out = fmt::format("PathFileType\t4\t(X/Y/Z)\t{}\n", file_name);
  out += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
  out += fmt::format("{:.{}g}\t{:.{}g}\t{}\t{}\tm\t{:.{}g}\t1\t{}\n", rate, 10, rate, 10,
                     motion.num_frames(), n, rate, 10, motion.num_frames());
  out += "Frame#\tTime";
  for (const auto& name : layout.joint_names()) out += "\t" + name + "\t\t";
  out += "\n\t";
  for (int j = 1; j <= n; ++j) out += fmt::format("\tX{0}\tY{0}\tZ{0}", j);
  out += "\n\n";
  const int p = options.precision;
  for (int f = 0; f < motion.num_frames(); ++f) {
    out += fmt::format("{}\t{:.{}g}", f + 1, motion.time_s(f), 12);
    for (int j = 0; j < n; ++j) {
      if (motion.is_missing(f, j)) {
        out += "\t\t\t";
        continue;
      }
      const auto x = motion.position(f, j);
      out += fmt::format("\t{:.{}g}\t{:.{}g}\t{:.{}g}", x.x(), p, x.y(), p, x.z(), p);
    }
    out += '\n';
  }
  return out;
}

}  // namespace kinemo::io
