// Helpers shared by the format readers (private to src/io).
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"
#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io::internal {

// Parses a JSON document; any failure is a ParseError naming the file (and the byte, for
// syntax errors). Not only syntax fails: e.g. out_of_range 406 for a number beyond double
// ("1e999"), which the fuzzers found.
inline nlohmann::json ParseJsonOrThrow(std::string_view text, const std::string& source_name) {
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw ParseError(source_name, {0, static_cast<std::int64_t>(e.byte)},
                     fmt::format("invalid JSON: {}", e.what()));
  } catch (const nlohmann::json::exception& e) {
    throw ParseError(source_name, {}, fmt::format("invalid JSON: {}", e.what()));
  }
}

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Lower-case ASCII copy (header and unit names are ASCII; locale-independent on purpose).
inline std::string AsciiLower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

// Rate assumed for keypoint files that state none (OpenPose folders, KERAAL video
// keypoints, MediaPipe CSV): 30 frames/s, the usual webcam/Kinect video rate. Readers
// that use it set metadata.extra["rate_assumed"] = "true" so users know to pass --rate.
inline constexpr double kAssumedVideoRateHz = 30.0;

// Keys of MotionMetadata::extra that describe what the coordinates are
// (docs/CONVENTIONS.md, "2D and image-space data").
inline constexpr const char* kDimensionsKey = "dimensions";    // "2" or "3"
inline constexpr const char* kCoordinatesKey = "coordinates";  // see below
inline constexpr const char* kImageNormalised = "image_normalised";
inline constexpr const char* kImagePixels = "image_pixels";

// The rate a reader should use: the caller's override, else the file's, else `fallback`
// (marking it as assumed in the metadata when the file gave none).
inline double ChooseRate(const ReadOptions& options, double file_rate_hz, double fallback_hz,
                         MotionMetadata* metadata) {
  if (options.rate_hz > 0.0) return options.rate_hz;
  if (file_rate_hz > 0.0 && std::isfinite(file_rate_hz)) return file_rate_hz;
  if (metadata) metadata->extra["rate_assumed"] = "true";
  return fallback_hz;
}

// Marks a motion as image-space keypoints (u right, v down, z = 0 for 2D).
inline void MarkImageSpace(MotionMetadata* metadata, int dimensions, const char* coordinates) {
  metadata->extra[kDimensionsKey] = std::to_string(dimensions);
  metadata->extra[kCoordinatesKey] = coordinates;
}

// Throws InvalidArgument when the caller forced a layout that a fixed-layout format
// cannot honour.
inline void RequireLayout(const ReadOptions& options, std::string_view expected_id,
                          const std::string& source, std::string_view format_name) {
  if (options.layout && options.layout->id() != expected_id)
    throw InvalidArgument(fmt::format("{}: {} files have the {} layout, not '{}'", source,
                                      format_name, expected_id, options.layout->id()));
}

// Checks a value read from a file; coordinates beyond this magnitude (in metres after
// conversion) are not a human body and almost certainly a corrupt file (1e6 m = 1000 km).
inline constexpr double kMaxCoordinateMagnitudeM = 1e6;

// Largest motion a reader builds, in joint samples (frames x joints; 32 bytes each, so
// about 1 GB): a 30-minute 120 Hz capture of 100 markers is 22 million. Readers whose output
// size is not bounded by the file's own size (padding of short rows, end sites multiplied
// by frames) check it so that a small hostile file cannot exhaust memory.
inline constexpr std::int64_t kMaxMotionSamples = 30'000'000;

inline void CheckMotionSize(std::int64_t frames, std::int64_t joints, const std::string& source) {
  if (joints > 0 && frames > kMaxMotionSamples / joints)
    throw ParseError(source, {}, fmt::format("{} frames x {} joints exceeds the limit of {} joint samples",
                                             frames, joints, kMaxMotionSamples));
}

}  // namespace kinemo::io::internal
