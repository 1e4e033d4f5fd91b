#include "kinemo/depth/camera.h"

#include <cmath>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::depth {
namespace {

// Gauss-Newton on Distort converges quadratically; 20 iterations is far more than the 3-6
// that real lenses need and bounds the work for pathological coefficients.
constexpr int kUndistortMaxIterations = 20;
constexpr double kUndistortTolerance = 1e-14;

bool AllFinite(std::initializer_list<double> values) {
  for (double v : values)
    if (!std::isfinite(v)) return false;
  return true;
}

}  // namespace

void RigidTransform::Validate(const std::string& what) const {
  if (!rotation.allFinite() || !translation_m.allFinite())
    throw InvalidArgument(fmt::format("{}: rotation and translation must be finite numbers", what));
  const double orthonormality =
      (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthonormality > kRotationTolerance || std::abs(rotation.determinant() - 1.0) > kRotationTolerance)
    throw InvalidArgument(fmt::format(
        "{}: rotation is not a proper rotation matrix (|R^T R - I| = {:.3g}, det = {:.6f}; "
        "expected orthonormal with determinant +1)",
        what, orthonormality, rotation.determinant()));
}

PinholeCamera::PinholeCamera(int width, int height, double fx, double fy, double cx, double cy,
                             BrownConradyDistortion distortion)
    : width_(width), height_(height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), distortion_(distortion) {
  if (width <= 0 || height <= 0)
    throw InvalidArgument(fmt::format("camera: image size {}x{} must be positive", width, height));
  if (!AllFinite({fx, fy, cx, cy}) || fx <= 0.0 || fy <= 0.0)
    throw InvalidArgument(fmt::format(
        "camera: focal lengths must be positive and all intrinsics finite (fx={}, fy={}, cx={}, cy={})",
        fx, fy, cx, cy));
  const auto& d = distortion;
  if (!AllFinite({d.k1, d.k2, d.p1, d.p2, d.k3}))
    throw InvalidArgument("camera: distortion coefficients must be finite");
}

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& n, Eigen::Matrix2d* jacobian) const {
  const auto& d = distortion_;
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const Eigen::Vector2d distorted(x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
                                  y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y);
  if (jacobian) {
    // d(radial)/d(r2); d(r2)/dx = 2x.
    const double dradial = d.k1 + r2 * (2.0 * d.k2 + 3.0 * d.k3 * r2);
    (*jacobian)(0, 0) = radial + 2.0 * x * x * dradial + 2.0 * d.p1 * y + 6.0 * d.p2 * x;
    (*jacobian)(0, 1) = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
    (*jacobian)(1, 0) = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
    (*jacobian)(1, 1) = radial + 2.0 * y * y * dradial + 6.0 * d.p1 * y + 2.0 * d.p2 * x;
  }
  return distorted;
}

Eigen::Vector2d PinholeCamera::Undistort(const Eigen::Vector2d& distorted) const {
  if (distortion_.IsZero()) return distorted;
  Eigen::Vector2d n = distorted;
  for (int i = 0; i < kUndistortMaxIterations; ++i) {
    Eigen::Matrix2d jacobian;
    const Eigen::Vector2d residual = Distort(n, &jacobian) - distorted;
    if (residual.squaredNorm() < kUndistortTolerance * kUndistortTolerance) break;
    const double det = jacobian.determinant();
    if (!(std::abs(det) > 1e-12)) break;  // fold of the model; keep the last estimate
    n -= jacobian.inverse() * residual;
  }
  return n;
}

std::optional<Eigen::Vector2d> PinholeCamera::Project(const Eigen::Vector3d& p,
                                                      Eigen::Matrix<double, 2, 3>* jacobian) const {
  if (!(p.z() > kMinDepthM) || !p.allFinite()) return std::nullopt;
  const double inv_z = 1.0 / p.z();
  const Eigen::Vector2d n(p.x() * inv_z, p.y() * inv_z);
  Eigen::Matrix2d distortion_jacobian;
  const Eigen::Vector2d nd = Distort(n, jacobian ? &distortion_jacobian : nullptr);
  if (jacobian) {
    Eigen::Matrix<double, 2, 3> dn_dp;
    dn_dp << inv_z, 0.0, -n.x() * inv_z, 0.0, inv_z, -n.y() * inv_z;
    Eigen::Matrix<double, 2, 3> j = distortion_jacobian * dn_dp;
    j.row(0) *= fx_;
    j.row(1) *= fy_;
    *jacobian = j;
  }
  return Eigen::Vector2d(fx_ * nd.x() + cx_, fy_ * nd.y() + cy_);
}

Eigen::Vector3d PinholeCamera::Ray(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d nd((pixel.x() - cx_) / fx_, (pixel.y() - cy_) / fy_);
  const Eigen::Vector2d n = Undistort(nd);
  return {n.x(), n.y(), 1.0};
}

Eigen::Vector3d PinholeCamera::BackProject(const Eigen::Vector2d& pixel, double depth_m) const {
  return Ray(pixel) * depth_m;
}

bool PinholeCamera::Contains(const Eigen::Vector2d& pixel, double margin_px) const {
  return pixel.x() >= -0.5 + margin_px && pixel.y() >= -0.5 + margin_px &&
         pixel.x() < width_ - 0.5 - margin_px && pixel.y() < height_ - 0.5 - margin_px;
}

PinholeCamera PinholeCamera::Scaled(double scale) const {
  KINEMO_CHECK(scale > 0.0);
  // Pixel centres: u' + 0.5 = scale (u + 0.5).
  return PinholeCamera(std::max(1, static_cast<int>(std::lround(width_ * scale))),
                       std::max(1, static_cast<int>(std::lround(height_ * scale))), fx_ * scale,
                       fy_ * scale, (cx_ + 0.5) * scale - 0.5, (cy_ + 0.5) * scale - 0.5, distortion_);
}

}  // namespace kinemo::depth
