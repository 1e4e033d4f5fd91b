// The table of formats: how each is recognised, read and written. To add a format, add
// src/io/<format>.cc with its parse/format functions and one entry to Formats() below.
#include <algorithm>
#include <cctype>
#include <fstream>
#include <functional>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "kinemo/core/error.h"
#include "kinemo/io/bvh.h"
#include "kinemo/io/c3d.h"
#include "kinemo/io/delimited_text.h"
#include "kinemo/io/keraal.h"
#include "kinemo/io/mediapipe_csv.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/io/native_csv.h"
#include "kinemo/io/native_json.h"
#include "kinemo/io/openpose.h"
#include "kinemo/io/text.h"
#include "kinemo/io/trc.h"
#include "kinemo/io/uiprmd.h"

namespace kinemo::io {
namespace {

namespace fs = std::filesystem;

struct FormatEntry {
  FormatInfo info;
  // Higher wins; 0 = not this format. `path` may be a directory.
  std::function<int(const fs::path& path)> sniff;
  std::function<Motion(const fs::path&, const ReadOptions&)> read;
  std::function<void(const Motion&, const fs::path&, const WriteOptions&)> write;
};

std::string LowerExtension(const fs::path& path) {
  std::string name = path.filename().string();
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  // Double extensions such as .txt.gz count as their inner extension.
  if (name.size() > 3 && name.ends_with(".gz")) name.resize(name.size() - 3);
  const auto dot = name.rfind('.');
  return dot == std::string::npos ? "" : name.substr(dot);
}

int ByExtension(const fs::path& path, std::initializer_list<const char*> extensions, int score = 10) {
  const std::string ext = LowerExtension(path);
  for (const char* e : extensions)
    if (ext == e) return score;
  return 0;
}

// The first bytes of a regular file (content sniffing); empty for directories and
// unreadable files. Not decompressed: gzip'd formats are recognised by name.
std::string Head(const fs::path& path, std::size_t bytes = 8192) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return {};
  std::ifstream in(path, std::ios::binary);
  std::string head(bytes, '\0');
  in.read(head.data(), static_cast<std::streamsize>(bytes));
  head.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return head;
}

bool DirectoryHasJson(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return false;
  for (const auto& entry : fs::directory_iterator(path, ec))
    if (entry.is_regular_file() && ByExtension(entry.path(), {".json"}) &&
        LooksLikeOpenPoseJson(Head(entry.path(), 4096)))
      return true;
  return false;
}

std::string FirstLine(const std::string& head) {
  const auto end = head.find_first_of("\r\n");
  return head.substr(0, end);
}

void WriteText(const fs::path& p, const std::string& content) { WriteFileBytes(p, content); }

const std::vector<FormatEntry>& Formats() {
  static const std::vector<FormatEntry> formats = [] {
    std::vector<FormatEntry> f;
    f.push_back({{"csv", {".csv"}, true, true, "kinemo native CSV (frame,time_s,<joint>_x,...)"},
                 [](const fs::path& p) { return ByExtension(p, {".csv"}); },
                 [](const fs::path& p, const ReadOptions& o) {
                   return ParseNativeCsv(ReadFileBytes(p), p.string(), o);
                 },
                 [](const Motion& m, const fs::path& p, const WriteOptions& o) {
                   WriteFileBytes(p, FormatNativeCsv(m, o));
                 }});
    f.push_back({{"json", {".json"}, true, true, "kinemo native JSON (layout embedded)"},
                 [](const fs::path& p) {
                   if (!ByExtension(p, {".json"})) return 0;
                   const std::string head = Head(p);
                   // An empty or new file is ours (writing); content decides otherwise.
                   return head.empty() || head.find(kNativeJsonFormatName) != std::string::npos ? 20 : 5;
                 },
                 [](const fs::path& p, const ReadOptions& o) {
                   return ParseNativeJson(ReadFileBytes(p), p.string(), o);
                 },
                 [](const Motion& m, const fs::path& p, const WriteOptions& o) {
                   WriteText(p, FormatNativeJson(m, o));
                 }});
    f.push_back({{"uiprmd", {".txt", ".txt.gz"}, true, false,
                  "UI-PRMD Kinect positions + angles (forward kinematics)"},
                 [](const fs::path& p) { return LooksLikeUiPrmdPositions(p) ? 30 : 0; },
                 [](const fs::path& p, const ReadOptions& o) { return ReadUiPrmdKinect(p, o); },
                 nullptr});
    f.push_back({{"keraal_kinect", {".txt"}, true, false,
                  "KERAAL Kinect text (25 joints x 7 values per line)"},
                 [](const fs::path& p) {
                   return ByExtension(p, {".txt"}) &&
                                  CountValuesOnFirstLine(Head(p)) == 25 * kKeraalValuesPerTarget
                              ? 20
                              : 0;
                 },
                 [](const fs::path& p, const ReadOptions& o) {
                   Motion m = ParseKeraalKinect(ReadFileBytes(p), p.string(), o);
                   FillKeraalMetadataFromName(p, &m.metadata);
                   return m;
                 },
                 nullptr});
    f.push_back({{"keraal_vicon", {".txt"}, true, false,
                  "KERAAL Vicon text (17 targets x 7 values per line)"},
                 [](const fs::path& p) {
                   return ByExtension(p, {".txt"}) &&
                                  CountValuesOnFirstLine(Head(p)) == 17 * kKeraalValuesPerTarget
                              ? 20
                              : 0;
                 },
                 [](const fs::path& p, const ReadOptions& o) {
                   Motion m = ParseKeraalVicon(ReadFileBytes(p), p.string(), o);
                   FillKeraalMetadataFromName(p, &m.metadata);
                   return m;
                 },
                 nullptr});
    f.push_back({{"keraal_json", {".json"}, true, false,
                  "KERAAL OpenPose/BlazePose/AlphaPose keypoints {\"positions\": ...}"},
                 [](const fs::path& p) {
                   return ByExtension(p, {".json"}) &&
                                  Head(p, 512).find("\"positions\"") != std::string::npos
                              ? 20
                              : 0;
                 },
                 [](const fs::path& p, const ReadOptions& o) {
                   Motion m = ParseKeraalKeypointJson(ReadFileBytes(p), p.string(), o);
                   FillKeraalMetadataFromName(p, &m.metadata);
                   return m;
                 },
                 nullptr});
    f.push_back({{"mediapipe_csv", {".csv"}, true, false,
                  "MediaPipe Pose landmark CSV (label,<landmark>_x,_y,_z,_v)"},
                 [](const fs::path& p) {
                   return ByExtension(p, {".csv"}) && LooksLikeMediaPipeCsvHeader(FirstLine(Head(p)))
                              ? 20
                              : 0;
                 },
                 [](const fs::path& p, const ReadOptions& o) {
                   return ParseMediaPipeCsv(ReadFileBytes(p), p.string(), o);
                 },
                 nullptr});
    f.push_back({{"openpose", {"<directory>", ".json"}, true, false,
                  "OpenPose keypoint JSON, one file per frame (a folder of them, or one)"},
                 [](const fs::path& p) {
                   if (DirectoryHasJson(p)) return 20;
                   return ByExtension(p, {".json"}) && LooksLikeOpenPoseJson(Head(p, 4096)) ? 20 : 0;
                 },
                 [](const fs::path& p, const ReadOptions& o) { return ReadOpenPose(p, o); },
                 nullptr});
    f.push_back({{"text", {".txt", ".tsv", ".dat"}, true, true,
                  "generic delimited text (numbers only; needs --layout)"},
                 [](const fs::path& p) { return ByExtension(p, {".txt", ".tsv", ".dat"}, 5); },
                 [](const fs::path& p, const ReadOptions& o) {
                   return ParseDelimitedText(ReadFileBytes(p), p.string(), o);
                 },
                 [](const Motion& m, const fs::path& p, const WriteOptions& o) {
                   WriteText(p, FormatDelimitedText(m, o));
                 }});
    f.push_back({{"bvh", {".bvh"}, true, true, "Biovision hierarchy (forward kinematics)"},
                 [](const fs::path& p) { return ByExtension(p, {".bvh"}); },
                 [](const fs::path& p, const ReadOptions& o) {
                   return BvhToMotion(ReadBvh(p), p.string(), o);
                 },
                 [](const Motion& m, const fs::path& p, const WriteOptions& o) {
                   WriteBvh(BvhFromMotion(m), p, std::max(o.precision, 9));
                 }});
    f.push_back({{"c3d", {".c3d"}, true, false, "C3D biomechanics (3D points)"},
                 [](const fs::path& p) { return ByExtension(p, {".c3d"}); },
                 [](const fs::path& p, const ReadOptions& o) {
                   return C3dToMotion(ParseC3d(ReadFileBytes(p), p.string(), o), p.string(), o);
                 },
                 nullptr});
    f.push_back({{"trc", {".trc"}, true, true, "OpenSim marker trajectories"},
                 [](const fs::path& p) { return ByExtension(p, {".trc"}); },
                 [](const fs::path& p, const ReadOptions& o) {
                   return ParseTrc(ReadFileBytes(p), p.string(), o);
                 },
                 [](const Motion& m, const fs::path& p, const WriteOptions& o) {
                   WriteText(p, FormatTrc(m, p.filename().string(), o));
                 }});
    return f;
  }();
  return formats;
}

const FormatEntry& FindFormat(const std::string& id) {
  for (const auto& f : Formats())
    if (f.info.id == id) return f;
  std::vector<std::string> ids;
  for (const auto& f : Formats()) ids.push_back(f.info.id);
  throw InvalidArgument(fmt::format("unknown format '{}' (known: {})", id, fmt::join(ids, ", ")));
}

const FormatEntry* SniffFormat(const fs::path& path, bool for_writing) {
  const FormatEntry* best = nullptr;
  int best_score = 0;
  for (const auto& f : Formats()) {
    if (for_writing ? !f.write : !f.read) continue;
    const int score = f.sniff(path);
    if (score > best_score) {
      best_score = score;
      best = &f;
    }
  }
  return best;
}

std::string SupportedList(bool for_writing) {
  std::vector<std::string> items;
  for (const auto& f : Formats())
    if (for_writing ? static_cast<bool>(f.write) : static_cast<bool>(f.read))
      items.push_back(fmt::format("{} ({})", f.info.id, fmt::join(f.info.extensions, " ")));
  return fmt::format("{}", fmt::join(items, ", "));
}

}  // namespace

std::string_view ToString(PersonSelection selection) {
  switch (selection) {
    case PersonSelection::kTracked: return "tracked";
    case PersonSelection::kLargest: return "largest";
    case PersonSelection::kMostConfident: return "most_confident";
  }
  return "tracked";
}

PersonSelection PersonSelectionFromString(std::string_view name) {
  for (auto s : {PersonSelection::kTracked, PersonSelection::kLargest,
                 PersonSelection::kMostConfident})
    if (ToString(s) == name) return s;
  throw InvalidArgument(
      fmt::format("unknown person selection '{}' (known: tracked, largest, most_confident)", name));
}

std::vector<FormatInfo> ListFormats() {
  std::vector<FormatInfo> out;
  for (const auto& f : Formats()) out.push_back(f.info);
  return out;
}

std::string DetectFormat(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(fmt::format("cannot open file {}: no such file", path.string()));
  if (const FormatEntry* f = SniffFormat(path, false)) return f->info.id;
  throw IoError(fmt::format("{}: unrecognised motion format (readable: {})", path.string(),
                            SupportedList(false)));
}

Motion ReadMotion(const fs::path& path, const ReadOptions& options) {
  return ReadMotionAs(DetectFormat(path), path, options);
}

Motion ReadMotionAs(const std::string& format_id, const fs::path& path, const ReadOptions& options) {
  const FormatEntry& f = FindFormat(format_id);
  if (!f.read) throw InvalidArgument(fmt::format("format '{}' cannot be read", format_id));
  Motion motion = f.read(path, options);
  if (motion.metadata.source_file.empty()) motion.metadata.source_file = path.string();
  if (motion.metadata.source_format.empty()) motion.metadata.source_format = format_id;
  return motion;
}

void WriteMotion(const Motion& motion, const fs::path& path, const WriteOptions& options) {
  if (motion.num_joints() == 0) throw InvalidArgument("cannot write a motion without a layout");
  const FormatEntry* f = SniffFormat(path, true);
  if (!f)
    throw IoError(fmt::format("{}: cannot write this format (writable: {})", path.string(),
                              SupportedList(true)));
  f->write(motion, path, options);
}

}  // namespace kinemo::io
