// The kinematic tree the skeleton fit works on (METHOD.md step 3): root at the hip centre
// with 6 degrees of freedom, Euler angles per joint relative to its parent, bone lengths
// per subject held fixed, rest directions from the layout.
//
// Model (immutable, shared) and per-call data are separate, Pinocchio style: a
// KinematicModel is built once per subject (BuildKinematicModel) and then used by free
// functions (ForwardKinematics, PositionJacobian) that take a Pose and write into caller
// storage without allocating.
//
// Conventions (docs/CONVENTIONS.md): metres, radians, right-handed, +Y up. The body frame
// of the rest pose: +X the subject's left, +Y up, +Z forward (the subject faces +Z).
//
// Degrees of freedom per joint (documented in docs/ARCHITECTURE.md, section fit):
//  - root: translation (3) + rotation (3). The rotation is stored as a matrix; the solver
//    moves it by local Y-X-Z Euler increments around the current value (re-centred after
//    every step), so the root has no gimbal lock at any body orientation.
//  - joints with one child: the twist about the bone to the child is not observable from
//    joint positions (the child's own rotation absorbs it), so it is not a variable.
//    Elbows and knees are 1-DoF hinges (flexion); the shoulder and hip carry the twist
//    instead (3 DoF, observable when the elbow/knee is bent, held by the weak pose prior
//    when it is straight); other single-child joints have 2 swing angles.
//  - joints with several children (chest, wrist with hand and thumb): 3 Euler angles.
//  - leaves: none.
// Per-joint Euler orders are chosen so that the singular configuration (middle angle at
// +-90 degrees) is outside the joint's normal range; see JointDofKind and kinematic_model.cc.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "kinemo/core/layout.h"
#include "kinemo/core/motion.h"

namespace kinemo::fit {

// Upper bounds used for fixed-capacity workspaces (no allocation in the per-frame loop).
inline constexpr int kMaxModelJoints = 64;
inline constexpr int kMaxModelDofs = 6 + 3 * kMaxModelJoints;

// How a joint moves relative to its parent.
enum class JointDofKind {
  kRoot,     // 6 DoF (translation + rotation)
  kFixed,    // a leaf: no rotation variable
  kHinge,    // 1 angle (elbow and knee flexion)
  kSwing,    // 2 angles: swing of the single child bone, twist locked
  kBall,     // 3 angles
};
std::string_view ToString(JointDofKind kind);

// One rotational degree of freedom: a rotation about `axis` (unit vector in the joint's
// local frame, applied after the previous angles of the same joint: intrinsic order).
struct AngleDof {
  std::string name;            // e.g. "left_elbow.flexion", "spine.angle0"
  Eigen::Vector3d axis;        // unit, local frame
  double lower_rad = -kPi;     // anatomical range (soft limit in the fit)
  double upper_rad = kPi;
  bool has_limit = false;      // false: no anatomical range is known for this angle

  static constexpr double kPi = 3.14159265358979323846;
};

struct ModelJoint {
  int parent = -1;                  // model (= layout) index, -1 for the root
  JointDofKind kind = JointDofKind::kFixed;
  int first_angle = 0;              // index of its first angle in Pose::angles
  int num_angles = 0;
  // Parent->joint offset in the parent's frame: bone length x rest direction.
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  double bone_length_m = 0.0;
  // Which CoreJoint the joint is (for the anatomical table), if any.
  std::optional<CoreJoint> core;
};

// An articulated pose of a model: what the fit solves for.
struct Pose {
  Eigen::Vector3d root_translation = Eigen::Vector3d::Zero();  // world position of the root
  Eigen::Matrix3d root_rotation = Eigen::Matrix3d::Identity();  // world_R_root
  Eigen::VectorXd angles;  // KinematicModel::num_angles() Euler angles, radians
};

// How bone lengths and rest directions are estimated from a recording.
struct ModelOptions {
  // Joints with confidence below this are not used for bone lengths. 0.6 keeps Kinect
  // "tracked" joints (confidence 1) and drops "inferred" ones (0.5), which the SDK marks
  // as guessed (Kinect for Windows SDK 2.0, TrackingState).
  double min_confidence = 0.6;
  // Average the lengths of mirrored bones (left/right), which halves their variance;
  // real left/right differences in adults are a few millimetres (Auerbach & Ruff 2006,
  // J. Anat. 208: 1-2% bilateral asymmetry in long bones), well under Kinect noise.
  bool symmetric_bone_lengths = true;
  // Estimate the rest directions of the children of multi-child joints (hips around the
  // pelvis, shoulders and neck around the chest) from the recording (Kabsch alignment per
  // frame, averaged), because every sensor places these joints differently; the
  // canonical directions are used when false.
  bool estimate_rest_directions = true;
  // Bones with fewer confident frames than this get an error (the model would be a guess),
  // unless estimate_unseen_bones is set.
  int min_frames_per_bone = 1;
  // Bridge bones that are (almost) never confidently seen instead of refusing the
  // recording: such a bone takes, in this order, the median over frames where both ends
  // are present at any confidence > 0; its mirrored bone's length; the layout's rest
  // offset scaled by the body's size (median measured/rest ratio of the calibrated
  // bones); its parent bone's length. A depth camera leaves some joints unseen for a
  // whole recording (a head tip above the head, feet out of view, a side turned away);
  // the fit still needs the whole tree. ModelSummary::bone_source says which bones were
  // estimated and how. Off by default: with clean mocap input an unseen bone is an error.
  bool estimate_unseen_bones = false;

  bool IsValid(std::string* error) const;
};

// How a bone's length was obtained (ModelOptions::estimate_unseen_bones).
enum class BoneLengthSource {
  kNone,            // the root: no bone
  kMeasured,        // median over frames with both ends confident
  kLowConfidence,   // median over frames with both ends present at any confidence
  kMirrored,        // the mirrored bone's length
  kRestOffset,      // the layout's rest offset scaled by the body's size
  kParentBone,      // the parent bone's length (nothing else known)
};
std::string_view ToString(BoneLengthSource source);

struct ModelSummary {
  int frames_used_for_lengths = 0;
  std::vector<BoneLengthSource> bone_source;  // per model joint (kNone for the root)
  std::vector<int> samples_per_bone;       // per model joint (0 for the root)
  std::vector<double> length_spread_m;     // per model joint: median absolute deviation
  std::string message;
};

class KinematicModel {
 public:
  // Builds a model on `layout`'s tree (the layout's root must be the core pelvis) with
  // the given parent->child bone lengths per joint (entry of the root ignored) and
  // optional rest directions (unit, parent frame; empty = from the layout's rest offsets
  // where they are non-zero, else the canonical table in kinematic_model.cc). Throws
  // InvalidArgument when the layout is not usable (root is not the pelvis, too many
  // joints) or a length is not positive and finite.
  KinematicModel(LayoutPtr layout, const std::vector<double>& bone_lengths_m,
                 const std::vector<Eigen::Vector3d>& rest_directions = {});

  const SkeletonLayout& layout() const { return *layout_; }
  const LayoutPtr& layout_ptr() const { return layout_; }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  int num_angles() const { return static_cast<int>(angles_.size()); }
  // Solver variables: 3 translation + 3 root rotation + angles.
  int num_dofs() const { return 6 + num_angles(); }
  const ModelJoint& joint(int j) const { return joints_[j]; }
  const AngleDof& angle(int a) const { return angles_[a]; }
  const std::vector<AngleDof>& angles() const { return angles_; }
  // Joints in an order where every parent precedes its children.
  const std::vector<int>& order() const { return order_; }
  // Per joint: the angle indices that move it (angles of its strict ancestors), sorted.
  const std::vector<int>& ancestor_angles(int j) const { return ancestor_angles_[j]; }
  // Pivot joint of an angle (the joint it belongs to).
  int angle_joint(int a) const { return angle_joint_[a]; }
  // 1 + axis index (1 = X, 2 = Y, 3 = Z) with the axis' sign when an angle's axis is a
  // coordinate axis, 0 otherwise (forward kinematics then rotates two columns only).
  int axis_code(int a) const { return axis_code_[a]; }

  // The zero pose: rest directions, root at the origin.
  Pose RestPose() const;

 private:
  LayoutPtr layout_;
  std::vector<ModelJoint> joints_;
  std::vector<AngleDof> angles_;
  std::vector<int> angle_joint_;
  std::vector<int> axis_code_;
  std::vector<int> order_;
  std::vector<std::vector<int>> ancestor_angles_;
};

// Estimates bone lengths (median over frames where both ends have confidence >=
// min_confidence, optional left/right symmetry) and rest directions from `motion` and
// builds the model on the motion's layout. Throws InvalidArgument when the layout is not
// usable or a bone has too few confident frames (message names the bone).
KinematicModel BuildKinematicModel(const Motion& motion, const ModelOptions& options = {},
                                   ModelSummary* summary = nullptr);

// The mirrored joint of each joint (left<->right by name), or -1.
std::vector<int> MirroredJoints(const SkeletonLayout& layout);

// The canonical rest direction (unit, body frame of the rest pose) of the bone from
// `joint`'s parent to `joint`.
Eigen::Vector3d CanonicalRestDirection(const SkeletonLayout& layout, int joint);

// ---- Forward kinematics and Jacobians (no allocation; caller provides storage) ----

// Per-call results of forward kinematics.
struct FkResult {
  std::array<Eigen::Vector3d, kMaxModelJoints> position;   // world joint positions
  std::array<Eigen::Matrix3d, kMaxModelJoints> rotation;   // world_R_joint (after its angles)
  // World axis of each solver DoF: 0-2 unused (translation), 3-5 root rotation axes,
  // 6 + a the axis of angle a.
  std::array<Eigen::Vector3d, kMaxModelDofs> dof_axis;
};

// Forward kinematics by recursion over the tree (the fast route).
void ForwardKinematics(const KinematicModel& model, const Pose& pose, FkResult* result);

// Forward kinematics by composing 4x4 homogeneous transforms per joint from scratch
// (the second route, for tests).
void ForwardKinematicsHomogeneous(const KinematicModel& model, const Pose& pose,
                                  std::vector<Eigen::Vector3d>* positions);

// d(position of `joint`)/d(solver DoF `dof`) after ForwardKinematics: the translation
// DoFs give unit vectors, rotations give axis x (p_joint - p_pivot); zero when the DoF
// does not move the joint. Root rotation DoFs are the local Y-X-Z increments of
// ApplyIncrement.
Eigen::Vector3d PositionDerivative(const KinematicModel& model, const FkResult& fk, int joint,
                                   int dof);

// The full 3*num_joints x num_dofs position Jacobian (dense; for tests and batch).
Eigen::MatrixXd PositionJacobian(const KinematicModel& model, const FkResult& fk);

// pose <- pose (+) delta: translation += delta[0..2], root rotation right-multiplied by
// R_Y(delta[3]) R_X(delta[4]) R_Z(delta[5]), angles += delta[6..].
void ApplyIncrement(const KinematicModel& model, const double* delta, Pose* pose);

// Rotation of an intrinsic sequence of angles about the joint's local axes.
Eigen::Matrix3d JointLocalRotation(const KinematicModel& model, int joint,
                                   const Eigen::VectorXd& angles);

// Root orientation as yaw (about +Y), pitch (about +X), roll (about +Z), intrinsic Y-X-Z,
// radians: the order in which a standing body's common rotation (yaw) comes first.
Eigen::Vector3d RootYawPitchRoll(const Eigen::Matrix3d& root_rotation);

}  // namespace kinemo::fit
