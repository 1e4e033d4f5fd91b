#include "kinemo/core/layout.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <mutex>
#include <unordered_set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "kinemo/core/error.h"

namespace kinemo {
namespace {

constexpr std::array<std::string_view, kNumCoreJoints> kCoreJointNames = {
    "pelvis",      "spine",       "neck",       "head",        "left_shoulder", "right_shoulder",
    "left_elbow",  "right_elbow", "left_wrist", "right_wrist", "left_hip",      "right_hip",
    "left_knee",   "right_knee",  "left_ankle", "right_ankle"};

std::string Normalise(std::string_view name) {
  std::string out;
  for (char c : name)
    if (std::isalnum(static_cast<unsigned char>(c)))
      out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  return out;
}

std::string AsciiLowerCopy(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// Candidate names per core joint, most specific first. "{s}" stands for left/right
// spelled as the layout spells it. Ordered so that e.g. in BVH/Mixamo/KERAAL layouts,
// where "LeftShoulder" is the clavicle and "LeftArm" the shoulder joint, the latter wins.
std::vector<std::string> SidedCandidates(CoreJoint joint, bool left) {
  const std::string s = left ? "left" : "right";
  const std::string c = left ? "l" : "r";
  auto sided = [&](std::initializer_list<const char*> parts) {
    std::vector<std::string> out;
    for (const char* p : parts) {
      out.push_back(s + p);        // leftshoulder
      out.push_back(c + p);        // lshoulder
      out.push_back(p + s);        // shoulderleft
    }
    return out;
  };
  switch (joint) {
    case CoreJoint::kLeftShoulder:
    case CoreJoint::kRightShoulder: return sided({"arm", "upperarm", "shoulder"});
    case CoreJoint::kLeftElbow:
    case CoreJoint::kRightElbow: return sided({"elbow", "forearm"});
    case CoreJoint::kLeftWrist:
    case CoreJoint::kRightWrist: return sided({"wrist", "hand"});
    case CoreJoint::kLeftHip:
    case CoreJoint::kRightHip: return sided({"hip", "upleg", "upperleg", "thigh"});
    case CoreJoint::kLeftKnee:
    case CoreJoint::kRightKnee: return sided({"knee", "leg", "lowerleg", "tibia", "shin"});
    case CoreJoint::kLeftAnkle:
    case CoreJoint::kRightAnkle: return sided({"ankle", "foot"});
    default: return {};
  }
}

std::vector<std::string> CentralCandidates(CoreJoint joint) {
  switch (joint) {
    case CoreJoint::kPelvis:
      return {"pelvis", "midhip", "hipcenter", "hipcentre", "spinebase", "waist", "hips", "hip",
              "root"};
    case CoreJoint::kSpine: return {"spinemid", "spine", "spine1", "chest", "torso"};
    case CoreJoint::kNeck:  // "lowerneck": CMU BVH, whose "Neck" is the upper neck
      return {"spineshoulder", "shouldercenter", "thorax", "lowerneck", "neck"};
    case CoreJoint::kHead: return {"head", "nose"};
    default: return {};
  }
}

}  // namespace

std::string_view ToString(CoreJoint joint) { return kCoreJointNames[static_cast<int>(joint)]; }

std::optional<CoreJoint> CoreJointFromString(std::string_view name) {
  for (int i = 0; i < kNumCoreJoints; ++i)
    if (EqualsIgnoreCase(kCoreJointNames[i], name)) return static_cast<CoreJoint>(i);
  return std::nullopt;
}

std::array<CoreJointSource, kNumCoreJoints> GuessCoreMapping(
    const std::vector<std::string>& joint_names) {
  std::map<std::string, int> index;
  for (int i = 0; i < static_cast<int>(joint_names.size()); ++i)
    index.emplace(Normalise(joint_names[i]), i);
  auto find_first = [&](const std::vector<std::string>& candidates) {
    for (const auto& c : candidates)
      if (auto it = index.find(c); it != index.end()) return it->second;
    return -1;
  };
  std::array<CoreJointSource, kNumCoreJoints> core{};
  for (int i = 0; i < kNumCoreJoints; ++i) {
    const auto joint = static_cast<CoreJoint>(i);
    const bool central = i <= static_cast<int>(CoreJoint::kHead);
    const bool left = !central && (i % 2 == 0);
    core[i].joint_a = find_first(central ? CentralCandidates(joint) : SidedCandidates(joint, left));
  }
  auto midpoint_of = [&](CoreJoint target, CoreJoint a, CoreJoint b) {
    auto& t = core[static_cast<int>(target)];
    const auto& sa = core[static_cast<int>(a)];
    const auto& sb = core[static_cast<int>(b)];
    if (!t.available() && sa.available() && sb.available() && !sa.is_midpoint() &&
        !sb.is_midpoint()) {
      t.joint_a = sa.joint_a;
      t.joint_b = sb.joint_a;
    }
  };
  // Layouts without a pelvis or neck joint (COCO, MediaPipe): midpoints, as is usual.
  midpoint_of(CoreJoint::kPelvis, CoreJoint::kLeftHip, CoreJoint::kRightHip);
  midpoint_of(CoreJoint::kNeck, CoreJoint::kLeftShoulder, CoreJoint::kRightShoulder);
  return core;
}

SkeletonLayout::SkeletonLayout(std::string id, std::vector<std::string> joint_names,
                               std::vector<int> parents,
                               std::optional<std::array<CoreJointSource, kNumCoreJoints>> core,
                               std::vector<Eigen::Vector3d> rest_offsets)
    : id_(std::move(id)),
      names_(std::move(joint_names)),
      parents_(std::move(parents)),
      rest_offsets_(std::move(rest_offsets)) {
  const int n = static_cast<int>(names_.size());
  if (id_.empty()) throw InvalidArgument("skeleton layout: empty id");
  if (n == 0) throw InvalidArgument(fmt::format("skeleton layout '{}': no joints", id_));
  if (static_cast<int>(parents_.size()) != n)
    throw InvalidArgument(fmt::format("skeleton layout '{}': {} joint names but {} parents", id_,
                                      n, parents_.size()));
  if (!rest_offsets_.empty() && static_cast<int>(rest_offsets_.size()) != n)
    throw InvalidArgument(fmt::format("skeleton layout '{}': {} joints but {} rest offsets", id_,
                                      n, rest_offsets_.size()));
  // Names are unique ignoring case. A hash set keeps this linear: marker sets and hostile
  // files can hold thousands of names (the C3D fuzzer spent most of its time here).
  std::unordered_set<std::string> seen;
  seen.reserve(names_.size());
  for (int i = 0; i < n; ++i) {
    if (names_[i].empty())
      throw InvalidArgument(fmt::format("skeleton layout '{}': joint {} has an empty name", id_, i));
    if (!seen.insert(AsciiLowerCopy(names_[i])).second)
      throw InvalidArgument(
          fmt::format("skeleton layout '{}': joint name '{}' appears twice", id_, names_[i]));
  }
  children_.assign(n, {});
  for (int i = 0; i < n; ++i) {
    const int p = parents_[i];
    if (p == -1) {
      if (root_ >= 0)
        throw InvalidArgument(fmt::format(
            "skeleton layout '{}': two roots ('{}' and '{}'); exactly one joint may have parent -1",
            id_, names_[root_], names_[i]));
      root_ = i;
    } else if (p < 0 || p >= n || p == i) {
      throw InvalidArgument(fmt::format("skeleton layout '{}': joint '{}' has invalid parent {}",
                                        id_, names_[i], p));
    } else {
      children_[p].push_back(i);
    }
  }
  if (root_ < 0) throw InvalidArgument(fmt::format("skeleton layout '{}': no root (parent -1)", id_));
  // Breadth-first from the root; joints not reached are on a cycle.
  order_.push_back(root_);
  for (std::size_t k = 0; k < order_.size(); ++k)
    for (int c : children_[order_[k]]) order_.push_back(c);
  if (static_cast<int>(order_.size()) != n)
    throw InvalidArgument(
        fmt::format("skeleton layout '{}': parents form a cycle (only {} of {} joints reach the root)",
                    id_, order_.size(), n));
  for (int j : order_)
    if (parents_[j] >= 0) bones_.push_back({parents_[j], j});
  core_ = core ? *core : GuessCoreMapping(names_);
  for (const auto& s : core_)
    if (s.joint_a >= n || s.joint_b >= n)
      throw InvalidArgument(fmt::format("skeleton layout '{}': core mapping out of range", id_));
}

const std::string& SkeletonLayout::joint_name(int joint) const {
  KINEMO_CHECK(joint >= 0 && joint < num_joints());
  return names_[joint];
}

int SkeletonLayout::parent(int joint) const {
  KINEMO_CHECK(joint >= 0 && joint < num_joints());
  return parents_[joint];
}

const std::vector<int>& SkeletonLayout::children(int joint) const {
  KINEMO_CHECK(joint >= 0 && joint < num_joints());
  return children_[joint];
}

std::optional<int> SkeletonLayout::FindJoint(std::string_view name) const {
  for (int i = 0; i < num_joints(); ++i)
    if (EqualsIgnoreCase(names_[i], name)) return i;
  return std::nullopt;
}

int SkeletonLayout::JointIndex(std::string_view name) const {
  if (auto j = FindJoint(name)) return *j;
  throw InvalidArgument(fmt::format("layout '{}' has no joint named '{}' (joints: {})", id_, name,
                                    fmt::join(names_, ", ")));
}

bool SkeletonLayout::has_full_core() const {
  return std::all_of(core_.begin(), core_.end(), [](const auto& s) { return s.available(); });
}

// ---------------------------------------------------------------------------------------
// Built-in layouts. Sources: Kinect for Windows SDK 1.8 NUI_SKELETON_POSITION_INDEX and
// SDK 2.0 JointType enumerations; OpenPose output doc (BODY_25, COCO 18) and BODY_25B
// model card; COCO keypoint order; Human3.6M 17-joint order as used by VideoPose3D;
// MediaPipe Pose landmark model; UI-PRMD and KERAAL per ../shared/data/README.md.
namespace {

struct LayoutSpec {
  const char* id;
  std::vector<std::string> names;
  std::vector<int> parents;
};

std::vector<LayoutSpec> BuiltInSpecs() {
  std::vector<LayoutSpec> specs;
  specs.push_back({"kinect_v1",
                   {"HipCenter", "Spine", "ShoulderCenter", "Head", "ShoulderLeft", "ElbowLeft",
                    "WristLeft", "HandLeft", "ShoulderRight", "ElbowRight", "WristRight",
                    "HandRight", "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft", "HipRight",
                    "KneeRight", "AnkleRight", "FootRight"},
                   {-1, 0, 1, 2, 2, 4, 5, 6, 2, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18}});
  specs.push_back({"kinect_v2",
                   {"SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft",
                    "WristLeft", "HandLeft", "ShoulderRight", "ElbowRight", "WristRight",
                    "HandRight", "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft", "HipRight",
                    "KneeRight", "AnkleRight", "FootRight", "SpineShoulder", "HandTipLeft",
                    "ThumbLeft", "HandTipRight", "ThumbRight"},
                   {-1, 0, 20, 2, 20, 4, 5, 6, 20, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18, 1, 7, 6,
                    11, 10}});
  specs.push_back({"openpose_body25",
                   {"Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
                    "LWrist", "MidHip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle",
                    "REye", "LEye", "REar", "LEar", "LBigToe", "LSmallToe", "LHeel", "RBigToe",
                    "RSmallToe", "RHeel"},
                   {1, 8, 1, 2, 3, 1, 5, 6, -1, 8, 9, 10, 8, 12, 13, 0, 0, 15, 16, 14, 14, 14, 11,
                    11, 11}});
  specs.push_back({"openpose_body25b",
                   {"Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow",
                    "RElbow", "LWrist", "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle",
                    "RAnkle", "Neck", "Head", "LBigToe", "LSmallToe", "LHeel", "RBigToe",
                    "RSmallToe", "RHeel"},
                   {17, 0, 0, 1, 2, 17, 17, 5, 6, 7, 8, 17, 17, 11, 12, 13, 14, -1, 17, 15, 15, 15,
                    16, 16, 16}});
  specs.push_back({"coco17",
                   {"nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder",
                    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
                    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
                    "right_ankle"},
                   {-1, 0, 0, 1, 2, 0, 0, 5, 6, 7, 8, 5, 6, 11, 12, 13, 14}});
  specs.push_back({"coco18",
                   {"Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
                    "LWrist", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye",
                    "LEye", "REar", "LEar"},
                   {1, -1, 1, 2, 3, 1, 5, 6, 1, 8, 9, 1, 11, 12, 0, 0, 14, 15}});
  specs.push_back({"h36m17",
                   {"pelvis", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee",
                    "left_ankle", "spine", "thorax", "neck_nose", "head", "left_shoulder",
                    "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist"},
                   {-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15}});
  specs.push_back({"mediapipe33",
                   {"nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner",
                    "right_eye", "right_eye_outer", "left_ear", "right_ear", "mouth_left",
                    "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
                    "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky",
                    "left_index", "right_index", "left_thumb", "right_thumb", "left_hip",
                    "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
                    "left_heel", "right_heel", "left_foot_index", "right_foot_index"},
                   {-1, 0, 1, 2, 0, 4, 5, 3, 6, 0, 0, 0, 0, 11, 12, 13, 14, 15, 16, 15, 16, 15, 16,
                    11, 12, 23, 24, 25, 26, 27, 28, 27, 28}});
  specs.push_back({"uiprmd22",
                   {"waist", "spine", "chest", "neck", "head", "head_tip", "left_collar",
                    "left_upper_arm", "left_forearm", "left_hand", "right_collar",
                    "right_upper_arm", "right_forearm", "right_hand", "left_upper_leg",
                    "left_lower_leg", "left_foot", "left_leg_toes", "right_upper_leg",
                    "right_lower_leg", "right_foot", "right_leg_toes"},
                   {-1, 0, 1, 2, 3, 4, 2, 6, 7, 8, 2, 10, 11, 12, 0, 14, 15, 16, 0, 18, 19, 20}});
  specs.push_back({"keraal_vicon17",
                   {"right_forearm", "left_forearm", "right_arm", "left_arm", "chest",
                    "right_thigh", "left_thigh", "right_shoulder", "left_shoulder", "right_hand",
                    "left_hand", "right_foot", "left_foot", "hips", "head", "right_tibia",
                    "left_tibia"},
                   {2, 3, 7, 8, 13, 13, 13, 4, 4, 0, 1, 15, 16, -1, 4, 5, 6}});
  specs.push_back({"core16",
                   std::vector<std::string>(kCoreJointNames.begin(), kCoreJointNames.end()),
                   {-1, 0, 1, 2, 2, 2, 4, 5, 6, 7, 0, 0, 10, 11, 12, 13}});
  return specs;
}

const std::map<std::string, LayoutPtr, std::less<>>& Registry() {
  static const auto* registry = [] {
    auto* r = new std::map<std::string, LayoutPtr, std::less<>>();
    for (auto& spec : BuiltInSpecs())
      r->emplace(spec.id, std::make_shared<const SkeletonLayout>(spec.id, std::move(spec.names),
                                                                 std::move(spec.parents)));
    return r;
  }();
  return *registry;
}

}  // namespace

std::vector<std::string> RegisteredLayoutIds() {
  std::vector<std::string> ids;
  for (const auto& [id, layout] : Registry()) ids.push_back(id);
  return ids;
}

LayoutPtr FindLayout(std::string_view id) {
  const auto& r = Registry();
  if (auto it = r.find(id); it != r.end()) return it->second;
  return nullptr;
}

LayoutPtr GetLayout(std::string_view id) {
  if (auto layout = FindLayout(id)) return layout;
  throw InvalidArgument(fmt::format("unknown skeleton layout '{}' (known: {})", id,
                                    fmt::join(RegisteredLayoutIds(), ", ")));
}

LayoutPtr DetectLayout(const std::vector<std::string>& joint_names) {
  for (const auto& [id, layout] : Registry()) {
    const auto& names = layout->joint_names();
    if (names.size() != joint_names.size()) continue;
    bool same = true;
    for (std::size_t i = 0; i < names.size() && same; ++i)
      same = EqualsIgnoreCase(names[i], joint_names[i]);
    if (same) return layout;
  }
  return nullptr;
}

LayoutPtr CoreLayout() {
  static const LayoutPtr core = GetLayout("core16");
  return core;
}

}  // namespace kinemo
