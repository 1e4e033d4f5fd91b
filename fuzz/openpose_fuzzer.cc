// libFuzzer target: OpenPose frames (the input split at NUL bytes into frames), every person selection. Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "kinemo/core/error.h"
#include "kinemo/io/openpose.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    std::vector<kinemo::io::OpenPoseFrameText> frames;
    std::size_t start = 0;
    for (std::size_t i = 0; i <= size; ++i)
      if (i == size || data[i] == 0) {
        frames.push_back({"frame" + std::to_string(frames.size()), std::string(input.substr(start, i - start))});
        start = i + 1;
      }
    for (auto selection : {kinemo::io::PersonSelection::kTracked, kinemo::io::PersonSelection::kLargest,
                           kinemo::io::PersonSelection::kMostConfident}) {
      kinemo::io::ReadOptions options;
      options.person = selection;
      try {
        (void)kinemo::io::ParseOpenPoseFrames(frames, "fuzz", options);
      } catch (const kinemo::Error&) {
      }
    }
  } catch (const kinemo::Error&) {
  }
  return 0;
}
