// Motion: frames, missing joints, times/rate, slicing (with per-frame labels), core
// conversion and bone statistics.
#include <cmath>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/core/motion.h"

namespace kinemo {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

LayoutPtr Chain() {
  return std::make_shared<const SkeletonLayout>("chain", std::vector<std::string>{"a", "b", "c"},
                                                std::vector<int>{-1, 0, 1});
}

Motion::Frame Frame(double scale) {
  Motion::Frame f(3, 3);
  f << 0, 0, 0,  //
      0, scale, 2 * scale,  //
      0, 0, 0;
  return f;
}

TEST(Motion, AppendAccessAndMissing) {
  Motion m(Chain(), 10.0);
  m.AppendFrame(Frame(1.0));
  Motion::Frame f = Frame(1.0);
  f(0, 2) = kNaN;
  Eigen::VectorXd c(3);
  c << 0.5, 0.0, 1.0;
  m.AppendFrame(f, c);
  ASSERT_EQ(m.num_frames(), 2);
  EXPECT_DOUBLE_EQ(m.time_s(1), 0.1);
  EXPECT_DOUBLE_EQ(m.confidence(1, 0), 0.5);
  EXPECT_TRUE(m.is_missing(1, 1));  // confidence 0
  EXPECT_TRUE(m.is_missing(1, 2));  // non-finite position
  EXPECT_TRUE(std::isnan(m.position(1, 2).x()));
  EXPECT_EQ(m.CountMissing(), 2);
  EXPECT_EQ(m.MissingPerJoint(), (std::vector<int>{0, 1, 1}));
  EXPECT_DOUBLE_EQ(m.duration_s(), 0.2);
}

TEST(Motion, RejectsWrongSizesAndBackwardTime) {
  Motion m(Chain(), 0.0);
  EXPECT_THROW(m.AppendFrame(Motion::Frame::Zero(3, 2)), InvalidArgument);
  m.AppendFrame(Frame(1.0), {}, 1.0);
  try {
    m.AppendFrame(Frame(1.0), {}, 0.5);
    ADD_FAILURE();
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("before the previous frame"));
  }
  EXPECT_THROW(Motion(nullptr), InvalidArgument);
  EXPECT_THROW(m.set_rate_hz(-1.0), InvalidArgument);
}

TEST(Motion, EstimatedRateFromTimes) {
  Motion m(Chain(), 0.0);
  for (int f = 0; f < 5; ++f) m.AppendFrame(Frame(1.0), {}, f * 0.04);
  EXPECT_NEAR(m.EstimatedRateHz(), 25.0, 1e-12);
}

TEST(Motion, SliceKeepsMetadataAndCutsFrameLabels) {
  Motion m(Chain(), 30.0);
  for (int f = 0; f < 6; ++f) m.AppendFrame(Frame(1.0 + f));
  m.metadata.subject = "s01";
  m.metadata.frame_labels = {"up", "up", "down", "down", "up", "up"};
  const Motion s = m.Slice(2, 4);
  EXPECT_EQ(s.num_frames(), 2);
  EXPECT_EQ(s.metadata.subject, "s01");
  EXPECT_EQ(s.metadata.frame_labels, (std::vector<std::string>{"down", "down"}));
  EXPECT_DOUBLE_EQ(s.position(0, 1).y(), 3.0);
  EXPECT_THROW(m.Slice(3, 9), InvalidArgument);
  // Labels that do not match the frame count are not sliced into garbage.
  m.metadata.frame_labels = {"x"};
  EXPECT_TRUE(m.Slice(0, 2).metadata.frame_labels.empty());
}

TEST(Motion, CoreLayoutConversionUsesMidpoints) {
  Motion m(GetLayout("coco17"), 30.0);
  Motion::Frame f = Motion::Frame::Zero(3, 17);
  f.col(11) << 1, 1, 0;   // left hip
  f.col(12) << -1, 1, 0;  // right hip
  Eigen::VectorXd c = Eigen::VectorXd::Ones(17);
  c[12] = 0.5;
  m.AppendFrame(f, c);
  const Motion core = ToCoreLayout(m);
  EXPECT_EQ(core.layout().id(), "core16");
  EXPECT_LT((core.position(0, static_cast<int>(CoreJoint::kPelvis)) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(core.confidence(0, static_cast<int>(CoreJoint::kPelvis)), 0.5);  // min of the pair
  EXPECT_FALSE(core.is_missing(0, static_cast<int>(CoreJoint::kLeftHip)));
  EXPECT_TRUE(core.is_missing(0, static_cast<int>(CoreJoint::kSpine)));  // COCO has no spine
}

TEST(Motion, BoneLengthStats) {
  Motion m(Chain(), 30.0);
  m.AppendFrame(Frame(1.0));
  m.AppendFrame(Frame(3.0));
  const auto stats = ComputeBoneLengthStats(m);
  ASSERT_EQ(stats.size(), 2u);
  EXPECT_DOUBLE_EQ(stats[0].mean_m, 2.0);
  EXPECT_DOUBLE_EQ(stats[0].coefficient_of_variation, 0.5);
  EXPECT_EQ(stats[0].samples, 2);
}

}  // namespace
}  // namespace kinemo
