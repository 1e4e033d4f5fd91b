#include "static_files.h"

#include <fstream>
#include <iterator>
#include <map>
#include <system_error>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::server::internal {

namespace fs = std::filesystem;

StaticFiles::StaticFiles(const fs::path& root) {
  std::error_code error;
  root_ = fs::canonical(root, error);
  if (error || !fs::is_directory(root_))
    throw IoError(fmt::format("web directory {}: not a readable directory", root.string()));
}

std::string StaticFiles::MimeType(const fs::path& path) {
  static const std::map<std::string, std::string> kTypes = {
      {".html", "text/html; charset=utf-8"},  {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},          {".wasm", "application/wasm"},
      {".svg", "image/svg+xml"},              {".png", "image/png"},
      {".ico", "image/x-icon"},               {".txt", "text/plain; charset=utf-8"},
      {".csv", "text/csv; charset=utf-8"},    {".map", "application/json"}};
  const auto it = kTypes.find(path.extension().string());
  // Model and asset blobs (.tflite, .binarypb, .data) are opaque bytes to the browser.
  return it == kTypes.end() ? "application/octet-stream" : it->second;
}

std::optional<StaticFile> StaticFiles::Find(std::string_view url_path) const {
  if (url_path.empty() || url_path.front() != '/') return std::nullopt;
  if (url_path.find('\0') != std::string_view::npos ||
      url_path.find('\\') != std::string_view::npos)
    return std::nullopt;
  fs::path relative;
  std::size_t begin = 1;
  while (begin <= url_path.size()) {
    std::size_t end = url_path.find('/', begin);
    if (end == std::string_view::npos) end = url_path.size();
    const std::string_view segment = url_path.substr(begin, end - begin);
    if (!segment.empty()) {
      if (segment.front() == '.') return std::nullopt;  // "..", ".git", ".env"
      relative /= std::string(segment);
    }
    begin = end + 1;
  }
  fs::path candidate = root_ / relative;
  std::error_code error;
  if (fs::is_directory(candidate, error)) candidate /= "index.html";
  // Resolve symlinks and make sure the result is still inside the root.
  const fs::path resolved = fs::canonical(candidate, error);
  if (error) return std::nullopt;
  const auto [root_end, unused] =
      std::mismatch(root_.begin(), root_.end(), resolved.begin(), resolved.end());
  if (root_end != root_.end()) return std::nullopt;
  if (!fs::is_regular_file(resolved, error)) return std::nullopt;
  const auto size = fs::file_size(resolved, error);
  if (error || size > kMaxStaticFileBytes) return std::nullopt;
  std::ifstream in(resolved, std::ios::binary);
  if (!in) return std::nullopt;
  StaticFile file;
  file.content.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  file.mime_type = MimeType(resolved);
  return file;
}

}  // namespace kinemo::server::internal
