#include "kinemo/core/error.h"

#include <cstdio>
#include <cstdlib>

#include <fmt/format.h>

namespace kinemo {
namespace {

std::string FormatParseError(const std::string& path, const FileLocation& location,
                             const std::string& what) {
  if (location.line > 0) return fmt::format("{}:{}: {}", path, location.line, what);
  if (location.byte_offset >= 0)
    return fmt::format("{}: at byte {}: {}", path, location.byte_offset, what);
  return fmt::format("{}: {}", path, what);
}

}  // namespace

ParseError::ParseError(std::string path, FileLocation location, const std::string& what)
    : IoError(FormatParseError(path, location, what)),
      path_(std::move(path)),
      location_(location) {}

namespace internal {
void CheckFailed(const char* file, int line, const char* condition, const std::string& message) {
  std::fprintf(stderr, "kinemo: internal check failed at %s:%d: %s %s\n", file, line, condition,
               message.c_str());
  std::abort();
}
}  // namespace internal

}  // namespace kinemo
