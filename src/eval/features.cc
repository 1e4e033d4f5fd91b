#include "kinemo/eval/features.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::eval {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using CJ = CoreJoint;

// What an angle function returns when every joint it needs is there but the angle has no
// meaningful value at this pose (e.g. shoulder flexion with the arm in the frontal
// plane); nullopt means a degenerate (coincident) joint configuration instead. Both give
// a NaN degree; only this one keeps the joints' confidence (features.h, AngleSeries).
constexpr double kUndefinedAtPose = std::numeric_limits<double>::quiet_NaN();

// An upper-arm angle measured in a body plane is reported only while the arm's projection
// onto that plane is at least this share of the upper arm's length, i.e. the arm is more
// than 30 deg (asin 0.5) away from the plane's normal. Below that, a 1-2 cm Kinect joint
// error (the upper arm is ~30 cm) swings the projection's direction by tens of degrees,
// and where the projection passes through zero atan2 jumps by up to 180 deg (UI-PRMD m07
// s09: right shoulder flexion came down from 180 deg through 270 to 352 instead of back
// to 0, the arm being a little behind the frontal plane on the way down).
constexpr double kMinProjectedArmShare = 0.5;

// Shoulder flexion's anatomical range is about -60 (extension) to 180 deg (flexion)
// (AAOS norms, e.g. Norkin & White, Measurement of Joint Motion, 2016); its 360-deg seam
// is put at -90 (arm pointing straight back), outside that range, so a series that
// resumes after an undefined stretch lands on the branch the body can reach.
constexpr double kShoulderFlexionBranchLowDeg = -90.0;

// The core joints of one frame; `present[j]` false when missing or below min confidence.
struct CorePose {
  std::array<Eigen::Vector3d, kNumCoreJoints> p;
  std::array<double, kNumCoreJoints> confidence{};
  std::array<bool, kNumCoreJoints> present{};
  const Eigen::Vector3d& operator[](CJ j) const { return p[static_cast<int>(j)]; }
};

struct BodyFrame {
  Eigen::Vector3d up, right, forward;
};

// Orthonormal frame from an `up` axis and a left->right line; nullopt when degenerate.
std::optional<BodyFrame> MakeFrame(const Eigen::Vector3d& up_raw, const Eigen::Vector3d& lateral_raw,
                                   double min_length) {
  if (up_raw.norm() < min_length || lateral_raw.norm() < min_length) return std::nullopt;
  BodyFrame f;
  f.up = up_raw.normalized();
  Eigen::Vector3d right = lateral_raw - lateral_raw.dot(f.up) * f.up;
  if (right.norm() < min_length) return std::nullopt;
  f.right = right.normalized();
  f.forward = f.up.cross(f.right);
  return f;
}

using AngleFunction = std::function<std::optional<double>(const CorePose&, double min_length)>;

struct AngleDef {
  AngleInfo info;
  AngleFunction compute;
};

// The upper arm's planar angle from `zero_axis` towards `positive_axis`, or
// kUndefinedAtPose while its projection onto that plane is shorter than
// kMinProjectedArmShare of the arm (see there).
std::optional<double> GatedArmAngle(const Eigen::Vector3d& arm, const Eigen::Vector3d& zero_axis,
                                    const Eigen::Vector3d& positive_axis, double min_length) {
  const double x = arm.dot(zero_axis), y = arm.dot(positive_axis);
  const double share2 = kMinProjectedArmShare * kMinProjectedArmShare;
  if (x * x + y * y < share2 * arm.squaredNorm()) {
    if (arm.squaredNorm() < min_length * min_length) return std::nullopt;  // degenerate bone
    return kUndefinedAtPose;
  }
  return std::atan2(y, x) * kRadToDeg;
}

std::optional<BodyFrame> Thorax(const CorePose& q, double min_length) {
  return MakeFrame(q[CJ::kNeck] - q[CJ::kPelvis], q[CJ::kRightShoulder] - q[CJ::kLeftShoulder], min_length);
}
std::optional<BodyFrame> Pelvis(const CorePose& q, double min_length) {
  return MakeFrame(q[CJ::kNeck] - q[CJ::kPelvis], q[CJ::kRightHip] - q[CJ::kLeftHip], min_length);
}
// Pelvis frame with the world vertical (+Y) as up, for trunk angles against gravity.
std::optional<BodyFrame> PelvisWorld(const CorePose& q, double min_length) {
  return MakeFrame(Eigen::Vector3d::UnitY(), q[CJ::kRightHip] - q[CJ::kLeftHip], min_length);
}

// Planar angle of `v` in the plane spanned by `zero_axis` (angle 0) and `positive_axis`
// (angle +90), in degrees; nullopt when v is (nearly) normal to the plane.
std::optional<double> PlanarAngle(const Eigen::Vector3d& v, const Eigen::Vector3d& zero_axis,
                                  const Eigen::Vector3d& positive_axis, double min_length) {
  const double x = v.dot(zero_axis), y = v.dot(positive_axis);
  // Squared lengths, not std::hypot: hypot guards against overflow that metre-scale
  // coordinates cannot reach and was ~6% of an evaluation (bench/eval_benchmark, perf).
  if (x * x + y * y < min_length * min_length) return std::nullopt;
  return std::atan2(y, x) * kRadToDeg;
}

std::vector<AngleDef> BuildCatalogue() {
  std::vector<AngleDef> defs;
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    const std::string s = left ? "left" : "right";
    const CJ shoulder = left ? CJ::kLeftShoulder : CJ::kRightShoulder;
    const CJ elbow = left ? CJ::kLeftElbow : CJ::kRightElbow;
    const CJ wrist = left ? CJ::kLeftWrist : CJ::kRightWrist;
    const CJ hip = left ? CJ::kLeftHip : CJ::kRightHip;
    const CJ knee = left ? CJ::kLeftKnee : CJ::kRightKnee;
    const CJ ankle = left ? CJ::kLeftAnkle : CJ::kRightAnkle;
    // Outward = away from the body's midline: -right for the left side.
    const double outward = left ? -1.0 : 1.0;
    const std::vector<CJ> thorax_joints = {CJ::kPelvis, CJ::kNeck, CJ::kLeftShoulder, CJ::kRightShoulder};
    const std::vector<CJ> pelvis_joints = {CJ::kPelvis, CJ::kNeck, CJ::kLeftHip, CJ::kRightHip};
    auto with = [](std::vector<CJ> base, std::initializer_list<CJ> more) {
      for (CJ j : more)
        if (std::find(base.begin(), base.end(), j) == base.end()) base.push_back(j);
      return base;
    };

    defs.push_back({{s + "_elbow_flexion", "180 - angle at the elbow (paper eq. 11); 0 = straight arm",
                     {shoulder, elbow, wrist}, std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto a = AngleBetween(q[shoulder], q[elbow], q[wrist], m);
                      if (!a) return std::nullopt;
                      return 180.0 - *a;
                    }});
    defs.push_back({{s + "_shoulder_elevation",
                     "angle between upper arm and trunk-down (paper eq. 12); 0 = hanging, 180 = overhead",
                     {CJ::kPelvis, CJ::kNeck, shoulder, elbow}, std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      const Eigen::Vector3d down = q[CJ::kPelvis] - q[CJ::kNeck];
                      return AngleBetween(q[shoulder] + down, q[shoulder], q[elbow], m);
                    }});
    defs.push_back({{s + "_shoulder_abduction",
                     "upper arm in the thorax frontal plane; 0 = hanging, + = outward",
                     with(thorax_joints, {elbow}), std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto f = Thorax(q, m);
                      if (!f) return std::nullopt;
                      return PlanarAngle(q[elbow] - q[shoulder], -f->up, outward * f->right, m);
                    }});
    defs.push_back({{s + "_shoulder_flexion",
                     "upper arm in the thorax sagittal plane; 0 = hanging, + = forward; undefined while "
                     "the arm is within 30 deg of the trunk's left-right axis (e.g. abducted sideways)",
                     with(thorax_joints, {elbow}), kShoulderFlexionBranchLowDeg},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto f = Thorax(q, m);
                      if (!f) return std::nullopt;
                      return GatedArmAngle(q[elbow] - q[shoulder], -f->up, f->forward, m);
                    }});
    defs.push_back({{s + "_hip_flexion", "thigh in the pelvis sagittal plane; 0 = in line with the trunk, + = forward",
                     with(pelvis_joints, {knee}), std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto f = Pelvis(q, m);
                      if (!f) return std::nullopt;
                      return PlanarAngle(q[knee] - q[hip], -f->up, f->forward, m);
                    }});
    defs.push_back({{s + "_hip_abduction", "thigh in the pelvis frontal plane; + = outward",
                     with(pelvis_joints, {knee}), std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto f = Pelvis(q, m);
                      if (!f) return std::nullopt;
                      return PlanarAngle(q[knee] - q[hip], -f->up, outward * f->right, m);
                    }});
    defs.push_back({{s + "_knee_flexion", "180 - angle at the knee; 0 = straight leg", {hip, knee, ankle}, std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto a = AngleBetween(q[hip], q[knee], q[ankle], m);
                      if (!a) return std::nullopt;
                      return 180.0 - *a;
                    }});
  }
  defs.push_back({{"trunk_flexion", "trunk (pelvis->neck) vs vertical in the pelvis sagittal plane; + = forward lean",
                   {CJ::kPelvis, CJ::kNeck, CJ::kLeftHip, CJ::kRightHip}, std::nullopt},
                  [](const CorePose& q, double m) -> std::optional<double> {
                    auto f = PelvisWorld(q, m);
                    if (!f) return std::nullopt;
                    return PlanarAngle(q[CJ::kNeck] - q[CJ::kPelvis], f->up, f->forward, m);
                  }});
  defs.push_back({{"trunk_lateral_lean", "trunk vs vertical in the pelvis frontal plane; + = to the right",
                   {CJ::kPelvis, CJ::kNeck, CJ::kLeftHip, CJ::kRightHip}, std::nullopt},
                  [](const CorePose& q, double m) -> std::optional<double> {
                    auto f = PelvisWorld(q, m);
                    if (!f) return std::nullopt;
                    return PlanarAngle(q[CJ::kNeck] - q[CJ::kPelvis], f->up, f->right, m);
                  }});
  defs.push_back({{"trunk_rotation", "shoulder line vs hip line about the trunk axis; + = shoulders turned left",
                   {CJ::kPelvis, CJ::kNeck, CJ::kLeftHip, CJ::kRightHip, CJ::kLeftShoulder, CJ::kRightShoulder}, std::nullopt},
                  [](const CorePose& q, double m) -> std::optional<double> {
                    auto f = Pelvis(q, m);
                    if (!f) return std::nullopt;
                    return PlanarAngle(q[CJ::kRightShoulder] - q[CJ::kLeftShoulder], f->right, f->forward, m);
                  }});
  defs.push_back({{"neck_flexion", "neck->head vs trunk up in the thorax sagittal plane; + = forward",
                   {CJ::kPelvis, CJ::kNeck, CJ::kHead, CJ::kLeftShoulder, CJ::kRightShoulder}, std::nullopt},
                  [](const CorePose& q, double m) -> std::optional<double> {
                    auto f = Thorax(q, m);
                    if (!f) return std::nullopt;
                    return PlanarAngle(q[CJ::kHead] - q[CJ::kNeck], f->up, f->forward, m);
                  }});
  // Plane of elevation (ISB recommendation, Wu et al., J Biomech 38:981, 2005: the
  // humerus' elevation plane): where the raised upper arm points in the thorax's
  // transverse plane. It is what tells shoulder abduction (frontal plane) from scaption
  // (30-45 deg forward of it) apart; shoulder_flexion cannot, because it is undefined
  // when the arm lies in the frontal plane. Undefined (missing) while the arm hangs.
  // Appended after the older angles so their catalogue order stays as it was.
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    const CJ shoulder = left ? CJ::kLeftShoulder : CJ::kRightShoulder;
    const CJ elbow = left ? CJ::kLeftElbow : CJ::kRightElbow;
    const double outward = left ? -1.0 : 1.0;
    defs.push_back({{std::string(left ? "left" : "right") + "_shoulder_plane_of_elevation",
                     "upper arm direction in the thorax transverse plane; 0 = sideways (abduction plane), "
                     "+90 = forward (flexion plane); undefined while the arm is elevated less than 30 deg",
                     {CJ::kPelvis, CJ::kNeck, CJ::kLeftShoulder, CJ::kRightShoulder, elbow}, std::nullopt},
                    [=](const CorePose& q, double m) -> std::optional<double> {
                      auto f = Thorax(q, m);
                      if (!f) return std::nullopt;
                      // Below 30 deg of elevation the transverse projection is shorter than
                      // half the arm (sin 30 = kMinProjectedArmShare): undefined.
                      return GatedArmAngle(q[elbow] - q[shoulder], outward * f->right, f->forward, m);
                    }});
  }
  return defs;
}

const std::vector<AngleDef>& Catalogue() {
  static const std::vector<AngleDef> defs = BuildCatalogue();
  return defs;
}

// "angle:a,b,c" -> a definition, or nullopt when `name` is not of that form.
std::optional<AngleDef> ParseThreePointAngle(std::string_view name) {
  constexpr std::string_view kPrefix = "angle:";
  if (name.substr(0, kPrefix.size()) != kPrefix) return std::nullopt;
  std::string_view rest = name.substr(kPrefix.size());
  std::array<CJ, 3> joints{};
  for (int k = 0; k < 3; ++k) {
    const size_t comma = rest.find(',');
    const std::string_view part = k < 2 ? rest.substr(0, comma) : rest;
    if ((k < 2 && comma == std::string_view::npos) || (k == 2 && rest.find(',') != std::string_view::npos))
      return std::nullopt;
    auto j = CoreJointFromString(part);
    if (!j) return std::nullopt;
    joints[k] = *j;
    if (k < 2) rest = rest.substr(comma + 1);
  }
  const auto [a, b, c] = joints;
  return AngleDef{{std::string(name), "angle at the middle joint between the two others", {a, b, c}, std::nullopt},
                  [a, b, c](const CorePose& q, double m) { return AngleBetween(q[a], q[b], q[c], m); }};
}

std::optional<AngleDef> FindDef(std::string_view name) {
  for (const auto& d : Catalogue())
    if (d.info.name == name) return d;
  return ParseThreePointAngle(name);
}

}  // namespace

int AngleSeries::IndexOf(std::string_view name) const {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  return -1;
}

const std::vector<AngleInfo>& AngleCatalogue() {
  static const std::vector<AngleInfo> infos = [] {
    std::vector<AngleInfo> v;
    for (const auto& d : Catalogue()) v.push_back(d.info);
    return v;
  }();
  return infos;
}

std::vector<std::string> AngleCatalogueNames() {
  std::vector<std::string> names;
  for (const auto& i : AngleCatalogue()) names.push_back(i.name);
  return names;
}

bool IsKnownAngle(std::string_view name) { return FindDef(name).has_value(); }

bool AngleFeatureOptions::IsValid(std::string* error) const {
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0)) {
    if (error) *error = fmt::format("min_confidence must be in [0, 1], got {}", min_confidence);
    return false;
  }
  if (!(min_bone_length_m > 0.0) || !std::isfinite(min_bone_length_m)) {
    if (error) *error = fmt::format("min_bone_length_m must be > 0, got {}", min_bone_length_m);
    return false;
  }
  return true;
}

std::string MirrorAngleName(std::string_view name, double* sign) {
  *sign = (name == "trunk_lateral_lean" || name == "trunk_rotation") ? -1.0 : 1.0;
  constexpr std::string_view kLeft = "left_", kRight = "right_";
  if (name.substr(0, kLeft.size()) == kLeft) return std::string(kRight) + std::string(name.substr(kLeft.size()));
  if (name.substr(0, kRight.size()) == kRight) return std::string(kLeft) + std::string(name.substr(kRight.size()));
  return std::string(name);
}

std::optional<double> AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c, double min_length) {
  const Eigen::Vector3d u = a - b, v = c - b;
  const double nu = u.norm(), nv = v.norm();
  if (!(nu >= min_length) || !(nv >= min_length)) return std::nullopt;
  // atan2 of |u x v| and u.v is accurate near 0 and 180 deg, where acos loses digits.
  return std::atan2(u.cross(v).norm(), u.dot(v)) * kRadToDeg;
}

namespace {

// UnwrapDegrees on one column with a declared branch: each run of consecutive present
// samples starts in (branch_low_deg, branch_low_deg + 360] and is continuous within; no
// median shift (the branch is already chosen).
void UnwrapRunsOnBranch(Eigen::Ref<Eigen::VectorXd> col, double branch_low_deg) {
  bool in_run = false;
  double previous = 0.0;
  for (int i = 0; i < col.size(); ++i) {
    if (!std::isfinite(col[i])) {
      in_run = false;
      continue;
    }
    double v = col[i];
    if (in_run) {
      v += 360.0 * std::round((previous - v) / 360.0);
    } else {
      v -= 360.0 * std::ceil((v - branch_low_deg) / 360.0 - 1.0);
    }
    col[i] = v;
    previous = v;
    in_run = true;
  }
}

// UnwrapDegrees on one column.
void UnwrapColumn(Eigen::Ref<Eigen::VectorXd> col) {
  double previous = kNaN, offset = 0.0;
  std::vector<double> present;
  for (int i = 0; i < col.size(); ++i) {
    if (!std::isfinite(col[i])) continue;
    double v = col[i] + offset;
    if (std::isfinite(previous)) {
      while (v - previous > 180.0) { v -= 360.0; offset -= 360.0; }
      while (v - previous < -180.0) { v += 360.0; offset += 360.0; }
    }
    col[i] = v;
    previous = v;
    present.push_back(v);
  }
  if (present.empty()) return;
  std::nth_element(present.begin(), present.begin() + present.size() / 2, present.end());
  const double median = present[present.size() / 2];
  const double shift = -360.0 * std::floor((median + 180.0) / 360.0);
  if (shift != 0.0)
    for (int i = 0; i < col.size(); ++i)
      if (std::isfinite(col[i])) col[i] += shift;
}

}  // namespace

void UnwrapDegrees(Eigen::MatrixXd* degrees) {
  for (int c = 0; c < degrees->cols(); ++c) UnwrapColumn(degrees->col(c));
}

AngleSeries ComputeAngles(const Motion& motion, const std::vector<std::string>& names,
                          const AngleFeatureOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("angle features: " + error);
  if (motion.num_joints() == 0) throw InvalidArgument("angle features: the motion has no layout");
  std::vector<AngleDef> defs;
  for (const auto& name : names) {
    auto d = FindDef(name);
    if (!d) {
      std::string known;
      for (const auto& n : AngleCatalogueNames()) known += (known.empty() ? "" : ", ") + n;
      throw InvalidArgument(fmt::format("unknown angle '{}' (known: {}; or angle:a,b,c with core joint names)",
                                        name, known));
    }
    for (CJ j : d->info.joints)
      if (!motion.layout().core(j).available())
        throw InvalidArgument(fmt::format("angle '{}' needs core joint '{}', which layout '{}' does not provide",
                                          name, ToString(j), motion.layout().id()));
    defs.push_back(std::move(*d));
  }
  AngleSeries out;
  out.names = names;
  const int n = motion.num_frames();
  out.degrees.resize(n, static_cast<Eigen::Index>(defs.size()));
  out.confidence.resize(n, static_cast<Eigen::Index>(defs.size()));
  out.times_s = motion.times();
  out.rate_hz = motion.rate_hz() > 0 ? motion.rate_hz() : motion.EstimatedRateHz();
  const auto& mapping = motion.layout().core_mapping();
  CorePose pose;
  for (int f = 0; f < n; ++f) {
    for (int j = 0; j < kNumCoreJoints; ++j) {
      const CoreJointSource& src = mapping[j];
      pose.present[j] = false;
      pose.confidence[j] = 0.0;
      if (!src.available()) continue;
      double conf = motion.confidence(f, src.joint_a);
      Eigen::Vector3d p = motion.position(f, src.joint_a);
      if (src.is_midpoint()) {
        conf = std::min(conf, motion.confidence(f, src.joint_b));
        p = 0.5 * (p + motion.position(f, src.joint_b));
      }
      pose.confidence[j] = conf;
      pose.present[j] = conf > 0.0 && conf >= options.min_confidence && p.allFinite();
      pose.p[j] = p;
    }
    for (size_t a = 0; a < defs.size(); ++a) {
      double conf = 1.0;
      bool ok = true;
      for (CJ j : defs[a].info.joints) {
        const int k = static_cast<int>(j);
        ok = ok && pose.present[k];
        conf = std::min(conf, pose.confidence[k]);
      }
      std::optional<double> value;
      if (ok) value = defs[a].compute(pose, options.min_bone_length_m);
      // kUndefinedAtPose arrives as a NaN value: the joints were seen, so their
      // confidence is kept (AngleSeries: undefined, not missing).
      out.degrees(f, static_cast<Eigen::Index>(a)) = value ? *value : kNaN;
      out.confidence(f, static_cast<Eigen::Index>(a)) = value ? conf : 0.0;
    }
  }
  for (size_t a = 0; a < defs.size(); ++a) {
    auto col = out.degrees.col(static_cast<Eigen::Index>(a));
    if (defs[a].info.branch_low_deg)
      UnwrapRunsOnBranch(col, *defs[a].info.branch_low_deg);
    else
      UnwrapColumn(col);
  }
  return out;
}

}  // namespace kinemo::eval
