#include "kinemo/fit/export.h"

#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "kinemo/io/motion_io.h"
#include "test_util.h"

namespace kinemo::fit {
namespace {

FitResult FitSyntheticMotion() {
  auto model = testing::AdultCoreModel();
  std::mt19937_64 rng(21);
  Motion motion(model->layout_ptr(), 30);
  for (int f = 0; f < 12; ++f)
    motion.AppendFrame(testing::Positions(*model, testing::PlausiblePose(*model, 0.5, 0.2 * f, &rng)));
  return FitMotion(motion, FitOptions{});
}

TEST(FittedSkeletonBvh, BvhForwardKinematicsReproducesTheFittedJoints) {
  const FitResult result = FitSyntheticMotion();
  const io::BvhDocument doc = FittedSkeletonBvh(result);
  // Through the text format and io's own BVH forward kinematics (an independent route).
  const io::BvhDocument parsed = io::ParseBvh(io::FormatBvh(doc, 12), "fit.bvh");
  ASSERT_EQ(parsed.num_frames(), result.fitted.num_frames());
  const auto& layout = result.fitted.layout();
  for (int f = 0; f < parsed.num_frames(); ++f) {
    const Eigen::Matrix3Xd p = io::ForwardKinematics(parsed, f);
    for (int b = 0; b < static_cast<int>(parsed.joints.size()); ++b) {
      if (parsed.joints[b].is_end_site) continue;
      const int j = layout.JointIndex(parsed.joints[b].name);
      EXPECT_LT((p.col(b) - result.fitted.position(f, j)).norm(), 1e-8)
          << "frame " << f << " " << parsed.joints[b].name;
    }
  }
}

TEST(FittedAngleTable, OneRowPerFrameOneColumnPerAngle) {
  const FitResult result = FitSyntheticMotion();
  const io::AngleTable table = FittedAngleTable(result);
  EXPECT_NO_THROW(table.Validate());
  EXPECT_EQ(table.num_rows(), 12);
  EXPECT_EQ(table.num_columns(), result.model->num_dofs());
  const io::AngleTable parsed =
      io::ParseAngleTable(io::FormatAngleTable(table, io::AngleFileFlavour::kMot), "fit.mot");
  EXPECT_NEAR(parsed.values_deg(5, 7), table.values_deg(5, 7), 1e-4);
}

TEST(EulerZyx, InvertsTheBvhChannelOrder) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(-0.7, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d zyx = EulerZyx(r);
  EXPECT_NEAR(zyx[0], 0.4, 1e-12);
  EXPECT_NEAR(zyx[1], -0.7, 1e-12);
  EXPECT_NEAR(zyx[2], 1.2, 1e-12);
}

}  // namespace
}  // namespace kinemo::fit
