#include "kinemo/io/native_csv.h"

#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "io_internal.h"
#include "kinemo/core/error.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;
// A coordinate beyond 1000 km is a corrupt file, not a body (same bound as io_internal.h).
constexpr double kMaxCoordinateMagnitudeM = 1e6;

struct JointColumns {
  std::string name;
  int x = -1, y = -1, z = -1, c = -1;
};

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() > suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

}  // namespace

Motion ParseNativeCsv(std::string_view text, const std::string& source_name,
                      const ReadOptions& options) {
  const auto lines = SplitLines(text);
  if (lines.empty() || Trim(lines[0]).empty())
    throw ParseError(source_name, {1, -1}, "empty file, expected a header 'frame,time_s,<joint>_x,...'");
  const auto header = SplitFields(lines[0], ",", false);
  if (header.size() < 5 || Trim(header[0]) != "frame" || Trim(header[1]) != "time_s")
    throw ParseError(source_name, {1, -1},
                     "expected a header starting 'frame,time_s,<joint>_x,<joint>_y,<joint>_z'");
  std::vector<JointColumns> joints;
  for (std::size_t i = 2; i < header.size(); ++i) {
    const std::string_view h = Trim(header[i]);
    const char axis = h.size() > 2 && h[h.size() - 2] == '_' ? h.back() : '\0';
    if (!(EndsWith(h, "_x") || EndsWith(h, "_y") || EndsWith(h, "_z") || EndsWith(h, "_c")))
      throw ParseError(source_name, {1, -1},
                       fmt::format("column {} '{}': expected <joint>_x, _y, _z or _c", i + 1, h));
    const std::string name(h.substr(0, h.size() - 2));
    if (axis == 'x') {
      joints.push_back({name});
      joints.back().x = static_cast<int>(i);
      continue;
    }
    if (joints.empty() || joints.back().name != name)
      throw ParseError(source_name, {1, -1},
                       fmt::format("column {} '{}': expected '{}_x' first", i + 1, h, name));
    int& slot = axis == 'y' ? joints.back().y : axis == 'z' ? joints.back().z : joints.back().c;
    if (slot >= 0) throw ParseError(source_name, {1, -1}, fmt::format("column '{}' repeated", h));
    slot = static_cast<int>(i);
  }
  std::vector<std::string> names;
  for (const auto& j : joints) {
    if (j.y < 0 || j.z < 0)
      throw ParseError(source_name, {1, -1},
                       fmt::format("joint '{}' lacks its _y or _z column", j.name));
    names.push_back(j.name);
  }
  LayoutPtr layout = options.layout;
  std::vector<int> column_of_joint;  // layout joint -> index into `joints`
  if (layout) {
    column_of_joint.assign(layout->num_joints(), -1);
    for (int k = 0; k < static_cast<int>(joints.size()); ++k) {
      const auto j = layout->FindJoint(joints[k].name);
      if (!j)
        throw ParseError(source_name, {1, -1},
                         fmt::format("joint '{}' is not in layout '{}'", joints[k].name, layout->id()));
      column_of_joint[*j] = k;
    }
  } else {
    layout = DetectLayout(names);
    if (!layout)
      throw ParseError(source_name, {1, -1},
                       fmt::format("the {} joint names match no registered layout; pass --layout "
                                   "or --layout-file",
                                   names.size()));
    for (int k = 0; k < layout->num_joints(); ++k) column_of_joint.push_back(k);
  }

  Motion motion(layout, options.rate_hz);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "csv";
  Motion::Frame positions(3, layout->num_joints());
  Eigen::VectorXd confidences(layout->num_joints());
  std::vector<double> times;
  for (std::size_t li = 1; li < lines.size(); ++li) {
    if (Trim(lines[li]).empty()) continue;
    const auto line_no = static_cast<std::int64_t>(li + 1);
    const auto fields = SplitFields(lines[li], ",", false);
    if (fields.size() != header.size())
      throw ParseError(source_name, {line_no, -1},
                       fmt::format("{} fields, the header has {}", fields.size(), header.size()));
    double time_s = 0.0;
    if (!ParseDouble(fields[1], &time_s, false))
      throw ParseError(source_name, {line_no, -1},
                       fmt::format("time_s '{}' is not a finite number", Trim(fields[1])));
    for (int j = 0; j < layout->num_joints(); ++j) {
      const int k = column_of_joint[j];
      if (k < 0) {
        positions.col(j).setConstant(kNaN);
        confidences[j] = 0.0;
        continue;
      }
      const JointColumns& cols = joints[k];
      double v[3];
      int empty = 0;
      const int idx[3] = {cols.x, cols.y, cols.z};
      for (int a = 0; a < 3; ++a) {
        const auto f = Trim(fields[idx[a]]);
        if (f.empty()) {
          v[a] = kNaN;
          ++empty;
        } else if (ParseDouble(f, &v[a], true) && std::isnan(v[a])) {
          ++empty;  // "nan" marks a missing joint like an empty field
        } else if (!ParseDouble(f, &v[a], true) || std::isinf(v[a])) {
          throw ParseError(source_name, {line_no, -1},
                           fmt::format("column '{}': '{}' is not a number", header[idx[a]], f));
        } else if (std::abs(v[a]) > kMaxCoordinateMagnitudeM) {
          throw ParseError(source_name, {line_no, -1},
                           fmt::format("column '{}': {} m is beyond the plausible range", header[idx[a]], f));
        }
      }
      if (empty != 0 && empty != 3)
        throw ParseError(source_name, {line_no, -1},
                         fmt::format("joint '{}' has only some of x, y, z", cols.name));
      double c = 1.0;
      if (cols.c >= 0) {
        const auto f = Trim(fields[cols.c]);
        if (!f.empty() && (!ParseDouble(f, &c, false) || c < 0.0 || c > 1.0))
          throw ParseError(source_name, {line_no, -1},
                           fmt::format("column '{}': '{}' is not a confidence in [0, 1]",
                                       header[cols.c], f));
      }
      positions.col(j) = Eigen::Vector3d(v[0], v[1], v[2]);
      confidences[j] = std::isnan(v[0]) ? 0.0 : c;
    }
    try {
      motion.AppendFrame(positions, confidences, time_s);
    } catch (const InvalidArgument& e) {
      throw ParseError(source_name, {line_no, -1}, e.what());
    }
    times.push_back(time_s);
  }
  if (motion.rate_hz() == 0.0 && motion.num_frames() >= 2) {
    const double rate = motion.EstimatedRateHz();
    if (rate > 0.0) motion.set_rate_hz(rate);
  }
  return motion;
}

std::string FormatNativeCsv(const Motion& motion, const WriteOptions& options) {
  std::string out = "frame,time_s";
  const auto& layout = motion.layout();
  for (const auto& name : layout.joint_names())
    out += fmt::format(",{0}_x,{0}_y,{0}_z,{0}_c", name);
  out += '\n';
  const int p = options.precision;
  for (int f = 0; f < motion.num_frames(); ++f) {
    out += fmt::format("{},{:.{}g}", f, motion.time_s(f), 12);
    for (int j = 0; j < layout.num_joints(); ++j) {
      if (motion.is_missing(f, j)) {
        out += ",,,,0";
        continue;
      }
      const auto x = motion.position(f, j);
      out += fmt::format(",{:.{}g},{:.{}g},{:.{}g},{:.{}g}", x.x(), p, x.y(), p, x.z(), p,
                         motion.confidence(f, j), 4);
    }
    out += '\n';
  }
  return out;
}

}  // namespace kinemo::io
