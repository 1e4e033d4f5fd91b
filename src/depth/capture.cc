#include "kinemo/depth/capture.h"

#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::depth {

PinholeCamera CameraFromFieldOfView(int width, int height, double horizontal_fov_rad, double vertical_fov_rad) {
  constexpr double kPi = 3.14159265358979323846;
  if (!(horizontal_fov_rad > 0.0 && horizontal_fov_rad < kPi && vertical_fov_rad > 0.0 && vertical_fov_rad < kPi))
    throw InvalidArgument(fmt::format("fields of view {} / {} rad must be in (0, pi)", horizontal_fov_rad,
                                      vertical_fov_rad));
  const double fx = 0.5 * width / std::tan(0.5 * horizontal_fov_rad);
  const double fy = 0.5 * height / std::tan(0.5 * vertical_fov_rad);
  return PinholeCamera(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0);
}

DepthImage DepthImageFromBuffer(const std::uint16_t* data, int width, int height, int stride_bytes,
                                double units_m) {
  if (!data || width <= 0 || height <= 0 || stride_bytes < width * 2 || stride_bytes % 2 != 0)
    throw InvalidArgument(fmt::format("depth buffer: {}x{} with stride {} bytes is not a 16-bit image",
                                      width, height, stride_bytes));
  DepthImage image(width, height, units_m);
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(data);
  for (int v = 0; v < height; ++v) {
    const auto* row = reinterpret_cast<const std::uint16_t*>(bytes + static_cast<std::ptrdiff_t>(v) * stride_bytes);
    std::copy(row, row + width, image.mutable_values().begin() + static_cast<std::ptrdiff_t>(v) * width);
  }
  return image;
}

ColorImage ColorImageFromRgbBuffer(const std::uint8_t* rgb, int width, int height, int stride_bytes) {
  if (!rgb || width <= 0 || height <= 0 || stride_bytes < width * 3)
    throw InvalidArgument(fmt::format("colour buffer: {}x{} with stride {} bytes is not an RGB888 image",
                                      width, height, stride_bytes));
  ColorImage image{width, height, std::vector<std::uint8_t>(static_cast<std::size_t>(width) * height * 3)};
  for (int v = 0; v < height; ++v) {
    const std::uint8_t* row = rgb + static_cast<std::ptrdiff_t>(v) * stride_bytes;
    std::uint8_t* out = image.bgr.data() + static_cast<std::ptrdiff_t>(v) * width * 3;
    for (int u = 0; u < width; ++u) {
      out[3 * u + 0] = row[3 * u + 2];
      out[3 * u + 1] = row[3 * u + 1];
      out[3 * u + 2] = row[3 * u + 0];
    }
  }
  return image;
}

bool CaptureOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* what) {
    if (error) *error = what;
    return false;
  };
  if (max_frames < 0) return fail("max_frames must be >= 0");
  if (!(max_color_skew_ms >= 0.0)) return fail("max_color_skew_ms must be >= 0");
  if (!FindLayout(layout_id)) return fail("layout_id is not a registered layout");
  return true;
}

CaptureSummary CaptureRecording(RgbdSource& source, const std::filesystem::path& directory,
                                const CaptureOptions& options, const std::function<bool()>& keep_going) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("CaptureOptions: " + error);
  const auto start = std::chrono::steady_clock::now();
  RecordingInfo info;
  info.rate_hz = source.rate_hz() > 0.0 ? source.rate_hz() : 30.0;
  info.layout = GetLayout(options.layout_id);
  info.calibration = source.calibration();
  info.metadata["generator"] = "kinemo capture";
  RecordingWriter writer(directory, info, options.writer);
  CaptureSummary summary;
  RgbdFrame frame;
  while ((options.max_frames == 0 || summary.frames < options.max_frames) && (!keep_going || keep_going())) {
    if (!source.Read(&frame)) break;
    const ColorImage* color = nullptr;
    if (frame.color) {
      const double skew_ms = std::abs(static_cast<double>(frame.color_timestamp_us - frame.depth_timestamp_us)) / 1000.0;
      if (skew_ms <= options.max_color_skew_ms) {
        color = &*frame.color;
        ++summary.color_frames;
      } else {
        ++summary.color_dropped_for_skew;
      }
    }
    writer.WriteFrame(frame.depth, nullptr, color);
    ++summary.frames;
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace kinemo::depth
