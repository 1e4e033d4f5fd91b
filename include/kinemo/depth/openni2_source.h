// OpenNI2 RGB-D source: PrimeSense / Kinect v1 (via the libfreenect driver) / Xtion /
// Astra devices and .oni recordings. Only built when kinemo/config.h has
// KINEMO_HAVE_OPENNI2 == 1 (CMake option KINEMO_WITH_OPENNI2 and Debian's libopenni2-dev).
#pragma once

#include "kinemo/config.h"

#if KINEMO_HAVE_OPENNI2

#include <memory>
#include <string>

#include "kinemo/depth/capture.h"

namespace kinemo::depth {

struct OpenNI2SourceOptions {
  // "" = the first device found; a path ending in .oni = play that recording.
  std::string uri;
  // Requested depth/colour modes; the device's closest mode is used when unsupported.
  int width = 640;
  int height = 480;
  int fps = 30;
  bool color = true;
  // Ask the device to register depth to colour in hardware (PrimeSense-class devices
  // support it): the depth image is then in colour-camera geometry and the recording has
  // no separate colour camera. When false or unsupported, the nominal Kinect v1 layout
  // (colour camera 2.5 cm to the depth camera's right, no rotation) is written and kinemo
  // registers in software.
  bool hardware_registration = true;
};

class OpenNI2Source final : public RgbdSource {
 public:
  // Throws IoError with OpenNI's extended error text when no device / file can be opened.
  explicit OpenNI2Source(const OpenNI2SourceOptions& options);
  ~OpenNI2Source() override;
  OpenNI2Source(const OpenNI2Source&) = delete;
  OpenNI2Source& operator=(const OpenNI2Source&) = delete;

  CameraCalibration calibration() const override;
  double rate_hz() const override;
  bool Read(RgbdFrame* frame) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kinemo::depth

#endif  // KINEMO_HAVE_OPENNI2
