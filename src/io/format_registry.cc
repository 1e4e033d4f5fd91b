// The table of formats: how each is recognised, read and written. To add a format, add
// src/io/<format>.cc with its parse/format functions and one entry to Formats() below.
#include <algorithm>
#include <cctype>
#include <functional>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "kinemo/core/error.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/io/native_csv.h"
#include "kinemo/io/text.h"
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
    f.push_back({{"uiprmd", {".txt", ".txt.gz"}, true, false,
                  "UI-PRMD Kinect positions + angles (forward kinematics)"},
                 [](const fs::path& p) { return LooksLikeUiPrmdPositions(p) ? 20 : 0; },
                 [](const fs::path& p, const ReadOptions& o) { return ReadUiPrmdKinect(p, o); },
                 nullptr});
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
