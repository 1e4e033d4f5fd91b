// libFuzzer target: the MediaPipe landmark CSV reader. Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/mediapipe_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    (void)kinemo::io::LooksLikeMediaPipeCsvHeader(input);
    (void)kinemo::io::ParseMediaPipeCsv(input, "fuzz.csv");
  } catch (const kinemo::Error&) {
  }
  return 0;
}
