// Depth-to-colour registration (issue "Camera and images"): forward warping with a z-buffer.
#include <algorithm>
#include <cmath>

#include "kinemo/core/error.h"
#include "kinemo/depth/depth_image.h"

namespace kinemo::depth {

DepthImage RegisterDepthToColor(const DepthImage& depth, const PinholeCamera& depth_camera,
                                const PinholeCamera& color_camera, const RigidTransform& depth_to_color) {
  if (depth.width() != depth_camera.width() || depth.height() != depth_camera.height())
    throw InvalidArgument("RegisterDepthToColor: depth image size does not match the depth camera");
  DepthImage out(color_camera.width(), color_camera.height(), depth.units_m());
  constexpr std::uint16_t kEmpty = 0xFFFF;  // z-buffer sentinel, replaced by 0 at the end
  auto& z = out.mutable_values();
  std::fill(z.begin(), z.end(), kEmpty);
  // Ray directions of the depth camera are per pixel and fixed: compute them row by row.
  for (int v = 0; v < depth.height(); ++v) {
    for (int u = 0; u < depth.width(); ++u) {
      const std::uint16_t raw = depth.raw(u, v);
      if (raw == 0) continue;
      const double z_depth = raw * depth.units_m();
      const Eigen::Vector3d p = depth_to_color * depth_camera.BackProject({u, v}, z_depth);
      const auto pixel = color_camera.Project(p);
      if (!pixel) continue;
      const double z_color_units = p.z() / depth.units_m();
      if (!(z_color_units >= 1.0 && z_color_units < kEmpty)) continue;
      const auto value = static_cast<std::uint16_t>(std::lround(z_color_units));
      // Footprint of one depth pixel in the colour image: ratio of focal lengths scaled by
      // the depth change between the cameras; at least one pixel.
      const double footprint = std::max(color_camera.fx() / depth_camera.fx(),
                                        color_camera.fy() / depth_camera.fy()) * z_depth / p.z();
      const int half = std::max(0, static_cast<int>(std::ceil(footprint * 0.5 - 0.5)));
      const int cu = static_cast<int>(std::lround(pixel->x()));
      const int cv = static_cast<int>(std::lround(pixel->y()));
      for (int y = std::max(0, cv - half); y <= std::min(out.height() - 1, cv + half); ++y)
        for (int x = std::max(0, cu - half); x <= std::min(out.width() - 1, cu + half); ++x)
          if (value < out.raw(x, y)) out.set_raw(x, y, value);
    }
  }
  for (auto& value : z)
    if (value == kEmpty) value = 0;
  return out;
}

}  // namespace kinemo::depth
