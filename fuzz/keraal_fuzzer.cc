// libFuzzer target: KERAAL Kinect and Vicon text. Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/keraal.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    if (size > 0 && (data[0] & 1)) (void)kinemo::io::ParseKeraalVicon(input, "fuzz.txt");
    else (void)kinemo::io::ParseKeraalKinect(input, "fuzz.txt");
  } catch (const kinemo::Error&) {
  }
  return 0;
}
