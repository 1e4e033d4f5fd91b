// Skeleton layouts: the registry, tree validation, the core mapping of every built-in
// layout (reviewed joint by joint against each layout's documentation), custom layout JSON.
#include <map>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/core/layout.h"
#include "kinemo/io/motion_io.h"

namespace kinemo {
namespace {

using ::testing::HasSubstr;

// "a" = joint a, "a+b" = midpoint, "-" = unavailable; order of CoreJoint.
std::string Describe(const SkeletonLayout& l) {
  std::string out;
  for (int c = 0; c < kNumCoreJoints; ++c) {
    const auto& s = l.core(static_cast<CoreJoint>(c));
    if (c) out += ' ';
    out += !s.available() ? "-" : s.is_midpoint() ? l.joint_name(s.joint_a) + "+" + l.joint_name(s.joint_b)
                                                   : l.joint_name(s.joint_a);
  }
  return out;
}

TEST(LayoutRegistry, HasEveryBuiltInLayout) {
  EXPECT_EQ(RegisteredLayoutIds(),
            (std::vector<std::string>{"coco17", "coco18", "core16", "h36m17", "keraal_vicon17", "kinect_v1",
                                      "kinect_v2", "mediapipe33", "openpose_body25", "openpose_body25b",
                                      "uiprmd22"}));
  const std::map<std::string, int> sizes = {{"kinect_v1", 20}, {"kinect_v2", 25}, {"openpose_body25", 25},
                                            {"openpose_body25b", 25}, {"coco17", 17}, {"coco18", 18},
                                            {"h36m17", 17}, {"mediapipe33", 33}, {"uiprmd22", 22},
                                            {"keraal_vicon17", 17}, {"core16", 16}};
  for (const auto& [id, n] : sizes) {
    EXPECT_EQ(GetLayout(id)->num_joints(), n) << id;
    EXPECT_EQ(static_cast<int>(GetLayout(id)->bones().size()), n - 1) << id;
    EXPECT_EQ(DetectLayout(GetLayout(id)->joint_names()), GetLayout(id)) << id;
  }
  try {
    GetLayout("kinect_v3");
    ADD_FAILURE();
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown skeleton layout 'kinect_v3' (known: coco17"));
  }
}

TEST(LayoutCoreMapping, EveryBuiltInLayout) {
  // Order: pelvis spine neck head lsho rsho lelb relb lwri rwri lhip rhip lknee rknee lank rank.
  const std::map<std::string, std::string> expected = {
      {"kinect_v1", "HipCenter Spine ShoulderCenter Head ShoulderLeft ShoulderRight ElbowLeft ElbowRight WristLeft "
                    "WristRight HipLeft HipRight KneeLeft KneeRight AnkleLeft AnkleRight"},
      {"kinect_v2", "SpineBase SpineMid SpineShoulder Head ShoulderLeft ShoulderRight ElbowLeft ElbowRight WristLeft "
                    "WristRight HipLeft HipRight KneeLeft KneeRight AnkleLeft AnkleRight"},
      {"openpose_body25", "MidHip - Neck Nose LShoulder RShoulder LElbow RElbow LWrist RWrist LHip RHip LKnee RKnee "
                          "LAnkle RAnkle"},
      {"openpose_body25b", "LHip+RHip - Neck Head LShoulder RShoulder LElbow RElbow LWrist RWrist LHip RHip LKnee "
                           "RKnee LAnkle RAnkle"},
      {"coco17", "left_hip+right_hip - left_shoulder+right_shoulder nose left_shoulder right_shoulder left_elbow "
                 "right_elbow left_wrist right_wrist left_hip right_hip left_knee right_knee left_ankle right_ankle"},
      {"coco18", "LHip+RHip - Neck Nose LShoulder RShoulder LElbow RElbow LWrist RWrist LHip RHip LKnee RKnee "
                 "LAnkle RAnkle"},
      {"h36m17", "pelvis spine thorax head left_shoulder right_shoulder left_elbow right_elbow left_wrist "
                 "right_wrist left_hip right_hip left_knee right_knee left_ankle right_ankle"},
      {"mediapipe33", "left_hip+right_hip - left_shoulder+right_shoulder nose left_shoulder right_shoulder "
                      "left_elbow right_elbow left_wrist right_wrist left_hip right_hip left_knee right_knee "
                      "left_ankle right_ankle"},
      {"uiprmd22", "waist spine neck head left_upper_arm right_upper_arm left_forearm right_forearm left_hand "
                   "right_hand left_upper_leg right_upper_leg left_lower_leg right_lower_leg left_foot right_foot"},
      // KERAAL Vicon targets are rigid bodies on segments, not joint centres: the core
      // joints are the nearest targets (docs/FORMATS.md).
      {"keraal_vicon17", "hips chest left_arm+right_arm head left_arm right_arm left_forearm right_forearm "
                         "left_hand right_hand left_thigh right_thigh left_tibia right_tibia left_foot right_foot"},
      {"core16", "pelvis spine neck head left_shoulder right_shoulder left_elbow right_elbow left_wrist right_wrist "
                 "left_hip right_hip left_knee right_knee left_ankle right_ankle"},
  };
  for (const auto& id : RegisteredLayoutIds()) {
    ASSERT_TRUE(expected.count(id)) << "no expected core mapping for " << id;
    EXPECT_EQ(Describe(*GetLayout(id)), expected.at(id)) << id;
  }
}

TEST(LayoutValidation, RejectsNonTrees) {
  auto make = [](std::vector<std::string> names, std::vector<int> parents) {
    return SkeletonLayout("t", std::move(names), std::move(parents));
  };
  auto expect_message = [&](std::vector<std::string> n, std::vector<int> p, const std::string& message) {
    try {
      make(n, p);
      ADD_FAILURE() << message;
    } catch (const InvalidArgument& e) {
      EXPECT_THAT(e.what(), HasSubstr(message));
    }
  };
  expect_message({"a", "b"}, {-1, -1}, "two roots ('a' and 'b')");
  expect_message({"a", "b", "c"}, {-1, 2, 1}, "parents form a cycle");
  expect_message({"a", "A"}, {-1, 0}, "joint name 'A' appears twice");
  expect_message({"a", "b"}, {-1, 5}, "joint 'b' has invalid parent 5");
  expect_message({"a"}, {-1, 0}, "1 joint names but 2 parents");
  expect_message({}, {}, "no joints");
}

TEST(LayoutJson, MinimalFormLoadsAndOptionalExtrasApply) {
  const LayoutPtr l = io::ParseLayoutJson(
      R"({"id": "arm", "joints": ["Hips", "LeftArm", "LeftForeArm", "LeftHand"], "parents": [-1, 0, 1, 2]})", "arm.json");
  EXPECT_EQ(l->id(), "arm");
  EXPECT_EQ(Describe(*l).substr(0, 4), "Hips");
  EXPECT_EQ(l->joint_name(l->core(CoreJoint::kLeftShoulder).joint_a), "LeftArm");  // Mixamo naming
  EXPECT_EQ(l->joint_name(l->core(CoreJoint::kLeftElbow).joint_a), "LeftForeArm");
  const LayoutPtr with_core = io::ParseLayoutJson(
      R"({"id": "x", "joints": ["r", "a", "b"], "parents": [-1, 0, 0], "rest_offsets_m": [[0,0,0],[0.1,0,0],[-0.1,0,0]],
          "core": {"pelvis": ["a", "b"], "head": "r"}})",
      "x.json");
  EXPECT_TRUE(with_core->core(CoreJoint::kPelvis).is_midpoint());
  EXPECT_EQ(with_core->rest_offsets()[1].x(), 0.1);
  auto expect_parse_error = [](const std::string& json, const std::string& message) {
    try {
      io::ParseLayoutJson(json, "bad.json");
      ADD_FAILURE() << message;
    } catch (const ParseError& e) {
      EXPECT_THAT(e.what(), HasSubstr(message));
    }
  };
  expect_parse_error("{", "bad.json: at byte 2: invalid JSON");
  expect_parse_error(R"({"joints": ["a"], "parents": [-1]})", "\"id\" must be a string");
  expect_parse_error(R"({"id": "x", "joints": ["a", "b"], "parents": [-1, 7]})", "parent index 7 out of range");
  expect_parse_error(R"({"id": "x", "joints": ["a", "b"], "parents": [-1, -1]})", "two roots");
  expect_parse_error(R"({"id": "x", "joints": ["a"], "parents": [-1], "core": {"elbow": "a"}})",
                     "unknown core joint 'elbow'");
  expect_parse_error(R"({"id": "x", "joints": ["a"], "parents": [-1], "rest_offsets_m": [[0, 0]]})",
                     "entries must be [x, y, z] numbers");
}

}  // namespace
}  // namespace kinemo
