#include "kinemo/io/text.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <system_error>

#include <fmt/format.h>
#include <zlib.h>

#include "kinemo/core/error.h"

namespace kinemo::io {
namespace {

std::string Gunzip(const std::string& compressed, const std::filesystem::path& path) {
  z_stream stream{};
  // 16 + MAX_WBITS: expect a gzip header (zlib manual, inflateInit2).
  if (inflateInit2(&stream, 16 + MAX_WBITS) != Z_OK)
    throw IoError(fmt::format("{}: cannot initialise gzip decoder", path.string()));
  std::string out;
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  stream.avail_in = static_cast<uInt>(compressed.size());
  char buffer[1 << 16];
  int status = Z_OK;
  while (status != Z_STREAM_END) {
    stream.next_out = reinterpret_cast<Bytef*>(buffer);
    stream.avail_out = sizeof(buffer);
    status = inflate(&stream, Z_NO_FLUSH);
    if (status != Z_OK && status != Z_STREAM_END) {
      const auto offset = stream.total_in;
      inflateEnd(&stream);
      throw ParseError(path.string(), {0, static_cast<std::int64_t>(offset)},
                       status == Z_BUF_ERROR ? "gzip data is truncated"
                                             : "gzip data is corrupt");
    }
    out.append(buffer, sizeof(buffer) - stream.avail_out);
    if (out.size() > kMaxFileBytes) {
      inflateEnd(&stream);
      throw IoError(fmt::format("{}: decompresses to more than {} bytes", path.string(),
                                kMaxFileBytes));
    }
  }
  inflateEnd(&stream);
  return out;
}

}  // namespace

std::string ReadFileBytes(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw IoError(fmt::format("{}: is a directory, expected a file", path.string()));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(fmt::format("cannot open file {}", path.string()));
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size > kMaxFileBytes)
    throw IoError(fmt::format("{}: {} bytes is larger than the {} byte limit", path.string(), size,
                              kMaxFileBytes));
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw IoError(fmt::format("{}: read error", path.string()));
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
      static_cast<unsigned char>(bytes[1]) == 0x8b)
    return Gunzip(bytes, path);
  return bytes;
}

void WriteFileBytes(const std::filesystem::path& path, std::string_view content) {
  auto tmp = path;
  tmp += ".tmp-kinemo";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw IoError(fmt::format("cannot create file {}", path.string()));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw IoError(fmt::format("{}: write failed", path.string()));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw IoError(fmt::format("{}: cannot write: {}", path.string(), ec.message()));
  }
}

std::vector<std::string_view> SplitLines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t start = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\n' || text[i] == '\r') {
      lines.push_back(text.substr(start, i - start));
      if (text[i] == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      start = i + 1;
    }
  }
  if (start < text.size()) lines.push_back(text.substr(start));
  return lines;
}

std::vector<std::string_view> SplitFields(std::string_view line, std::string_view delimiters,
                                          bool collapse) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || delimiters.find(line[i]) != std::string_view::npos) {
      if (!collapse || i > start) fields.push_back(line.substr(start, i - start));
      start = i + 1;
    }
  }
  return fields;
}

std::string_view Trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

bool ParseDouble(std::string_view field, double* value, bool allow_non_finite) {
  field = Trim(field);
  if (field.empty()) return false;
  if (field.front() == '+') field.remove_prefix(1);
  const char* end = field.data() + field.size();
  auto [ptr, ec] = std::from_chars(field.data(), end, *value);
  if (ec == std::errc::result_out_of_range) {
    // Overflow: a value beyond double's range is not a coordinate.
    return false;
  }
  if (ec != std::errc() || ptr != end) return false;
  return allow_non_finite || std::isfinite(*value);
}

char GuessDelimiter(std::string_view line) {
  for (char d : {'\t', ';', ','})
    if (line.find(d) != std::string_view::npos) return d;
  return ' ';
}

}  // namespace kinemo::io
