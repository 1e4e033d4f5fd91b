// 2D keypoints of one person in one image, and OpenPose's per-frame JSON
// (`<name>_keypoints.json`: {"version", "people": [{"pose_keypoints_2d": [x, y, c, ...]}]}).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "kinemo/io/motion_io.h"

namespace kinemo::depth {

struct Keypoints2D {
  Eigen::Matrix2Xd pixels;       // 2 x joints, pixel coordinates (OpenCV convention)
  Eigen::VectorXd confidences;   // joints; 0 = not detected (its pixel is meaningless)

  int num_joints() const { return static_cast<int>(confidences.size()); }
  static Keypoints2D Undetected(int num_joints) {
    return {Eigen::Matrix2Xd::Zero(2, num_joints), Eigen::VectorXd::Zero(num_joints)};
  }
};

// Parses one OpenPose keypoint file and picks one person: `selection` as in io (largest
// bounding box, most confident, or tracked = nearest to `previous`, falling back to the
// largest when there is no previous detection). A file with no people gives all joints
// undetected. Throws ParseError when the JSON is malformed or a person has a number of
// values other than 3 x `num_joints`.
Keypoints2D ParseOpenPoseKeypoints(const std::string& json_text, const std::string& source_name,
                                   int num_joints, io::PersonSelection selection,
                                   const Keypoints2D* previous = nullptr);
// One person as an OpenPose keypoint file (version 1.3 layout, "pose_keypoints_2d").
std::string OpenPoseKeypointsJson(const Keypoints2D& keypoints);

}  // namespace kinemo::depth
