// libFuzzer target: generic delimited text, both orientations. Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/core/layout.h"
#include "kinemo/io/delimited_text.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    kinemo::io::ReadOptions options;
    options.layout = kinemo::GetLayout("coco17");
    options.text_orientation = size > 0 && (data[0] & 1) ? "joint" : "frame";
    (void)kinemo::io::ParseDelimitedText(input, "fuzz.txt", options);
    options.layout = kinemo::GetLayout("core16");
    (void)kinemo::io::ParseDelimitedText(input, "fuzz.txt", options);
  } catch (const kinemo::Error&) {
  }
  return 0;
}
