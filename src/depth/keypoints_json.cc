#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibration_json.h"
#include "kinemo/core/error.h"
#include "kinemo/depth/keypoints.h"

namespace kinemo::depth {
namespace {

double BoundingBoxArea(const Keypoints2D& k) {
  double min_x = std::numeric_limits<double>::infinity(), max_x = -min_x;
  double min_y = min_x, max_y = -min_x;
  int n = 0;
  for (int j = 0; j < k.num_joints(); ++j) {
    if (k.confidences[j] <= 0.0) continue;
    min_x = std::min(min_x, k.pixels(0, j));
    max_x = std::max(max_x, k.pixels(0, j));
    min_y = std::min(min_y, k.pixels(1, j));
    max_y = std::max(max_y, k.pixels(1, j));
    ++n;
  }
  return n < 2 ? 0.0 : (max_x - min_x) * (max_y - min_y);
}

double MeanConfidence(const Keypoints2D& k) {
  return k.num_joints() == 0 ? 0.0 : k.confidences.mean();
}

// Mean pixel distance over joints detected in both, infinity when none are shared.
double TrackingDistance(const Keypoints2D& a, const Keypoints2D& b) {
  double sum = 0.0;
  int n = 0;
  for (int j = 0; j < std::min(a.num_joints(), b.num_joints()); ++j) {
    if (a.confidences[j] <= 0.0 || b.confidences[j] <= 0.0) continue;
    sum += (a.pixels.col(j) - b.pixels.col(j)).norm();
    ++n;
  }
  return n == 0 ? std::numeric_limits<double>::infinity() : sum / n;
}

}  // namespace

Keypoints2D ParseOpenPoseKeypoints(const std::string& json_text, const std::string& source_name,
                                   int num_joints, io::PersonSelection selection,
                                   const Keypoints2D* previous) {
  const nlohmann::json root = internal::ParseJsonText(json_text, source_name);
  if (!root.is_object() || !root.contains("people") || !root["people"].is_array())
    throw ParseError(source_name, FileLocation{},
                     "expected an OpenPose keypoint file: an object with a \"people\" array");
  std::vector<Keypoints2D> people;
  for (std::size_t p = 0; p < root["people"].size(); ++p) {
    const auto& person = root["people"][p];
    const auto it = person.find("pose_keypoints_2d");
    if (it == person.end() || !it->is_array())
      throw ParseError(source_name, FileLocation{},
                       fmt::format("people[{}]: missing the \"pose_keypoints_2d\" array", p));
    if (it->size() != static_cast<std::size_t>(3 * num_joints))
      throw ParseError(source_name, FileLocation{},
                       fmt::format("people[{}].pose_keypoints_2d: expected 3 x {} = {} values (x, y, "
                                   "confidence per joint of the layout), got {}",
                                   p, num_joints, 3 * num_joints, it->size()));
    Keypoints2D k = Keypoints2D::Undetected(num_joints);
    for (int j = 0; j < num_joints; ++j) {
      double v[3];
      for (int c = 0; c < 3; ++c) {
        const auto& value = (*it)[3 * j + c];
        if (!value.is_number() || !std::isfinite(value.get<double>()))
          throw ParseError(source_name, FileLocation{},
                           fmt::format("people[{}].pose_keypoints_2d[{}]: expected a finite number, got {}",
                                       p, 3 * j + c, value.dump()));
        v[c] = value.get<double>();
      }
      if (v[2] < 0.0 || v[2] > 1.0)
        throw ParseError(source_name, FileLocation{},
                         fmt::format("people[{}]: joint {} confidence {} is outside [0, 1]", p, j, v[2]));
      k.pixels.col(j) << v[0], v[1];
      k.confidences[j] = v[2];
    }
    people.push_back(std::move(k));
  }
  if (people.empty()) return Keypoints2D::Undetected(num_joints);
  std::size_t best = 0;
  auto pick_max = [&](auto score) {
    double best_score = -std::numeric_limits<double>::infinity();
    for (std::size_t p = 0; p < people.size(); ++p)
      if (const double s = score(people[p]); s > best_score) best_score = s, best = p;
  };
  switch (selection) {
    case io::PersonSelection::kLargest:
      pick_max(BoundingBoxArea);
      break;
    case io::PersonSelection::kMostConfident:
      pick_max(MeanConfidence);
      break;
    case io::PersonSelection::kTracked: {
      double best_distance = std::numeric_limits<double>::infinity();
      if (previous)
        for (std::size_t p = 0; p < people.size(); ++p)
          if (const double d = TrackingDistance(people[p], *previous); d < best_distance)
            best_distance = d, best = p;
      if (!std::isfinite(best_distance)) pick_max(BoundingBoxArea);
      break;
    }
  }
  return people[best];
}

std::string OpenPoseKeypointsJson(const Keypoints2D& keypoints) {
  nlohmann::json values = nlohmann::json::array();
  for (int j = 0; j < keypoints.num_joints(); ++j) {
    const bool detected = keypoints.confidences[j] > 0.0;
    // Rounded to 1/1000 px: far below any detector's error, keeps files small.
    auto round3 = [](double x) { return std::round(x * 1000.0) / 1000.0; };
    values.push_back(detected ? round3(keypoints.pixels(0, j)) : 0.0);
    values.push_back(detected ? round3(keypoints.pixels(1, j)) : 0.0);
    values.push_back(round3(keypoints.confidences[j]));
  }
  nlohmann::json root = {{"version", 1.3},
                         {"people", nlohmann::json::array({{{"person_id", {-1}},
                                                            {"pose_keypoints_2d", values}}})}};
  return root.dump();
}

}  // namespace kinemo::depth
