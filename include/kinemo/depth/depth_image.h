// Depth images: 16-bit unsigned values, depth along the camera's z axis in `units_m`
// (0.001 = millimetres, what OpenNI, Kinect and RealSense tools write), 0 = no measurement.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "kinemo/depth/camera.h"

namespace kinemo::depth {

class DepthImage {
 public:
  // Depth unit of OpenNI, the Kinect SDKs and librealsense's default: millimetres.
  static constexpr double kDefaultUnitsM = 0.001;

  DepthImage() = default;
  // A width x height image of zeros (no measurement). Throws InvalidArgument on a
  // non-positive size or unit.
  DepthImage(int width, int height, double units_m = kDefaultUnitsM);

  int width() const { return width_; }
  int height() const { return height_; }
  double units_m() const { return units_m_; }
  bool empty() const { return width_ == 0; }

  // Raw values, row-major; (u, v) = (column, row). Unchecked for speed: callers bound-check.
  std::uint16_t raw(int u, int v) const { return values_[static_cast<std::size_t>(v) * width_ + u]; }
  void set_raw(int u, int v, std::uint16_t value) {
    values_[static_cast<std::size_t>(v) * width_ + u] = value;
  }
  // Depth in metres, 0 when there is no measurement.
  double depth_m(int u, int v) const { return raw(u, v) * units_m_; }
  // Sets a depth in metres, rounded to the unit; values outside (0, 65535 units] become 0.
  void set_depth_m(int u, int v, double depth_m);
  const std::vector<std::uint16_t>& values() const { return values_; }
  std::vector<std::uint16_t>& mutable_values() { return values_; }

  // Fraction of pixels with a measurement.
  double ValidFraction() const;

 private:
  int width_ = 0;
  int height_ = 0;
  double units_m_ = kDefaultUnitsM;
  std::vector<std::uint16_t> values_;
};

// Reads a 16-bit single-channel PNG (8-bit or colour images are refused: they cannot hold
// millimetre depth). Throws IoError when unreadable, ParseError when not 16-bit grayscale.
DepthImage ReadDepthPng(const std::filesystem::path& path, double units_m = DepthImage::kDefaultUnitsM);
// Writes a 16-bit grayscale PNG. `compression` 0-9 (zlib level; 1 is ~3x faster than the
// default 3 for ~10% larger files). Throws IoError on failure.
void WriteDepthPng(const DepthImage& image, const std::filesystem::path& path, int compression = 1);

// Depth-to-colour registration: re-projects every depth pixel into the colour camera
// (color_T_depth = `depth_to_color`) and keeps the nearest surface per colour pixel
// (z-buffer), so depth can be looked up at colour-image keypoints. Each depth pixel is
// splatted over the colour pixels its footprint covers, so a colour camera with a finer
// resolution gets no pinholes. The result is in the colour camera's geometry, depth along
// the colour camera's z, in the input's units.
DepthImage RegisterDepthToColor(const DepthImage& depth, const PinholeCamera& depth_camera,
                                const PinholeCamera& color_camera, const RigidTransform& depth_to_color);

}  // namespace kinemo::depth
