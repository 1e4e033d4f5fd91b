// The depth module's implementation of the fit's depth term input (fit::DepthObservation,
// paper eq. 4 E_d): a depth image plus the camera that took it and its pose in the world.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "kinemo/depth/camera.h"
#include "kinemo/depth/depth_image.h"
#include "kinemo/fit/depth_term.h"

namespace kinemo::depth {

struct DepthObservationOptions {
  // Half-size of the square sampled around the pixel: 2 -> 5 x 5 pixels, enough for a
  // median under structured-light noise, small enough to stay on a wrist at 4 m (~10 px).
  int window_px = 2;
  // Split of front-most surface vs background, as LiftOptions::cluster_gap_*.
  double cluster_gap_base_m = 0.05;
  double cluster_gap_per_m2 = 0.006;
  // Added to the measured surface depth. 0 (default): the depth image's own value, the
  // surface; the fitter's FitOptions::depth_surface_offset_m models the skin-to-joint-centre
  // distance, so setting both would count it twice.
  double centre_offset_m = 0.0;

  bool IsValid(std::string* error) const;
};

class DepthImageObservation final : public fit::DepthObservation {
 public:
  // `world_T_camera`: the depth camera's pose (CameraCalibration::camera_to_world). The
  // image must match the camera's size. Throws InvalidArgument otherwise.
  DepthImageObservation(PinholeCamera camera, const RigidTransform& world_T_camera,
                        std::shared_ptr<const DepthImage> image, DepthObservationOptions options = {});

  bool Project(const Eigen::Vector3d& world_point, Eigen::Vector2d* pixel, double* depth_m,
               Eigen::Matrix3d* jacobian) const override;
  // The median of the front-most depth cluster in the window, plus centre_offset_m.
  std::optional<double> MeasuredDepth(const Eigen::Vector2d& pixel) const override;

  const PinholeCamera& camera() const { return camera_; }
  const DepthImage& image() const { return *image_; }

 private:
  PinholeCamera camera_;
  RigidTransform camera_T_world_;
  std::shared_ptr<const DepthImage> image_;
  DepthObservationOptions options_;
};

}  // namespace kinemo::depth
