#include "kinemo/depth/depth_image.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "kinemo/core/error.h"
#include "test_util.h"

namespace kinemo::depth {
namespace {

using testing::ScratchDir;
using testing::WriteFile;

TEST(DepthPng, SixteenBitValuesSurviveARoundTrip) {
  ScratchDir dir;
  DepthImage image(97, 61);  // odd sizes catch stride mistakes
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> value(0, 65535);
  for (int v = 0; v < image.height(); ++v)
    for (int u = 0; u < image.width(); ++u) image.set_raw(u, v, static_cast<std::uint16_t>(value(rng)));
  image.set_raw(0, 0, 0);
  image.set_raw(1, 0, 1);
  image.set_raw(2, 0, 65535);
  image.set_raw(3, 0, 256);  // a byte-order mistake would turn this into 1
  for (int compression : {0, 1, 9}) {
    std::string name = "d";
    name += std::to_string(compression);
    name += ".png";
    const auto path = dir.path() / name;
    WriteDepthPng(image, path, compression);
    const DepthImage back = ReadDepthPng(path);
    ASSERT_EQ(back.width(), image.width());
    ASSERT_EQ(back.height(), image.height());
    EXPECT_EQ(back.values(), image.values()) << "compression " << compression;
  }
}

TEST(DepthPng, ReadsWhatOpenCvWrites) {
  ScratchDir dir;
  cv::Mat mat(4, 5, CV_16UC1);
  for (int v = 0; v < 4; ++v)
    for (int u = 0; u < 5; ++u) mat.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(1000 + 100 * v + u);
  const auto path = dir.path() / "cv.png";
  ASSERT_TRUE(cv::imwrite(path.string(), mat));
  const DepthImage image = ReadDepthPng(path, 0.0001);
  EXPECT_EQ(image.raw(3, 2), 1203);
  EXPECT_DOUBLE_EQ(image.depth_m(3, 2), 0.1203);
  EXPECT_DOUBLE_EQ(image.units_m(), 0.0001);
}

TEST(DepthPng, RefusesEightBitColourCorruptAndMissingFiles) {
  ScratchDir dir;
  const auto eight = dir.path() / "eight.png";
  ASSERT_TRUE(cv::imwrite(eight.string(), cv::Mat(4, 4, CV_8UC1, cv::Scalar(7))));
  KINEMO_EXPECT_THROW_WITH(ReadDepthPng(eight), ParseError, "expected a 16-bit single-channel depth PNG");
  const auto colour = dir.path() / "colour.png";
  ASSERT_TRUE(cv::imwrite(colour.string(), cv::Mat(4, 4, CV_16UC3, cv::Scalar(7, 8, 9))));
  KINEMO_EXPECT_THROW_WITH(ReadDepthPng(colour), ParseError, "3 channel(s)");
  const auto corrupt = dir.path() / "corrupt.png";
  WriteFile(corrupt, "\x89PNG\r\n\x1a\nnot really");
  KINEMO_EXPECT_THROW_WITH(ReadDepthPng(corrupt), ParseError, "corrupt.png");
  KINEMO_EXPECT_THROW_WITH(ReadDepthPng(dir.path() / "none.png"), IoError, "no such file");
  KINEMO_EXPECT_THROW_WITH(DepthImage(0, 3), InvalidArgument, "size 0x3");
}

TEST(DepthImage, SetDepthRoundsToTheUnitAndRejectsOutOfRange) {
  DepthImage image(2, 1);
  image.set_depth_m(0, 0, 2.0004);
  EXPECT_EQ(image.raw(0, 0), 2000);
  image.set_depth_m(1, 0, 70.0);  // beyond 65.535 m in mm
  EXPECT_EQ(image.raw(1, 0), 0);
  image.set_depth_m(1, 0, -1.0);
  EXPECT_EQ(image.raw(1, 0), 0);
  EXPECT_DOUBLE_EQ(image.ValidFraction(), 0.5);
}

// A fronto-parallel plane seen by the depth camera, registered into a colour camera with a
// different focal length and offset: every colour pixel that sees the plane must get the
// plane's depth in the colour frame.
TEST(Registration, PlaneLandsAtTheRightDepthInTheColourCamera) {
  const PinholeCamera depth_camera(160, 120, 145.0, 145.0, 79.5, 59.5);
  const PinholeCamera color_camera(320, 240, 260.0, 260.0, 159.5, 119.5);
  RigidTransform color_T_depth;
  color_T_depth.rotation = Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitY()).toRotationMatrix();
  color_T_depth.translation_m = {-0.025, 0.003, 0.01};
  DepthImage depth(160, 120);
  for (int v = 0; v < 120; ++v)
    for (int u = 0; u < 160; ++u) depth.set_depth_m(u, v, 2.0);
  const DepthImage registered = RegisterDepthToColor(depth, depth_camera, color_camera, color_T_depth);
  ASSERT_EQ(registered.width(), 320);
  // The plane z_d = 2 in colour coordinates: points x_c = R x_d + t with x_d.z = 2.
  const Eigen::Vector3d normal_color = color_T_depth.rotation * Eigen::Vector3d::UnitZ();
  const double offset = normal_color.dot(color_T_depth.translation_m) + 2.0;
  int checked = 0, holes = 0;
  for (int v = 20; v < 220; v += 7)
    for (int u = 30; u < 290; u += 7) {
      const std::uint16_t raw = registered.raw(u, v);
      if (raw == 0) {
        ++holes;
        continue;
      }
      const Eigen::Vector3d ray = color_camera.Ray({u, v});
      const double z_expected = offset / normal_color.dot(ray);
      EXPECT_NEAR(raw * 0.001, z_expected, 0.0015) << u << "," << v;
      ++checked;
    }
  EXPECT_GT(checked, 800);
  EXPECT_EQ(holes, 0) << "the footprint splat must leave no pinholes in an upsampled view";
}

TEST(Registration, NearerSurfaceWinsAndIdentityKeepsTheImage) {
  const PinholeCamera camera(40, 30, 40.0, 40.0, 19.5, 14.5);
  DepthImage depth(40, 30);
  for (int v = 0; v < 30; ++v)
    for (int u = 0; u < 40; ++u) depth.set_depth_m(u, v, (u >= 15 && u < 25) ? 1.5 : 3.0);
  const DepthImage same = RegisterDepthToColor(depth, camera, camera, RigidTransform{});
  EXPECT_EQ(same.values(), depth.values());
  // A colour camera 10 cm to the right: the near block shifts left less than the far
  // background, so it covers background pixels; the z-buffer must keep the near depth.
  RigidTransform shifted;
  shifted.translation_m = {-0.1, 0.0, 0.0};
  const DepthImage moved = RegisterDepthToColor(depth, camera, camera, shifted);
  // Near block: shift 40 * 0.1 / 1.5 = 2.7 px; far: 1.3 px.
  EXPECT_EQ(moved.raw(14, 15), 1500);
  EXPECT_EQ(moved.raw(20, 15), 1500);
  EXPECT_EQ(moved.raw(30, 15), 3000);
}

}  // namespace
}  // namespace kinemo::depth
