// Errors: one channel per kind (see ../shared/STYLE.md and docs/ARCHITECTURE.md).
//  - Bugs and broken invariants: KINEMO_CHECK, on in release, names file and line, aborts.
//  - I/O and parsing: exceptions derived from kinemo::Error. A ParseError carries the path,
//    the line or byte offset and what was expected, so a user can act on the message.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace kinemo {

// Base of every exception kinemo throws for bad input or failed I/O.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A value or argument that the caller passed and that cannot be used (unknown layout id,
// mismatched dimensions, NaN where a number is required). The CLI maps it to exit code 2.
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

// A file that cannot be opened or read at all. The CLI maps it to exit code 3.
class IoError : public Error {
 public:
  using Error::Error;
};

// Where in a file a parse error happened: a 1-based line for text formats, a byte offset
// for binary ones. Both zero means "the file as a whole".
struct FileLocation {
  std::int64_t line = 0;
  std::int64_t byte_offset = -1;
};

// A file whose content does not follow its format. The message reads
//   "<path>:<line>: <what>" or "<path>: at byte <offset>: <what>".
class ParseError : public IoError {
 public:
  ParseError(std::string path, FileLocation location, const std::string& what);

  const std::string& path() const { return path_; }
  const FileLocation& location() const { return location_; }

 private:
  std::string path_;
  FileLocation location_;
};

namespace internal {
[[noreturn]] void CheckFailed(const char* file, int line, const char* condition,
                              const std::string& message);
}  // namespace internal

}  // namespace kinemo

// Invariant checks that stay on in release builds. A failure is a bug in kinemo, never a
// consequence of user input (user input gets an exception).
#define KINEMO_CHECK(condition)                                                   \
  do {                                                                            \
    if (!(condition)) ::kinemo::internal::CheckFailed(__FILE__, __LINE__, #condition, ""); \
  } while (false)

#define KINEMO_CHECK_MSG(condition, message)                                      \
  do {                                                                            \
    if (!(condition))                                                             \
      ::kinemo::internal::CheckFailed(__FILE__, __LINE__, #condition, (message)); \
  } while (false)
