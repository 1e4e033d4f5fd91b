#include "kinemo/eval/features.h"

#include <cmath>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"

namespace kinemo::eval {
namespace {

constexpr double kTolDeg = 1e-6;

// A hand-built core16 pose, person facing +Z, +Y up, right side towards -X
// (right = forward x up, docs/CONVENTIONS.md).
struct Pose {
  std::array<Eigen::Vector3d, kNumCoreJoints> p;
  Eigen::Vector3d& operator[](CoreJoint j) { return p[static_cast<int>(j)]; }
};

Pose StandingPose() {
  using CJ = CoreJoint;
  Pose q;
  q[CJ::kPelvis] = {0, 1.0, 0};
  q[CJ::kSpine] = {0, 1.25, 0};
  q[CJ::kNeck] = {0, 1.5, 0};
  q[CJ::kHead] = {0, 1.7, 0};
  q[CJ::kLeftShoulder] = {0.2, 1.5, 0};
  q[CJ::kRightShoulder] = {-0.2, 1.5, 0};
  q[CJ::kLeftElbow] = {0.2, 1.2, 0};
  q[CJ::kRightElbow] = {-0.2, 1.2, 0};
  q[CJ::kLeftWrist] = {0.2, 0.95, 0};
  q[CJ::kRightWrist] = {-0.2, 0.95, 0};
  q[CJ::kLeftHip] = {0.1, 1.0, 0};
  q[CJ::kRightHip] = {-0.1, 1.0, 0};
  q[CJ::kLeftKnee] = {0.1, 0.55, 0};
  q[CJ::kRightKnee] = {-0.1, 0.55, 0};
  q[CJ::kLeftAnkle] = {0.1, 0.1, 0};
  q[CJ::kRightAnkle] = {-0.1, 0.1, 0};
  return q;
}

Motion MotionOf(const std::vector<Pose>& poses) {
  Motion m(CoreLayout(), 30.0);
  for (const auto& q : poses) {
    Motion::Frame f(3, kNumCoreJoints);
    for (int j = 0; j < kNumCoreJoints; ++j) f.col(j) = q.p[j];
    m.AppendFrame(f);
  }
  return m;
}

double AngleOf(const Pose& q, const std::string& name) {
  const AngleSeries s = ComputeAngles(MotionOf({q}), {name});
  return s.degrees(0, 0);
}

TEST(AngleBetween, RightAngleAndDegenerateRay) {
  EXPECT_NEAR(*AngleBetween({1, 0, 0}, {0, 0, 0}, {0, 1, 0}), 90.0, kTolDeg);
  EXPECT_NEAR(*AngleBetween({1, 0, 0}, {0, 0, 0}, {-1, 0, 0}), 180.0, kTolDeg);
  EXPECT_FALSE(AngleBetween({0, 0, 0}, {0, 0, 0}, {1, 0, 0}, 1e-6).has_value());
}

TEST(ComputeAngles, StandingPoseIsNeutral) {
  const Pose q = StandingPose();
  for (const char* name : {"left_elbow_flexion", "right_knee_flexion", "left_shoulder_elevation",
                           "right_shoulder_abduction", "left_shoulder_flexion", "left_hip_flexion",
                           "trunk_flexion", "trunk_lateral_lean", "trunk_rotation", "neck_flexion"})
    EXPECT_NEAR(AngleOf(q, name), 0.0, kTolDeg) << name;
}

TEST(ComputeAngles, ElbowFlexedNinetyDegreesForward) {
  Pose q = StandingPose();
  q[CoreJoint::kLeftWrist] = {0.2, 1.2, 0.25};  // forearm forward, horizontal
  EXPECT_NEAR(AngleOf(q, "left_elbow_flexion"), 90.0, kTolDeg);
  EXPECT_NEAR(AngleOf(q, "right_elbow_flexion"), 0.0, kTolDeg);
}

TEST(ComputeAngles, ShoulderAbductionIsInTheFrontalPlaneWithSign) {
  Pose q = StandingPose();
  // Left arm raised sideways to horizontal (outward = +X for the left side).
  q[CoreJoint::kLeftElbow] = {0.5, 1.5, 0};
  EXPECT_NEAR(AngleOf(q, "left_shoulder_abduction"), 90.0, kTolDeg);
  EXPECT_NEAR(AngleOf(q, "left_shoulder_elevation"), 90.0, kTolDeg);
  // Straight sideways the arm is normal to the sagittal plane: flexion is undefined there
  // and reported missing, not as a number.
  EXPECT_TRUE(std::isnan(AngleOf(q, "left_shoulder_flexion")));
  // 45 deg adduction across the body is negative abduction.
  q[CoreJoint::kLeftElbow] = Eigen::Vector3d(0.2, 1.5, 0) + Eigen::Vector3d(-std::sqrt(0.045), -std::sqrt(0.045), 0);
  EXPECT_NEAR(AngleOf(q, "left_shoulder_abduction"), -45.0, kTolDeg);
}

TEST(ComputeAngles, ShoulderPlaneOfElevationSeparatesAbductionFromScaption) {
  Pose q = StandingPose();
  const Eigen::Vector3d shoulder(0.2, 1.5, 0);  // left shoulder; outward = +X, forward = +Z
  for (double plane_deg : {0.0, 30.0, 90.0}) {
    const double p = plane_deg * M_PI / 180.0;
    q[CoreJoint::kLeftElbow] = shoulder + 0.3 * Eigen::Vector3d(std::cos(p), 0, std::sin(p));  // horizontal
    EXPECT_NEAR(AngleOf(q, "left_shoulder_plane_of_elevation"), plane_deg, kTolDeg);
  }
  // Arm hanging (elevation 0, and 20 deg): undefined, reported missing.
  q[CoreJoint::kLeftElbow] = shoulder + Eigen::Vector3d(0, -0.3, 0);
  EXPECT_TRUE(std::isnan(AngleOf(q, "left_shoulder_plane_of_elevation")));
  const double e = 20.0 * M_PI / 180.0;
  q[CoreJoint::kLeftElbow] = shoulder + 0.3 * Eigen::Vector3d(std::sin(e), -std::cos(e), 0);
  EXPECT_TRUE(std::isnan(AngleOf(q, "left_shoulder_plane_of_elevation")));
}

TEST(ComputeAngles, ShoulderFlexionForwardAndOverheadDoesNotWrap) {
  // Right arm swinging forward and up to overhead: 0 -> 90 -> 180 deg of flexion, then a
  // little beyond; the series must be continuous (no jump to -180).
  std::vector<Pose> poses;
  for (int deg = 0; deg <= 200; deg += 10) {
    Pose q = StandingPose();
    const double a = deg * M_PI / 180.0;
    q[CoreJoint::kRightElbow] = Eigen::Vector3d(-0.2, 1.5, 0) + 0.3 * Eigen::Vector3d(0, -std::cos(a), std::sin(a));
    poses.push_back(q);
  }
  const AngleSeries s = ComputeAngles(MotionOf(poses), {"right_shoulder_flexion", "right_shoulder_elevation"});
  for (int k = 0; k < s.num_frames(); ++k) {
    EXPECT_NEAR(s.degrees(k, 0), 10.0 * k, 1e-6) << k;
    EXPECT_NEAR(s.degrees(k, 1), std::min(10.0 * k, 360.0 - 10.0 * k), 1e-6) << k;  // 3D angle folds at 180
  }
}

TEST(ComputeAngles, ShoulderFlexionIsUndefinedSidewaysAndComesBackToZero) {
  // Right arm abducted in the frontal plane up to overhead and down again, 10 deg in front
  // of the plane on the way up and 10 deg behind it on the way down (UI-PRMD m07 s09 does
  // this). The sagittal projection passes through zero with the arm sideways: flexion is
  // undefined there (NaN, the joints' confidence kept), and after the overhead stretch it
  // comes back to 0 on its anatomical branch, not to 360 the other way round.
  std::vector<Pose> poses;
  std::vector<double> abduction_deg, off_plane_deg;
  for (int deg = 0; deg <= 180; deg += 5) abduction_deg.push_back(deg), off_plane_deg.push_back(10);
  for (int deg = 175; deg >= 0; deg -= 5) abduction_deg.push_back(deg), off_plane_deg.push_back(-10);
  for (size_t k = 0; k < abduction_deg.size(); ++k) {
    Pose q = StandingPose();
    const double a = abduction_deg[k] * M_PI / 180.0, b = off_plane_deg[k] * M_PI / 180.0;
    q[CoreJoint::kRightElbow] = Eigen::Vector3d(-0.2, 1.5, 0) +
                                0.3 * Eigen::Vector3d(-std::sin(a) * std::cos(b), -std::cos(a), std::sin(a) * std::sin(b));
    poses.push_back(q);
  }
  const AngleSeries s = ComputeAngles(MotionOf(poses), {"right_shoulder_flexion"});
  int undefined = 0;
  for (int k = 0; k < s.num_frames(); ++k) {
    // Defined exactly where the projection is at least half the arm (the gate).
    const double a = abduction_deg[k] * M_PI / 180.0, b = off_plane_deg[k] * M_PI / 180.0;
    const double share = std::hypot(std::cos(a), std::sin(a) * std::sin(b));
    if (std::abs(share - 0.5) < 1e-3) continue;  // on the gate itself either is right
    if (share < 0.5) {
      EXPECT_TRUE(std::isnan(s.degrees(k, 0))) << k;
      EXPECT_GT(s.confidence(k, 0), 0.0) << k << ": undefined, not missing";
      ++undefined;
      continue;
    }
    ASSERT_TRUE(std::isfinite(s.degrees(k, 0))) << k;
    EXPECT_GT(s.degrees(k, 0), -90.0) << k;
    EXPECT_LE(s.degrees(k, 0), 270.0) << k;
  }
  EXPECT_GT(undefined, 0);
  EXPECT_NEAR(s.degrees(0, 0), 0.0, kTolDeg);
  EXPECT_NEAR(s.degrees(s.num_frames() - 1, 0), 0.0, kTolDeg);
}

TEST(ComputeAngles, KneeAndHipFlexionInASquat) {
  Pose q = StandingPose();
  // Thighs horizontal forward, shins vertical: hip flexion 90, knee flexion 90.
  q[CoreJoint::kLeftKnee] = {0.1, 1.0, 0.45};
  q[CoreJoint::kLeftAnkle] = {0.1, 0.55, 0.45};
  EXPECT_NEAR(AngleOf(q, "left_hip_flexion"), 90.0, kTolDeg);
  EXPECT_NEAR(AngleOf(q, "left_knee_flexion"), 90.0, kTolDeg);
  EXPECT_NEAR(AngleOf(q, "angle:left_hip,left_knee,left_ankle"), 90.0, kTolDeg);
}

TEST(ComputeAngles, TrunkLeanForwardAndSideways) {
  Pose q = StandingPose();
  q[CoreJoint::kNeck] = {0, 1.0 + 0.5 * std::cos(M_PI / 6), 0.5 * std::sin(M_PI / 6)};  // 30 deg forward
  EXPECT_NEAR(AngleOf(q, "trunk_flexion"), 30.0, kTolDeg);
  q = StandingPose();
  q[CoreJoint::kNeck] = {-0.5 * std::sin(M_PI / 9), 1.0 + 0.5 * std::cos(M_PI / 9), 0};  // 20 deg to the right (-X)
  EXPECT_NEAR(AngleOf(q, "trunk_lateral_lean"), 20.0, kTolDeg);
}

TEST(ComputeAngles, MissingOrLowConfidenceJointGivesMissingAngle) {
  Motion m = MotionOf({StandingPose(), StandingPose(), StandingPose()});
  m.SetMissing(1, static_cast<int>(CoreJoint::kLeftElbow));
  m.SetPosition(2, static_cast<int>(CoreJoint::kLeftElbow), StandingPose()[CoreJoint::kLeftElbow], 0.1);
  const AngleSeries s = ComputeAngles(m, {"left_elbow_flexion", "right_elbow_flexion"});
  EXPECT_NEAR(s.degrees(0, 0), 0.0, kTolDeg);
  EXPECT_TRUE(std::isnan(s.degrees(1, 0)));
  EXPECT_EQ(s.confidence(1, 0), 0.0);
  EXPECT_TRUE(std::isnan(s.degrees(2, 0)));  // below min_confidence 0.3
  EXPECT_NEAR(s.degrees(1, 1), 0.0, kTolDeg);  // the other side is unaffected
}

TEST(ComputeAngles, UnknownAngleAndMissingCoreJointAreClearErrors) {
  const Motion m = MotionOf({StandingPose()});
  EXPECT_THAT([&] { ComputeAngles(m, {"left_wing_flap"}); },
              testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("unknown angle 'left_wing_flap'")));
  EXPECT_THAT([&] { ComputeAngles(m, {"angle:left_hip,nose,left_knee"}); },
              testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("unknown angle")));
}

TEST(UnwrapDegrees, RemovesJumpsAndCentresMedian) {
  Eigen::MatrixXd d(5, 1);
  d << 170, 179, -179, -170, std::numeric_limits<double>::quiet_NaN();
  UnwrapDegrees(&d);
  // Unwrapped 170, 179, 181, 190; the median (181) is moved into (-180, 180].
  EXPECT_NEAR(d(2, 0), -179.0, kTolDeg);
  EXPECT_NEAR(d(3, 0), -170.0, kTolDeg);
  EXPECT_NEAR(d(0, 0), -190.0, kTolDeg);
  EXPECT_TRUE(std::isnan(d(4, 0)));
  Eigen::MatrixXd e(3, 1);
  e << 370, 371, 372;
  UnwrapDegrees(&e);
  EXPECT_NEAR(e(1, 0), 11.0, kTolDeg);
}

TEST(AngleCatalogue, EveryNameIsComputableOnTheCoreLayout) {
  const Motion m = MotionOf({StandingPose()});
  const auto names = AngleCatalogueNames();
  EXPECT_GE(names.size(), 18u);
  const AngleSeries s = ComputeAngles(m, names);
  // Every angle but the plane of elevation, which is undefined with the arms hanging.
  for (int a = 0; a < s.num_angles(); ++a) {
    if (names[a].find("plane_of_elevation") != std::string::npos) {
      EXPECT_FALSE(std::isfinite(s.degrees(0, a))) << names[a];
      continue;
    }
    EXPECT_TRUE(std::isfinite(s.degrees(0, a))) << names[a];
  }
}

}  // namespace
}  // namespace kinemo::eval
