// libFuzzer target: the native JSON reader (and writer, on what it read). Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/native_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    const kinemo::Motion m = kinemo::io::ParseNativeJson(input, "fuzz.json");
    (void)kinemo::io::ParseNativeJson(kinemo::io::FormatNativeJson(m), "again.json");
  } catch (const kinemo::Error&) {
  }
  return 0;
}
