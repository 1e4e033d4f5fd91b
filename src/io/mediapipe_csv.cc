#include "kinemo/io/mediapipe_csv.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;

struct LandmarkColumns {
  int joint = -1;
  int column[4] = {-1, -1, -1, -1};  // x y z v
};

}  // namespace

bool LooksLikeMediaPipeCsvHeader(std::string_view header_line) {
  const auto fields = SplitFields(Trim(header_line), ",", false);
  if (fields.size() < 4) return false;
  const LayoutPtr mp = GetLayout("mediapipe33");
  int landmark_columns = 0;
  for (auto f : fields) {
    const std::string h = internal::AsciiLower(Trim(f));
    if (h.size() > 2 && h[h.size() - 2] == '_' && mp->FindJoint(h.substr(0, h.size() - 2)))
      ++landmark_columns;
  }
  return landmark_columns >= 4 && landmark_columns + 1 >= static_cast<int>(fields.size());
}

Motion ParseMediaPipeCsv(std::string_view text, const std::string& source_name,
                         const ReadOptions& options) {
  internal::RequireLayout(options, "mediapipe33", source_name, "MediaPipe landmark CSV");
  const LayoutPtr layout = GetLayout("mediapipe33");
  const auto lines = SplitLines(text);
  if (lines.empty() || Trim(lines[0]).empty())
    throw ParseError(source_name, {1, -1},
                     "empty file, expected a header 'label,<landmark>_x,<landmark>_y,...'");
  const auto header = SplitFields(lines[0], ",", false);
  int label_column = -1;
  std::vector<LandmarkColumns> landmarks;
  for (std::size_t i = 0; i < header.size(); ++i) {
    const std::string h = internal::AsciiLower(Trim(header[i]));
    if (h == "label") {
      label_column = static_cast<int>(i);
      continue;
    }
    const char axis = h.size() > 2 && h[h.size() - 2] == '_' ? h.back() : '\0';
    const auto slot = std::string_view("xyzv").find(axis);
    const auto joint = axis ? layout->FindJoint(h.substr(0, h.size() - 2)) : std::nullopt;
    if (slot == std::string_view::npos || !joint)
      throw ParseError(source_name, {1, -1},
                       fmt::format("column {} '{}': expected 'label' or <landmark>_x/_y/_z/_v with "
                                   "a MediaPipe Pose landmark name",
                                   i + 1, Trim(header[i])));
    auto it = std::find_if(landmarks.begin(), landmarks.end(),
                           [&](const auto& l) { return l.joint == *joint; });
    if (it == landmarks.end()) {
      landmarks.push_back({*joint});
      it = landmarks.end() - 1;
    }
    if (it->column[slot] >= 0)
      throw ParseError(source_name, {1, -1}, fmt::format("column '{}' repeated", Trim(header[i])));
    it->column[slot] = static_cast<int>(i);
  }
  for (const auto& l : landmarks)
    for (int a = 0; a < 3; ++a)
      if (l.column[a] < 0)
        throw ParseError(source_name, {1, -1},
                         fmt::format("landmark '{}' lacks its _{} column", layout->joint_name(l.joint),
                                     "xyz"[a]));
  if (landmarks.empty()) throw ParseError(source_name, {1, -1}, "no landmark columns");

  Motion motion(layout, internal::ChooseRate(options, 0.0, internal::kAssumedVideoRateHz, nullptr));
  if (options.rate_hz <= 0.0) motion.metadata.extra["rate_assumed"] = "true";
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "mediapipe_csv";
  internal::MarkImageSpace(&motion.metadata, 3, internal::kImageNormalised);
  const int n = layout->num_joints();
  Motion::Frame positions(3, n);
  Eigen::VectorXd confidences(n);
  std::vector<std::string> labels;
  for (std::size_t li = 1; li < lines.size(); ++li) {
    if (Trim(lines[li]).empty()) continue;
    const auto line_no = static_cast<std::int64_t>(li + 1);
    const auto fields = SplitFields(lines[li], ",", false);
    if (fields.size() != header.size())
      throw ParseError(source_name, {line_no, -1},
                       fmt::format("{} fields, the header has {}", fields.size(), header.size()));
    positions.setConstant(kNaN);
    confidences.setZero();
    for (const auto& l : landmarks) {
      double v[4] = {0, 0, 0, 1.0};
      for (int a = 0; a < 4; ++a) {
        if (l.column[a] < 0) continue;
        const auto f = Trim(fields[l.column[a]]);
        if (!ParseDouble(f, &v[a], false) || std::abs(v[a]) > internal::kMaxCoordinateMagnitudeM)
          throw ParseError(source_name, {line_no, -1},
                           fmt::format("column '{}': '{}' is not a finite number",
                                       Trim(header[l.column[a]]), f));
      }
      if (v[3] < 0.0 || v[3] > 1.0)
        throw ParseError(source_name, {line_no, -1},
                         fmt::format("column '{}': visibility {} is not in [0, 1]",
                                     Trim(header[l.column[3]]), v[3]));
      positions.col(l.joint) = Eigen::Vector3d(v[0], v[1], v[2]);
      confidences[l.joint] = v[3];
    }
    motion.AppendFrame(positions, confidences);
    if (label_column >= 0) labels.emplace_back(Trim(fields[label_column]));
  }
  if (motion.empty()) throw ParseError(source_name, {}, "no frames (header only)");
  motion.metadata.frame_labels = std::move(labels);
  return motion;
}

}  // namespace kinemo::io
