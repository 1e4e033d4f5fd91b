// Camera model of the depth pipeline (METHOD.md step 1-2): a pinhole camera with
// Brown-Conrady lens distortion, rigid transforms between sensors and the world, and the
// calibration a recording carries (docs/DEPTH.md, docs/FORMATS.md "kinemo recording").
//
// Axes: OpenCV camera axes, x right, y down, z forward (the optical axis); depth is the z
// coordinate in metres, not the distance along the ray. Pixel (0, 0) is the centre of the
// top-left pixel, as in OpenCV.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace kinemo::depth {

// Brown-Conrady distortion in OpenCV's order and meaning (k1, k2, p1, p2, k3): radial
// terms k1 r^2 + k2 r^4 + k3 r^6 and tangential (decentering) terms p1, p2, applied to
// normalised image coordinates (Brown 1966, "Decentering distortion of lenses";
// OpenCV calib3d documentation of projectPoints).
struct BrownConradyDistortion {
  double k1 = 0.0;
  double k2 = 0.0;
  double p1 = 0.0;
  double p2 = 0.0;
  double k3 = 0.0;

  bool IsZero() const { return k1 == 0.0 && k2 == 0.0 && p1 == 0.0 && p2 == 0.0 && k3 == 0.0; }
};

// A rigid transform b_T_a: maps points given in frame a to frame b, p_b = R p_a + t.
struct RigidTransform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const {
    return rotation * point + translation_m;
  }
  // c_T_a = c_T_b * b_T_a.
  RigidTransform operator*(const RigidTransform& other) const {
    return {rotation * other.rotation, rotation * other.translation_m + translation_m};
  }
  RigidTransform Inverse() const {
    return {rotation.transpose(), -(rotation.transpose() * translation_m)};
  }
  // Throws InvalidArgument naming `what` when the rotation is not orthonormal with
  // determinant +1 (tolerance kRotationTolerance) or a value is not finite.
  void Validate(const std::string& what) const;

  // Orthonormality tolerance for rotations read from files: calibration tools write
  // rotations with 6-9 significant digits, so 1e-5 accepts them and rejects a typo.
  static constexpr double kRotationTolerance = 1e-5;
};

// A calibrated pinhole camera with distortion. Immutable after construction; cheap to copy.
class PinholeCamera {
 public:
  PinholeCamera() = default;
  // Throws InvalidArgument when width/height are not positive, a focal length is not
  // positive or any value is not finite.
  PinholeCamera(int width, int height, double fx, double fy, double cx, double cy,
                BrownConradyDistortion distortion = {});

  int width() const { return width_; }
  int height() const { return height_; }
  double fx() const { return fx_; }
  double fy() const { return fy_; }
  double cx() const { return cx_; }
  double cy() const { return cy_; }
  const BrownConradyDistortion& distortion() const { return distortion_; }
  bool valid() const { return width_ > 0; }

  // Normalised undistorted coordinates (x/z, y/z) -> distorted normalised coordinates.
  // `jacobian` (optional): d(distorted)/d(normalised), 2x2.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized, Eigen::Matrix2d* jacobian = nullptr) const;
  // Inverse of Distort by Gauss-Newton on the distortion model (converges to 1e-12 in a few
  // iterations over the image for real lenses; OpenCV's undistortPoints uses a fixed-point
  // iteration that is less exact at the image corners).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted) const;

  // Projects a point in camera coordinates (metres) to a pixel. nullopt when the point is
  // not in front of the camera (z <= kMinDepthM). `jacobian` (optional): d(u, v)/d(point).
  // The pixel may lie outside the image; check with Contains.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_camera,
                                         Eigen::Matrix<double, 2, 3>* jacobian = nullptr) const;
  // The point at depth `depth_m` (its z coordinate) that projects to `pixel`.
  Eigen::Vector3d BackProject(const Eigen::Vector2d& pixel, double depth_m) const;
  // The viewing ray through `pixel` as (x/z, y/z, 1).
  Eigen::Vector3d Ray(const Eigen::Vector2d& pixel) const;
  // True when the pixel centre lies inside the image (with `margin_px` to spare).
  bool Contains(const Eigen::Vector2d& pixel, double margin_px = 0.0) const;

  // The same camera for an image resized by `scale` (e.g. 0.5 for half resolution).
  PinholeCamera Scaled(double scale) const;

  // Smallest depth Project accepts: 1 mm, far below any depth sensor's minimum range
  // (~0.4 m for structured light), so only points at or behind the camera are refused.
  static constexpr double kMinDepthM = 1e-3;

 private:
  int width_ = 0;
  int height_ = 0;
  double fx_ = 0.0, fy_ = 0.0, cx_ = 0.0, cy_ = 0.0;
  BrownConradyDistortion distortion_;
};

// Everything a recording needs to turn pixels and depths into world points.
struct CameraCalibration {
  PinholeCamera depth_camera;
  // Absent: keypoints are in depth-image pixels and there is no colour stream.
  std::optional<PinholeCamera> color_camera;
  // color_T_depth: maps depth-camera points into the colour camera (identity if absent).
  RigidTransform depth_to_color;
  // world_T_depth: the depth camera's pose in the motion's world frame.
  RigidTransform camera_to_world;

  // The camera the 2D keypoints are given in: the colour camera when present.
  const PinholeCamera& keypoint_camera() const {
    return color_camera ? *color_camera : depth_camera;
  }
  // world_T_keypoint_camera.
  RigidTransform keypoint_camera_to_world() const {
    return color_camera ? camera_to_world * depth_to_color.Inverse() : camera_to_world;
  }
};

// Parses the calibration keys of recording.json ("depth_camera", "color_camera",
// "depth_to_color", "camera_to_world"; docs/FORMATS.md) from a JSON text. Throws
// ParseError naming `source_name` and the offending key.
CameraCalibration ParseCalibrationJson(const std::string& json_text, const std::string& source_name);
// The same keys as a JSON object text (pretty-printed), for writing recording.json.
std::string CalibrationToJson(const CameraCalibration& calibration);

// One camera from an OpenCV calibration file (cv::FileStorage YAML/XML as written by
// OpenCV's calibration sample, or the ROS camera_info YAML): keys "camera_matrix" (or
// "cameraMatrix", "K"), "distortion_coefficients" (or "dist_coeffs", "distCoeffs", "D"),
// "image_width"/"image_height" (or "width"/"height"). Extrinsics "R" (3x3) and "T" (3, unit `translation_scale_to_m`)
// come back in `extrinsics` when present. Throws IoError / ParseError with the file and key.
struct OpenCvCalibration {
  PinholeCamera camera;
  std::optional<RigidTransform> extrinsics;
};
OpenCvCalibration LoadOpenCvCalibration(const std::string& path, double translation_scale_to_m = 1.0);

}  // namespace kinemo::depth
