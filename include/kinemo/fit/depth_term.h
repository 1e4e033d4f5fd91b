// The depth term E_d of the skeleton fit (METHOD.md step 3, paper eq. 4): the fitted
// joint's depth along the camera axis against the depth image at the joint's pixel.
//
// The fit module only defines this interface; the camera side (intrinsics, extrinsics,
// depth-image sampling) lives in the depth module, which implements it. The per-frame fit
// (kinemo/fit/fitter.h) takes an optional `const DepthObservation*` per frame; E_d is on
// exactly when one is given.
#pragma once

#include <optional>

#include <Eigen/Core>

namespace kinemo::fit {

// A depth image and the camera that took it, for the depth term E_d (paper eq. 4).
// Implementations must be safe to call concurrently from several threads (const methods,
// no hidden mutable state) and must not throw: an unusable point is reported by `false`
// or `std::nullopt`.
class DepthObservation {
 public:
  virtual ~DepthObservation() = default;
  // Projects a world point (metres) into the depth image; false when behind the camera or
  // outside the image. `depth_m`: the point's depth along the camera z axis. `jacobian`
  // (optional, may be null): d(u, v, depth_m)/d(world_point), 3x3 (rows u, v, depth_m;
  // u, v in pixels).
  virtual bool Project(const Eigen::Vector3d& world_point, Eigen::Vector2d* pixel,
                       double* depth_m, Eigen::Matrix3d* jacobian) const = 0;
  // Measured depth (metres along z) at a pixel, robustly sampled; nullopt when none.
  virtual std::optional<double> MeasuredDepth(const Eigen::Vector2d& pixel) const = 0;
};

}  // namespace kinemo::fit
