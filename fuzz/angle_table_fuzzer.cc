// libFuzzer target: the MOT/STO reader and writer. Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/angle_table.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    const kinemo::io::AngleTable t = kinemo::io::ParseAngleTable(input, "fuzz.mot");
    (void)kinemo::io::ParseAngleTable(kinemo::io::FormatAngleTable(t, kinemo::io::AngleFileFlavour::kSto), "again.sto");
  } catch (const kinemo::Error&) {
  }
  return 0;
}
