#include "kinemo/depth/simulator.h"

#include <cmath>

#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/depth/lifting.h"
#include "kinemo/io/motion_io.h"
#include "test_util.h"

namespace kinemo::depth {
namespace {

using testing::ScratchDir;

// Real motion: UI-PRMD Kinect, standing shoulder abduction (bundled sample, data/README.md).
Motion ShoulderAbduction(int frames = 12) {
  const Motion motion = io::ReadMotion(std::string(KINEMO_TEST_DATA_DIR) +
                                       "/ui-prmd/Segmented_Movements/Kinect/Positions/m07_s01_e01_positions.txt.gz");
  return motion.Slice(0, std::min(frames, motion.num_frames()));
}

int Joint(const Motion& m, CoreJoint j) { return m.layout().core(j).joint_a; }

TEST(DepthCameraSimulator, PlacesTheCameraInFrontAndBeside) {
  const Motion motion = ShoulderAbduction();
  SimulatorOptions front;
  DepthCameraSimulator at_front(motion, front);
  const RigidTransform camera_T_world = at_front.calibration().camera_to_world.Inverse();
  const auto& camera = at_front.calibration().depth_camera;
  const Eigen::Vector3d pelvis = camera_T_world * *motion.CorePosition(0, CoreJoint::kPelvis);
  EXPECT_NEAR(pelvis.norm(), 3.0, 0.15) << "distance to the hip centre";
  const auto left = camera.Project(camera_T_world * motion.position(0, Joint(motion, CoreJoint::kLeftShoulder)));
  const auto right = camera.Project(camera_T_world * motion.position(0, Joint(motion, CoreJoint::kRightShoulder)));
  ASSERT_TRUE(left && right);
  EXPECT_GT(left->x(), right->x()) << "facing the camera, the subject's left is on the image's right";
  const auto head = camera.Project(camera_T_world * *motion.CorePosition(0, CoreJoint::kHead));
  EXPECT_LT(head->y(), left->y()) << "image y points down";

  SimulatorOptions side;
  side.angle_deg = 90.0;
  DepthCameraSimulator at_side(motion, side);
  const RigidTransform side_T_world = at_side.calibration().camera_to_world.Inverse();
  const double z_left = (side_T_world * motion.position(0, Joint(motion, CoreJoint::kLeftShoulder))).z();
  const double z_right = (side_T_world * motion.position(0, Joint(motion, CoreJoint::kRightShoulder))).z();
  EXPECT_LT(z_left, z_right - 0.15) << "at +90 deg the camera looks at the subject's left side";
}

TEST(DepthCameraSimulator, NoiseGrowsWithDistanceAsModelled) {
  const Motion motion = ShoulderAbduction(2);
  for (double distance : {2.0, 3.5}) {
    SimulatorOptions options;
    options.distance_m = distance;
    options.disparity_step_px = 0.0;  // noise alone
    DepthCameraSimulator simulator(motion, options);
    DepthImage depth;
    Keypoints2D keypoints;
    simulator.RenderFrame(0, &depth, &keypoints);
    // Statistics on the wall: pixels whose clean depth is the wall plane.
    double sum = 0, sum2 = 0, z_mean = 0;
    int n = 0;
    const auto& clean = simulator.clean_depth();
    for (int v = 0; v < depth.height(); v += 2)
      for (int u = 0; u < 60; u += 2) {  // left image edge: wall only
        const float z = clean[v * depth.width() + u];
        if (z == 0.0f || depth.raw(u, v) == 0 || std::abs(z - (distance + 1.0)) > 0.5) continue;
        const double e = depth.depth_m(u, v) - z;
        sum += e, sum2 += e * e, z_mean += z, ++n;
      }
    ASSERT_GT(n, 1000);
    z_mean /= n;
    const double sigma = std::sqrt(sum2 / n - (sum / n) * (sum / n));
    const double expected = options.noise_coefficient_per_m * z_mean * z_mean;
    EXPECT_NEAR(sigma, expected, 0.25 * expected) << "distance " << distance;
  }
}

TEST(DepthCameraSimulator, QuantisesDisparityAndDropsPixelsAtEdges) {
  const Motion motion = ShoulderAbduction(2);
  SimulatorOptions options;
  options.noise_coefficient_per_m = 0.0;
  options.random_dropout_probability = 0.0;
  DepthCameraSimulator simulator(motion, options);
  DepthImage depth;
  Keypoints2D keypoints;
  simulator.RenderFrame(0, &depth, &keypoints);
  const auto& clean = simulator.clean_depth();
  const double fb = options.focal_px * options.baseline_m;
  int checked = 0, holes_at_edges = 0, edges = 0;
  for (int v = 0; v < depth.height(); ++v)
    for (int u = 1; u + 1 < depth.width(); ++u) {
      const std::uint16_t raw = depth.raw(u, v);
      const float z = clean[v * depth.width() + u];
      if (std::abs(clean[v * depth.width() + u + 1] - z) > options.edge_jump_m) {
        ++edges;
        holes_at_edges += raw == 0;
      }
      if (raw == 0) continue;
      // Measured depth = f b / (disparity rounded to 1/8 px), up to the 1 mm unit.
      const double d = std::round(fb / z / options.disparity_step_px) * options.disparity_step_px;
      EXPECT_NEAR(raw * 0.001, fb / d, 0.00051);
      ++checked;
    }
  EXPECT_GT(checked, 100000);
  EXPECT_GT(edges, 200);
  EXPECT_GT(holes_at_edges, edges / 3) << "edge dropouts and projector shadow";
}

TEST(DepthCameraSimulator, SameSeedSameFramesOtherSeedOtherNoise) {
  const Motion motion = ShoulderAbduction(2);
  SimulatorOptions options;
  DepthImage a, b, c;
  Keypoints2D ka, kb, kc;
  DepthCameraSimulator(motion, options).RenderFrame(1, &a, &ka);
  DepthCameraSimulator(motion, options).RenderFrame(1, &b, &kb);
  options.seed = 2;
  DepthCameraSimulator(motion, options).RenderFrame(1, &c, &kc);
  EXPECT_EQ(a.values(), b.values());
  EXPECT_EQ(ka.pixels, kb.pixels);
  EXPECT_NE(a.values(), c.values());
}

TEST(DepthCameraSimulator, ClosePartsLeaveTheImageAndSideViewsOcclude) {
  const Motion motion = ShoulderAbduction(6);
  SimulationSummary near_summary, side_summary, front_summary;
  DepthImage depth;
  Keypoints2D keypoints;
  SimulatorOptions close;
  close.distance_m = 1.5;
  DepthCameraSimulator near_sim(motion, close);
  SimulatorOptions side;
  side.angle_deg = 90.0;
  DepthCameraSimulator side_sim(motion, side);
  DepthCameraSimulator front_sim(motion, SimulatorOptions{});
  for (int f = 0; f < motion.num_frames(); ++f) {
    near_sim.RenderFrame(f, &depth, &keypoints, &near_summary);
    side_sim.RenderFrame(f, &depth, &keypoints, &side_summary);
    front_sim.RenderFrame(f, &depth, &keypoints, &front_summary);
  }
  // At 1.5 m the 45 deg vertical field of view spans ~1.25 m: head top or feet leave it.
  EXPECT_GE(near_summary.out_of_view_keypoints, motion.num_frames());
  EXPECT_EQ(front_summary.out_of_view_keypoints, 0);
  EXPECT_GT(side_summary.occluded_keypoints, front_summary.occluded_keypoints + motion.num_frames() * 3)
      << "from the side the far limbs hide behind the body";
}

// A keypoint counts as occluded (lower confidence, more noise) when a part it is not attached
// to covers its pixel, or none of its own surface is in sight: in a frontal view neither
// happens, for both bodies (the anatomical body's chest, seen from the 1 m camera, lies in
// front of the neck base and collar joints at its top edge: their own trunk, not an
// occluder, and the neck above it is in sight). From the subject's left side the right leg
// lies behind the left one and the right shoulder behind the trunk.
TEST(DepthCameraSimulator, OccludedWhenAnotherPartCoversItOrNoneOfItsOwnSurfaceIsSeen) {
  const Motion motion = io::ReadMotion(std::string(KINEMO_TEST_DATA_DIR) +
                                       "/ui-prmd/Segmented_Movements/Kinect/Positions/m07_s09_e02_positions.txt.gz");
  const int right_knee = Joint(motion, CoreJoint::kRightKnee), left_knee = Joint(motion, CoreJoint::kLeftKnee);
  const int right_ankle = Joint(motion, CoreJoint::kRightAnkle), left_ankle = Joint(motion, CoreJoint::kLeftAnkle);
  const int right_shoulder = Joint(motion, CoreJoint::kRightShoulder);
  for (BodyModel body : {BodyModel::kAnatomical, BodyModel::kCapsules}) {
    SCOPED_TRACE(BodyModelName(body));
    for (double angle : {0.0, 90.0}) {
      SimulatorOptions options;
      options.body = body;
      options.distance_m = 2.5;
      options.angle_deg = angle;
      options.miss_probability = 0.0;
      DepthCameraSimulator simulator(motion, options);
      SimulationSummary summary;
      DepthImage depth;
      Keypoints2D keypoints;
      std::vector<int> occluded(motion.num_joints(), 0);
      for (int f = 0; f < motion.num_frames(); ++f) {
        simulator.RenderFrame(f, &depth, &keypoints, &summary);
        for (int j = 0; j < motion.num_joints(); ++j)
          occluded[j] += keypoints.confidences[j] > 0.0 &&
                         keypoints.confidences[j] < options.min_confidence;  // x occluded_confidence_factor
      }
      int flagged = 0;
      for (int count : occluded) flagged += count;
      EXPECT_EQ(flagged, summary.occluded_keypoints) << "angle " << angle;
      if (angle == 0.0) {
        EXPECT_EQ(summary.occluded_keypoints, 0) << "frontal view";
      } else {
        EXPECT_GE(occluded[right_knee] + occluded[right_ankle], motion.num_frames()) << "far leg from the side";
        EXPECT_EQ(occluded[left_knee] + occluded[left_ankle], 0) << "near leg from the side";
        // Behind the trunk, which it is attached to: hidden because none of its own surface
        // is in sight (with the covering test alone, 48 of 74 frames on the anatomical body).
        EXPECT_GE(occluded[right_shoulder], motion.num_frames() * 9 / 10) << "far shoulder from the side";
      }
    }
  }
}

TEST(DepthCameraSimulator, RejectsBadOptionsAndLayoutsWithoutABody) {
  const Motion motion = ShoulderAbduction(2);
  SimulatorOptions bad;
  bad.distance_m = -1.0;
  KINEMO_EXPECT_THROW_WITH(DepthCameraSimulator(motion, bad), InvalidArgument, "distance_m");
  Motion empty(motion.layout_ptr(), 30.0);
  KINEMO_EXPECT_THROW_WITH(DepthCameraSimulator(empty, SimulatorOptions{}), InvalidArgument, "no frames");
}

// The whole pipeline on the simulator: write a recording, read it back, lift, compare with
// the motion it was rendered from (world frame of the recording's calibration).
double LiftedMpjpe(const Motion& truth, const Motion& lifted, int* compared) {
  double sum = 0.0;
  *compared = 0;
  for (int f = 0; f < truth.num_frames(); ++f)
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto t = truth.CorePosition(f, static_cast<CoreJoint>(c));
      const auto l = lifted.CorePosition(f, static_cast<CoreJoint>(c));
      if (!t || !l) continue;
      sum += (*t - *l).norm();
      ++*compared;
    }
  return *compared ? sum / *compared : 0.0;
}

TEST(SimulateRecording, LiftedRecordingLinesUpWithTheMotion) {
  ScratchDir dir;
  const Motion motion = ShoulderAbduction(10);
  for (bool color : {false, true}) {
    SimulatorOptions options;
    options.color_camera = color;
    const auto path = dir.path() / (color ? "color" : "depth");
    SimulationSummary summary;
    SimulateRecording(motion, options, path, {}, &summary);
    EXPECT_EQ(summary.frames, 10);
    const Recording recording = Recording::Open(path);
    EXPECT_EQ(recording.num_frames(), 10);
    EXPECT_EQ(recording.info().calibration.color_camera.has_value(), color);
    RecordingLiftSummary lift_summary;
    const Motion lifted = LiftRecording(recording, {}, &lift_summary);
    ASSERT_EQ(lifted.num_frames(), 10);
    int compared = 0;
    const double mpjpe = LiftedMpjpe(motion, lifted, &compared);
    EXPECT_GT(compared, 10 * 14) << lift_summary.keypoints.BriefReport();
    // A loose bound (the experiment reports the real numbers): a frame or axis mistake
    // would be off by metres, the plain median-at-keypoint lifter by ~0.1 m.
    EXPECT_LT(mpjpe, 0.08) << (color ? "with colour registration" : "depth pixels");
  }
}

}  // namespace
}  // namespace kinemo::depth
