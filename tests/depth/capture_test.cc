#include "kinemo/depth/capture.h"

#include <cmath>

#include <gtest/gtest.h>

#include "kinemo/config.h"
#include "kinemo/core/error.h"
#include "test_util.h"

namespace kinemo::depth {
namespace {

using testing::ScratchDir;

// A stand-in for a device: a fixed number of frames with a colour stream whose timestamps
// drift away from the depth stream's.
class FakeSource final : public RgbdSource {
 public:
  explicit FakeSource(int frames) : frames_(frames) {}
  CameraCalibration calibration() const override {
    CameraCalibration c;
    c.depth_camera = PinholeCamera(16, 12, 15.0, 15.0, 7.5, 5.5);
    c.color_camera = PinholeCamera(16, 12, 14.0, 14.0, 7.5, 5.5);
    c.depth_to_color.translation_m = {-0.025, 0, 0};
    return c;
  }
  double rate_hz() const override { return 30.0; }
  bool Read(RgbdFrame* frame) override {
    if (next_ >= frames_) return false;
    frame->depth = DepthImage(16, 12);
    frame->depth.set_raw(0, 0, static_cast<std::uint16_t>(100 + next_));
    frame->depth_timestamp_us = next_ * 33333;
    frame->color = ColorImage{16, 12, std::vector<std::uint8_t>(16 * 12 * 3, static_cast<std::uint8_t>(next_))};
    frame->color_timestamp_us = frame->depth_timestamp_us + next_ * 6000;  // 0, 6, 12, 18 ms skew
    ++next_;
    return true;
  }

 private:
  int frames_;
  int next_ = 0;
};

TEST(CaptureRecording, WritesAReadableRecordingAndDropsSkewedColour) {
  ScratchDir dir;
  FakeSource source(4);
  const CaptureSummary summary = CaptureRecording(source, dir.path() / "cap", CaptureOptions{});
  EXPECT_EQ(summary.frames, 4);
  EXPECT_EQ(summary.color_frames, 3);
  EXPECT_EQ(summary.color_dropped_for_skew, 1);
  const Recording r = Recording::Open(dir.path() / "cap");
  EXPECT_EQ(r.num_frames(), 4);
  EXPECT_FALSE(r.has_keypoints());
  EXPECT_TRUE(r.has_color());
  EXPECT_TRUE(r.ColorImagePath(2).has_value());
  EXPECT_FALSE(r.ColorImagePath(3).has_value());
  EXPECT_EQ(r.ReadDepth(3).raw(0, 0), 103);
  EXPECT_EQ(r.info().layout->id(), "openpose_body25");
  ASSERT_TRUE(r.info().calibration.color_camera.has_value());
}

TEST(CaptureRecording, StopsOnRequestAndAtMaxFrames) {
  ScratchDir dir;
  FakeSource source(10);
  CaptureOptions options;
  options.max_frames = 2;
  EXPECT_EQ(CaptureRecording(source, dir.path() / "a", options).frames, 2);
  int polls = 0;
  EXPECT_EQ(CaptureRecording(source, dir.path() / "b", CaptureOptions{}, [&] { return ++polls <= 3; }).frames, 3);
  options.layout_id = "nope";
  KINEMO_EXPECT_THROW_WITH(CaptureRecording(source, dir.path() / "c", options), InvalidArgument, "layout_id");
}

TEST(CaptureConversions, FieldOfViewToIntrinsics) {
  constexpr double kPi = 3.14159265358979323846;
  // PrimeSense Carmine / Kinect v1 depth: 58.0 x 45.0 deg at 640 x 480 (OpenNI reports these).
  const PinholeCamera c = CameraFromFieldOfView(640, 480, 58.0 * kPi / 180, 45.0 * kPi / 180);
  EXPECT_NEAR(c.fx(), 320.0 / std::tan(29.0 * kPi / 180), 1e-9);
  EXPECT_NEAR(c.fx(), 577.3, 0.1);
  EXPECT_NEAR(c.cx(), 319.5, 1e-12);
  KINEMO_EXPECT_THROW_WITH(CameraFromFieldOfView(640, 480, 0.0, 1.0), InvalidArgument, "fields of view");
}

TEST(CaptureConversions, BuffersWithPaddedStridesAndRgbToBgr) {
  // 3 x 2 depth with rows padded to 8 bytes.
  const std::uint16_t depth[] = {1, 2, 3, 0xDEAD, 4, 5, 6, 0xBEEF};
  const DepthImage image = DepthImageFromBuffer(depth, 3, 2, 8, 0.0001);
  EXPECT_EQ(image.raw(2, 0), 3);
  EXPECT_EQ(image.raw(0, 1), 4);
  EXPECT_EQ(image.raw(2, 1), 6);
  EXPECT_DOUBLE_EQ(image.depth_m(1, 1), 0.0005);
  KINEMO_EXPECT_THROW_WITH(DepthImageFromBuffer(depth, 3, 2, 4, 0.001), InvalidArgument, "stride 4");
  const std::uint8_t rgb[] = {10, 20, 30, 40, 50, 60, 0, 0};  // 2 x 1, padded to 8 bytes
  const ColorImage color = ColorImageFromRgbBuffer(rgb, 2, 1, 8);
  EXPECT_EQ(color.bgr, (std::vector<std::uint8_t>{30, 20, 10, 60, 50, 40}));
  KINEMO_EXPECT_THROW_WITH(ColorImageFromRgbBuffer(nullptr, 2, 1, 8), InvalidArgument, "RGB888");
}

TEST(CaptureBuild, OpenCvFeatureFlagIsSetByTheDepthModule) {
  // config.h is generated after the modules are configured; src/depth/CMakeLists.txt must
  // have set the flag by then (a wrong scope leaves it 0).
  EXPECT_EQ(KINEMO_HAVE_OPENCV, 1);
}

}  // namespace
}  // namespace kinemo::depth
