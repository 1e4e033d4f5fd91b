#include "kinemo/depth/depth_image.h"

#include <cmath>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "kinemo/core/error.h"

namespace kinemo::depth {

DepthImage::DepthImage(int width, int height, double units_m)
    : width_(width), height_(height), units_m_(units_m) {
  if (width <= 0 || height <= 0)
    throw InvalidArgument(fmt::format("depth image: size {}x{} must be positive", width, height));
  if (!(units_m > 0.0) || !std::isfinite(units_m))
    throw InvalidArgument(fmt::format("depth image: unit {} m must be positive", units_m));
  values_.assign(static_cast<std::size_t>(width) * height, 0);
}

void DepthImage::set_depth_m(int u, int v, double depth_m) {
  const double units = depth_m / units_m_;
  set_raw(u, v, (units > 0.5 && units <= 65535.0) ? static_cast<std::uint16_t>(std::lround(units)) : 0);
}

double DepthImage::ValidFraction() const {
  if (values_.empty()) return 0.0;
  std::size_t valid = 0;
  for (auto v : values_) valid += v != 0;
  return static_cast<double>(valid) / values_.size();
}

DepthImage ReadDepthPng(const std::filesystem::path& path, double units_m) {
  if (!std::filesystem::is_regular_file(path))
    throw IoError(fmt::format("{}: cannot open depth image (no such file)", path.string()));
  cv::Mat image;
  try {
    image = cv::imread(path.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  } catch (const cv::Exception& e) {
    throw ParseError(path.string(), FileLocation{}, fmt::format("cannot decode image: {}", e.msg));
  }
  if (image.empty())
    throw ParseError(path.string(), FileLocation{}, "cannot decode image (not a PNG or corrupt)");
  if (image.depth() != CV_16U || image.channels() != 1)
    throw ParseError(path.string(), FileLocation{},
                     fmt::format("expected a 16-bit single-channel depth PNG, got {} channel(s) of {} bits",
                                 image.channels(), image.depth() == CV_8U ? 8 : (image.depth() == CV_16U ? 16 : 32)));
  DepthImage depth(image.cols, image.rows, units_m);
  for (int v = 0; v < image.rows; ++v) {
    const auto* row = image.ptr<std::uint16_t>(v);
    std::copy(row, row + image.cols, depth.mutable_values().begin() + static_cast<std::ptrdiff_t>(v) * image.cols);
  }
  return depth;
}

void WriteDepthPng(const DepthImage& image, const std::filesystem::path& path, int compression) {
  KINEMO_CHECK(!image.empty());
  // cv::Mat over the buffer without copying; imwrite only reads it.
  const cv::Mat mat(image.height(), image.width(), CV_16UC1,
                    const_cast<std::uint16_t*>(image.values().data()));
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), mat, {cv::IMWRITE_PNG_COMPRESSION, std::clamp(compression, 0, 9)});
  } catch (const cv::Exception& e) {
    throw IoError(fmt::format("{}: cannot write depth PNG: {}", path.string(), e.msg));
  }
  if (!ok) throw IoError(fmt::format("{}: cannot write depth PNG", path.string()));
}

}  // namespace kinemo::depth
