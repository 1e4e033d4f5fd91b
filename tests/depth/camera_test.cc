#include "kinemo/depth/camera.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "kinemo/core/error.h"
#include "test_util.h"

namespace kinemo::depth {
namespace {

using testing::ScratchDir;
using testing::WriteFile;

// Tolerances in one place (STYLE.md): pixels and metres.
constexpr double kPixelTolerance = 1e-7;
constexpr double kMetreTolerance = 1e-9;

// A Kinect-v1-like depth camera with a clearly non-zero Brown-Conrady model.
PinholeCamera DistortedCamera() {
  return PinholeCamera(640, 480, 580.0, 582.0, 321.3, 238.7, {-0.21, 0.09, 0.0011, -0.0007, -0.02});
}

TEST(PinholeCamera, ProjectBackProjectRoundTripOverTheImage) {
  const PinholeCamera camera = DistortedCamera();
  for (int v = 0; v < camera.height(); v += 37)
    for (int u = 0; u < camera.width(); u += 41)
      for (double depth : {0.6, 2.0, 4.5}) {
        const Eigen::Vector2d pixel(u, v);
        const Eigen::Vector3d p = camera.BackProject(pixel, depth);
        EXPECT_NEAR(p.z(), depth, kMetreTolerance);
        const auto back = camera.Project(p);
        ASSERT_TRUE(back.has_value());
        EXPECT_NEAR((*back - pixel).norm(), 0.0, kPixelTolerance) << "pixel " << u << "," << v;
      }
}

TEST(PinholeCamera, BackProjectProjectRoundTripForRandomPoints) {
  const PinholeCamera camera = DistortedCamera();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-0.45, 0.45), z(0.5, 5.0);
  for (int i = 0; i < 500; ++i) {
    const double depth = z(rng);
    const Eigen::Vector3d p(xy(rng) * depth, xy(rng) * depth * 0.75, depth);
    const auto pixel = camera.Project(p);
    ASSERT_TRUE(pixel.has_value());
    EXPECT_NEAR((camera.BackProject(*pixel, depth) - p).norm(), 0.0, 1e-9);
  }
}

TEST(PinholeCamera, DistortionMatchesOpenCvProjectPoints) {
  const PinholeCamera camera = DistortedCamera();
  const auto& d = camera.distortion();
  const cv::Matx33d k(camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0, 1);
  const std::vector<double> coefficients = {d.k1, d.k2, d.p1, d.p2, d.k3};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> xy(-0.5, 0.5), z(0.5, 5.0);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < 200; ++i) {
    const double depth = z(rng);
    points.emplace_back(xy(rng) * depth, xy(rng) * depth * 0.75, depth);
  }
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, coefficients, expected);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto pixel = camera.Project({points[i].x, points[i].y, points[i].z});
    ASSERT_TRUE(pixel.has_value());
    EXPECT_NEAR(pixel->x(), expected[i].x, 1e-6);
    EXPECT_NEAR(pixel->y(), expected[i].y, 1e-6);
  }
}

TEST(PinholeCamera, UndistortAgreesWithOpenCvUndistortPoints) {
  const PinholeCamera camera = DistortedCamera();
  const auto& d = camera.distortion();
  const cv::Matx33d k(camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0, 1);
  const std::vector<double> coefficients = {d.k1, d.k2, d.p1, d.p2, d.k3};
  // Central pixels: OpenCV's fixed-point iteration is exact there (at the corners ours is
  // the more exact one, checked by the round trips above).
  std::vector<cv::Point2d> pixels;
  for (int v = 140; v <= 340; v += 50)
    for (int u = 200; u <= 440; u += 60) pixels.emplace_back(u, v);
  std::vector<cv::Point2d> normalized;
  cv::undistortPoints(pixels, normalized, k, coefficients, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    const Eigen::Vector3d ray = camera.Ray({pixels[i].x, pixels[i].y});
    EXPECT_NEAR(ray.x(), normalized[i].x, 1e-7);
    EXPECT_NEAR(ray.y(), normalized[i].y, 1e-7);
  }
}

TEST(PinholeCamera, ProjectJacobianMatchesFiniteDifferences) {
  const PinholeCamera camera = DistortedCamera();
  const Eigen::Vector3d p(0.4, -0.3, 2.2);
  Eigen::Matrix<double, 2, 3> analytic;
  ASSERT_TRUE(camera.Project(p, &analytic).has_value());
  constexpr double kStep = 1e-6;
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    dp[c] = kStep;
    const Eigen::Vector2d numeric = (*camera.Project(p + dp) - *camera.Project(p - dp)) / (2 * kStep);
    EXPECT_NEAR((analytic.col(c) - numeric).norm(), 0.0, 1e-4) << "column " << c;
  }
}

TEST(PinholeCamera, RefusesPointsBehindTheCameraAndBadIntrinsics) {
  const PinholeCamera camera = DistortedCamera();
  EXPECT_FALSE(camera.Project({0.0, 0.0, -1.0}).has_value());
  EXPECT_FALSE(camera.Project({0.0, 0.0, 0.0}).has_value());
  EXPECT_FALSE(camera.Project({std::nan(""), 0.0, 1.0}).has_value());
  KINEMO_EXPECT_THROW_WITH(PinholeCamera(0, 480, 500, 500, 320, 240), InvalidArgument, "size 0x480");
  KINEMO_EXPECT_THROW_WITH(PinholeCamera(640, 480, -500, 500, 320, 240), InvalidArgument, "focal");
  EXPECT_TRUE(camera.Contains({0, 0}));
  EXPECT_FALSE(camera.Contains({640, 10}));
  EXPECT_FALSE(camera.Contains({-0.6, 10}));
}

TEST(RigidTransform, InverseAndCompositionAgree) {
  RigidTransform a;
  a.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  a.translation_m = {0.1, -2.0, 0.5};
  const Eigen::Vector3d p(0.3, 0.2, -1.0);
  EXPECT_NEAR((a.Inverse() * (a * p) - p).norm(), 0.0, 1e-12);
  EXPECT_NEAR(((a * a.Inverse()) * p - p).norm(), 0.0, 1e-12);
  a.Validate("a");
  RigidTransform bad = a;
  bad.rotation(0, 0) += 0.01;
  KINEMO_EXPECT_THROW_WITH(bad.Validate("camera_to_world"), InvalidArgument, "camera_to_world: rotation is not");
}

constexpr const char* kCalibrationJson = R"({
  "depth_camera": {"width": 640, "height": 480, "fx": 580, "fy": 581, "cx": 319.5, "cy": 239.5,
                   "distortion": [-0.1, 0.02, 0.001, 0.0, 0.0]},
  "color_camera": {"width": 1280, "height": 960, "fx": 1050, "fy": 1050, "cx": 639.5, "cy": 479.5},
  "depth_to_color": {"rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation_m": [-0.025, 0, 0]},
  "camera_to_world": {"rotation": [[1,0,0],[0,-1,0],[0,0,-1]], "translation_m": [0, 1, 3]}
})";

TEST(CalibrationJson, ParsesAndRoundTrips) {
  const CameraCalibration c = ParseCalibrationJson(kCalibrationJson, "recording.json");
  EXPECT_EQ(c.depth_camera.width(), 640);
  EXPECT_DOUBLE_EQ(c.depth_camera.fy(), 581.0);
  EXPECT_DOUBLE_EQ(c.depth_camera.distortion().k1, -0.1);
  ASSERT_TRUE(c.color_camera.has_value());
  EXPECT_EQ(c.color_camera->width(), 1280);
  EXPECT_DOUBLE_EQ(c.depth_to_color.translation_m.x(), -0.025);
  EXPECT_DOUBLE_EQ(c.camera_to_world.translation_m.z(), 3.0);
  const CameraCalibration again = ParseCalibrationJson(CalibrationToJson(c), "again");
  EXPECT_DOUBLE_EQ(again.depth_camera.distortion().p1, 0.001);
  EXPECT_TRUE(again.camera_to_world.rotation.isApprox(c.camera_to_world.rotation));
  EXPECT_TRUE(again.color_camera.has_value());
}

TEST(CalibrationJson, BadFilesGiveClearErrors) {
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson("{\"depth_camera\": ", "r.json"), ParseError, "r.json: at byte");
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson("{}", "r.json"), ParseError, "missing key \"depth_camera\"");
  std::string text = kCalibrationJson;
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson(replaced("\"fx\": 580", "\"fx\": -580"), "r.json"), ParseError,
                           "depth_camera\": focal lengths");
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson(replaced("\"fx\": 580", "\"fx\": \"580\""), "r.json"), ParseError,
                           "\"depth_camera.fx\": expected a finite number");
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson(replaced("\"width\": 640", "\"width\": 640.5"), "r.json"),
                           ParseError, "whole number");
  KINEMO_EXPECT_THROW_WITH(
      ParseCalibrationJson(replaced("[-0.1, 0.02, 0.001, 0.0, 0.0]", "[-0.1, 0.02]"), "r.json"), ParseError,
      "depth_camera.distortion\": expected [k1, k2, p1, p2, k3]");
  KINEMO_EXPECT_THROW_WITH(
      ParseCalibrationJson(replaced("[[1,0,0],[0,-1,0],[0,0,-1]]", "[[1,0,0],[0,1,0],[0,0,-1]]"), "r.json"),
      ParseError, "determinant +1");
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson(replaced("[0, 1, 3]", "[0, 1]"), "r.json"), ParseError,
                           "camera_to_world.translation_m\": expected [x, y, z]");
  const std::string no_pose = R"({"depth_camera": {"width": 64, "height": 48, "fx": 50, "fy": 50, "cx": 32, "cy": 24}})";
  KINEMO_EXPECT_THROW_WITH(ParseCalibrationJson(no_pose, "r.json"), ParseError, "camera_to_world");
}

TEST(OpenCvCalibration, ReadsFileStorageYamlWrittenByOpenCv) {
  ScratchDir dir;
  const auto path = (dir.path() / "calib.yml").string();
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "image_width" << 640 << "image_height" << 480;
    fs << "camera_matrix" << cv::Mat(cv::Matx33d(575.8, 0, 314.5, 0, 576.2, 235.5, 0, 0, 1));
    fs << "distortion_coefficients" << cv::Mat(cv::Matx<double, 1, 5>(0.05, -0.12, 0.001, 0.002, 0.03));
    fs << "R" << cv::Mat(cv::Matx33d::eye());
    fs << "T" << cv::Mat(cv::Vec3d(-25.0, 0.0, 0.0));
  }
  const OpenCvCalibration c = LoadOpenCvCalibration(path, 0.001);
  EXPECT_EQ(c.camera.width(), 640);
  EXPECT_DOUBLE_EQ(c.camera.fx(), 575.8);
  EXPECT_DOUBLE_EQ(c.camera.cy(), 235.5);
  EXPECT_DOUBLE_EQ(c.camera.distortion().k3, 0.03);
  ASSERT_TRUE(c.extrinsics.has_value());
  EXPECT_NEAR(c.extrinsics->translation_m.x(), -0.025, 1e-12);
}

TEST(OpenCvCalibration, ReadsRosCameraInfoYaml) {
  ScratchDir dir;
  const auto path = dir.path() / "ros.yaml";
  WriteFile(path, "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_name: depth\n"
                  "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [570.3, 0, 319.5, 0, 570.3, 239.5, 0, 0, 1]\n"
                  "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
                  "  data: [0.1, -0.2, 0, 0, 0]\n");
  const OpenCvCalibration c = LoadOpenCvCalibration(path.string());
  EXPECT_DOUBLE_EQ(c.camera.fx(), 570.3);
  EXPECT_DOUBLE_EQ(c.camera.distortion().k2, -0.2);
  EXPECT_FALSE(c.extrinsics.has_value());
}

TEST(OpenCvCalibration, BadFilesGiveClearErrors) {
  ScratchDir dir;
  KINEMO_EXPECT_THROW_WITH(LoadOpenCvCalibration((dir.path() / "none.yml").string()), IoError, "no such file");
  const auto no_k = dir.path() / "no_k.yml";
  WriteFile(no_k, "%YAML:1.0\nimage_width: 640\nimage_height: 480\n");
  KINEMO_EXPECT_THROW_WITH(LoadOpenCvCalibration(no_k.string()), ParseError, "missing the camera matrix");
  const auto rational = dir.path() / "rational.yml";
  WriteFile(rational, "%YAML:1.0\nimage_width: 640\nimage_height: 480\n"
                      "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
                      "distortion_coefficients: {rows: 1, cols: 8, data: [0, 0, 0, 0, 0, 0.5, 0, 0]}\n");
  KINEMO_EXPECT_THROW_WITH(LoadOpenCvCalibration(rational.string()), ParseError, "only the Brown-Conrady");
  const auto no_size = dir.path() / "no_size.yml";
  WriteFile(no_size, "%YAML:1.0\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n");
  KINEMO_EXPECT_THROW_WITH(LoadOpenCvCalibration(no_size.string()), ParseError, "image size");
  const auto garbage = dir.path() / "garbage.yml";
  WriteFile(garbage, "this: is: not: [valid\n");
  EXPECT_THROW(LoadOpenCvCalibration(garbage.string()), ParseError);
}

}  // namespace
}  // namespace kinemo::depth
