// The simulator's bodies (docs/DEPTH.md "Simulator body").
//  - capsules (the earlier model): one radius per bone, approximating ANSUR II mean
//    circumferences / 2 pi (Gordon et al. 2014); the trunk is several overlapping capsules
//    (centre line plus both sides) so it is ~0.35 m wide and ~0.24 m deep.
//  - anatomical: every joint has its own radius and each limb tapers linearly between its
//    joints' radii (round cones); the trunk is two elliptic cylinders (pelvis-abdomen, chest)
//    with the source's breadths and depths, ending at the top of the shoulders, so the neck
//    base is as thick as a neck.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "kinemo/core/error.h"

#include "kinemo/depth/simulator.h"

namespace kinemo::depth {
namespace {

constexpr double kTwoPi = 6.28318530717958647692;

constexpr std::uint32_t Bit(CoreJoint joint) { return 1u << static_cast<int>(joint); }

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

std::vector<BodyPart> Capsules(const Motion& motion, int frame, double build_scale, const Eigen::Vector3d& forward,
                               std::vector<double>* joint_radius_m) {
  std::vector<BodyPart> capsules;
  capsules.reserve(std::size(kSegments) + 4);
  const auto& layout = motion.layout();
  if (joint_radius_m) joint_radius_m->assign(layout.num_joints(), kDefaultJointRadiusM * build_scale);
  std::vector<double> core_radius(kNumCoreJoints, 0.0);
  auto add = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius, std::uint32_t attached) {
    BodyPart part;
    part.a = a, part.b = b;
    part.radius_a_m = part.radius_b_m = radius * build_scale;
    part.attached_core_joints = attached;
    capsules.push_back(part);
  };
  for (const auto& s : kSegments) {
    const auto a = motion.CorePosition(frame, s.a);
    const auto b = motion.CorePosition(frame, s.b);
    if (!a || !b) continue;
    add(*a, *b, s.radius_m, Bit(s.a) | Bit(s.b));
    for (CoreJoint j : {s.a, s.b})
      core_radius[static_cast<int>(j)] = std::max(core_radius[static_cast<int>(j)], s.radius_m);
  }
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  for (auto [elbow, wrist] : {std::pair{CoreJoint::kLeftElbow, CoreJoint::kLeftWrist},
                              std::pair{CoreJoint::kRightElbow, CoreJoint::kRightWrist}}) {
    const auto e = motion.CorePosition(frame, elbow);
    const auto w = motion.CorePosition(frame, wrist);
    if (!e || !w || (*w - *e).norm() < 1e-6) continue;
    add(*w, *w + (*w - *e).normalized() * kHandLengthM, kHandRadiusM, Bit(wrist));
  }
  for (CoreJoint ankle : {CoreJoint::kLeftAnkle, CoreJoint::kRightAnkle}) {
    const auto a = motion.CorePosition(frame, ankle);
    if (!a) continue;
    add(*a, *a + forward * kFootLengthM - up * kFootDropM, kFootRadiusM, Bit(ankle));
  }
  if (joint_radius_m)
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto& source = layout.core(static_cast<CoreJoint>(c));
      if (source.available() && !source.is_midpoint() && core_radius[c] > 0.0)
        (*joint_radius_m)[source.joint_a] = core_radius[c] * build_scale;
    }
  return capsules;
}

// --- The anatomical body. ANSUR II summary statistics (Gordon et al. 2014, NATICK/TR-15/007),
// men's and women's means averaged and rounded, as quoted in docs/DEPTH.md (no copy of the
// report is in this environment); radius = circumference / 2 pi.
constexpr double kNeckBaseCircumferenceM = 0.39;  // neck circumference at the base
constexpr double kNeckCircumferenceM = 0.36;      // neck circumference (below the larynx)
constexpr double kHeadCircumferenceM = 0.56;
constexpr double kBicepsCircumferenceM = 0.32;    // upper arm, at the shoulder end
constexpr double kForearmCircumferenceM = 0.27;   // at the elbow end of the forearm
constexpr double kWristCircumferenceM = 0.165;
constexpr double kThighCircumferenceM = 0.60;     // upper thigh, at the hip end
constexpr double kKneeCircumferenceM = 0.38;
constexpr double kAnkleCircumferenceM = 0.22;
// Trunk: breadths across, depths front to back.
constexpr double kHipBreadthM = 0.35;
constexpr double kButtockDepthM = 0.24;
constexpr double kChestBreadthM = 0.31;
constexpr double kChestDepthM = 0.245;
// Assumed (not ANSUR II items): the pelvis piece reaches this far below the hip joint
// centres (the crotch; the femoral heads sit ~8 cm above it), hands and feet taper to these
// radii at their ends (half a hand's / forefoot's thickness), hands and feet as before.
constexpr double kPelvisBelowHipsM = 0.08;
constexpr double kHandEndRadiusM = 0.015;
constexpr double kFootEndRadiusM = 0.025;

constexpr double Radius(double circumference_m) { return circumference_m / kTwoPi; }

double AnatomicalJointRadius(CoreJoint joint) {
  switch (joint) {
    case CoreJoint::kPelvis: return kButtockDepthM / 2.0;
    case CoreJoint::kSpine: return kChestDepthM / 2.0;
    case CoreJoint::kNeck: return Radius(kNeckBaseCircumferenceM);
    case CoreJoint::kHead: return Radius(kHeadCircumferenceM);
    case CoreJoint::kLeftShoulder: case CoreJoint::kRightShoulder: return Radius(kBicepsCircumferenceM);
    case CoreJoint::kLeftElbow: case CoreJoint::kRightElbow: return Radius(kForearmCircumferenceM);
    case CoreJoint::kLeftWrist: case CoreJoint::kRightWrist: return Radius(kWristCircumferenceM);
    case CoreJoint::kLeftHip: case CoreJoint::kRightHip: return Radius(kThighCircumferenceM);
    case CoreJoint::kLeftKnee: case CoreJoint::kRightKnee: return Radius(kKneeCircumferenceM);
    case CoreJoint::kLeftAnkle: case CoreJoint::kRightAnkle: return Radius(kAnkleCircumferenceM);
    default: return kDefaultJointRadiusM;
  }
}

std::vector<BodyPart> Anatomical(const Motion& motion, int frame, double scale, const Eigen::Vector3d& forward,
                                 std::vector<double>* joint_radius_m) {
  std::vector<BodyPart> parts;
  parts.reserve(20);
  const auto& layout = motion.layout();
  if (joint_radius_m) joint_radius_m->assign(layout.num_joints(), kDefaultJointRadiusM * scale);
  auto pos = [&](CoreJoint j) { return motion.CorePosition(frame, j); };
  auto cone = [&](const Eigen::Vector3d& a, double ra, const Eigen::Vector3d& b, double rb, std::uint32_t attached) {
    BodyPart part;
    part.a = a, part.b = b;
    part.radius_a_m = ra * scale, part.radius_b_m = rb * scale;
    part.attached_core_joints = attached;
    parts.push_back(part);
  };
  auto limb = [&](CoreJoint ja, CoreJoint jb) {
    const auto a = pos(ja), b = pos(jb);
    if (a && b) cone(*a, AnatomicalJointRadius(ja), *b, AnatomicalJointRadius(jb), Bit(ja) | Bit(jb));
  };
  for (auto [a, b] : {std::pair{CoreJoint::kLeftShoulder, CoreJoint::kLeftElbow},
                      std::pair{CoreJoint::kRightShoulder, CoreJoint::kRightElbow},
                      std::pair{CoreJoint::kLeftElbow, CoreJoint::kLeftWrist},
                      std::pair{CoreJoint::kRightElbow, CoreJoint::kRightWrist},
                      std::pair{CoreJoint::kLeftHip, CoreJoint::kLeftKnee},
                      std::pair{CoreJoint::kRightHip, CoreJoint::kRightKnee},
                      std::pair{CoreJoint::kLeftKnee, CoreJoint::kLeftAnkle},
                      std::pair{CoreJoint::kRightKnee, CoreJoint::kRightAnkle}})
    limb(a, b);
  // Neck: from the base's radius to the neck's; the head a sphere.
  const auto neck = pos(CoreJoint::kNeck), head = pos(CoreJoint::kHead);
  if (neck && head)
    cone(*neck, Radius(kNeckBaseCircumferenceM), *head, Radius(kNeckCircumferenceM),
         Bit(CoreJoint::kNeck) | Bit(CoreJoint::kHead));
  if (head) cone(*head, Radius(kHeadCircumferenceM), *head, Radius(kHeadCircumferenceM), Bit(CoreJoint::kHead));
  // Hands continue the forearm, feet point forward and down from the ankle (lengths as in
  // the capsule body), tapering to their ends.
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  for (auto [elbow, wrist] : {std::pair{CoreJoint::kLeftElbow, CoreJoint::kLeftWrist},
                              std::pair{CoreJoint::kRightElbow, CoreJoint::kRightWrist}}) {
    const auto e = pos(elbow), w = pos(wrist);
    if (!e || !w || (*w - *e).norm() < 1e-6) continue;
    cone(*w, Radius(kWristCircumferenceM), *w + (*w - *e).normalized() * kHandLengthM * scale, kHandEndRadiusM,
         Bit(wrist));
  }
  for (CoreJoint ankle : {CoreJoint::kLeftAnkle, CoreJoint::kRightAnkle}) {
    const auto a = pos(ankle);
    if (!a) continue;
    cone(*a, Radius(kAnkleCircumferenceM), *a + (forward * kFootLengthM - up * kFootDropM) * scale, kFootEndRadiusM,
         Bit(ankle));
  }
  // Trunk: pelvis-abdomen from the crotch to the spine joint, chest from there to the top of
  // the shoulders (the shoulder joint centres plus the upper arm's radius).
  const auto lh = pos(CoreJoint::kLeftHip), rh = pos(CoreJoint::kRightHip);
  const auto ls = pos(CoreJoint::kLeftShoulder), rs = pos(CoreJoint::kRightShoulder);
  if (lh && rh && ls && rs) {
    const Eigen::Vector3d hips = (*lh + *rh) / 2.0, shoulders = (*ls + *rs) / 2.0;
    const auto spine_joint = pos(CoreJoint::kSpine);
    const Eigen::Vector3d spine = spine_joint ? *spine_joint : (hips + shoulders) / 2.0;
    auto piece = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& across,
                     double breadth, double depth, std::uint32_t attached) {
      const Eigen::Vector3d axis = b - a;
      if (axis.norm() < 1e-6) return;
      const Eigen::Vector3d unit = axis.normalized();
      Eigen::Vector3d lateral = across - across.dot(unit) * unit;
      if (lateral.norm() < 1e-6) return;
      BodyPart part;
      part.kind = BodyPart::Kind::kEllipticCylinder;
      part.a = a, part.b = b;
      part.lateral = lateral.normalized();
      part.half_width_m = breadth / 2.0 * scale;
      part.half_depth_m = depth / 2.0 * scale;
      part.attached_core_joints = attached;
      parts.push_back(part);
    };
    const Eigen::Vector3d lower_axis = (spine - hips).norm() > 1e-6 ? (spine - hips).normalized() : up;
    piece(hips - lower_axis * kPelvisBelowHipsM * scale, spine, *lh - *rh, kHipBreadthM, kButtockDepthM,
          Bit(CoreJoint::kPelvis) | Bit(CoreJoint::kLeftHip) | Bit(CoreJoint::kRightHip) | Bit(CoreJoint::kSpine));
    const Eigen::Vector3d upper_axis = (shoulders - spine).norm() > 1e-6 ? (shoulders - spine).normalized() : up;
    piece(spine, shoulders + upper_axis * Radius(kBicepsCircumferenceM) * scale, *ls - *rs, kChestBreadthM,
          kChestDepthM,
          Bit(CoreJoint::kSpine) | Bit(CoreJoint::kNeck) | Bit(CoreJoint::kLeftShoulder) |
              Bit(CoreJoint::kRightShoulder));
  }
  if (joint_radius_m)
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto& source = layout.core(static_cast<CoreJoint>(c));
      if (source.available() && !source.is_midpoint())
        (*joint_radius_m)[source.joint_a] = AnatomicalJointRadius(static_cast<CoreJoint>(c)) * scale;
    }
  return parts;
}

}  // namespace

const char* BodyModelName(BodyModel body) { return body == BodyModel::kCapsules ? "capsules" : "anatomical"; }

BodyModel ParseBodyModel(const std::string& name) {
  if (name == "anatomical") return BodyModel::kAnatomical;
  if (name == "capsules") return BodyModel::kCapsules;
  throw InvalidArgument("unknown body model '" + name + "' (expected anatomical or capsules)");
}

double BodyPart::Inside(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d ab = b - a;
  const double length2 = ab.squaredNorm();
  if (kind == Kind::kRoundCone) {
    const double t = length2 > 0.0 ? std::clamp((p - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
    return radius_a_m + t * (radius_b_m - radius_a_m) - (p - (a + t * ab)).norm();
  }
  const double length = std::sqrt(length2);
  const Eigen::Vector3d unit = ab / length;
  const Eigen::Vector3d depth_axis = unit.cross(lateral);
  const Eigen::Vector3d q = p - a;
  const double y = q.dot(unit), x = q.dot(lateral), z = q.dot(depth_axis);
  const double along = std::min(y, length - y);  // to the nearer flat end
  if (std::abs(x) >= half_width_m) return std::min(along, half_width_m - std::abs(x));
  return std::min(along, half_depth_m * std::sqrt(1.0 - (x / half_width_m) * (x / half_width_m)) - std::abs(z));
}

double BodyPart::BoundingRadius() const {
  return kind == Kind::kRoundCone ? std::max(radius_a_m, radius_b_m) : std::max(half_width_m, half_depth_m);
}

std::vector<BodyPart> BodyParts(const Motion& motion, int frame, BodyModel body, double build_scale,
                                const Eigen::Vector3d& forward, std::vector<double>* joint_radius_m) {
  return body == BodyModel::kCapsules ? Capsules(motion, frame, build_scale, forward, joint_radius_m)
                                      : Anatomical(motion, frame, build_scale, forward, joint_radius_m);
}

double DrawAnatomicalBodyScale(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(1.0, kBodyScaleSpread);
  const double limit = kBodyScaleTruncation * kBodyScaleSpread;
  for (;;) {  // rejection: a truncated normal (the chance of a retry is ~5%)
    const double scale = normal(rng);
    if (std::abs(scale - 1.0) <= limit) return scale;
  }
}

std::uint64_t SubjectSeed(const std::string& subject) {
  std::uint64_t hash = 14695981039346656037ULL;  // FNV-1a 64-bit offset basis and prime
  for (unsigned char c : subject) hash = (hash ^ c) * 1099511628211ULL;
  return hash;
}

}  // namespace kinemo::depth
