// libFuzzer target: the C3D reader (complete and truncated reads). Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/c3d.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    kinemo::io::ReadOptions options;
    options.allow_truncated = size > 0 && (data[size - 1] & 1);
    const kinemo::io::C3dDocument doc = kinemo::io::ParseC3d(input, "fuzz.c3d", options);
    (void)kinemo::io::C3dToMotion(doc, "fuzz.c3d", options);
  } catch (const kinemo::Error&) {
  }
  return 0;
}
