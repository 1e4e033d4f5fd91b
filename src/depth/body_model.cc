// The simulator's body: capsules around the bones of the common core. Radii approximate
// ANSUR II mean circumferences / 2 pi (Gordon et al. 2014); the trunk is several
// overlapping capsules (centre line plus both sides) so it is ~0.35 m wide and ~0.24 m deep.
#include <algorithm>

#include "kinemo/depth/simulator.h"

namespace kinemo::depth {
namespace {

struct Segment {
  CoreJoint a;
  CoreJoint b;
  double radius_m;
};

constexpr Segment kSegments[] = {
    {CoreJoint::kPelvis, CoreJoint::kSpine, 0.12},
    {CoreJoint::kSpine, CoreJoint::kNeck, 0.12},
    {CoreJoint::kNeck, CoreJoint::kHead, 0.05},
    {CoreJoint::kHead, CoreJoint::kHead, 0.095},
    {CoreJoint::kLeftShoulder, CoreJoint::kLeftHip, 0.07},
    {CoreJoint::kRightShoulder, CoreJoint::kRightHip, 0.07},
    {CoreJoint::kLeftShoulder, CoreJoint::kRightShoulder, 0.06},
    {CoreJoint::kLeftHip, CoreJoint::kRightHip, 0.09},
    {CoreJoint::kLeftShoulder, CoreJoint::kLeftElbow, 0.045},
    {CoreJoint::kRightShoulder, CoreJoint::kRightElbow, 0.045},
    {CoreJoint::kLeftElbow, CoreJoint::kLeftWrist, 0.035},
    {CoreJoint::kRightElbow, CoreJoint::kRightWrist, 0.035},
    {CoreJoint::kLeftHip, CoreJoint::kLeftKnee, 0.075},
    {CoreJoint::kRightHip, CoreJoint::kRightKnee, 0.075},
    {CoreJoint::kLeftKnee, CoreJoint::kLeftAnkle, 0.05},
    {CoreJoint::kRightKnee, CoreJoint::kRightAnkle, 0.05},
};
// Hands continue the forearm by 8 cm; feet reach 14 cm forward and 4 cm down from the ankle.
constexpr double kHandLengthM = 0.08;
constexpr double kHandRadiusM = 0.035;
constexpr double kFootLengthM = 0.14;
constexpr double kFootDropM = 0.04;
constexpr double kFootRadiusM = 0.035;

}  // namespace

std::vector<Capsule> BodyCapsules(const Motion& motion, int frame, double build_scale,
                                  const Eigen::Vector3d& forward, std::vector<double>* joint_radius_m) {
  std::vector<Capsule> capsules;
  capsules.reserve(std::size(kSegments) + 4);
  const auto& layout = motion.layout();
  if (joint_radius_m) joint_radius_m->assign(layout.num_joints(), kDefaultJointRadiusM * build_scale);
  std::vector<double> core_radius(kNumCoreJoints, 0.0);
  auto add = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
    capsules.push_back({a, b, radius * build_scale});
  };
  for (const auto& s : kSegments) {
    const auto a = motion.CorePosition(frame, s.a);
    const auto b = motion.CorePosition(frame, s.b);
    if (!a || !b) continue;
    add(*a, *b, s.radius_m);
    for (CoreJoint j : {s.a, s.b})
      core_radius[static_cast<int>(j)] = std::max(core_radius[static_cast<int>(j)], s.radius_m);
  }
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  for (auto [elbow, wrist] : {std::pair{CoreJoint::kLeftElbow, CoreJoint::kLeftWrist},
                              std::pair{CoreJoint::kRightElbow, CoreJoint::kRightWrist}}) {
    const auto e = motion.CorePosition(frame, elbow);
    const auto w = motion.CorePosition(frame, wrist);
    if (!e || !w || (*w - *e).norm() < 1e-6) continue;
    add(*w, *w + (*w - *e).normalized() * kHandLengthM, kHandRadiusM);
  }
  for (CoreJoint ankle : {CoreJoint::kLeftAnkle, CoreJoint::kRightAnkle}) {
    const auto a = motion.CorePosition(frame, ankle);
    if (!a) continue;
    add(*a, *a + forward * kFootLengthM - up * kFootDropM, kFootRadiusM);
  }
  if (joint_radius_m)
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto& source = layout.core(static_cast<CoreJoint>(c));
      if (source.available() && !source.is_midpoint() && core_radius[c] > 0.0)
        (*joint_radius_m)[source.joint_a] = core_radius[c] * build_scale;
    }
  return capsules;
}

}  // namespace kinemo::depth
