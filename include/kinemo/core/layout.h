// Skeleton layouts: immutable descriptions of a set of joints and the tree that connects
// them (joint names, parent per joint, bones), shared by every motion that uses them.
//
// Every layout maps onto a documented common core of 16 joints (CoreJoint) so that the
// later stages (fitting, features, evaluation) work on any layout; see
// docs/CONVENTIONS.md for the definitions and docs/FORMATS.md for the per-layout mapping.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace kinemo {

// The common core of joints that every later stage may rely on.
enum class CoreJoint {
  kPelvis,  // hip centre, the root of fitted skeletons (METHOD.md step 3)
  kSpine,   // mid spine / chest
  kNeck,    // base of the neck, between the shoulders
  kHead,
  kLeftShoulder,
  kRightShoulder,
  kLeftElbow,
  kRightElbow,
  kLeftWrist,
  kRightWrist,
  kLeftHip,
  kRightHip,
  kLeftKnee,
  kRightKnee,
  kLeftAnkle,
  kRightAnkle,
};
inline constexpr int kNumCoreJoints = 16;

std::string_view ToString(CoreJoint joint);              // "pelvis", "left_shoulder", ...
std::optional<CoreJoint> CoreJointFromString(std::string_view name);

// How a layout provides a core joint: one of its joints, the midpoint of two of its joints
// (e.g. the pelvis of COCO layouts is the midpoint of the hips), or not at all.
struct CoreJointSource {
  int joint_a = -1;  // -1: the layout has no such joint
  int joint_b = -1;  // >= 0: the core joint is the midpoint of joint_a and joint_b

  bool available() const { return joint_a >= 0; }
  bool is_midpoint() const { return joint_b >= 0; }
};

struct Bone {
  int parent = -1;
  int child = -1;
};

class SkeletonLayout {
 public:
  // Validates the description and throws InvalidArgument when it is not a tree: names
  // must be unique and non-empty, exactly one root (parent -1), every parent index in
  // range, no cycles. `core` maps core joints; by default it is derived from joint names
  // (see GuessCoreMapping). `rest_offsets` (optional) are parent->child offsets in metres.
  SkeletonLayout(std::string id, std::vector<std::string> joint_names, std::vector<int> parents,
                 std::optional<std::array<CoreJointSource, kNumCoreJoints>> core = std::nullopt,
                 std::vector<Eigen::Vector3d> rest_offsets = {});

  const std::string& id() const { return id_; }
  int num_joints() const { return static_cast<int>(names_.size()); }
  const std::vector<std::string>& joint_names() const { return names_; }
  const std::string& joint_name(int joint) const;
  int parent(int joint) const;
  const std::vector<int>& parents() const { return parents_; }
  const std::vector<int>& children(int joint) const;
  int root() const { return root_; }
  // Joints ordered so that every parent precedes its children.
  const std::vector<int>& topological_order() const { return order_; }
  // One bone per non-root joint, in topological order.
  const std::vector<Bone>& bones() const { return bones_; }
  const std::vector<Eigen::Vector3d>& rest_offsets() const { return rest_offsets_; }

  // Index of a joint by name (case-insensitive), or nullopt.
  std::optional<int> FindJoint(std::string_view name) const;
  // As FindJoint, but throws InvalidArgument naming the layout when absent.
  int JointIndex(std::string_view name) const;

  const CoreJointSource& core(CoreJoint joint) const {
    return core_[static_cast<int>(joint)];
  }
  const std::array<CoreJointSource, kNumCoreJoints>& core_mapping() const { return core_; }
  // True when every core joint is available.
  bool has_full_core() const;

 private:
  std::string id_;
  std::vector<std::string> names_;
  std::vector<int> parents_;
  std::vector<std::vector<int>> children_;
  std::vector<int> order_;
  std::vector<Bone> bones_;
  std::vector<Eigen::Vector3d> rest_offsets_;
  std::array<CoreJointSource, kNumCoreJoints> core_;
  int root_ = -1;
};

using LayoutPtr = std::shared_ptr<const SkeletonLayout>;

// Derives the core mapping from conventional joint names of the built-in layouts
// (e.g. "LShoulder", "ShoulderLeft", "left_shoulder", "Left upper arm").
std::array<CoreJointSource, kNumCoreJoints> GuessCoreMapping(
    const std::vector<std::string>& joint_names);

// The registry of built-in layouts, by stable lowercase id:
// kinect_v1, kinect_v2, openpose_body25, openpose_body25b, coco17, coco18, h36m17,
// mediapipe33, uiprmd22, keraal_vicon17, core16.
std::vector<std::string> RegisteredLayoutIds();
// Throws InvalidArgument listing the known ids when `id` is unknown.
LayoutPtr GetLayout(std::string_view id);
LayoutPtr FindLayout(std::string_view id);  // nullptr when unknown

// The registered layout whose joint names are exactly `joint_names` (in order,
// case-insensitive), or nullptr.
LayoutPtr DetectLayout(const std::vector<std::string>& joint_names);

// The layout of the common core itself: the 16 core joints, rooted at the pelvis.
LayoutPtr CoreLayout();

}  // namespace kinemo
