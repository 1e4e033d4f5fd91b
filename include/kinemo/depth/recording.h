// The kinemo recording folder (docs/FORMATS.md "kinemo recording"): what a depth camera
// session leaves on disk, readable and writable by other tools.
//
//   recording.json                  format, version, rate, layout, depth unit, calibration
//   depth/NNNNNN.png                16-bit depth along z in depth_units_m, 0 = none
//   color/NNNNNN.png|jpg            optional colour images
//   keypoints/NNNNNN_keypoints.json OpenPose keypoints in the layout's joint order
//
// NNNNNN is the frame index from 000000, the same in every folder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "kinemo/core/layout.h"
#include "kinemo/depth/camera.h"
#include "kinemo/depth/depth_image.h"
#include "kinemo/depth/keypoints.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::depth {

inline constexpr const char* kRecordingFormatName = "kinemo-recording";
inline constexpr int kRecordingFormatVersion = 1;

struct RecordingInfo {
  double rate_hz = 30.0;  // frames per second; > 0
  LayoutPtr layout;       // the keypoints' joint order
  // Written as "layout_file" (relative to the folder) instead of "layout" when non-empty;
  // the writer copies nothing, the caller places the file.
  std::string layout_file;
  double depth_units_m = DepthImage::kDefaultUnitsM;
  CameraCalibration calibration;
  // Free-form string metadata kept under "metadata" (e.g. the simulator's settings, the
  // motion a recording was rendered from, subject/action ids).
  std::map<std::string, std::string> metadata;
};

// The frame-index file name stem: 7 -> "000007".
std::string FrameStem(int frame);

// A recording folder opened for reading. Reading a frame touches only that frame's files.
class Recording {
 public:
  // Reads and validates recording.json and the folder listing. `options.layout` overrides
  // the recording's layout, `options.rate_hz` (> 0) its rate. Throws IoError when the
  // folder or recording.json is missing, ParseError (with the file) when recording.json
  // is malformed, frames are not numbered contiguously from 000000 or keypoint files do
  // not match the depth frames.
  static Recording Open(const std::filesystem::path& directory, const io::ReadOptions& options = {});
  // True when `path` is a folder holding a recording.json (cheap; does not validate).
  static bool IsRecording(const std::filesystem::path& path);

  const std::filesystem::path& directory() const { return directory_; }
  const RecordingInfo& info() const { return info_; }
  int num_frames() const { return num_frames_; }
  bool has_keypoints() const { return has_keypoints_; }
  bool has_color() const { return has_color_; }

  // Throws ParseError when the image does not match the calibrated depth camera size.
  DepthImage ReadDepth(int frame) const;
  // One frame's keypoints; `previous` feeds the tracked person selection. Throws IoError
  // when the recording has no keypoints/ folder (the message says how to make one).
  Keypoints2D ReadKeypoints(int frame, io::PersonSelection selection,
                            const Keypoints2D* previous = nullptr) const;
  // The colour image of a frame, when there is one.
  std::optional<std::filesystem::path> ColorImagePath(int frame) const;

 private:
  std::filesystem::path directory_;
  RecordingInfo info_;
  int num_frames_ = 0;
  bool has_keypoints_ = false;
  bool has_color_ = false;
  std::vector<std::string> color_extensions_;  // per frame, "" when absent
};

// An 8-bit colour image, BGR order (OpenCV's), row-major, 3 bytes per pixel.
struct ColorImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> bgr;
};

struct RecordingWriterOptions {
  // An existing recording (a folder with recording.json) is replaced only when true; any
  // other non-empty folder is never written into.
  bool overwrite = false;
  // zlib level of depth PNGs: 1 keeps writing at ~2 ms per 640x480 frame; files are ~10%
  // larger than at OpenCV's default 3.
  int png_compression = 1;
  // Colour images as "png" or "jpg".
  std::string color_extension = "png";
};

// Writes a recording folder frame by frame. recording.json is written at construction, so
// an interrupted capture leaves a readable recording of the frames written so far.
class RecordingWriter {
 public:
  // Throws InvalidArgument on an invalid info (no layout, bad rate) and IoError when the
  // folder cannot be created or is a non-empty folder that is not a recording.
  RecordingWriter(std::filesystem::path directory, RecordingInfo info,
                  RecordingWriterOptions options = {});

  // Appends frame num_frames(). `keypoints` may be null (no keypoints/ folder then: a
  // detector such as OpenPose fills it later from color/), but must be given for every
  // frame or none. Throws InvalidArgument on a size mismatch with the calibration.
  void WriteFrame(const DepthImage& depth, const Keypoints2D* keypoints,
                  const ColorImage* color = nullptr);
  int num_frames() const { return num_frames_; }
  const std::filesystem::path& directory() const { return directory_; }

 private:
  std::filesystem::path directory_;
  RecordingInfo info_;
  RecordingWriterOptions options_;
  int num_frames_ = 0;
  std::optional<bool> with_keypoints_;
};

// recording.json text for `info` (also used by tests and by tools that write recordings).
std::string RecordingJson(const RecordingInfo& info);

}  // namespace kinemo::depth
