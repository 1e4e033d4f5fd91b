// The simulator's bodies: the rendered surface is the model's surface, a joint's pixel sees
// its radius in front of the joint centre, and the per-subject size factor.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/depth/simulator.h"
#include "kinemo/io/motion_io.h"
#include "test_util.h"

namespace kinemo::depth {
namespace {

Motion UiprmdMotion(const char* file, int frames) {
  const Motion motion = io::ReadMotion(std::string(KINEMO_TEST_DATA_DIR) +
                                       "/ui-prmd/Segmented_Movements/Kinect/Positions/" + file);
  return motion.Slice(0, std::min(frames, motion.num_frames()));
}

// Exact signed distance from p to a round cone (the union of the spheres interpolated along
// its axis, which is the convex hull of its end spheres): min over s of |p - c(s)| - r(s), a
// convex function of s, minimised by ternary search. Independent of the rasteriser's
// closed-form ray intersection.
double RoundConeDistance(const BodyPart& part, const Eigen::Vector3d& p) {
  auto f = [&](double s) {
    return (p - (part.a + s * (part.b - part.a))).norm() - (part.radius_a_m + s * (part.radius_b_m - part.radius_a_m));
  };
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 60; ++i) {
    const double m1 = lo + (hi - lo) / 3.0, m2 = hi - (hi - lo) / 3.0;
    (f(m1) < f(m2) ? hi : lo) = (f(m1) < f(m2) ? m2 : m1);
  }
  return f((lo + hi) / 2.0);
}

// Positive inside: the round cone's depth below its surface; the elliptic cylinder's
// BodyPart::Inside (zero exactly on its surface).
double InsideOf(const BodyPart& part, const Eigen::Vector3d& p) {
  return part.kind == BodyPart::Kind::kRoundCone ? -RoundConeDistance(part, p) : part.Inside(p);
}

double MaxInside(const std::vector<BodyPart>& parts, const Eigen::Vector3d& p) {
  double best = -1e9;
  for (const auto& part : parts) best = std::max(best, InsideOf(part, p));
  return best;
}

// The body's facing direction as the simulator takes it (only the feet use it): at angle 0
// the camera looks at the body along -forward.
Eigen::Vector3d Forward(const Motion& motion) {
  const DepthCameraSimulator front(motion, SimulatorOptions{});
  Eigen::Vector3d f = front.calibration().camera_to_world.rotation.col(2) * -1.0;
  f.y() = 0.0;
  return f.normalized();
}

// The floor's height in the simulator: 4 cm below the lowest joint of the motion.
double FloorY(const Motion& motion) {
  double lowest = 1e9;
  for (int f = 0; f < motion.num_frames(); ++f)
    for (int j = 0; j < motion.num_joints(); ++j)
      if (!motion.is_missing(f, j)) lowest = std::min(lowest, motion.position(f, j).y());
  return lowest - 0.04;
}

TEST(AnatomicalBody, RenderedSurfaceIsTheModelsNearestSurface) {
  const Motion motion = UiprmdMotion("m01_s01_e01_positions.txt.gz", 30);  // deep squat
  for (double angle : {0.0, 60.0}) {
    SimulatorOptions options;
    options.body = BodyModel::kAnatomical;  // the default, set so these tests stay on it
    options.distance_m = 2.5;
    options.angle_deg = angle;
    options.build_scale = 1.1;
    DepthCameraSimulator simulator(motion, options);
    const int frame = 20;
    DepthImage depth;
    Keypoints2D keypoints;
    simulator.RenderFrame(frame, &depth, &keypoints);
    const std::vector<BodyPart> parts =
        BodyParts(motion, frame, BodyModel::kAnatomical, 1.1, Forward(motion));
    const double floor_y = FloorY(motion);
    ASSERT_GE(parts.size(), 15u);
    const auto& world_T_camera = simulator.calibration().camera_to_world;
    const auto& camera = simulator.calibration().depth_camera;
    const auto& clean = simulator.clean_depth();
    const double near_body = (world_T_camera.Inverse() * *motion.CorePosition(frame, CoreJoint::kPelvis)).z();
    int on_surface = 0, marched = 0;
    for (int v = 0; v < depth.height(); v += 4)
      for (int u = 0; u < depth.width(); u += 4) {
        const Eigen::Vector3d ray = camera.Ray(Eigen::Vector2d(u, v));  // z = 1
        const float z = clean[v * depth.width() + u];
        if (z > 0.0f && std::abs(z - near_body) < 0.6) {
          const Eigen::Vector3d p = world_T_camera * (ray * static_cast<double>(z));
          if (std::abs(p.y() - floor_y) < 1e-3) continue;  // the floor
          const double inside = MaxInside(parts, p);
          // Body pixels: on some part's surface and inside none (nothing nearer was missed there).
          if (inside > -0.05) {
            ++on_surface;
            EXPECT_NEAR(inside, 0.0, 1e-3) << "pixel " << u << "," << v << " angle " << angle;
            // The pixel's part label names the part it lies on (the occlusion test uses it).
            const std::int16_t part = simulator.part_of_pixel()[v * depth.width() + u];
            ASSERT_GE(part, 0) << "pixel " << u << "," << v;
            ASSERT_LT(part, static_cast<std::int16_t>(parts.size()));
            EXPECT_NEAR(parts[part].Inside(p), 0.0, 1e-3) << "pixel " << u << "," << v << " part " << part;
          }
        } else if (z > 0.0f && std::abs(z - near_body) > 0.9) {
          EXPECT_EQ(simulator.part_of_pixel()[v * depth.width() + u], DepthCameraSimulator::kBackgroundPart)
              << "wall or floor pixel " << u << "," << v;
        }
        // Every 4th body sample: march the ray through the body's depth range; no point in
        // front of the rendered surface may lie inside a part (the rasteriser missed nothing).
        if ((u / 4 + v / 4) % 4 != 0 || !(z > 0.0f && std::abs(z - near_body) < 0.6)) continue;
        for (double t = z - 0.3; t < z - 0.003; t += 0.01) {
          EXPECT_LT(MaxInside(parts, world_T_camera * (ray * t)), 0.0) << "pixel " << u << "," << v << " t " << t;
          ++marched;
        }
      }
    EXPECT_GT(on_surface, 1000);
    EXPECT_GT(marched, 5000);
  }
}

// At a visible limb joint the camera sees the joint's sphere: the surface lies the joint's
// radius (x the subject's factor) in front of the centre along the ray.
constexpr double kCoveredByNeighbourM = 0.005;
TEST(AnatomicalBody, JointPixelSeesItsRadiusInFrontOfTheCentre) {
  const Motion motion = UiprmdMotion("m07_s01_e01_positions.txt.gz", 30);  // shoulder abduction
  SimulatorOptions options;
  options.body = BodyModel::kAnatomical;  // the default, set so these tests stay on it
  options.distance_m = 2.5;
  options.random_dropout_probability = 0.0;
  options.edge_dropout_probability = 0.0;
  DepthCameraSimulator simulator(motion, options);
  const double scale = simulator.build_scale();
  const auto& camera = simulator.calibration().depth_camera;
  const RigidTransform camera_T_world = simulator.calibration().camera_to_world.Inverse();
  // ANSUR II circumference / 2 pi (docs/DEPTH.md "Simulator body").
  const std::pair<CoreJoint, double> joints[] = {
      {CoreJoint::kLeftElbow, 0.27}, {CoreJoint::kRightElbow, 0.27}, {CoreJoint::kLeftWrist, 0.165},
      {CoreJoint::kRightWrist, 0.165}, {CoreJoint::kLeftKnee, 0.38}, {CoreJoint::kRightKnee, 0.38},
      {CoreJoint::kHead, 0.56}};
  DepthImage depth;
  Keypoints2D keypoints;
  int checked = 0;
  for (int f = 0; f < motion.num_frames(); f += 3) {
    simulator.RenderFrame(f, &depth, &keypoints);
    for (auto [joint, circumference] : joints) {
      const auto world = motion.CorePosition(f, joint);
      ASSERT_TRUE(world);
      const Eigen::Vector3d p = camera_T_world * *world;
      const auto pixel = camera.Project(p);
      ASSERT_TRUE(pixel && camera.Contains(*pixel));
      const int u = static_cast<int>(std::lround(pixel->x())), v = static_cast<int>(std::lround(pixel->y()));
      const double r = circumference / (2.0 * 3.14159265358979) * scale;
      const double expected = p.z() - r / camera.Ray(*pixel).norm();
      const double clean = simulator.clean_depth()[v * depth.width() + u];
      // Never behind the joint's sphere (it is part of the body); nearer only where the next
      // segment leans towards the camera and covers the joint (a bent knee or elbow: up to
      // ~3.5 mm in these frames).
      EXPECT_LT(clean, expected + 1e-3) << ToString(joint) << " frame " << f;
      EXPECT_GT(clean, expected - kCoveredByNeighbourM) << ToString(joint) << " frame " << f;
      // Measured: the median of the 3 x 3 window, within 3 sigma_z plus one disparity step.
      std::vector<double> window;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du)
          if (depth.raw(u + du, v + dv) != 0) window.push_back(depth.depth_m(u + du, v + dv));
      ASSERT_GE(window.size(), 5u);
      std::nth_element(window.begin(), window.begin() + window.size() / 2, window.end());
      const double z = expected;
      const double sigma = options.noise_coefficient_per_m * z * z;
      const double step = z * z / (options.focal_px * options.baseline_m) * options.disparity_step_px;
      EXPECT_NEAR(window[window.size() / 2], expected, 3.0 * sigma + step) << ToString(joint) << " frame " << f;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 7 * 10);
}

TEST(AnatomicalBody, NeckIsANeckNotTheChestsSphere) {
  // The capsule body ends its 12 cm trunk capsule at the neck base; the anatomical body's
  // trunk ends at the top of the shoulders and the neck base has the neck's radius.
  const Motion motion = UiprmdMotion("m07_s01_e01_positions.txt.gz", 2);
  auto neck_radius = [&](BodyModel body) {
    SimulatorOptions options;
    options.body = body;
    options.build_scale = 1.0;
    options.noise_coefficient_per_m = 0.0;
    DepthCameraSimulator simulator(motion, options);
    DepthImage depth;
    Keypoints2D keypoints;
    simulator.RenderFrame(0, &depth, &keypoints);
    const Eigen::Vector3d p = simulator.calibration().camera_to_world.Inverse() *
                              *motion.CorePosition(0, CoreJoint::kNeck);
    const auto pixel = simulator.calibration().depth_camera.Project(p);
    const int u = static_cast<int>(std::lround(pixel->x())), v = static_cast<int>(std::lround(pixel->y()));
    return p.z() - simulator.clean_depth()[v * depth.width() + u];
  };
  EXPECT_NEAR(neck_radius(BodyModel::kCapsules), 0.12, 0.005);
  EXPECT_NEAR(neck_radius(BodyModel::kAnatomical), 0.39 / (2.0 * 3.14159265358979), 0.005);
}

TEST(AnatomicalBody, PerSubjectFactorIsReproducibleAndWithinItsRange) {
  EXPECT_EQ(SubjectSeed("a"), 0xaf63dc4c8601ec8cULL) << "FNV-1a 64 test vector";
  EXPECT_EQ(DrawAnatomicalBodyScale(7), DrawAnatomicalBodyScale(7));
  const double limit = kBodyScaleTruncation * kBodyScaleSpread;
  constexpr int kDraws = 4000;
  double sum = 0.0, sum2 = 0.0, lowest = 2.0, highest = 0.0;
  for (int s = 0; s < kDraws; ++s) {
    const double x = DrawAnatomicalBodyScale(SubjectSeed("s" + std::to_string(s)));
    sum += x, sum2 += x * x;
    lowest = std::min(lowest, x), highest = std::max(highest, x);
  }
  const double mean = sum / kDraws, sd = std::sqrt(sum2 / kDraws - mean * mean);
  EXPECT_GE(lowest, 1.0 - limit);
  EXPECT_LE(highest, 1.0 + limit);
  EXPECT_NEAR(mean, 1.0, 0.005);
  // A normal truncated at +-2 sd keeps 0.88 of its standard deviation.
  EXPECT_NEAR(sd, 0.88 * kBodyScaleSpread, 0.006);
  EXPECT_LT(lowest, 1.0 - 0.9 * limit) << "the draws use the whole range";
  EXPECT_GT(highest, 1.0 + 0.9 * limit);

  // The simulator: the same subject gets the same body for any view; another subject another.
  Motion motion = UiprmdMotion("m07_s01_e01_positions.txt.gz", 2);
  motion.metadata.subject = "s01";
  SimulatorOptions front, side;
  front.body = side.body = BodyModel::kAnatomical;  // the default, set so these tests stay on it
  side.angle_deg = 60.0;
  const double a = DepthCameraSimulator(motion, front).build_scale();
  EXPECT_EQ(a, DepthCameraSimulator(motion, side).build_scale());
  EXPECT_EQ(a, DrawAnatomicalBodyScale(front.seed ^ SubjectSeed("s01")));
  motion.metadata.subject = "s02";
  EXPECT_NE(a, DepthCameraSimulator(motion, front).build_scale());
}

TEST(AnatomicalBody, BodyModelNamesParseAndBadOnesAreRefused) {
  EXPECT_EQ(ParseBodyModel(BodyModelName(BodyModel::kAnatomical)), BodyModel::kAnatomical);
  EXPECT_EQ(ParseBodyModel(BodyModelName(BodyModel::kCapsules)), BodyModel::kCapsules);
  KINEMO_EXPECT_THROW_WITH(ParseBodyModel("ellipsoids"), InvalidArgument, "anatomical or capsules");
}

}  // namespace
}  // namespace kinemo::depth
