#include "kinemo/io/openpose.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include <nlohmann/json.hpp>

#include "io_internal.h"
#include "kinemo/io/text.h"

namespace kinemo::io {
namespace {

using internal::kNaN;
namespace fs = std::filesystem;

// BODY_25 vs BODY_25B: median over people of |k8 - (k9 + k12) / 2| / |k9 - k12|. In BODY_25
// (k8 MidHip, k9 RHip, k12 LHip) it is close to 0; in BODY_25B (k8 RElbow, k9 LWrist, k12
// RHip) it is of the order of 1. Threshold halfway-ish, generous to detector noise.
constexpr double kMidHipRatioThreshold = 0.25;

// Files larger than this are not single OpenPose frames (a frame with 100 people is ~40 kB).
constexpr std::size_t kMaxOpenPoseFrameBytes = 64 << 20;

bool NaturalLess(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      auto na = a.substr(i, ie - i), nb = b.substr(j, je - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

struct BoxStats {
  double area = 0.0;
  double mean_confidence = 0.0;
  int visible = 0;
};

BoxStats Stats(const Eigen::Matrix3Xd& k) {
  BoxStats s;
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  double sum = 0.0;
  for (int i = 0; i < k.cols(); ++i) {
    sum += k(2, i);
    if (k(2, i) <= 0.0) continue;
    ++s.visible;
    lo = lo.cwiseMin(k.col(i).head<2>());
    hi = hi.cwiseMax(k.col(i).head<2>());
  }
  if (s.visible >= 2) s.area = (hi - lo).prod();
  s.mean_confidence = k.cols() ? sum / k.cols() : 0.0;
  return s;
}

}  // namespace

bool LooksLikeOpenPoseJson(std::string_view head) {
  return head.find("\"people\"") != std::string_view::npos;
}

std::vector<OpenPosePerson> ParseOpenPoseFrame(std::string_view text, const std::string& source_name) {
  using nlohmann::json;
  json root = internal::ParseJsonOrThrow(text, source_name);
  auto fail = [&](const std::string& what) { throw ParseError(source_name, {}, what); };
  if (!root.is_object() || !root.contains("people") || !root["people"].is_array())
    fail("expected an OpenPose frame {\"people\": [{\"pose_keypoints_2d\": [...]}]}");
  std::vector<OpenPosePerson> people;
  const json& list = root["people"];
  for (std::size_t p = 0; p < list.size(); ++p) {
    const json& person = list[p];
    if (!person.is_object() || !person.contains("pose_keypoints_2d") ||
        !person["pose_keypoints_2d"].is_array())
      fail(fmt::format("people[{}] has no \"pose_keypoints_2d\" array", p));
    const json& values = person["pose_keypoints_2d"];
    if (values.empty() || values.size() % 3 != 0)
      fail(fmt::format("people[{}].pose_keypoints_2d has {} values, expected 3 per keypoint (x, y, c)",
                       p, values.size()));
    OpenPosePerson out;
    out.keypoints.resize(3, static_cast<Eigen::Index>(values.size() / 3));
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (!values[i].is_number())
        fail(fmt::format("people[{}].pose_keypoints_2d[{}] is not a number", p, i));
      const double v = values[i].get<double>();
      if (!std::isfinite(v) || std::abs(v) > internal::kMaxCoordinateMagnitudeM)
        fail(fmt::format("people[{}].pose_keypoints_2d[{}] = {} is not a plausible value", p, i, v));
      out.keypoints(static_cast<Eigen::Index>(i % 3), static_cast<Eigen::Index>(i / 3)) = v;
    }
    for (int k = 0; k < out.keypoints.cols(); ++k)
      if (out.keypoints(2, k) < 0.0 || out.keypoints(2, k) > 1.0)
        fail(fmt::format("people[{}] keypoint {}: confidence {} is not in [0, 1]", p, k,
                         out.keypoints(2, k)));
    people.push_back(std::move(out));
  }
  return people;
}

LayoutPtr GuessOpenPoseLayout(int keypoint_count, const std::vector<const OpenPosePerson*>& people) {
  if (keypoint_count == 18) return GetLayout("coco18");
  if (keypoint_count == 17) return GetLayout("coco17");
  if (keypoint_count != 25)
    throw InvalidArgument(fmt::format(
        "{} keypoints per person match no OpenPose model (18 COCO, 25 BODY_25/BODY_25B); pass "
        "--layout",
        keypoint_count));
  std::vector<double> ratios;
  for (const OpenPosePerson* p : people) {
    const auto& k = p->keypoints;
    if (k(2, 8) <= 0.0 || k(2, 9) <= 0.0 || k(2, 12) <= 0.0) continue;
    const double width = (k.col(9).head<2>() - k.col(12).head<2>()).norm();
    if (width <= 0.0) continue;
    ratios.push_back((k.col(8).head<2>() - 0.5 * (k.col(9).head<2>() + k.col(12).head<2>())).norm() /
                     width);
  }
  if (ratios.empty()) return GetLayout("openpose_body25");  // OpenPose's default model
  std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
  return GetLayout(ratios[ratios.size() / 2] < kMidHipRatioThreshold ? "openpose_body25"
                                                                     : "openpose_body25b");
}

int ChoosePerson(const std::vector<OpenPosePerson>& people, PersonSelection selection,
                 const Eigen::Matrix3Xd& previous) {
  if (people.empty()) return -1;
  if (selection == PersonSelection::kTracked && previous.cols() > 0) {
    int best = -1;
    double best_distance = 0.0;
    for (std::size_t i = 0; i < people.size(); ++i) {
      const auto& k = people[i].keypoints;
      if (k.cols() != previous.cols()) continue;
      double sum = 0.0;
      int count = 0;
      for (int j = 0; j < k.cols(); ++j)
        if (k(2, j) > 0.0 && previous(2, j) > 0.0) {
          sum += (k.col(j).head<2>() - previous.col(j).head<2>()).norm();
          ++count;
        }
      if (count == 0) continue;
      const double distance = sum / count;
      if (best < 0 || distance < best_distance) {
        best = static_cast<int>(i);
        best_distance = distance;
      }
    }
    if (best >= 0) return best;
    // Nobody shares a visible keypoint with the previous choice: fall back to the largest.
  }
  int best = 0;
  for (std::size_t i = 1; i < people.size(); ++i) {
    const auto a = Stats(people[i].keypoints), b = Stats(people[best].keypoints);
    const bool better = selection == PersonSelection::kMostConfident
                            ? a.mean_confidence > b.mean_confidence
                            : a.area > b.area;
    if (better) best = static_cast<int>(i);
  }
  return best;
}

Motion ParseOpenPoseFrames(const std::vector<OpenPoseFrameText>& frames,
                           const std::string& source_name, const ReadOptions& options) {
  if (frames.empty()) throw ParseError(source_name, {}, "no OpenPose frames (no *.json files)");
  std::vector<std::vector<OpenPosePerson>> parsed;
  parsed.reserve(frames.size());
  int keypoints = 0;
  std::vector<const OpenPosePerson*> everyone;
  for (const auto& f : frames) {
    parsed.push_back(ParseOpenPoseFrame(f.text, f.name));
    for (const auto& p : parsed.back()) {
      const int k = static_cast<int>(p.keypoints.cols());
      if (keypoints == 0) keypoints = k;
      if (k != keypoints)
        throw ParseError(f.name, {},
                         fmt::format("a person has {} keypoints, earlier people had {}", k, keypoints));
    }
  }
  for (const auto& people : parsed)
    for (const auto& p : people) everyone.push_back(&p);
  if (keypoints == 0) throw ParseError(source_name, {}, "no person in any frame");
  LayoutPtr layout = options.layout;
  if (layout) {
    if (layout->num_joints() != keypoints)
      throw InvalidArgument(fmt::format("{}: people have {} keypoints, layout '{}' has {} joints",
                                        source_name, keypoints, layout->id(), layout->num_joints()));
  } else {
    layout = GuessOpenPoseLayout(keypoints, everyone);
  }
  Motion motion(layout, internal::ChooseRate(options, 0.0, internal::kAssumedVideoRateHz, nullptr));
  if (options.rate_hz <= 0.0) motion.metadata.extra["rate_assumed"] = "true";
  motion.metadata.source_file = source_name;
  motion.metadata.source_format = "openpose";
  motion.metadata.extra["person_selection"] = std::string(ToString(options.person));
  internal::MarkImageSpace(&motion.metadata, 2, internal::kImagePixels);
  std::size_t max_people = 0;
  Eigen::Matrix3Xd previous;
  Motion::Frame positions(3, keypoints);
  Eigen::VectorXd confidences(keypoints);
  motion.Reserve(static_cast<int>(parsed.size()));
  for (const auto& people : parsed) {
    max_people = std::max(max_people, people.size());
    const int chosen = ChoosePerson(people, options.person, previous);
    if (chosen < 0) {
      positions.setConstant(kNaN);
      confidences.setZero();
    } else {
      const auto& k = people[chosen].keypoints;
      positions.topRows<2>() = k.topRows<2>();
      positions.row(2).setZero();
      confidences = k.row(2).transpose();
      previous = k;
    }
    motion.AppendFrame(positions, confidences);
  }
  motion.metadata.extra["max_people_per_frame"] = std::to_string(max_people);
  return motion;
}

Motion ReadOpenPose(const fs::path& path, const ReadOptions& options) {
  std::vector<OpenPoseFrameText> frames;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(path, ec)) {
      if (!entry.is_regular_file()) continue;
      std::string name = entry.path().filename().string();
      std::string lower = name;
      std::transform(lower.begin(), lower.end(), lower.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (lower.ends_with(".json")) names.push_back(name);
    }
    if (ec) throw IoError(fmt::format("cannot list directory {}: {}", path.string(), ec.message()));
    std::sort(names.begin(), names.end(), NaturalLess);
    for (const auto& name : names) {
      const fs::path file = path / name;
      const auto size = fs::file_size(file, ec);
      if (!ec && size > kMaxOpenPoseFrameBytes)
        throw IoError(fmt::format("{}: {} bytes is too large for an OpenPose frame", file.string(), size));
      frames.push_back({file.string(), ReadFileBytes(file)});
    }
  } else {
    frames.push_back({path.string(), ReadFileBytes(path)});
  }
  return ParseOpenPoseFrames(frames, path.string(), options);
}

}  // namespace kinemo::io
