// Reading and writing motions in every supported format (docs/FORMATS.md), chosen by
// file extension and content. One file per format under src/io/; the table of formats is
// in src/io/format_registry.cc (where to add a format: docs/ARCHITECTURE.md).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "kinemo/core/layout.h"
#include "kinemo/core/motion.h"

namespace kinemo::io {

// How to choose the person in multi-person keypoint files (OpenPose and the like).
enum class PersonSelection {
  kTracked,         // the person nearest the previous frame's choice (default)
  kLargest,         // the largest bounding box in each frame
  kMostConfident,   // the highest mean keypoint confidence in each frame
};
std::string_view ToString(PersonSelection selection);
PersonSelection PersonSelectionFromString(std::string_view name);  // throws InvalidArgument

struct ReadOptions {
  // Overrides the layout a format would infer (`--layout` / `--layout-file`). Required by
  // formats that do not name their joints (generic delimited text).
  LayoutPtr layout;
  // Overrides the frame rate; 0 = from the file, or the format's documented default.
  double rate_hz = 0.0;
  PersonSelection person = PersonSelection::kTracked;
  // Generic delimited text: "frame" (one frame per line) or "joint" (one joint per line,
  // frames separated by blank lines).
  std::string text_orientation = "frame";
  // Generic text and native CSV: values per joint (3 = x y z, 4 = x y z confidence),
  // 0 = infer from the column count and the layout.
  int values_per_joint = 0;
  // Multiply file values by this to get metres (e.g. 0.001 for millimetres). 0 = the
  // format's own unit: metres for generic text, the file's declared unit for TRC/C3D,
  // and for BVH (which declares none) a guess from the skeleton's height
  // (docs/FORMATS.md, "BVH units").
  double unit_scale_to_m = 0.0;
  // C3D: a file whose data block ends before the header's last frame is an error by
  // default; when true, the complete frames are returned and the motion's metadata
  // extra "truncated" says how many frames were expected and how many were read.
  bool allow_truncated = false;
  // C3D: the file's vertical axis ("+Z", "-Z", "+Y", "-Y", "+X", "-X"), rotated onto our
  // +Y. Empty = "+Z", the lab convention (docs/FORMATS.md, "C3D").
  std::string vertical_axis;
};

struct WriteOptions {
  int precision = 6;  // significant digits of coordinates in text formats
};

struct FormatInfo {
  std::string id;                       // e.g. "csv", "bvh", "c3d"
  std::vector<std::string> extensions;  // e.g. {".csv"}
  bool can_read = false;
  bool can_write = false;
  std::string description;
};

std::vector<FormatInfo> ListFormats();

// The format id of `path` from its extension and, where ambiguous, its content
// (e.g. UI-PRMD's *_positions.txt.gz vs generic text). Throws IoError when unknown.
std::string DetectFormat(const std::filesystem::path& path);

// Reads any supported motion file or directory (OpenPose keypoint folders, recording
// folders). Throws ParseError / IoError / InvalidArgument with an actionable message.
Motion ReadMotion(const std::filesystem::path& path, const ReadOptions& options = {});
// As ReadMotion, with the format given explicitly.
Motion ReadMotionAs(const std::string& format_id, const std::filesystem::path& path,
                    const ReadOptions& options = {});

// Writes `motion` in the format of `path`'s extension. Throws IoError when the format
// cannot be written.
void WriteMotion(const Motion& motion, const std::filesystem::path& path,
                 const WriteOptions& options = {});

// Loads a custom layout: {"id": "...", "joints": ["name", ...], "parents": [-1, 0, ...]}
// with optional "rest_offsets_m": [[x, y, z], ...] and "core": {"pelvis": "name" or
// ["a", "b"], ...}. Throws ParseError naming what is wrong.
LayoutPtr LoadLayoutFile(const std::filesystem::path& path);
LayoutPtr ParseLayoutJson(const std::string& json_text, const std::string& source_name);

}  // namespace kinemo::io
