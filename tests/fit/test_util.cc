#include "test_util.h"

#include <fmt/format.h>

namespace kinemo::fit::testing {

LayoutPtr RandomLayout(int num_joints, std::mt19937_64* rng) {
  std::vector<std::string> names = {"pelvis"};
  std::vector<int> parents = {-1};
  for (int j = 1; j < num_joints; ++j) {
    names.push_back(fmt::format("joint{}", j));
    parents.push_back(std::uniform_int_distribution<int>(0, j - 1)(*rng));
  }
  return std::make_shared<const SkeletonLayout>("random", names, parents);
}

KinematicModel RandomModel(LayoutPtr layout, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> length(0.05, 0.5);
  std::normal_distribution<double> normal;
  std::vector<double> lengths(layout->num_joints());
  std::vector<Eigen::Vector3d> dirs(layout->num_joints());
  for (int j = 0; j < layout->num_joints(); ++j) {
    lengths[j] = length(*rng);
    dirs[j] = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
  }
  return KinematicModel(layout, lengths, dirs);
}

Pose RandomPose(const KinematicModel& model, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pose pose = model.RestPose();
  for (int a = 0; a < model.num_angles(); ++a) pose.angles[a] = u(*rng);
  pose.root_translation = Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  pose.root_rotation =
      Eigen::AngleAxisd(3 * u(*rng), Eigen::Vector3d(u(*rng), u(*rng), u(*rng)).normalized())
          .toRotationMatrix();
  return pose;
}

Pose PlausiblePose(const KinematicModel& model, double fraction, double yaw_rad,
                   std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Pose pose = model.RestPose();
  for (int a = 0; a < model.num_angles(); ++a) {
    const AngleDof& dof = model.angle(a);
    if (!dof.has_limit) continue;
    const double lo = std::max(dof.lower_rad, -1.2), hi = std::min(dof.upper_rad, 1.5);
    const double mid = 0.5 * (lo + hi) * fraction;
    pose.angles[a] = mid + (u(*rng) - 0.5) * (hi - lo) * fraction;
  }
  pose.root_translation = Eigen::Vector3d(0, 1, 3);
  pose.root_rotation = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return pose;
}

Eigen::Matrix3Xd Positions(const KinematicModel& model, const Pose& pose) {
  FkResult fk;
  ForwardKinematics(model, pose, &fk);
  Eigen::Matrix3Xd out(3, model.num_joints());
  for (int j = 0; j < model.num_joints(); ++j) out.col(j) = fk.position[j];
  return out;
}

std::shared_ptr<const KinematicModel> AdultCoreModel() {
  // Core order: pelvis spine neck head lsh rsh lel rel lwr rwr lhip rhip lkn rkn lank rank.
  // Lengths roughly those of a 1.75 m adult (Winter 2009, table 4.1 segment proportions).
  const std::vector<double> lengths = {0,    0.25, 0.25, 0.25, 0.18, 0.18, 0.30, 0.30,
                                       0.26, 0.26, 0.10, 0.10, 0.43, 0.43, 0.42, 0.42};
  return std::make_shared<const KinematicModel>(CoreLayout(), lengths);
}

bool PinholeDepth::Project(const Eigen::Vector3d& p, Eigen::Vector2d* pixel, double* depth_m,
                           Eigen::Matrix3d* jacobian) const {
  if (p.z() <= 0.1) return false;
  *pixel = Eigen::Vector2d(f_ * p.x() / p.z() + cx_, f_ * p.y() / p.z() + cy_);
  *depth_m = p.z();
  if (jacobian) {
    const double iz = 1.0 / p.z();
    *jacobian << f_ * iz, 0, -f_ * p.x() * iz * iz, 0, f_ * iz, -f_ * p.y() * iz * iz, 0, 0, 1;
  }
  return true;
}

Eigen::Vector3d PinholeDepth::Unproject(const Eigen::Vector2d& pixel, double depth) const {
  return {(pixel.x() - cx_) * depth / f_, (pixel.y() - cy_) * depth / f_, depth};
}

}  // namespace kinemo::fit::testing
