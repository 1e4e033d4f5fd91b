// libFuzzer target: UI-PRMD reconstruction (input split at the first NUL into positions and angles). Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/uiprmd.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    const std::size_t split = input.find('\0');
    const std::string_view positions = input.substr(0, split);
    const std::string_view angles = split == std::string_view::npos ? input : input.substr(split + 1);
    (void)kinemo::io::ReconstructUiPrmd(positions, angles, "fuzz.txt");
  } catch (const kinemo::Error&) {
  }
  return 0;
}
