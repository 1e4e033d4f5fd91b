// Static files of the web coach, served from one directory without ever leaving it.
// Internal to the server module.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace kinemo::server::internal {

struct StaticFile {
  std::string content;
  std::string mime_type;
};

// Largest static file served (the MediaPipe Pose assets are ~30 MiB together; the
// biggest single one, the heavy landmark model, is ~27 MiB).
inline constexpr std::size_t kMaxStaticFileBytes = std::size_t{64} << 20;

class StaticFiles {
 public:
  // `root` must be an existing directory (throws IoError otherwise).
  explicit StaticFiles(const std::filesystem::path& root);

  // The file for a URL path (already percent-decoded by the HTTP layer), or nullopt when
  // there is none or the path is not allowed: ".." or hidden (".x") segments, NUL or
  // backslash characters, anything resolving (through symlinks) outside the root, or
  // anything that is not a regular file. A directory gives its index.html.
  std::optional<StaticFile> Find(std::string_view url_path) const;

  static std::string MimeType(const std::filesystem::path& path);

 private:
  std::filesystem::path root_;  // canonical
};

}  // namespace kinemo::server::internal
