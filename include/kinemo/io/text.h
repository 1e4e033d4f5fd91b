// Text-file helpers shared by the readers: whole-file reading with transparent gzip,
// line splitting with 1-based line numbers (LF, CRLF and CR), and strict number parsing
// whose errors name the file and the line.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace kinemo::io {

// Largest file the readers accept (1 GiB): beyond it a motion file is almost certainly not
// a motion file, and reading it would exhaust memory.
inline constexpr std::size_t kMaxFileBytes = std::size_t{1} << 30;

// Reads a whole file; gzip content (magic 1f 8b) is decompressed. Throws IoError when the
// file cannot be opened, exceeds kMaxFileBytes, or is corrupt gzip.
std::string ReadFileBytes(const std::filesystem::path& path);

// Writes `content` to `path` atomically enough for users: to a temporary file beside it,
// then renamed, so a failed write never leaves a half-written output. Throws IoError.
void WriteFileBytes(const std::filesystem::path& path, std::string_view content);

// Splits text into lines (without terminators); accepts LF, CRLF and lone CR.
std::vector<std::string_view> SplitLines(std::string_view text);

// Splits a line at any of `delimiters`; with `collapse`, runs of delimiters count as one
// and leading/trailing delimiters are ignored (whitespace-separated formats).
std::vector<std::string_view> SplitFields(std::string_view line, std::string_view delimiters,
                                          bool collapse);

std::string_view Trim(std::string_view s);

// Parses a whole field as a double ("nan", "inf" accepted only when allow_non_finite).
// Returns false when the field is not a number.
bool ParseDouble(std::string_view field, double* value, bool allow_non_finite = true);

// Guesses the delimiter of a delimited text line: ',', ';', '\t' or whitespace (" ").
char GuessDelimiter(std::string_view line);

}  // namespace kinemo::io
