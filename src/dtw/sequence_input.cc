// Missing-value policy, Motion -> sequence, plain numeric CSV (sequence_input.h).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/dtw/sequence_input.h"

namespace kinemo::dtw {

std::string_view ToString(MissingValuePolicy policy) {
  switch (policy) {
    case MissingValuePolicy::kReject: return "reject";
    case MissingValuePolicy::kInterpolate: return "interpolate";
    case MissingValuePolicy::kDropFrames: return "drop";
  }
  return "unknown";
}

MissingValuePolicy MissingValuePolicyFromString(std::string_view name) {
  if (name == "reject") return MissingValuePolicy::kReject;
  if (name == "interpolate") return MissingValuePolicy::kInterpolate;
  if (name == "drop") return MissingValuePolicy::kDropFrames;
  throw InvalidArgument(fmt::format(
      "unknown missing-value policy '{}' (expected reject, interpolate or drop)", name));
}

MissingValueSummary ApplyMissingValuePolicy(Eigen::MatrixXd* sequence, MissingValuePolicy policy,
                                            std::string_view name) {
  KINEMO_CHECK(sequence != nullptr);
  Eigen::MatrixXd& s = *sequence;
  MissingValueSummary summary;
  for (Eigen::Index i = 0; i < s.rows(); ++i)
    for (Eigen::Index k = 0; k < s.cols(); ++k) {
      if (std::isinf(s(i, k)))
        throw InvalidArgument(fmt::format("{}: row {}, column {} is {} (expected a finite number)",
                                          name, i, k, s(i, k)));
      if (std::isnan(s(i, k))) {
        if (policy == MissingValuePolicy::kReject)
          throw InvalidArgument(fmt::format(
              "{}: row {}, column {} is missing (policy 'reject'; use 'interpolate' or 'drop')", name,
              i, k));
        ++summary.missing_values;
      }
    }
  if (summary.missing_values == 0) return summary;
  if (policy == MissingValuePolicy::kDropFrames) {
    std::vector<Eigen::Index> keep;
    for (Eigen::Index i = 0; i < s.rows(); ++i)
      if (!s.row(i).array().isNaN().any()) keep.push_back(i);
    if (keep.empty())
      throw InvalidArgument(fmt::format(
          "{}: every one of its {} frames has a missing value (policy 'drop' leaves nothing)", name,
          s.rows()));
    Eigen::MatrixXd kept(static_cast<Eigen::Index>(keep.size()), s.cols());
    for (std::size_t r = 0; r < keep.size(); ++r) kept.row(r) = s.row(keep[r]);
    summary.dropped_frames = static_cast<int>(s.rows() - kept.rows());
    s = std::move(kept);
    return summary;
  }
  // kInterpolate, per column.
  for (Eigen::Index k = 0; k < s.cols(); ++k) {
    Eigen::Index previous = -1;  // last valid row
    for (Eigen::Index i = 0; i <= s.rows(); ++i) {
      if (i < s.rows() && std::isnan(s(i, k))) continue;
      // Rows previous+1 .. i-1 are missing.
      if (previous < 0 && i == s.rows())
        throw InvalidArgument(fmt::format(
            "{}: column {} is missing in every frame (cannot interpolate)", name, k));
      for (Eigen::Index g = previous + 1; g < i; ++g) {
        if (previous < 0) {
          s(g, k) = s(i, k);  // before the first valid frame: hold it
        } else if (i == s.rows()) {
          s(g, k) = s(previous, k);  // after the last valid frame: hold it
        } else {
          const double t = static_cast<double>(g - previous) / static_cast<double>(i - previous);
          s(g, k) = (1.0 - t) * s(previous, k) + t * s(i, k);
        }
        ++summary.filled_values;
      }
      previous = i;
    }
  }
  return summary;
}

Eigen::MatrixXd MotionToSequence(const Motion& motion, MissingValuePolicy policy,
                                 MissingValueSummary* summary) {
  if (motion.empty()) throw InvalidArgument("MotionToSequence: the motion has no frames");
  const int joints = motion.num_joints();
  Eigen::MatrixXd s(motion.num_frames(), 3 * joints);
  for (int f = 0; f < motion.num_frames(); ++f)
    for (int j = 0; j < joints; ++j) {
      if (motion.is_missing(f, j)) {
        if (policy == MissingValuePolicy::kReject)
          throw InvalidArgument(fmt::format(
              "motion {}: frame {}, joint '{}' is missing (policy 'reject'; use 'interpolate' or "
              "'drop')",
              motion.metadata.source_file, f, motion.layout().joint_name(j)));
        s.block<1, 3>(f, 3 * j).setConstant(std::nan(""));
      } else {
        s.block<1, 3>(f, 3 * j) = motion.position(f, j).transpose();
      }
    }
  const MissingValueSummary result = ApplyMissingValuePolicy(
      &s, policy, fmt::format("motion {}", motion.metadata.source_file));
  if (summary) *summary = result;
  return s;
}

namespace {

std::string_view TrimView(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> Split(std::string_view line, char delimiter) {
  std::vector<std::string_view> fields;
  if (delimiter == ' ') {  // runs of whitespace
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
      if (j > i) fields.push_back(line.substr(i, j - i));
      i = j;
    }
    return fields;
  }
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i)
    if (i == line.size() || line[i] == delimiter) {
      fields.push_back(TrimView(line.substr(start, i - start)));
      start = i + 1;
    }
  return fields;
}

// A number, or NaN for a missing cell ("", "nan", "NaN", "NA"); false when not numeric.
bool ParseCell(std::string_view cell, double* value) {
  if (cell.empty() || cell == "nan" || cell == "NaN" || cell == "NAN" || cell == "NA") {
    *value = std::nan("");
    return true;
  }
  if (cell.front() == '+') cell.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), *value);
  return ec == std::errc() && ptr == cell.data() + cell.size();
}

}  // namespace

Eigen::MatrixXd ReadNumericCsv(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(fmt::format("cannot open file {}", path.string()));
  std::vector<double> values;
  Eigen::Index cols = -1;
  char delimiter = 0;
  std::string line;
  std::int64_t line_number = 0;
  bool seen_first = false;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string_view text = TrimView(line);
    if (text.empty() || text.front() == '#') continue;
    if (delimiter == 0) {
      delimiter = text.find(',') != std::string_view::npos    ? ','
                  : text.find(';') != std::string_view::npos  ? ';'
                  : text.find('\t') != std::string_view::npos ? '\t'
                                                              : ' ';
    }
    const std::vector<std::string_view> fields = Split(text, delimiter);
    std::vector<double> row(fields.size());
    bool numeric = true;
    std::size_t bad = 0;
    for (std::size_t c = 0; c < fields.size() && numeric; ++c)
      if (!ParseCell(fields[c], &row[c])) numeric = false, bad = c;
    if (!numeric) {
      if (!seen_first) {  // a header line of column names
        seen_first = true;
        cols = static_cast<Eigen::Index>(fields.size());
        continue;
      }
      throw ParseError(path.string(), {line_number, -1},
                       fmt::format("column {} is '{}' (expected a number, or empty/nan for a "
                                   "missing value)",
                                   bad + 1, fields[bad]));
    }
    seen_first = true;
    for (std::size_t c = 0; c < row.size(); ++c)
      if (std::isinf(row[c]))
        throw ParseError(path.string(), {line_number, -1},
                         fmt::format("column {} is infinite (expected a finite number)", c + 1));
    if (cols < 0) cols = static_cast<Eigen::Index>(row.size());
    if (static_cast<Eigen::Index>(row.size()) != cols)
      throw ParseError(path.string(), {line_number, -1},
                       fmt::format("{} columns (expected {} like the first line)", row.size(), cols));
    values.insert(values.end(), row.begin(), row.end());
  }
  if (in.bad()) throw IoError(fmt::format("{}: read error", path.string()));
  if (values.empty())
    throw ParseError(path.string(), {0, -1}, "no numeric rows (expected one frame per line)");
  const Eigen::Index rows = static_cast<Eigen::Index>(values.size()) / cols;
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      values.data(), rows, cols);
}

}  // namespace kinemo::dtw
