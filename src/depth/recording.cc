#include "kinemo/depth/recording.h"

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibration_json.h"
#include "kinemo/core/error.h"

namespace kinemo::depth {
namespace fs = std::filesystem;

namespace {

constexpr int kFrameDigits = 6;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(fmt::format("{}: cannot open file", path.string()));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw IoError(fmt::format("{}: cannot write file", path.string()));
}

// Frame indices of files named <6 digits><suffix> in `dir`.
std::vector<int> ListFrames(const fs::path& dir, const std::string& suffix) {
  std::vector<int> frames;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.size() != kFrameDigits + suffix.size() || name.compare(kFrameDigits, suffix.size(), suffix) != 0)
      continue;
    bool digits = true;
    for (int i = 0; i < kFrameDigits; ++i) digits = digits && std::isdigit(static_cast<unsigned char>(name[i]));
    if (digits) frames.push_back(std::stoi(name.substr(0, kFrameDigits)));
  }
  std::sort(frames.begin(), frames.end());
  return frames;
}

}  // namespace

std::string FrameStem(int frame) {
  KINEMO_CHECK(frame >= 0 && frame < 1000000);
  return fmt::format("{:06d}", frame);
}

bool Recording::IsRecording(const fs::path& path) {
  std::error_code ec;
  return fs::is_directory(path, ec) && fs::is_regular_file(path / "recording.json", ec);
}

Recording Recording::Open(const fs::path& directory, const io::ReadOptions& options) {
  if (!fs::is_directory(directory))
    throw IoError(fmt::format("{}: not a recording folder (no such directory)", directory.string()));
  const fs::path json_path = directory / "recording.json";
  if (!fs::is_regular_file(json_path))
    throw IoError(fmt::format("{}: not a recording folder (missing recording.json; see docs/FORMATS.md "
                              "\"kinemo recording\")",
                              directory.string()));
  const std::string source = json_path.string();
  const nlohmann::json root = internal::ParseJsonText(ReadText(json_path), source);
  auto fail = [&](const std::string& what) -> void { throw ParseError(source, FileLocation{}, what); };
  if (!root.is_object()) fail("expected a JSON object");
  if (root.value("format", std::string()) != kRecordingFormatName)
    fail(fmt::format("\"format\": expected \"{}\"", kRecordingFormatName));
  if (!root.contains("version") || !root["version"].is_number_integer())
    fail("\"version\": expected an integer");
  if (root["version"].get<int>() != kRecordingFormatVersion)
    fail(fmt::format("\"version\": {} is not supported (this kinemo reads version {})",
                     root["version"].get<int>(), kRecordingFormatVersion));

  Recording recording;
  recording.directory_ = directory;
  RecordingInfo& info = recording.info_;
  info.rate_hz = internal::JsonNumber(root, "rate_hz", "recording", source);
  if (info.rate_hz <= 0.0) fail(fmt::format("\"rate_hz\": expected a positive frame rate, got {}", info.rate_hz));
  if (options.rate_hz > 0.0) info.rate_hz = options.rate_hz;
  if (root.contains("depth_units_m")) {
    info.depth_units_m = internal::JsonNumber(root, "depth_units_m", "recording", source);
    if (info.depth_units_m <= 0.0) fail("\"depth_units_m\": expected a positive unit in metres");
  }
  info.calibration = internal::CalibrationFromJson(root, source);
  if (options.layout) {
    info.layout = options.layout;
  } else if (root.contains("layout")) {
    if (!root["layout"].is_string()) fail("\"layout\": expected a layout id string");
    try {
      info.layout = GetLayout(root["layout"].get<std::string>());
    } catch (const InvalidArgument& e) {
      fail(fmt::format("\"layout\": {}", e.what()));
    }
  } else if (root.contains("layout_file")) {
    if (!root["layout_file"].is_string()) fail("\"layout_file\": expected a path string");
    info.layout_file = root["layout_file"].get<std::string>();
    fs::path layout_path = info.layout_file;
    if (layout_path.is_relative()) layout_path = directory / layout_path;
    info.layout = io::LoadLayoutFile(layout_path);
  } else {
    fail("missing \"layout\" (a layout id) or \"layout_file\" (a layout JSON path), or pass --layout");
  }
  if (root.contains("metadata") && root["metadata"].is_object())
    for (const auto& [key, value] : root["metadata"].items())
      info.metadata[key] = value.is_string() ? value.get<std::string>() : value.dump();

  const fs::path depth_dir = directory / "depth";
  if (!fs::is_directory(depth_dir))
    throw IoError(fmt::format("{}: recording has no depth/ folder", directory.string()));
  const std::vector<int> frames = ListFrames(depth_dir, ".png");
  if (frames.empty())
    throw ParseError(depth_dir.string(), FileLocation{}, "no depth frames (expected 000000.png, 000001.png, ...)");
  for (int i = 0; i < static_cast<int>(frames.size()); ++i)
    if (frames[i] != i)
      throw ParseError((depth_dir / (FrameStem(i) + ".png")).string(), FileLocation{},
                       fmt::format("missing depth frame: frames must be numbered contiguously from "
                                   "000000 ({} files found, the last is {})",
                                   frames.size(), FrameStem(frames.back())));
  recording.num_frames_ = static_cast<int>(frames.size());

  const fs::path keypoint_dir = directory / "keypoints";
  if (fs::is_directory(keypoint_dir)) {
    recording.has_keypoints_ = true;
    const std::vector<int> keypoint_frames = ListFrames(keypoint_dir, "_keypoints.json");
    for (int i = 0; i < recording.num_frames_; ++i)
      if (!std::binary_search(keypoint_frames.begin(), keypoint_frames.end(), i))
        throw ParseError((keypoint_dir / (FrameStem(i) + "_keypoints.json")).string(), FileLocation{},
                         fmt::format("missing keypoint file for depth frame {} (every depth frame needs one)", i));
    if (!keypoint_frames.empty() && keypoint_frames.back() >= recording.num_frames_)
      throw ParseError((keypoint_dir / (FrameStem(keypoint_frames.back()) + "_keypoints.json")).string(),
                       FileLocation{},
                       fmt::format("keypoint file without a depth frame (the recording has {} depth frames)",
                                   recording.num_frames_));
  }
  const fs::path color_dir = directory / "color";
  recording.color_extensions_.assign(recording.num_frames_, "");
  if (fs::is_directory(color_dir)) {
    for (const char* ext : {".png", ".jpg", ".jpeg"})
      for (int frame : ListFrames(color_dir, ext))
        if (frame < recording.num_frames_) recording.color_extensions_[frame] = ext;
    for (const auto& e : recording.color_extensions_) recording.has_color_ = recording.has_color_ || !e.empty();
  }
  return recording;
}

DepthImage Recording::ReadDepth(int frame) const {
  KINEMO_CHECK(frame >= 0 && frame < num_frames_);
  const fs::path path = directory_ / "depth" / (FrameStem(frame) + ".png");
  DepthImage depth = ReadDepthPng(path, info_.depth_units_m);
  const auto& camera = info_.calibration.depth_camera;
  if (depth.width() != camera.width() || depth.height() != camera.height())
    throw ParseError(path.string(), FileLocation{},
                     fmt::format("depth image is {}x{} but recording.json's depth_camera is {}x{}",
                                 depth.width(), depth.height(), camera.width(), camera.height()));
  return depth;
}

Keypoints2D Recording::ReadKeypoints(int frame, io::PersonSelection selection,
                                     const Keypoints2D* previous) const {
  KINEMO_CHECK(frame >= 0 && frame < num_frames_);
  if (!has_keypoints_)
    throw IoError(fmt::format("{}: recording has no keypoints/ folder; run a 2D detector on color/ (e.g. "
                              "OpenPose --image_dir color --write_json keypoints), see docs/DEPTH.md",
                              directory_.string()));
  const fs::path path = directory_ / "keypoints" / (FrameStem(frame) + "_keypoints.json");
  return ParseOpenPoseKeypoints(ReadText(path), path.string(), info_.layout->num_joints(), selection,
                                previous);
}

std::optional<fs::path> Recording::ColorImagePath(int frame) const {
  KINEMO_CHECK(frame >= 0 && frame < num_frames_);
  if (color_extensions_[frame].empty()) return std::nullopt;
  return directory_ / "color" / (FrameStem(frame) + color_extensions_[frame]);
}

std::string RecordingJson(const RecordingInfo& info) {
  KINEMO_CHECK(info.layout != nullptr);
  nlohmann::json root = nlohmann::json::object();
  root["format"] = kRecordingFormatName;
  root["version"] = kRecordingFormatVersion;
  root["rate_hz"] = info.rate_hz;
  if (info.layout_file.empty())
    root["layout"] = info.layout->id();
  else
    root["layout_file"] = info.layout_file;
  root["depth_units_m"] = info.depth_units_m;
  internal::CalibrationToJson(info.calibration, &root);
  if (!info.metadata.empty()) root["metadata"] = info.metadata;
  return root.dump(2) + "\n";
}

RecordingWriter::RecordingWriter(fs::path directory, RecordingInfo info, RecordingWriterOptions options)
    : directory_(std::move(directory)), info_(std::move(info)), options_(std::move(options)) {
  if (!info_.layout) throw InvalidArgument("RecordingWriter: the recording needs a layout");
  if (!(info_.rate_hz > 0.0) || !std::isfinite(info_.rate_hz))
    throw InvalidArgument(fmt::format("RecordingWriter: rate {} Hz must be positive", info_.rate_hz));
  if (!(info_.depth_units_m > 0.0)) throw InvalidArgument("RecordingWriter: depth unit must be positive");
  if (!info_.calibration.depth_camera.valid())
    throw InvalidArgument("RecordingWriter: the calibration needs a depth camera");
  if (options_.color_extension != "png" && options_.color_extension != "jpg")
    throw InvalidArgument("RecordingWriter: colour images are \"png\" or \"jpg\"");
  std::error_code ec;
  if (fs::exists(directory_)) {
    if (!fs::is_directory(directory_))
      throw IoError(fmt::format("{}: exists and is not a folder", directory_.string()));
    const bool empty = fs::is_empty(directory_);
    if (!empty) {
      if (!Recording::IsRecording(directory_))
        throw IoError(fmt::format("{}: folder is not empty and not a recording; refusing to write into it",
                                  directory_.string()));
      if (!options_.overwrite)
        throw IoError(fmt::format("{}: a recording exists there (pass overwrite / --force to replace it)",
                                  directory_.string()));
      for (const char* sub : {"depth", "color", "keypoints"}) fs::remove_all(directory_ / sub, ec);
      fs::remove(directory_ / "recording.json", ec);
    }
  }
  fs::create_directories(directory_ / "depth", ec);
  if (ec) throw IoError(fmt::format("{}: cannot create folder: {}", directory_.string(), ec.message()));
  WriteText(directory_ / "recording.json", RecordingJson(info_));
}

void RecordingWriter::WriteFrame(const DepthImage& depth, const Keypoints2D* keypoints, const ColorImage* color) {
  const auto& camera = info_.calibration.depth_camera;
  if (depth.width() != camera.width() || depth.height() != camera.height())
    throw InvalidArgument(fmt::format("RecordingWriter: depth frame is {}x{}, the depth camera {}x{}",
                                      depth.width(), depth.height(), camera.width(), camera.height()));
  if (with_keypoints_ && *with_keypoints_ != (keypoints != nullptr))
    throw InvalidArgument("RecordingWriter: keypoints must be given for every frame or for none");
  with_keypoints_ = keypoints != nullptr;
  const std::string stem = FrameStem(num_frames_);
  WriteDepthPng(depth, directory_ / "depth" / (stem + ".png"), options_.png_compression);
  if (keypoints) {
    if (keypoints->num_joints() != info_.layout->num_joints())
      throw InvalidArgument(fmt::format("RecordingWriter: {} keypoints for a layout of {} joints",
                                        keypoints->num_joints(), info_.layout->num_joints()));
    std::error_code ec;
    fs::create_directories(directory_ / "keypoints", ec);
    WriteText(directory_ / "keypoints" / (stem + "_keypoints.json"), OpenPoseKeypointsJson(*keypoints));
  }
  if (color) {
    if (color->width <= 0 || color->height <= 0 ||
        color->bgr.size() != static_cast<std::size_t>(color->width) * color->height * 3)
      throw InvalidArgument("RecordingWriter: colour image size does not match its buffer");
    std::error_code ec;
    fs::create_directories(directory_ / "color", ec);
    const cv::Mat mat(color->height, color->width, CV_8UC3, const_cast<std::uint8_t*>(color->bgr.data()));
    const fs::path path = directory_ / "color" / (stem + "." + options_.color_extension);
    if (!cv::imwrite(path.string(), mat)) throw IoError(fmt::format("{}: cannot write colour image", path.string()));
  }
  ++num_frames_;
}

}  // namespace kinemo::depth
