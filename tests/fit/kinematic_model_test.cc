#include "kinemo/fit/kinematic_model.h"

#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "test_util.h"

namespace kinemo::fit {
namespace {

using ::testing::HasSubstr;
using testing::kFiniteDifferenceStep;
using testing::kFkTolerance;
using testing::kJacobianTolerance;

// Models of every kind the fit meets: built-in layouts rooted at the pelvis (canonical
// rest directions, anatomical joints) and random trees (random directions, generic joints).
std::vector<KinematicModel> TestModels() {
  std::mt19937_64 rng(42);
  std::vector<KinematicModel> models;
  for (const char* id : {"core16", "h36m17", "kinect_v2", "kinect_v1", "uiprmd22"}) {
    auto layout = GetLayout(id);
    std::uniform_real_distribution<double> length(0.05, 0.5);
    std::vector<double> lengths(layout->num_joints());
    for (double& l : lengths) l = length(rng);
    models.emplace_back(layout, lengths);
  }
  for (int size : {2, 5, 12, 30}) models.push_back(testing::RandomModel(testing::RandomLayout(size, &rng), &rng));
  return models;
}

TEST(KinematicModel, TwoForwardKinematicsRoutesAgreeOnRandomModelsAndPoses) {
  std::mt19937_64 rng(7);
  for (const auto& model : TestModels()) {
    for (int trial = 0; trial < 20; ++trial) {
      const Pose pose = testing::RandomPose(model, &rng);
      FkResult fk;
      ForwardKinematics(model, pose, &fk);
      std::vector<Eigen::Vector3d> second;
      ForwardKinematicsHomogeneous(model, pose, &second);
      for (int j = 0; j < model.num_joints(); ++j)
        ASSERT_LT((fk.position[j] - second[j]).norm(), kFkTolerance)
            << model.layout().id() << " joint " << j;
    }
  }
}

TEST(KinematicModel, BoneLengthsArePreservedByEveryPose) {
  std::mt19937_64 rng(8);
  for (const auto& model : TestModels()) {
    const Pose pose = testing::RandomPose(model, &rng);
    FkResult fk;
    ForwardKinematics(model, pose, &fk);
    for (int j = 0; j < model.num_joints(); ++j) {
      const int p = model.joint(j).parent;
      if (p < 0) continue;
      EXPECT_NEAR((fk.position[j] - fk.position[p]).norm(), model.joint(j).bone_length_m, 1e-12);
    }
  }
}

TEST(KinematicModel, AnalyticJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(9);
  for (const auto& model : TestModels()) {
    for (int trial = 0; trial < 5; ++trial) {
      const Pose pose = testing::RandomPose(model, &rng);
      FkResult fk;
      ForwardKinematics(model, pose, &fk);
      const Eigen::MatrixXd analytic = PositionJacobian(model, fk);
      Eigen::MatrixXd numeric(analytic.rows(), analytic.cols());
      std::vector<double> delta(model.num_dofs(), 0.0);
      for (int d = 0; d < model.num_dofs(); ++d) {
        Pose plus = pose, minus = pose;
        delta[d] = kFiniteDifferenceStep;
        ApplyIncrement(model, delta.data(), &plus);
        delta[d] = -kFiniteDifferenceStep;
        ApplyIncrement(model, delta.data(), &minus);
        delta[d] = 0.0;
        FkResult fp, fm;
        ForwardKinematics(model, plus, &fp);
        ForwardKinematics(model, minus, &fm);
        for (int j = 0; j < model.num_joints(); ++j)
          numeric.block<3, 1>(3 * j, d) =
              (fp.position[j] - fm.position[j]) / (2 * kFiniteDifferenceStep);
      }
      EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), kJacobianTolerance)
          << model.layout().id();
    }
  }
}

TEST(KinematicModel, CoreSkeletonHasAnatomicalJoints) {
  auto model = testing::AdultCoreModel();
  const auto& layout = model->layout();
  EXPECT_EQ(model->joint(layout.JointIndex("pelvis")).kind, JointDofKind::kRoot);
  EXPECT_EQ(model->joint(layout.JointIndex("left_elbow")).kind, JointDofKind::kHinge);
  EXPECT_EQ(model->joint(layout.JointIndex("right_knee")).kind, JointDofKind::kHinge);
  EXPECT_EQ(model->joint(layout.JointIndex("left_shoulder")).kind, JointDofKind::kBall);
  EXPECT_EQ(model->joint(layout.JointIndex("spine")).kind, JointDofKind::kSwing);
  EXPECT_EQ(model->joint(layout.JointIndex("left_wrist")).kind, JointDofKind::kFixed);
  // 6 root + spine 2 + chest 3 + 2 x (shoulder 3 + elbow 1 + hip 3 + knee 1).
  EXPECT_EQ(model->num_dofs(), 6 + 2 + 3 + 2 * 8);
}

TEST(KinematicModel, ElbowAndKneeFlexionBendTheAnatomicalWay) {
  auto model = testing::AdultCoreModel();
  const auto& layout = model->layout();
  Pose pose = model->RestPose();
  const int elbow = layout.JointIndex("left_elbow"), knee = layout.JointIndex("right_knee");
  pose.angles[model->joint(elbow).first_angle] = 1.5;  // ~86 deg
  pose.angles[model->joint(knee).first_angle] = 1.5;
  const Eigen::Matrix3Xd p = testing::Positions(*model, pose);
  // Forearm forward (+z), shank backward (-z), body facing +z.
  EXPECT_GT(p(2, layout.JointIndex("left_wrist")) - p(2, elbow), 0.2);
  EXPECT_LT(p(2, layout.JointIndex("right_ankle")) - p(2, knee), -0.2);
}

TEST(KinematicModel, RejectsLayoutsNotRootedAtThePelvis) {
  auto coco = GetLayout("coco17");
  std::vector<double> lengths(coco->num_joints(), 0.2);
  try {
    KinematicModel model(coco, lengths);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), HasSubstr("not at the hip centre"));
    EXPECT_THAT(e.what(), HasSubstr("ToCoreLayout"));
  }
}

TEST(KinematicModel, RejectsNonPositiveBoneLengths) {
  std::vector<double> lengths(kNumCoreJoints, 0.2);
  lengths[5] = 0.0;
  EXPECT_THAT([&] { KinematicModel(CoreLayout(), lengths); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("has length 0")));
  lengths[5] = std::nan("");
  EXPECT_THROW(KinematicModel(CoreLayout(), lengths), InvalidArgument);
  EXPECT_THAT([&] { KinematicModel(CoreLayout(), std::vector<double>(3, 0.2)); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("3 bone lengths for 16 joints")));
}

TEST(BuildKinematicModel, MedianBoneLengthsIgnoreOutliersAndUnconfidentFrames) {
  auto truth = testing::AdultCoreModel();
  std::mt19937_64 rng(3);
  Motion motion(CoreLayout(), 30);
  for (int f = 0; f < 41; ++f) {
    Eigen::Matrix3Xd p = testing::Positions(*truth, testing::PlausiblePose(*truth, 0.5, 0.3 * f, &rng));
    Eigen::VectorXd c = Eigen::VectorXd::Ones(kNumCoreJoints);
    if (f % 10 == 0) p.col(8) += Eigen::Vector3d(0.4, 0, 0);  // a wrist jumps 40 cm
    if (f % 7 == 0) {
      p.col(7) += Eigen::Vector3d(0, 0.3, 0);  // a guessed elbow
      c[7] = 0.5;
    }
    motion.AppendFrame(p, c);
  }
  ModelSummary summary;
  const KinematicModel model = BuildKinematicModel(motion, {}, &summary);
  for (int j = 1; j < kNumCoreJoints; ++j)
    EXPECT_NEAR(model.joint(j).bone_length_m, truth->joint(j).bone_length_m, 1e-9)
        << CoreLayout()->joint_name(j);
  EXPECT_LT(summary.samples_per_bone[7], 41);  // the unconfident elbow frames were dropped
}

TEST(BuildKinematicModel, SymmetryAveragesMirroredBones) {
  std::vector<double> lengths = {0,    0.25, 0.25, 0.25, 0.18, 0.18, 0.28, 0.32,
                                 0.26, 0.26, 0.10, 0.10, 0.43, 0.43, 0.42, 0.42};
  auto truth = std::make_shared<const KinematicModel>(CoreLayout(), lengths);
  Motion motion(CoreLayout(), 30);
  motion.AppendFrame(testing::Positions(*truth, truth->RestPose()));
  const KinematicModel symmetric = BuildKinematicModel(motion, {});
  EXPECT_NEAR(symmetric.joint(6).bone_length_m, 0.30, 1e-12);
  EXPECT_NEAR(symmetric.joint(7).bone_length_m, 0.30, 1e-12);
  const KinematicModel as_measured =
      BuildKinematicModel(motion, ModelOptions{.symmetric_bone_lengths = false});
  EXPECT_NEAR(as_measured.joint(6).bone_length_m, 0.28, 1e-12);
}

TEST(BuildKinematicModel, EstimatesRestDirectionsOfMultiChildJoints) {
  // A sensor that puts the hips 30 deg below the pelvis: the calibrated model reproduces
  // that frame exactly at the rest pose (up to the root rotation).
  auto layout = CoreLayout();
  std::vector<Eigen::Vector3d> dirs(kNumCoreJoints);
  for (int j = 1; j < kNumCoreJoints; ++j) dirs[j] = CanonicalRestDirection(*layout, j);
  dirs[10] = Eigen::Vector3d(std::cos(0.5), -std::sin(0.5), 0);
  dirs[11] = Eigen::Vector3d(-std::cos(0.5), -std::sin(0.5), 0);
  std::vector<double> lengths = {0,    0.25, 0.25, 0.25, 0.18, 0.18, 0.3, 0.3,
                                 0.26, 0.26, 0.10, 0.10, 0.43, 0.43, 0.42, 0.42};
  KinematicModel truth(layout, lengths, dirs);
  Motion motion(layout, 30);
  motion.AppendFrame(testing::Positions(truth, truth.RestPose()));
  const KinematicModel model = BuildKinematicModel(motion, {});
  const Eigen::Vector3d hip = model.joint(10).offset.normalized();
  const Eigen::Vector3d spine = model.joint(1).offset.normalized();
  EXPECT_NEAR(hip.dot(spine), -std::sin(0.5), 1e-6);
}

TEST(BuildKinematicModel, ClearErrorsForUnusableRecordings) {
  Motion empty(CoreLayout(), 30);
  EXPECT_THAT([&] { BuildKinematicModel(empty); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("no frames")));
  Motion missing(CoreLayout(), 30);
  Eigen::Matrix3Xd p = Eigen::Matrix3Xd::Constant(3, kNumCoreJoints, std::nan(""));
  missing.AppendFrame(p);
  EXPECT_THAT([&] { BuildKinematicModel(missing); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("pelvis -> spine has 0 frames")));
  EXPECT_THAT([&] { BuildKinematicModel(missing, ModelOptions{.min_confidence = 2}); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("min_confidence")));
}

TEST(KinematicModel, RootYawPitchRollInvertsTheYXZSequence) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(2.5, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  const Eigen::Vector3d ypr = RootYawPitchRoll(r);
  EXPECT_NEAR(ypr[0], 2.5, 1e-12);
  EXPECT_NEAR(ypr[1], 0.3, 1e-12);
  EXPECT_NEAR(ypr[2], -0.2, 1e-12);
}

TEST(MirroredJoints, PairsLeftAndRightByName) {
  const auto mirror = MirroredJoints(*GetLayout("kinect_v2"));
  const auto& l = *GetLayout("kinect_v2");
  EXPECT_EQ(mirror[l.JointIndex("ElbowLeft")], l.JointIndex("ElbowRight"));
  EXPECT_EQ(mirror[l.JointIndex("SpineMid")], -1);
  const auto m2 = MirroredJoints(*GetLayout("openpose_body25"));
  const auto& o = *GetLayout("openpose_body25");
  EXPECT_EQ(m2[o.JointIndex("LKnee")], o.JointIndex("RKnee"));
}


TEST(BuildKinematicModel, BridgesUnseenBonesOnlyWhenAsked) {
  // A depth camera's view: the left wrist never seen, the head only at low confidence, both
  // ankles out of view. Core-16 order: 3 head, 8/9 wrists, 12/13 knees, 14/15 ankles.
  const std::vector<double> lengths = {0,    0.25, 0.25, 0.25, 0.18, 0.18, 0.30, 0.30,
                                       0.26, 0.26, 0.10, 0.10, 0.43, 0.43, 0.42, 0.42};
  const auto truth = std::make_shared<const KinematicModel>(CoreLayout(), lengths);
  std::mt19937_64 rng(5);
  Motion motion(CoreLayout(), 30);
  for (int f = 0; f < 10; ++f) {
    Eigen::VectorXd c = Eigen::VectorXd::Ones(kNumCoreJoints);
    c[8] = c[14] = c[15] = 0.0;
    c[3] = 0.4;
    motion.AppendFrame(testing::Positions(*truth, testing::PlausiblePose(*truth, 0.5, 0.2 * f, &rng)), c);
  }
  try {
    BuildKinematicModel(motion, {});
    ADD_FAILURE() << "an unseen bone must be refused by default";
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("cannot calibrate"));
  }
  ModelSummary summary;
  const KinematicModel model = BuildKinematicModel(motion, {.estimate_unseen_bones = true}, &summary);
  ASSERT_EQ(static_cast<int>(summary.bone_source.size()), kNumCoreJoints);
  EXPECT_EQ(summary.bone_source[0], BoneLengthSource::kNone);
  EXPECT_EQ(summary.bone_source[9], BoneLengthSource::kMeasured);
  EXPECT_EQ(summary.bone_source[8], BoneLengthSource::kMirrored);
  EXPECT_NEAR(model.joint(8).bone_length_m, 0.26, 1e-9);
  EXPECT_EQ(summary.bone_source[3], BoneLengthSource::kLowConfidence);
  EXPECT_NEAR(model.joint(3).bone_length_m, 0.25, 1e-9);
  // Neither ankle is ever seen and core16 has no rest offsets: the shank copies the thigh.
  EXPECT_EQ(summary.bone_source[14], BoneLengthSource::kParentBone);
  EXPECT_NEAR(model.joint(14).bone_length_m, 0.43, 1e-9);
  EXPECT_EQ(ToString(BoneLengthSource::kParentBone), "parent_bone");
}

}  // namespace
}  // namespace kinemo::fit
