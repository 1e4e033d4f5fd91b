#include "kinemo/fit/kinematic_model.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numeric>

#include <Eigen/SVD>
#include <fmt/format.h>

#include "kinemo/core/error.h"

#include "bone_lengths_internal.h"

namespace kinemo::fit {
namespace {

constexpr double kDeg = AngleDof::kPi / 180.0;

const Eigen::Vector3d kLeft = Eigen::Vector3d::UnitX();
const Eigen::Vector3d kUp = Eigen::Vector3d::UnitY();
const Eigen::Vector3d kForward = Eigen::Vector3d::UnitZ();

// An anatomical angle: local axis (left side of the body; the right side is mirrored in
// the sagittal plane) and range. Ranges: American Academy of Orthopaedic Surgeons, "Joint
// Motion: Method of Measuring and Recording" (1965), as tabulated in Norkin & White,
// "Measurement of Joint Motion", 5th ed. (2016), appendix A. Thoracolumbar ranges are
// used for both spine joints (generous: the soft limit only acts beyond them).
struct AnatomicalAngle {
  const char* name;
  Eigen::Vector3d axis;  // positive rotation = the named motion
  double lower_deg;
  double upper_deg;
};

struct AnatomicalJoint {
  JointDofKind kind;
  std::vector<AnatomicalAngle> angles;  // intrinsic order
};

// The per-joint Euler orders. The singular configuration of a 3-angle sequence is the
// middle angle at +-90 deg; of a 2-angle swing the child bone along the first axis.
//  - shoulder, hip: flexion (X) - axial rotation (Y) - abduction (Z). Twist in the middle:
//    singular only at +-90 deg of axial rotation, at or beyond the anatomical range; the
//    usual alternatives lock at 90 deg of abduction (X-Z-Y, the T pose) or of flexion
//    (Z-X-Y, a front raise), or at rest (ISB Y-X-Y; Wu et al. 2005, J Biomech 38:981).
//  - chest relative to the lower spine: flexion (X) - lateral bending (Z) - axial (Y):
//    singular at 90 deg of lateral bending, far beyond the 35 deg range.
//  - lower spine (one child): flexion (X) then lateral bending (Z): singular with the
//    trunk horizontal sideways.
//  - elbow, knee: one flexion angle.
std::optional<AnatomicalJoint> AnatomyOf(CoreJoint joint) {
  switch (joint) {
    case CoreJoint::kSpine:
      return AnatomicalJoint{JointDofKind::kSwing,
                             {{"flexion", kLeft, -25, 80}, {"lateral_bending", kForward, -35, 35}}};
    case CoreJoint::kNeck:
      return AnatomicalJoint{JointDofKind::kBall,
                             {{"flexion", kLeft, -25, 80},
                              {"lateral_bending", kForward, -35, 35},
                              {"axial_rotation", kUp, -45, 45}}};
    case CoreJoint::kLeftShoulder:
    case CoreJoint::kRightShoulder:
      // Flexion brings the hanging arm forward: rotation about -X. Internal rotation turns
      // the front of the left arm medially (-X): rotation about -Y. Abduction lifts the
      // left arm laterally (+X): rotation about +Z.
      return AnatomicalJoint{JointDofKind::kBall,
                             {{"flexion", -kLeft, -60, 180},
                              {"internal_rotation", -kUp, -90, 70},
                              {"abduction", kForward, -30, 180}}};
    case CoreJoint::kLeftElbow:
    case CoreJoint::kRightElbow:
      return AnatomicalJoint{JointDofKind::kHinge, {{"flexion", -kLeft, 0, 150}}};
    case CoreJoint::kLeftHip:
    case CoreJoint::kRightHip:
      return AnatomicalJoint{JointDofKind::kBall,
                             {{"flexion", -kLeft, -30, 120},
                              {"internal_rotation", -kUp, -45, 45},
                              {"abduction", kForward, -30, 45}}};
    case CoreJoint::kLeftKnee:
    case CoreJoint::kRightKnee:
      // Knee flexion moves the shank backward: rotation about +X.
      return AnatomicalJoint{JointDofKind::kHinge, {{"flexion", kLeft, 0, 135}}};
    default:
      return std::nullopt;
  }
}

bool IsRightSide(CoreJoint joint) {
  switch (joint) {
    case CoreJoint::kRightShoulder:
    case CoreJoint::kRightElbow:
    case CoreJoint::kRightWrist:
    case CoreJoint::kRightHip:
    case CoreJoint::kRightKnee:
    case CoreJoint::kRightAnkle: return true;
    default: return false;
  }
}

// Mirror of an axial vector (rotation axis) in the sagittal plane x -> -x.
Eigen::Vector3d MirrorAxis(const Eigen::Vector3d& axis) { return {axis.x(), -axis.y(), -axis.z()}; }

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Side of a joint from its name: +1 left, -1 right, 0 central or unknown.
int SideFromName(std::string_view name) {
  const std::string lower = Lower(name);
  if (lower.find("left") != std::string::npos) return 1;
  if (lower.find("right") != std::string::npos) return -1;
  if (name.size() >= 2 && std::isupper(static_cast<unsigned char>(name[1]))) {
    if (name[0] == 'L') return 1;
    if (name[0] == 'R') return -1;
  }
  return 0;
}

std::optional<CoreJoint> CoreOf(const SkeletonLayout& layout, int joint) {
  for (int c = 0; c < kNumCoreJoints; ++c) {
    const auto& source = layout.core(static_cast<CoreJoint>(c));
    if (source.available() && !source.is_midpoint() && source.joint_a == joint)
      return static_cast<CoreJoint>(c);
  }
  return std::nullopt;
}

Eigen::Matrix3d AxisRotation(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

// Rodrigues' formula written out (independent of Eigen::AngleAxis, for the second FK route).
Eigen::Matrix3d RodriguesRotation(const Eigen::Vector3d& axis, double angle) {
  Eigen::Matrix3d k;
  k << 0, -axis.z(), axis.y(), axis.z(), 0, -axis.x(), -axis.y(), axis.x(), 0;
  return Eigen::Matrix3d::Identity() + std::sin(angle) * k + (1 - std::cos(angle)) * k * k;
}

// Two unit axes perpendicular to `direction` and to each other (for generic swings).
std::pair<Eigen::Vector3d, Eigen::Vector3d> PerpendicularAxes(const Eigen::Vector3d& direction) {
  const Eigen::Vector3d d = direction.normalized();
  Eigen::Vector3d helper = std::abs(d.x()) < 0.9 ? kLeft : kUp;
  const Eigen::Vector3d a1 = (helper - helper.dot(d) * d).normalized();
  return {a1, d.cross(a1)};
}

// Kabsch: the rotation R minimising sum |R a_i - b_i|^2 (columns of a, b).
Eigen::Matrix3d Kabsch(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b) {
  const Eigen::Matrix3d h = a * b.transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1;
  return svd.matrixV() * d * svd.matrixU().transpose();
}

double Median(std::vector<double> values) {
  KINEMO_CHECK(!values.empty());
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  double m = values[mid];
  if (values.size() % 2 == 0) m = 0.5 * (m + *std::max_element(values.begin(), values.begin() + mid));
  return m;
}

}  // namespace

std::string_view ToString(JointDofKind kind) {
  switch (kind) {
    case JointDofKind::kRoot: return "root";
    case JointDofKind::kFixed: return "fixed";
    case JointDofKind::kHinge: return "hinge";
    case JointDofKind::kSwing: return "swing";
    case JointDofKind::kBall: return "ball";
  }
  return "?";
}

bool ModelOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0))
    return fail(fmt::format("ModelOptions.min_confidence must be in [0, 1], got {}", min_confidence));
  if (min_frames_per_bone < 1)
    return fail(fmt::format("ModelOptions.min_frames_per_bone must be >= 1, got {}",
                            min_frames_per_bone));
  return true;
}

std::vector<int> MirroredJoints(const SkeletonLayout& layout) {
  const int n = layout.num_joints();
  std::vector<int> mirror(n, -1);
  auto swap_side = [](std::string name) {
    std::string lower = Lower(name);
    for (auto [from, to] : {std::pair{"left", "right"}, std::pair{"right", "left"}}) {
      if (auto pos = lower.find(from); pos != std::string::npos) {
        std::string out = lower;
        out.replace(pos, std::string_view(from).size(), to);
        return out;
      }
    }
    if (name.size() >= 2 && std::isupper(static_cast<unsigned char>(name[1])) &&
        (name[0] == 'L' || name[0] == 'R'))
      return Lower(std::string(1, name[0] == 'L' ? 'R' : 'L') + name.substr(1));
    return std::string();
  };
  for (int i = 0; i < n; ++i) {
    const std::string target = swap_side(layout.joint_name(i));
    if (target.empty()) continue;
    for (int k = 0; k < n; ++k)
      if (k != i && Lower(layout.joint_name(k)) == target) mirror[i] = k;
  }
  return mirror;
}

Eigen::Vector3d CanonicalRestDirection(const SkeletonLayout& layout, int joint) {
  const int parent = layout.parent(joint);
  if (parent < 0) return Eigen::Vector3d::Zero();
  if (const auto& offsets = layout.rest_offsets();
      !offsets.empty() && offsets[joint].norm() > 1e-9)
    return offsets[joint].normalized();
  if (auto core = CoreOf(layout, joint)) {
    switch (*core) {
      case CoreJoint::kSpine:
      case CoreJoint::kNeck:
      case CoreJoint::kHead: return kUp;
      case CoreJoint::kLeftShoulder:
      case CoreJoint::kLeftHip: return kLeft;
      case CoreJoint::kRightShoulder:
      case CoreJoint::kRightHip: return -kLeft;
      default: return -kUp;  // arms hang, legs stand: elbows, wrists, knees, ankles below
    }
  }
  // Joints outside the core: feet and toes point forward; sided children of a
  // multi-child joint (collars, hip markers) point to their side; everything else
  // continues its parent bone (hands after wrists, head tips after heads).
  const std::string lower = Lower(layout.joint_name(joint));
  if (lower.find("foot") != std::string::npos || lower.find("toe") != std::string::npos ||
      lower.find("heel") != std::string::npos)
    return kForward;
  const int side = SideFromName(layout.joint_name(joint));
  if (layout.children(parent).size() >= 2 && side != 0 &&
      SideFromName(layout.joint_name(parent)) == 0)
    return side * kLeft;
  if (layout.parent(parent) < 0) return kUp;
  return CanonicalRestDirection(layout, parent);
}

KinematicModel::KinematicModel(LayoutPtr layout, const std::vector<double>& bone_lengths_m,
                               const std::vector<Eigen::Vector3d>& rest_directions)
    : layout_(std::move(layout)) {
  if (!layout_) throw InvalidArgument("kinematic model: no layout");
  const SkeletonLayout& l = *layout_;
  const int n = l.num_joints();
  if (n > kMaxModelJoints)
    throw InvalidArgument(fmt::format("kinematic model: layout '{}' has {} joints, at most {} supported",
                                      l.id(), n, kMaxModelJoints));
  if (n < 2) throw InvalidArgument(fmt::format("kinematic model: layout '{}' has fewer than 2 joints", l.id()));
  const auto& pelvis = l.core(CoreJoint::kPelvis);
  if (!pelvis.available() || pelvis.is_midpoint() || pelvis.joint_a != l.root())
    throw InvalidArgument(fmt::format(
        "kinematic model: layout '{}' is rooted at '{}', not at the hip centre (pelvis); fit its "
        "core-16 skeleton instead (ToCoreLayout)",
        l.id(), l.joint_name(l.root())));
  if (static_cast<int>(bone_lengths_m.size()) != n)
    throw InvalidArgument(fmt::format("kinematic model: {} bone lengths for {} joints",
                                      bone_lengths_m.size(), n));
  if (!rest_directions.empty() && static_cast<int>(rest_directions.size()) != n)
    throw InvalidArgument(fmt::format("kinematic model: {} rest directions for {} joints",
                                      rest_directions.size(), n));
  order_ = l.topological_order();
  joints_.resize(n);
  ancestor_angles_.resize(n);
  for (int j : order_) {
    ModelJoint& mj = joints_[j];
    mj.parent = l.parent(j);
    mj.core = CoreOf(l, j);
    if (mj.parent >= 0) {
      const double length = bone_lengths_m[j];
      if (!std::isfinite(length) || length <= 0.0)
        throw InvalidArgument(fmt::format("kinematic model: bone {} -> {} has length {} m",
                                          l.joint_name(mj.parent), l.joint_name(j), length));
      Eigen::Vector3d dir =
          rest_directions.empty() ? CanonicalRestDirection(l, j) : rest_directions[j];
      if (!dir.allFinite() || dir.norm() < 1e-9)
        throw InvalidArgument(fmt::format("kinematic model: bone {} -> {} has no rest direction",
                                          l.joint_name(mj.parent), l.joint_name(j)));
      mj.bone_length_m = length;
      mj.offset = length * dir.normalized();
    }
    // Degrees of freedom.
    const auto& children = l.children(j);
    mj.first_angle = num_angles();
    if (mj.parent < 0) {
      mj.kind = JointDofKind::kRoot;
    } else if (children.empty()) {
      mj.kind = JointDofKind::kFixed;
    } else {
      const std::string& name = l.joint_name(j);
      auto add = [&](const std::string& suffix, const Eigen::Vector3d& axis, double lo, double hi,
                     bool limited) {
        AngleDof a;
        a.name = name + "." + suffix;
        a.axis = axis.normalized();
        a.lower_rad = lo;
        a.upper_rad = hi;
        a.has_limit = limited;
        angles_.push_back(a);
        angle_joint_.push_back(j);
      };
      std::optional<AnatomicalJoint> anatomy = mj.core ? AnatomyOf(*mj.core) : std::nullopt;
      if (anatomy && children.size() >= 2 && anatomy->kind != JointDofKind::kBall)
        anatomy.reset();  // e.g. a layout with two children at the elbow: generic ball
      if (anatomy) {
        mj.kind = anatomy->kind;
        const bool right = IsRightSide(*mj.core);
        for (const auto& a : anatomy->angles)
          add(a.name, right ? MirrorAxis(a.axis) : a.axis, a.lower_deg * kDeg, a.upper_deg * kDeg,
              true);
      } else if (children.size() == 1) {
        mj.kind = JointDofKind::kSwing;
        const Eigen::Vector3d child_dir = rest_directions.empty()
                                              ? CanonicalRestDirection(l, children[0])
                                              : rest_directions[children[0]];
        const auto [a1, a2] = PerpendicularAxes(child_dir);
        add("swing0", a1, -AngleDof::kPi, AngleDof::kPi, false);
        add("swing1", a2, -AngleDof::kPi, AngleDof::kPi, false);
      } else {
        mj.kind = JointDofKind::kBall;
        add("x", kLeft, -AngleDof::kPi, AngleDof::kPi, false);
        add("y", kUp, -AngleDof::kPi, AngleDof::kPi, false);
        add("z", kForward, -AngleDof::kPi, AngleDof::kPi, false);
      }
    }
    mj.num_angles = num_angles() - mj.first_angle;
  }
  for (const AngleDof& a : angles_) {
    int code = 0;
    for (int k = 0; k < 3; ++k)
      if (std::abs(std::abs(a.axis[k]) - 1.0) < 1e-15) code = (k + 1) * (a.axis[k] > 0 ? 1 : -1);
    axis_code_.push_back(code);
  }
  // Angles moving each joint: those of its strict ancestors.
  for (int j : order_) {
    const int p = joints_[j].parent;
    if (p < 0) continue;
    auto& list = ancestor_angles_[j];
    list = ancestor_angles_[p];
    for (int a = 0; a < joints_[p].num_angles; ++a) list.push_back(joints_[p].first_angle + a);
    std::sort(list.begin(), list.end());
  }
}

Pose KinematicModel::RestPose() const {
  Pose pose;
  pose.angles = Eigen::VectorXd::Zero(num_angles());
  return pose;
}

std::string_view ToString(BoneLengthSource source) {
  switch (source) {
    case BoneLengthSource::kNone: return "none";
    case BoneLengthSource::kMeasured: return "measured";
    case BoneLengthSource::kLowConfidence: return "low_confidence";
    case BoneLengthSource::kMirrored: return "mirrored";
    case BoneLengthSource::kRestOffset: return "rest_offset";
    case BoneLengthSource::kParentBone: return "parent_bone";
  }
  return "unknown";
}

namespace {

// ModelOptions::estimate_unseen_bones: fills the bones left at kNone (other than the
// root), in topological order so a parent bone is known before its children.
void EstimateUnseenBones(const Motion& motion, std::vector<double>* lengths,
                         std::vector<BoneLengthSource>* source) {
  const SkeletonLayout& layout = motion.layout();
  const std::vector<int> mirror = MirroredJoints(layout);
  const auto& rest = layout.rest_offsets();
  // Body size relative to the layout's rest pose, from the measured bones.
  std::vector<double> ratios;
  if (!rest.empty())
    for (int j = 0; j < layout.num_joints(); ++j)
      if ((*source)[j] == BoneLengthSource::kMeasured && rest[j].norm() > 1e-9)
        ratios.push_back((*lengths)[j] / rest[j].norm());
  const double size_ratio = ratios.empty() ? 0.0 : Median(ratios);
  for (int j : layout.topological_order()) {
    const int p = layout.parent(j);
    if (p < 0 || (*source)[j] != BoneLengthSource::kNone) continue;
    std::vector<double> present;
    for (int f = 0; f < motion.num_frames(); ++f)
      if (!motion.is_missing(f, j) && !motion.is_missing(f, p) && motion.confidence(f, j) > 0.0 &&
          motion.confidence(f, p) > 0.0) {
        const double length = (motion.position(f, j) - motion.position(f, p)).norm();
        if (std::isfinite(length) && length > 0) present.push_back(length);
      }
    const int m = mirror[j];
    if (!present.empty()) {
      (*lengths)[j] = Median(present);
      (*source)[j] = BoneLengthSource::kLowConfidence;
    } else if (m >= 0 && m != j && (*source)[m] != BoneLengthSource::kNone) {
      (*lengths)[j] = (*lengths)[m];
      (*source)[j] = BoneLengthSource::kMirrored;
    } else if (size_ratio > 0.0 && rest[j].norm() > 1e-9) {
      (*lengths)[j] = size_ratio * rest[j].norm();
      (*source)[j] = BoneLengthSource::kRestOffset;
    } else if (const int g = layout.parent(p); g >= 0 && (*lengths)[p] > 0.0) {
      (*lengths)[j] = (*lengths)[p];
      (*source)[j] = BoneLengthSource::kParentBone;
    } else {
      throw InvalidArgument(fmt::format(
          "kinematic model: bone {} -> {} is never seen and has no mirrored, rest-pose or parent "
          "bone to estimate it from",
          layout.joint_name(p), layout.joint_name(j)));
    }
  }
}

}  // namespace

KinematicModel BuildKinematicModel(const Motion& motion, const ModelOptions& options,
                                   ModelSummary* summary) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(error);
  if (!motion.layout_ptr()) throw InvalidArgument("kinematic model: motion has no layout");
  if (motion.empty()) throw InvalidArgument("kinematic model: motion has no frames");
  const SkeletonLayout& layout = motion.layout();
  const int n = layout.num_joints();
  auto confident = [&](int f, int j) {
    return motion.confidence(f, j) >= options.min_confidence && !motion.is_missing(f, j);
  };
  // Bone lengths: median over confident frames.
  std::vector<std::vector<double>> samples(n);
  for (int f = 0; f < motion.num_frames(); ++f)
    for (const Bone& b : layout.bones())
      if (confident(f, b.parent) && confident(f, b.child)) {
        const double length = (motion.position(f, b.child) - motion.position(f, b.parent)).norm();
        if (std::isfinite(length) && length > 0) samples[b.child].push_back(length);
      }
  std::vector<double> lengths(n, 0.0), spread(n, 0.0);
  std::vector<int> counts(n, 0);
  std::vector<BoneLengthSource> source(n, BoneLengthSource::kNone);
  for (const Bone& b : layout.bones()) {
    const auto& s = samples[b.child];
    counts[b.child] = static_cast<int>(s.size());
    if (static_cast<int>(s.size()) < options.min_frames_per_bone && options.estimate_unseen_bones)
      continue;  // bridged below, once every measurable bone is known
    if (static_cast<int>(s.size()) < options.min_frames_per_bone)
      throw InvalidArgument(fmt::format(
          "kinematic model: bone {} -> {} has {} frames with both ends at confidence >= {} "
          "(need {}); the recording cannot calibrate it",
          layout.joint_name(b.parent), layout.joint_name(b.child), s.size(), options.min_confidence,
          options.min_frames_per_bone));
    lengths[b.child] = Median(s);
    source[b.child] = BoneLengthSource::kMeasured;
    std::vector<double> deviation;
    deviation.reserve(s.size());
    for (double v : s) deviation.push_back(std::abs(v - lengths[b.child]));
    spread[b.child] = Median(deviation);
  }
  if (options.estimate_unseen_bones) EstimateUnseenBones(motion, &lengths, &source);
  if (options.symmetric_bone_lengths) {
    lengths = internal::AverageMirroredBoneLengths(layout, lengths);
  }
  // Rest directions of multi-child joints: per confident frame, the Kabsch rotation from
  // the reference directions to the observed ones; observed directions rotated back and
  // averaged. Two passes (the second uses the first's mean as reference).
  std::vector<Eigen::Vector3d> directions(n, Eigen::Vector3d::Zero());
  for (int j = 0; j < n; ++j)
    if (layout.parent(j) >= 0) directions[j] = CanonicalRestDirection(layout, j);
  if (options.estimate_rest_directions) {
    for (int j = 0; j < n; ++j) {
      const auto& children = layout.children(j);
      const int k = static_cast<int>(children.size());
      if (k < 2) continue;
      Eigen::Matrix3Xd reference(3, k);
      for (int c = 0; c < k; ++c) reference.col(c) = directions[children[c]];
      // Collinear reference directions cannot define a frame: keep the canonical ones.
      bool spans = false;
      for (int c = 1; c < k && !spans; ++c)
        spans = reference.col(0).cross(reference.col(c)).norm() > 0.2;
      if (!spans) continue;
      for (int pass = 0; pass < 2; ++pass) {
        Eigen::Matrix3Xd sum = Eigen::Matrix3Xd::Zero(3, k);
        int used = 0;
        for (int f = 0; f < motion.num_frames(); ++f) {
          if (!confident(f, j)) continue;
          Eigen::Matrix3Xd observed(3, k);
          bool ok = true;
          for (int c = 0; c < k && ok; ++c) {
            ok = confident(f, children[c]);
            if (!ok) break;
            const Eigen::Vector3d v = motion.position(f, children[c]) - motion.position(f, j);
            ok = v.norm() > 1e-6;
            if (ok) observed.col(c) = v.normalized();
          }
          if (!ok) continue;
          const Eigen::Matrix3d r = Kabsch(reference, observed);
          sum += r.transpose() * observed;
          ++used;
        }
        if (used == 0) break;
        for (int c = 0; c < k; ++c) reference.col(c) = sum.col(c).normalized();
      }
      for (int c = 0; c < k; ++c) directions[children[c]] = reference.col(c);
    }
  }
  if (summary) {
    summary->frames_used_for_lengths = motion.num_frames();
    summary->samples_per_bone = counts;
    summary->bone_source = source;
    summary->length_spread_m = spread;
    summary->message = fmt::format("{} bones calibrated from {} frames", layout.bones().size(),
                                   motion.num_frames());
  }
  return KinematicModel(motion.layout_ptr(), lengths, directions);
}

namespace {
// r <- r * R(axis, angle) for a coordinate axis (code = +-(1 + index)): two columns change.
inline void RotateAboutCoordinateAxis(int code, double angle, Eigen::Matrix3d* r) {
  const int k = std::abs(code) - 1;
  const double theta = code > 0 ? angle : -angle;
  const double c = std::cos(theta), s = std::sin(theta);
  // The two columns spanning the plane of rotation, in right-handed order.
  const int i = (k + 1) % 3, j = (k + 2) % 3;
  const Eigen::Vector3d ci = r->col(i), cj = r->col(j);
  r->col(i) = c * ci + s * cj;
  r->col(j) = c * cj - s * ci;
}
}  // namespace

void ForwardKinematics(const KinematicModel& model, const Pose& pose, FkResult* result) {
  KINEMO_CHECK(pose.angles.size() == model.num_angles());
  const Eigen::Matrix3d& root_r = pose.root_rotation;
  result->dof_axis[3] = root_r.col(1);  // local Y-X-Z increments at zero
  result->dof_axis[4] = root_r.col(0);
  result->dof_axis[5] = root_r.col(2);
  for (int j : model.order()) {
    const ModelJoint& mj = model.joint(j);
    Eigen::Matrix3d r;
    if (mj.parent < 0) {
      result->position[j] = pose.root_translation;
      r = root_r;
    } else {
      const Eigen::Matrix3d& parent_r = result->rotation[mj.parent];
      result->position[j] = result->position[mj.parent] + parent_r * mj.offset;
      r = parent_r;
      for (int k = 0; k < mj.num_angles; ++k) {
        const int a = mj.first_angle + k;
        const int code = model.axis_code(a);
        if (code != 0) {
          result->dof_axis[6 + a] = code > 0 ? r.col(code - 1) : Eigen::Vector3d(-r.col(-code - 1));
          RotateAboutCoordinateAxis(code, pose.angles[a], &r);
        } else {
          const Eigen::Vector3d& axis = model.angle(a).axis;
          result->dof_axis[6 + a] = r * axis;
          r = r * AxisRotation(axis, pose.angles[a]);
        }
      }
    }
    result->rotation[j] = r;
  }
}

void ForwardKinematicsHomogeneous(const KinematicModel& model, const Pose& pose,
                                  std::vector<Eigen::Vector3d>* positions) {
  const int n = model.num_joints();
  positions->assign(n, Eigen::Vector3d::Zero());
  for (int j = 0; j < n; ++j) {
    std::vector<int> path;  // root ... j
    for (int k = j; k >= 0; k = model.joint(k).parent) path.push_back(k);
    std::reverse(path.begin(), path.end());
    Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
    t.topLeftCorner<3, 3>() = pose.root_rotation;
    t.topRightCorner<3, 1>() = pose.root_translation;
    for (std::size_t i = 1; i < path.size(); ++i) {
      const ModelJoint& parent = model.joint(path[i - 1]);
      // The parent's own rotation (identity for the root: already in t), then the offset.
      Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
      Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
      for (int k = 0; k < parent.num_angles; ++k) {
        const int a = parent.first_angle + k;
        rot = rot * RodriguesRotation(model.angle(a).axis, pose.angles[a]);
      }
      local.topLeftCorner<3, 3>() = rot;
      Eigen::Matrix4d translate = Eigen::Matrix4d::Identity();
      translate.topRightCorner<3, 1>() = model.joint(path[i]).offset;
      t = t * local * translate;
    }
    (*positions)[j] = t.topRightCorner<3, 1>();
  }
}

Eigen::Vector3d PositionDerivative(const KinematicModel& model, const FkResult& fk, int joint,
                                   int dof) {
  if (dof < 3) return Eigen::Vector3d::Unit(dof);
  const int root = model.order().front();
  if (dof < 6) return fk.dof_axis[dof].cross(fk.position[joint] - fk.position[root]);
  const int a = dof - 6;
  const auto& list = model.ancestor_angles(joint);
  if (!std::binary_search(list.begin(), list.end(), a)) return Eigen::Vector3d::Zero();
  return fk.dof_axis[dof].cross(fk.position[joint] - fk.position[model.angle_joint(a)]);
}

Eigen::MatrixXd PositionJacobian(const KinematicModel& model, const FkResult& fk) {
  Eigen::MatrixXd jac(3 * model.num_joints(), model.num_dofs());
  for (int j = 0; j < model.num_joints(); ++j)
    for (int d = 0; d < model.num_dofs(); ++d)
      jac.block<3, 1>(3 * j, d) = PositionDerivative(model, fk, j, d);
  return jac;
}

void ApplyIncrement(const KinematicModel& model, const double* delta, Pose* pose) {
  pose->root_translation += Eigen::Vector3d(delta[0], delta[1], delta[2]);
  pose->root_rotation = pose->root_rotation * AxisRotation(kUp, delta[3]) *
                        AxisRotation(kLeft, delta[4]) * AxisRotation(kForward, delta[5]);
  for (int a = 0; a < model.num_angles(); ++a) pose->angles[a] += delta[6 + a];
}

Eigen::Matrix3d JointLocalRotation(const KinematicModel& model, int joint,
                                   const Eigen::VectorXd& angles) {
  const ModelJoint& mj = model.joint(joint);
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (int k = 0; k < mj.num_angles; ++k) {
    const int a = mj.first_angle + k;
    r = r * AxisRotation(model.angle(a).axis, angles[a]);
  }
  return r;
}

Eigen::Vector3d RootYawPitchRoll(const Eigen::Matrix3d& r) {
  // R = R_Y(yaw) R_X(pitch) R_Z(roll): r(1,2) = -sin(pitch).
  const double pitch = std::asin(std::clamp(-r(1, 2), -1.0, 1.0));
  const double yaw = std::atan2(r(0, 2), r(2, 2));
  const double roll = std::atan2(r(1, 0), r(1, 1));
  return {yaw, pitch, roll};
}

}  // namespace kinemo::fit
