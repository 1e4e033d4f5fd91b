// OpenNI2 device and .oni playback. Compiled only with KINEMO_HAVE_OPENNI2 (see
// src/depth/CMakeLists.txt); all conversions it needs are in capture.cc and tested there.
#include "kinemo/depth/openni2_source.h"

#if KINEMO_HAVE_OPENNI2

#include <OpenNI.h>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::depth {

namespace {
// Kinect v1 / PrimeSense: the RGB camera sits ~2.5 cm beside the IR camera (nominal; the
// device does not report its extrinsics).
constexpr double kNominalColorOffsetM = 0.025;
// Wait for a frame at most this long before deciding the stream has stopped.
constexpr int kReadTimeoutMs = 2000;

[[noreturn]] void Fail(const std::string& what) {
  throw IoError(fmt::format("OpenNI2: {}: {}", what, openni::OpenNI::getExtendedError()));
}
}  // namespace

struct OpenNI2Source::Impl {
  openni::Device device;
  openni::VideoStream depth;
  openni::VideoStream color;
  bool has_color = false;
  bool registered = false;
  bool playback = false;
  int frames_left = -1;  // playback: frames not yet read
  double depth_units_m = 0.001;
  CameraCalibration calibration;
  double fps = 30.0;
};

OpenNI2Source::OpenNI2Source(const OpenNI2SourceOptions& options) : impl_(std::make_unique<Impl>()) {
  if (openni::OpenNI::initialize() != openni::STATUS_OK) Fail("initialise");
  Impl& s = *impl_;
  const char* uri = options.uri.empty() ? openni::ANY_DEVICE : options.uri.c_str();
  if (s.device.open(uri) != openni::STATUS_OK)
    Fail(options.uri.empty() ? std::string("no device found (is it plugged in and is the driver installed?)")
                             : "cannot open " + options.uri);
  s.playback = s.device.isFile();
  if (s.depth.create(s.device, openni::SENSOR_DEPTH) != openni::STATUS_OK) Fail("no depth stream");
  if (!s.playback) {
    openni::VideoMode mode = s.depth.getVideoMode();
    mode.setResolution(options.width, options.height);
    mode.setFps(options.fps);
    mode.setPixelFormat(openni::PIXEL_FORMAT_DEPTH_1_MM);
    s.depth.setVideoMode(mode);  // the device keeps its mode when it does not support this one
  }
  if (options.color && s.device.hasSensor(openni::SENSOR_COLOR) &&
      s.color.create(s.device, openni::SENSOR_COLOR) == openni::STATUS_OK) {
    s.has_color = true;
    if (!s.playback) {
      openni::VideoMode mode = s.color.getVideoMode();
      mode.setResolution(options.width, options.height);
      mode.setFps(options.fps);
      mode.setPixelFormat(openni::PIXEL_FORMAT_RGB888);
      s.color.setVideoMode(mode);
    }
    s.device.setDepthColorSyncEnabled(true);
    if (options.hardware_registration &&
        s.device.isImageRegistrationModeSupported(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR))
      s.registered = s.device.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR) == openni::STATUS_OK;
  }
  if (s.playback) {
    if (auto* control = s.device.getPlaybackControl()) {
      control->setRepeatEnabled(false);
      control->setSpeed(-1.0f);  // as fast as frames are read
      s.frames_left = control->getNumberOfFrames(s.depth);
    }
  }
  if (s.depth.start() != openni::STATUS_OK) Fail("cannot start the depth stream");
  if (s.has_color && s.color.start() != openni::STATUS_OK) Fail("cannot start the colour stream");

  const openni::VideoMode depth_mode = s.depth.getVideoMode();
  s.fps = depth_mode.getFps() > 0 ? depth_mode.getFps() : 30.0;
  s.depth_units_m = depth_mode.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM ? 1e-4 : 1e-3;
  if (s.registered) {
    // Registered depth shares the colour camera's geometry.
    const openni::VideoMode color_mode = s.color.getVideoMode();
    s.calibration.depth_camera =
        CameraFromFieldOfView(color_mode.getResolutionX(), color_mode.getResolutionY(),
                              s.color.getHorizontalFieldOfView(), s.color.getVerticalFieldOfView());
  } else {
    s.calibration.depth_camera =
        CameraFromFieldOfView(depth_mode.getResolutionX(), depth_mode.getResolutionY(),
                              s.depth.getHorizontalFieldOfView(), s.depth.getVerticalFieldOfView());
    if (s.has_color) {
      const openni::VideoMode color_mode = s.color.getVideoMode();
      s.calibration.color_camera =
          CameraFromFieldOfView(color_mode.getResolutionX(), color_mode.getResolutionY(),
                                s.color.getHorizontalFieldOfView(), s.color.getVerticalFieldOfView());
      s.calibration.depth_to_color.translation_m = Eigen::Vector3d(-kNominalColorOffsetM, 0, 0);
    }
  }
}

OpenNI2Source::~OpenNI2Source() {
  impl_->depth.stop();
  impl_->depth.destroy();
  if (impl_->has_color) {
    impl_->color.stop();
    impl_->color.destroy();
  }
  impl_->device.close();
  openni::OpenNI::shutdown();
}

CameraCalibration OpenNI2Source::calibration() const { return impl_->calibration; }
double OpenNI2Source::rate_hz() const { return impl_->fps; }

bool OpenNI2Source::Read(RgbdFrame* frame) {
  Impl& s = *impl_;
  if (s.playback && s.frames_left == 0) return false;
  openni::VideoStream* streams[] = {&s.depth};
  int ready = -1;
  if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, kReadTimeoutMs) != openni::STATUS_OK) return false;
  openni::VideoFrameRef depth_frame;
  if (s.depth.readFrame(&depth_frame) != openni::STATUS_OK || !depth_frame.isValid()) return false;
  frame->depth = DepthImageFromBuffer(static_cast<const std::uint16_t*>(depth_frame.getData()), depth_frame.getWidth(),
                                      depth_frame.getHeight(), depth_frame.getStrideInBytes(), s.depth_units_m);
  frame->depth_timestamp_us = static_cast<std::int64_t>(depth_frame.getTimestamp());
  frame->color.reset();
  if (s.has_color) {
    openni::VideoFrameRef color_frame;
    if (s.color.readFrame(&color_frame) == openni::STATUS_OK && color_frame.isValid()) {
      frame->color = ColorImageFromRgbBuffer(static_cast<const std::uint8_t*>(color_frame.getData()),
                                             color_frame.getWidth(), color_frame.getHeight(),
                                             color_frame.getStrideInBytes());
      frame->color_timestamp_us = static_cast<std::int64_t>(color_frame.getTimestamp());
    }
  }
  if (s.playback && s.frames_left > 0) --s.frames_left;
  return true;
}

}  // namespace kinemo::depth

#endif  // KINEMO_HAVE_OPENNI2
