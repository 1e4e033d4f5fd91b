// A virtual structured-light depth camera (Kinect v1 / PrimeSense class) that renders real
// motions into kinemo recording folders, so the real lifting and fitting pipeline runs on
// data with known ground truth (the paper's distance/angle experiment, Fig. 7).
//
// What it models (docs/DEPTH.md "Simulator", with sources):
//  - the body around the bones of the common core (BodyParts): tapered limbs and an
//    elliptic trunk sized from ANSUR II (or the earlier capsules), times a per-subject
//    build factor; a wall behind the subject
//    and the floor;
//  - depth noise in the disparity domain: sigma_z = 1.425e-3 z^2 (Khoshelham & Elberink
//    2012, Sensors 12(2):1437), part spatially correlated over the matching window, then
//    disparity quantisation to 1/8 pixel (the same paper: depth resolution ~ z^2);
//  - missing pixels: the projector's shadow beside foreground edges (its width follows from
//    the baseline), dropouts at depth discontinuities, random dropouts, range limits;
//  - self-occlusion through the z-buffer;
//  - 2D keypoints by projecting the motion's joints, with detector-like pixel noise,
//    lower confidence and more noise on occluded joints, random misses, and none outside
//    the image.
// This is our own model, not a recording rendered by other tools: results on it say how
// the pipeline handles this model's effects, not how a real sensor behaves.
#pragma once

#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "kinemo/core/motion.h"
#include "kinemo/depth/camera.h"
#include "kinemo/depth/depth_image.h"
#include "kinemo/depth/keypoints.h"
#include "kinemo/depth/recording.h"

namespace kinemo::depth {

// The simulator's body models (docs/DEPTH.md "Simulator body").
enum class BodyModel {
  // Tapered limbs (round cones: each end's radius from the joint's ANSUR II thickness), the
  // trunk as two elliptic cylinders (pelvis-abdomen and chest, width and depth from ANSUR II
  // breadths and depths), a neck-sized neck and a head sphere.
  kAnatomical,
  // The earlier model: one capsule radius per bone, the trunk as capsules along the spine
  // and both sides (reruns the numbers measured before the anatomical body existed).
  kCapsules,
};
// "anatomical" / "capsules"; ParseBodyModel throws InvalidArgument on anything else.
const char* BodyModelName(BodyModel body);
BodyModel ParseBodyModel(const std::string& name);

// One convex piece of the body, world coordinates.
struct BodyPart {
  enum class Kind {
    // The convex hull of the spheres (a, radius_a_m) and (b, radius_b_m): a capsule when
    // the radii are equal, a sphere when a == b, a tapered limb otherwise.
    kRoundCone,
    // An elliptic cylinder with flat ends at a and b: semi-axes half_width_m along
    // `lateral` (a unit vector perpendicular to b - a) and half_depth_m across both.
    kEllipticCylinder,
  };
  Kind kind = Kind::kRoundCone;
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius_a_m = 0.0;
  double radius_b_m = 0.0;
  Eigen::Vector3d lateral = Eigen::Vector3d::UnitX();
  double half_width_m = 0.0;
  double half_depth_m = 0.0;
  // The core joints the part hangs on (bit c = CoreJoint c): a limb its two joints, a trunk
  // piece the joints at its ends and corners, a hand its wrist. A joint seen through a part
  // attached to it is not occluded (the simulator's keypoints; docs/DEPTH.md "Simulator").
  std::uint32_t attached_core_joints = 0;

  // How far the point p lies inside the part, measured to its surface (negative outside;
  // for the elliptic cylinder along the depth axis, the way a frontal camera sees it).
  double Inside(const Eigen::Vector3d& p) const;
  // A radius that bounds the part around its axis segment a-b.
  double BoundingRadius() const;
};

// The body of `motion`'s frame: `body`'s parts around the common core's bones (world
// coordinates), every size times `build_scale`. `forward` is the body's horizontal facing
// direction (for the feet). Core joints missing in the frame drop their parts.
// `joint_radius_m` (optional): per joint of the motion's layout, its thickness in the model
// (capsules: the largest radius of the capsules that end at it; anatomical: the joint's own
// radius), kDefaultJointRadiusM x build_scale for joints outside the core.
std::vector<BodyPart> BodyParts(const Motion& motion, int frame, BodyModel body, double build_scale,
                                const Eigen::Vector3d& forward, std::vector<double>* joint_radius_m = nullptr);
inline constexpr double kDefaultJointRadiusM = 0.04;

// Per-subject body factor of the anatomical model: normal with mean 1 and standard
// deviation kBodyScaleSpread (the coefficient of variation of ANSUR II circumferences),
// truncated to 1 +- kBodyScaleTruncation x spread; reproducible from `seed`.
inline constexpr double kBodyScaleSpread = 0.09;
inline constexpr double kBodyScaleTruncation = 2.0;
double DrawAnatomicalBodyScale(std::uint64_t seed);
// A reproducible 64-bit seed from a subject's name (FNV-1a: the same on every platform).
std::uint64_t SubjectSeed(const std::string& subject);

struct SimulatorOptions {
  // Camera placement relative to the subject: horizontal distance from the subject's mean
  // hip centre, and the viewing angle about the vertical axis (0 = in front, 90 = from the
  // subject's left side). The paper's experiment: 1.5-4 m, 0-90 deg (METHOD.md section 3).
  double distance_m = 3.0;
  double angle_deg = 0.0;
  // Height of the optical centre above the floor; 1.0 m is a tripod or TV-top placement.
  // The camera looks at the mean hip centre.
  double camera_height_m = 1.0;
  // A wall this far behind the subject (measured from the hip centre, along the view).
  double wall_behind_subject_m = 1.0;

  // Depth camera: Kinect v1 IR camera at VGA: 640 x 480, focal length ~580 px (Khoshelham
  // & Elberink 2012 calibrate 585.6 px; OpenNI reports 575.8), baseline 7.5 cm.
  int width = 640;
  int height = 480;
  double focal_px = 580.0;
  BrownConradyDistortion distortion;
  double baseline_m = 0.075;
  // Keypoints from a colour camera 2.5 cm beside the IR camera (Kinect v1 layout), so
  // depth-to-colour registration runs; false: keypoints in depth pixels.
  bool color_camera = false;
  double color_focal_px = 525.0;  // Kinect v1 RGB at VGA (OpenNI default intrinsics)
  double color_offset_m = 0.025;

  // Noise: sigma_z = noise_coefficient_per_m * z^2 (Khoshelham & Elberink 2012). The share
  // `correlated_noise_fraction` of the variance is spatially smooth over cells of
  // noise_cell_px (structured light matches ~9 px windows, so neighbours share errors).
  double noise_coefficient_per_m = 1.425e-3;
  double correlated_noise_fraction = 0.6;
  int noise_cell_px = 8;
  // Disparity quantisation: Kinect v1 reports disparity in 1/8 pixel steps.
  double disparity_step_px = 0.125;
  // Missing pixels.
  bool projector_shadow = true;
  double edge_jump_m = 0.1;               // a depth discontinuity for dropouts and shadows
  double edge_dropout_probability = 0.5;  // of a pixel beside a discontinuity
  double random_dropout_probability = 0.002;
  double min_range_m = 0.5;  // Kinect v1 (OpenNI) near limit
  double max_range_m = 6.0;  // beyond: no measurement

  // Keypoints: Gaussian pixel noise equal to keypoint_noise_m at the joint's depth
  // (2 cm, roughly what 2D detectors such as OpenPose show on clean images; assumed).
  double keypoint_noise_m = 0.02;
  double occlusion_margin_m = 0.05;  // joint counts as occluded this far behind a surface
  double occluded_confidence_factor = 0.35;
  double occluded_noise_factor = 2.5;
  double miss_probability = 0.02;    // a visible joint the detector misses
  double min_confidence = 0.6;       // detected joints: uniform in [min, max]
  double max_confidence = 0.95;

  // Body: the anatomical body (ANSUR II sizes); kCapsules reruns the earlier model.
  BodyModel body = BodyModel::kAnatomical;
  // Body build: sizes times this factor; 0 = drawn per recording from the seed (people
  // differ; the lifter must not rely on one body size): anatomical, DrawAnatomicalBodyScale
  // (seed); capsules, uniform in [0.85, 1.2] as before.
  double build_scale = 0.0;
  std::uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

struct SimulationSummary {
  int frames = 0;
  double build_scale = 1.0;
  int keypoints = 0;
  int occluded_keypoints = 0;
  int out_of_view_keypoints = 0;
  int missed_keypoints = 0;
  double valid_depth_fraction = 0.0;  // mean over frames
  double seconds = 0.0;
};

// Renders frames of one motion. Holds the camera set-up, the static background and the
// random state: one simulator per thread.
class DepthCameraSimulator {
 public:
  // Throws InvalidArgument when the options are invalid or the motion lacks the core
  // joints the body model needs (hips, shoulders) in its frames.
  DepthCameraSimulator(const Motion& motion, SimulatorOptions options);

  const CameraCalibration& calibration() const { return calibration_; }
  double build_scale() const { return build_scale_; }
  // Renders frame `frame` of the motion: the noisy depth image (depth camera geometry) and
  // the keypoints (colour pixels when the options ask for a colour camera).
  void RenderFrame(int frame, DepthImage* depth, Keypoints2D* keypoints, SimulationSummary* summary = nullptr);
  // The noise-free z-buffer of the last RenderFrame (metres, 0 = nothing), for tests.
  const std::vector<float>& clean_depth() const { return clean_; }
  // Per pixel of the last RenderFrame: the index of the body part (in BodyParts order) that
  // produced clean_depth() there, kBackgroundPart for the wall, the floor or nothing.
  static constexpr std::int16_t kBackgroundPart = -1;
  const std::vector<std::int16_t>& part_of_pixel() const { return part_of_pixel_; }

 private:
  // Each rasteriser draws `part_world` into clean_ where it is nearer than what is there and
  // labels those pixels `part` (its index in BodyParts order) in part_of_pixel_.
  void RasteriseRoundCone(const BodyPart& part_world, std::int16_t part);
  void RasteriseEllipticCylinder(const BodyPart& part_world, std::int16_t part);
  // Whether some pixel of the last rendering within reach_m of the joint (camera frame,
  // projected at `pixel`) lies on a part attached to the joint or containing it.
  bool OwnSurfaceVisible(const std::vector<BodyPart>& parts, int joint, const Eigen::Vector3d& joint_world,
                         const Eigen::Vector3d& joint_camera, const Eigen::Vector2d& pixel, double reach_m) const;
  // Capsule p-q of radius r (camera frame) over the pixel box.
  void RasteriseCapsule(const Eigen::Vector3d& pa, const Eigen::Vector3d& pb, double r, int u0, int u1, int v0, int v1,
                        std::int16_t part);
  // The z-buffer test of every rasteriser: pixel i takes depth z and label `part` when z is
  // a valid depth nearer than what the pixel holds.
  void KeepNearer(std::ptrdiff_t i, double z, std::int16_t part) {
    if (z > PinholeCamera::kMinDepthM && (clean_[i] == 0.0f || z < clean_[i])) {
      clean_[i] = static_cast<float>(z);
      part_of_pixel_[i] = part;
    }
  }
  // Whether `part` is the joint's own tissue: it hangs on the joint (or on the joint's core
  // ancestor) or contains the joint.
  bool BelongsToJoint(const BodyPart& part, int joint, const Eigen::Vector3d& joint_world) const {
    return (part.attached_core_joints & joint_core_bits_[joint]) != 0 || part.Inside(joint_world) > 0.0;
  }
  // Pixel box [u0, u1] x [v0, v1] of a part bounded by radius r around p-q (camera frame);
  // false when it lies behind the camera.
  bool PixelBox(const Eigen::Vector3d& p, const Eigen::Vector3d& q, double r, int* u0, int* u1, int* v0, int* v1) const;

  const Motion& motion_;
  SimulatorOptions options_;
  CameraCalibration calibration_;
  RigidTransform camera_T_world_;
  Eigen::Vector3d forward_;
  double build_scale_ = 1.0;
  std::vector<Eigen::Vector2f> rays_;  // per pixel (x/z, y/z)
  std::vector<float> background_;      // wall and floor depth per pixel
  std::vector<float> clean_;
  std::vector<std::int16_t> part_of_pixel_;
  // Per joint of the motion's layout: the core joints it belongs to (itself when it is one,
  // else its nearest core ancestor), as BodyPart::attached_core_joints bits.
  std::vector<std::uint32_t> joint_core_bits_;
  std::vector<float> noise_cells_;
  std::vector<std::uint8_t> invalid_;  // per pixel: no measurement (shadow, dropout); reused per frame
  std::mt19937_64 rng_;
};

// Renders every frame into a recording folder (recording.json, depth/, keypoints/), with
// the simulator's settings and the motion's metadata under "metadata".
void SimulateRecording(const Motion& motion, const SimulatorOptions& options,
                       const std::filesystem::path& directory,
                       const RecordingWriterOptions& writer_options = {},
                       SimulationSummary* summary = nullptr);

}  // namespace kinemo::depth
