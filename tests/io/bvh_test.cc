// BVH forward kinematics checked by a second route (quaternions, recursion from the root,
// channel by channel) on the CMU sample and on random trees with random channel orders;
// the unit guess; the core mapping of CMU joint names.
#include <functional>
#include <numbers>
#include <random>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "kinemo/io/bvh.h"
#include "kinemo/io/motion_io.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

using testing::DataPath;

// Second route: recursive, quaternion-based, position = parent + q_parent * (offset +
// translation channels expressed in the parent frame after the preceding rotations).
Eigen::Matrix3Xd QuaternionFk(const BvhDocument& doc, int frame) {
  Eigen::Matrix3Xd out(3, doc.joints.size());
  std::vector<std::vector<int>> children(doc.joints.size());
  for (std::size_t j = 1; j < doc.joints.size(); ++j) children[doc.joints[j].parent].push_back(static_cast<int>(j));
  std::function<void(int, const Eigen::Quaterniond&, const Eigen::Vector3d&)> visit =
      [&](int j, const Eigen::Quaterniond& parent_q, const Eigen::Vector3d& parent_p) {
        Eigen::Quaterniond q = parent_q;
        Eigen::Vector3d p = parent_p + parent_q * doc.joints[j].offset;
        int column = doc.channel_offset(j);
        for (BvhChannel c : doc.joints[j].channels) {
          const double v = doc.values(frame, column++);
          const int axis = c == BvhChannel::kXposition || c == BvhChannel::kXrotation ? 0
                           : c == BvhChannel::kYposition || c == BvhChannel::kYrotation ? 1 : 2;
          const bool is_rotation = c == BvhChannel::kXrotation || c == BvhChannel::kYrotation ||
                                   c == BvhChannel::kZrotation;
          if (is_rotation) q = q * Eigen::Quaterniond(Eigen::AngleAxisd(v * std::numbers::pi / 180.0, Eigen::Vector3d::Unit(axis)));
          else p += q * (v * Eigen::Vector3d::Unit(axis));
        }
        out.col(j) = p;
        for (int c : children[j]) visit(c, q, p);
      };
  visit(0, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  return out;
}

TEST(BvhForwardKinematics, HandComputedTwoJointCase) {
  const BvhDocument doc = ParseBvh(
      "HIERARCHY\nROOT a\n{\n OFFSET 1 2 3\n CHANNELS 4 Xposition Zrotation Yposition Xrotation\n"
      " JOINT b\n {\n  OFFSET 1 0 0\n  CHANNELS 1 Yrotation\n  End Site\n  {\n   OFFSET 0 0 2\n  }\n }\n}\n"
      "MOTION\nFrames: 1\nFrame Time: 0.5\n10 90 5 90 90\n",
      "mem.bvh");
  const Eigen::Matrix3Xd p = ForwardKinematics(doc, 0);
  // Root: T(1,2,3) T(10,0,0) Rz(90) T(0,5,0) Rx(90): position (1+10-5, 2, 3) = (6, 2, 3).
  EXPECT_LT((p.col(0) - Eigen::Vector3d(6, 2, 3)).norm(), 1e-12);
  // b: offset (1,0,0) under Rz(90) Rx(90) -> (0, 1, 0).
  EXPECT_LT((p.col(1) - Eigen::Vector3d(6, 3, 3)).norm(), 1e-12);
  // End site: (0,0,2) under Rz(90) Rx(90) Ry(90): Ry takes z to x, Rx keeps x, Rz takes x to y.
  EXPECT_LT((p.col(2) - Eigen::Vector3d(6, 5, 3)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(doc.frame_time_s, 0.5);
}

TEST(BvhForwardKinematics, MatchesQuaternionRouteOnCmu) {
  const BvhDocument doc = ReadBvh(DataPath("bvh/131_01_10frames.bvh"));
  for (int f = 0; f < doc.num_frames(); ++f)
    EXPECT_LT((ForwardKinematics(doc, f) - QuaternionFk(doc, f)).cwiseAbs().maxCoeff(), 1e-9) << f;
}

TEST(BvhForwardKinematics, MatchesQuaternionRouteOnRandomTrees) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    BvhDocument doc;
    const int n = 2 + trial % 9;
    for (int j = 0; j < n; ++j) {
      BvhJoint joint;
      joint.name = fmt::format("j{}", j);
      // Depth-first order: the parent is any joint on the path from the previous joint
      // to the root.
      if (j > 0) {
        std::vector<int> path;
        for (int k = j - 1; k >= 0; k = doc.joints[k].parent) path.push_back(k);
        joint.parent = path[std::uniform_int_distribution<std::size_t>(0, path.size() - 1)(rng)];
      }
      joint.offset = Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
      std::vector<BvhChannel> all = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition,
                                     BvhChannel::kXrotation, BvhChannel::kYrotation, BvhChannel::kZrotation};
      std::shuffle(all.begin(), all.end(), rng);
      all.resize(1 + trial % 6);
      joint.channels = all;
      doc.joints.push_back(joint);
    }
    doc.values = Eigen::MatrixXd::Random(3, doc.num_channels()) * 180.0;
    ASSERT_NO_THROW(doc.Validate());
    for (int f = 0; f < 3; ++f)
      EXPECT_LT((ForwardKinematics(doc, f) - QuaternionFk(doc, f)).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(BvhUnits, GuessFromRestPoseExtent) {
  BvhDocument doc = ReadBvh(DataPath("bvh/131_01_10frames.bvh"));
  std::string unit;
  EXPECT_DOUBLE_EQ(GuessBvhScaleToMetres(doc, &unit), 0.0254 / 0.45);
  EXPECT_EQ(unit, "CMU units (1/0.45 inch)");
  for (auto& j : doc.joints) j.offset *= 0.0254 / 0.45 * 100.0;  // now centimetres
  EXPECT_DOUBLE_EQ(GuessBvhScaleToMetres(doc, &unit), 0.01);
  for (auto& j : doc.joints) j.offset *= 1e-4;  // 1e-2 m: a toy
  KINEMO_EXPECT_THROW_MSG(GuessBvhScaleToMetres(doc), InvalidArgument, "pass the scale to metres explicitly");
  ReadOptions options;
  options.unit_scale_to_m = 100.0;  // explicit scale wins
  const Motion m = BvhToMotion(doc, "toy.bvh", options);
  EXPECT_EQ(m.metadata.extra.at("bvh_scale_to_m"), "100");
}

TEST(BvhLayout, CmuNamesMapToTheCore) {
  const Motion m = ReadMotion(DataPath("bvh/131_01_10frames.bvh"));
  const auto& layout = m.layout();
  auto core_name = [&](CoreJoint c) {
    const auto& s = layout.core(c);
    return s.available() && !s.is_midpoint() ? layout.joint_name(s.joint_a) : std::string("?");
  };
  EXPECT_EQ(core_name(CoreJoint::kPelvis), "Hips");
  EXPECT_EQ(core_name(CoreJoint::kSpine), "Chest");
  EXPECT_EQ(core_name(CoreJoint::kNeck), "lowerneck");  // CMU "Neck" is the upper neck
  EXPECT_EQ(core_name(CoreJoint::kHead), "Head");
  EXPECT_EQ(core_name(CoreJoint::kLeftShoulder), "LeftShoulder");
  EXPECT_EQ(core_name(CoreJoint::kRightElbow), "RightElbow");
  EXPECT_EQ(core_name(CoreJoint::kLeftWrist), "LeftWrist");
  EXPECT_EQ(core_name(CoreJoint::kRightHip), "RightHip");
  EXPECT_EQ(core_name(CoreJoint::kLeftKnee), "LeftKnee");
  EXPECT_EQ(core_name(CoreJoint::kRightAnkle), "RightAnkle");
  EXPECT_TRUE(layout.has_full_core());
  // Rest offsets are the BVH offsets in metres.
  ASSERT_EQ(static_cast<int>(layout.rest_offsets().size()), layout.num_joints());
  const int knee = layout.JointIndex("LeftKnee");
  EXPECT_LT((layout.rest_offsets()[knee] - Eigen::Vector3d(2.49329, -6.85026, 0.0) * (0.0254 / 0.45)).norm(), 1e-12);
}

}  // namespace
}  // namespace kinemo::io
