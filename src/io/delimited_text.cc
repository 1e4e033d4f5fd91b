#include "kinemo/io/delimited_text.h"

#include <cmath>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;

struct DataLine {
  std::int64_t line_no;
  std::vector<std::string_view> fields;
};

bool IsNumericLine(const std::vector<std::string_view>& fields) {
  double v;
  for (auto f : fields)
    if (!ParseDouble(f, &v, true)) return false;
  return !fields.empty();
}

// Splits the text into data lines (header, comments and blank lines handled); a blank
// line is recorded as an empty field list so the joint orientation can see frame breaks.
std::vector<DataLine> DataLines(std::string_view text, const std::string& source) {
  const auto lines = SplitLines(text);
  std::vector<DataLine> out;
  char delimiter = 0;
  bool first_content = true;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto line = Trim(lines[i]);
    const auto line_no = static_cast<std::int64_t>(i + 1);
    if (line.empty()) {
      out.push_back({line_no, {}});
      continue;
    }
    if (line.front() == '#') continue;
    if (!delimiter) delimiter = GuessDelimiter(line);
    auto fields = delimiter == ' ' ? SplitFields(line, " \t", true)
                                   : SplitFields(line, std::string_view(&delimiter, 1), false);
    if (first_content) {
      first_content = false;
      if (!IsNumericLine(fields)) continue;  // a header
    }
    out.push_back({line_no, std::move(fields)});
  }
  (void)source;
  return out;
}

double ParseValue(std::string_view field, const std::string& source, std::int64_t line_no,
                  std::size_t column) {
  double v = 0.0;
  if (!ParseDouble(field, &v, true))
    throw ParseError(source, {line_no, -1},
                     fmt::format("value {} '{}' is not a number", column + 1, Trim(field)));
  if (std::isinf(v))
    throw ParseError(source, {line_no, -1}, fmt::format("value {} is infinite", column + 1));
  return v;
}

struct JointValues {
  Eigen::Vector3d position;
  double confidence;
};

JointValues ToJoint(const std::vector<std::string_view>& fields, std::size_t first, int count,
                    double scale, const std::string& source, std::int64_t line_no) {
  Eigen::Vector3d p;
  for (int a = 0; a < 3; ++a) p[a] = ParseValue(fields[first + a], source, line_no, first + a) * scale;
  double c = 1.0;
  if (count == 4) {
    c = ParseValue(fields[first + 3], source, line_no, first + 3);
    if (!(c >= 0.0 && c <= 1.0))
      throw ParseError(source, {line_no, -1},
                       fmt::format("value {} = {} is not a confidence in [0, 1]", first + 4, c));
  }
  if (p.allFinite() && p.cwiseAbs().maxCoeff() > internal::kMaxCoordinateMagnitudeM)
    throw ParseError(source, {line_no, -1},
                     fmt::format("coordinate {} m beyond the plausible range (|x| <= {} m); wrong "
                                 "unit scale?",
                                 p.cwiseAbs().maxCoeff(), internal::kMaxCoordinateMagnitudeM));
  if (!p.allFinite()) c = 0.0;
  return {p, c};
}

}  // namespace

Motion ParseDelimitedText(std::string_view text, const std::string& source_name,
                          const ReadOptions& options) {
  if (!options.layout)
    throw InvalidArgument(fmt::format(
        "{}: generic delimited text does not name its joints; pass --layout or --layout-file",
        source_name));
  if (options.values_per_joint != 0 && options.values_per_joint != 3 &&
      options.values_per_joint != 4)
    throw InvalidArgument(fmt::format("values per joint must be 3 or 4 (or 0 = infer), got {}",
                                      options.values_per_joint));
  if (!(options.unit_scale_to_m >= 0.0) || !std::isfinite(options.unit_scale_to_m))
    throw InvalidArgument("unit scale must be a finite number > 0 (or 0 = metres)");
  const double scale = options.unit_scale_to_m > 0.0 ? options.unit_scale_to_m : 1.0;
  const LayoutPtr layout = options.layout;
  const int n = layout->num_joints();
  const auto lines = DataLines(text, source_name);
  Motion motion(layout, options.rate_hz);
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "text";
  Motion::Frame positions(3, n);
  Eigen::VectorXd confidences(n);

  auto append = [&](double t, std::int64_t line_no) {
    try {
      motion.AppendFrame(positions, confidences, t);
    } catch (const InvalidArgument& e) {
      throw ParseError(source_name, {line_no, -1}, e.what());
    }
  };

  bool saw_time = false;
  if (options.text_orientation == "frame") {
    for (const auto& line : lines) {
      if (line.fields.empty()) continue;
      const std::size_t count = line.fields.size();
      int vpj = options.values_per_joint;
      bool has_time = false;
      const auto un = static_cast<std::size_t>(n);
      if (vpj == 0) {
        if (count == 4 * un) vpj = 4;
        else if (count == 3 * un) vpj = 3;
        else if (count == 4 * un + 1) vpj = 4, has_time = true;
        else if (count == 3 * un + 1) vpj = 3, has_time = true;
      } else {
        has_time = count == vpj * un + 1;
        if (count != vpj * un && !has_time) vpj = 0;
      }
      if (vpj == 0)
        throw ParseError(
            source_name, {line.line_no, -1},
            fmt::format("{} values, expected {} joints x {} (layout '{}'), optionally after a time "
                        "column",
                        count, n,
                        options.values_per_joint ? std::to_string(options.values_per_joint)
                                                 : std::string("3 or 4"),
                        layout->id()));
      double t = -1.0;
      if (has_time) {
        t = ParseValue(line.fields[0], source_name, line.line_no, 0);
        if (!std::isfinite(t) || t < 0.0)
          throw ParseError(source_name, {line.line_no, -1}, "time must be a finite number >= 0");
      }
      saw_time |= has_time;
      const std::size_t first = has_time ? 1 : 0;
      for (int j = 0; j < n; ++j) {
        const auto v = ToJoint(line.fields, first + j * vpj, vpj, scale, source_name, line.line_no);
        positions.col(j) = v.position;
        confidences[j] = v.confidence;
      }
      append(t, line.line_no);
    }
  } else if (options.text_orientation == "joint") {
    bool has_blank_separators = false;
    for (std::size_t i = 1; i < lines.size(); ++i)
      has_blank_separators |= lines[i].fields.empty() && !lines[i - 1].fields.empty();
    int joint = 0;
    std::int64_t frame_start = 0;
    auto finish_frame = [&](std::int64_t line_no) {
      if (joint == 0) return;
      if (joint != n)
        throw ParseError(source_name, {frame_start, -1},
                         fmt::format("frame starting here has {} joint lines, layout '{}' has {}",
                                     joint, layout->id(), n));
      append(-1.0, line_no);
      joint = 0;
    };
    for (const auto& line : lines) {
      if (line.fields.empty()) {
        finish_frame(line.line_no);
        continue;
      }
      if (joint == n) {
        if (has_blank_separators)
          throw ParseError(source_name, {line.line_no, -1},
                           fmt::format("more than {} joint lines in a frame (layout '{}')", n,
                                       layout->id()));
        finish_frame(line.line_no);
      }
      const int count = static_cast<int>(line.fields.size());
      if ((count != 3 && count != 4) ||
          (options.values_per_joint != 0 && count != options.values_per_joint))
        throw ParseError(source_name, {line.line_no, -1},
                         fmt::format("{} values, expected one joint: x y z{}", count,
                                     options.values_per_joint == 3   ? ""
                                     : options.values_per_joint == 4 ? " c"
                                                                     : " [c]"));
      if (joint == 0) frame_start = line.line_no;
      const auto v = ToJoint(line.fields, 0, count, scale, source_name, line.line_no);
      positions.col(joint) = v.position;
      confidences[joint] = v.confidence;
      ++joint;
    }
    finish_frame(lines.empty() ? 1 : lines.back().line_no);
  } else {
    throw InvalidArgument(fmt::format("unknown text orientation '{}' (known: frame, joint)",
                                      options.text_orientation));
  }
  if (motion.empty()) throw ParseError(source_name, {}, "no frames (no numeric lines)");
  if (motion.rate_hz() == 0.0) {
    if (saw_time) {
      if (motion.EstimatedRateHz() > 0.0) motion.set_rate_hz(motion.EstimatedRateHz());
    } else {
      // No time column and no --rate: the documented video default, marked as assumed.
      motion.set_rate_hz(internal::ChooseRate(options, 0.0, internal::kAssumedVideoRateHz,
                                              &motion.metadata));
      for (int f = 0; f < motion.num_frames(); ++f) motion.SetTime(f, f / motion.rate_hz());
    }
  }
  return motion;
}

std::string FormatDelimitedText(const Motion& motion, const WriteOptions& options) {
  std::string out = fmt::format("# kinemo generic text: layout {}, time_s then x y z c per joint (m)\n",
                                motion.layout().id());
  const int p = options.precision;
  for (int f = 0; f < motion.num_frames(); ++f) {
    out += fmt::format("{:.{}g}", motion.time_s(f), 12);
    for (int j = 0; j < motion.num_joints(); ++j) {
      if (motion.is_missing(f, j)) {
        out += "\tnan\tnan\tnan\t0";
        continue;
      }
      const auto x = motion.position(f, j);
      out += fmt::format("\t{:.{}g}\t{:.{}g}\t{:.{}g}\t{:.{}g}", x.x(), p, x.y(), p, x.z(), p,
                         motion.confidence(f, j), 4);
    }
    out += '\n';
  }
  return out;
}

}  // namespace kinemo::io
