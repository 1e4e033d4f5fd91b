// libFuzzer target: the BVH reader, forward kinematics and the writer on what was read. Any input must give a kinemo::Error or a valid result;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinemo/core/error.h"
#include "kinemo/io/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  try {
    const kinemo::io::BvhDocument doc = kinemo::io::ParseBvh(input, "fuzz.bvh");
    const kinemo::io::BvhDocument again = kinemo::io::ParseBvh(kinemo::io::FormatBvh(doc), "again.bvh");
    if (again.num_frames() != doc.num_frames() || again.joints.size() != doc.joints.size()) __builtin_trap();
    kinemo::io::ReadOptions options;
    options.unit_scale_to_m = size > 0 && (data[0] & 1) ? 0.0 : 1.0;
    const kinemo::Motion m = kinemo::io::BvhToMotion(doc, "fuzz.bvh", options);
    if (!m.empty()) (void)kinemo::io::FormatBvh(kinemo::io::BvhFromMotion(m));
  } catch (const kinemo::Error&) {
  }
  return 0;
}
