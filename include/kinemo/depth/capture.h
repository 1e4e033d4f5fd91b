// Capturing RGB-D streams into recording folders. The device side (OpenNI2) is optional
// (KINEMO_HAVE_OPENNI2 in kinemo/config.h, kinemo/depth/openni2_source.h); everything
// here is device-independent and tested without a device.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "kinemo/depth/camera.h"
#include "kinemo/depth/depth_image.h"
#include "kinemo/depth/recording.h"

namespace kinemo::depth {

struct RgbdFrame {
  DepthImage depth;
  std::optional<ColorImage> color;
  std::int64_t depth_timestamp_us = 0;
  std::int64_t color_timestamp_us = 0;
};

// A stream of RGB-D frames: a device, a file, or a test fake.
class RgbdSource {
 public:
  virtual ~RgbdSource() = default;
  virtual CameraCalibration calibration() const = 0;
  virtual double rate_hz() const = 0;
  // Next frame; false at the end of the stream (a file) or when the device stops.
  virtual bool Read(RgbdFrame* frame) = 0;
};

// Intrinsics from fields of view (OpenNI reports horizontal and vertical FOV, not focal
// lengths): f = (size / 2) / tan(fov / 2), principal point at the image centre. Devices of
// this class ship factory-calibrated without reporting distortion, so none is set.
PinholeCamera CameraFromFieldOfView(int width, int height, double horizontal_fov_rad, double vertical_fov_rad);

// Frame buffers as devices deliver them (rows `stride_bytes` apart, possibly padded):
// 16-bit depth in `units_m` (OpenNI: PIXEL_FORMAT_DEPTH_1_MM = 0.001, _100_UM = 0.0001),
// and 8-bit RGB (converted to the BGR order recordings store). Throw InvalidArgument on a
// null buffer, a non-positive size or a stride shorter than a row.
DepthImage DepthImageFromBuffer(const std::uint16_t* data, int width, int height, int stride_bytes,
                                double units_m);
ColorImage ColorImageFromRgbBuffer(const std::uint8_t* rgb, int width, int height, int stride_bytes);

struct CaptureOptions {
  int max_frames = 0;          // 0 = until the source ends or `keep_going` says stop
  // Colour is stored with a depth frame only when their timestamps differ by at most this:
  // half a frame at 30 Hz, so a colour frame is never paired with the wrong depth frame.
  double max_color_skew_ms = 16.7;
  // Layout written to recording.json: the keypoints a detector will add later.
  // OpenPose's default model is BODY_25.
  std::string layout_id = "openpose_body25";
  RecordingWriterOptions writer;

  bool IsValid(std::string* error) const;
};

struct CaptureSummary {
  int frames = 0;
  int color_frames = 0;
  int color_dropped_for_skew = 0;
  double seconds = 0.0;
};

// Reads frames from `source` and writes them as a recording folder (no keypoints: run a
// detector on color/ afterwards, docs/DEPTH.md). `keep_going` (optional) is polled
// before every frame (e.g. cleared by a SIGINT handler).
CaptureSummary CaptureRecording(RgbdSource& source, const std::filesystem::path& directory,
                                const CaptureOptions& options,
                                const std::function<bool()>& keep_going = {});

}  // namespace kinemo::depth
