// Shared helpers for the fit tests: random models, synthetic observations, a pinhole
// DepthObservation.
#pragma once

#include <functional>
#include <memory>
#include <random>

#include "kinemo/fit/fitter.h"
#include "kinemo/fit/kinematic_model.h"

namespace kinemo::fit::testing {

// Tolerances in one place (Sophus style).
inline constexpr double kFkTolerance = 1e-12;         // metres, two FK routes
inline constexpr double kJacobianTolerance = 1e-6;    // central differences, step 1e-6
inline constexpr double kFiniteDifferenceStep = 1e-6;

// A random tree layout rooted at "pelvis" with `num_joints` joints.
LayoutPtr RandomLayout(int num_joints, std::mt19937_64* rng);
// A model on `layout` with random bone lengths (0.05-0.5 m) and random rest directions.
KinematicModel RandomModel(LayoutPtr layout, std::mt19937_64* rng);
// A random pose: angles uniform in +-1 rad, random root rotation and translation.
Pose RandomPose(const KinematicModel& model, std::mt19937_64* rng);
// A plausible pose: angles uniform within `fraction` of each anatomical range (0 for
// angles without one), root yaw `yaw_rad`, root at (0, 1, 3).
Pose PlausiblePose(const KinematicModel& model, double fraction, double yaw_rad,
                   std::mt19937_64* rng);
// Joint positions of a pose.
Eigen::Matrix3Xd Positions(const KinematicModel& model, const Pose& pose);
// A model of the core-16 skeleton with adult proportions (metres).
std::shared_ptr<const KinematicModel> AdultCoreModel();

// A pinhole depth camera at the origin looking along +z, with a depth image rendered by a
// callback (the "measured surface").
class PinholeDepth : public DepthObservation {
 public:
  PinholeDepth(std::function<std::optional<double>(const Eigen::Vector2d&)> measured,
               double focal_px = 500, double cx = 320, double cy = 240)
      : measured_(std::move(measured)), f_(focal_px), cx_(cx), cy_(cy) {}
  bool Project(const Eigen::Vector3d& p, Eigen::Vector2d* pixel, double* depth_m,
               Eigen::Matrix3d* jacobian) const override;
  std::optional<double> MeasuredDepth(const Eigen::Vector2d& pixel) const override {
    return measured_(pixel);
  }
  // Back-projection of a pixel at a depth (for rendering the measured surface).
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel, double depth) const;

 private:
  std::function<std::optional<double>(const Eigen::Vector2d&)> measured_;
  double f_, cx_, cy_;
};

}  // namespace kinemo::fit::testing
