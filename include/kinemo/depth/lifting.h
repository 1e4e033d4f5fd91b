// Lifting 2D keypoints to 3D with a depth image (METHOD.md step 2: "OpenPose 2D keypoints
// on the RGB image, mapped and aligned to the depth image and lifted to 3D").
//
// Per keypoint (docs/DEPTH.md "Lifting"):
//  1. the body's depth: median over keypoints of the depth in a small window at each one;
//  2. depth samples on a grid inside a disc around the keypoint whose radius is a fixed
//     physical size (sample_radius_m) at the body's depth, i.e. scaled with 1/distance;
//  3. the samples are split into depth clusters where sorted depths jump by more than the
//     sensor's noise allows (the gap grows with z^2, like structured-light noise,
//     Khoshelham & Elberink 2012); the front-most cluster with enough support within the
//     body's depth range is the body at that keypoint; the background (wall, far limbs
//     behind the silhouette edge) is behind it and is never chosen alone;
//  4. holes (too few valid samples) grow the disc up to max_fill_radius_scale times;
//  5. the cluster's median depth is back-projected with the intrinsics and pushed along
//     the viewing ray by the joint's surface-to-centre offset (the depth sees the skin,
//     the skeleton's joints are inside the limb);
//  6. confidence = detector confidence x depth support;
//  7. keypoints the detector marks as occluded (low confidence) show the occluder at their
//     pixel: their depth comes from their lifted skeleton neighbours instead, at a low
//     confidence (LiftOptions::estimate_occluded_depth).
// Joints with no usable depth stay missing; the fitter bridges them.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/layout.h"
#include "kinemo/core/motion.h"
#include "kinemo/depth/camera.h"
#include "kinemo/depth/depth_image.h"
#include "kinemo/depth/keypoints.h"
#include "kinemo/depth/recording.h"

namespace kinemo::depth {

struct LiftOptions {
  // Keypoints with a lower detector confidence are treated as undetected. OpenPose's own
  // rendering threshold is 0.05 (its --render_threshold default).
  double min_detector_confidence = 0.05;
  // Keypoints the detector reports with a confidence below this (but at or above
  // min_detector_confidence) are taken as occluded: detectors still place a joint hidden
  // behind the body or a limb, at a low confidence (OpenPose's guessed joints typically
  // score below 0.3-0.4; Kinect's "inferred" state is the same idea), and its pixel then
  // shows the occluder, whose depth lies in front of the joint (on simulated recordings
  // such joints were lifted 13 cm too near on average, docs/results/depth.md). They stay
  // The depth at their pixel is not used (status kOccluded). 0 = lift every detected
  // keypoint at its pixel's depth.
  double occluded_below_confidence = 0.4;
  // An occluded keypoint's depth estimated from its skeleton neighbours (parent and
  // children in the layout) that were lifted from their own depth: the median of their
  // joint-centre depths, and never in front of the occluder's surface plus the joint's
  // offset. Neighbouring joints lie within a bone length of each other, and a bone seen
  // across the image is mostly perpendicular to the viewing ray, so this is the depth
  // the fit would otherwise have to guess (status kOccludedEstimated). Its confidence is
  // the detector's x occluded_estimate_confidence_factor, so it carries little weight and
  // is below the bone-length threshold of RecordingFitOptions (0.3). Needs the layout
  // (the KeypointLifter constructor that takes one); without a lifted neighbour, or when
  // false, the joint stays missing (kOccluded) for the fitter to bridge.
  bool estimate_occluded_depth = true;
  double occluded_estimate_confidence_factor = 0.5;
  // Radius of the sampling disc at the body's depth: 4 cm, about a forearm's radius, so the
  // disc covers the limb at the keypoint and a little background at its edges.
  double sample_radius_m = 0.04;
  // Pixel radius bounds: at least 2 px so a far body still gets a median of several
  // samples, at most 24 px so a body near the camera does not sample neighbouring limbs.
  double min_sample_radius_px = 2.0;
  double max_sample_radius_px = 24.0;
  // Samples per axis of the grid inside the disc: 9 x 9 (~64 samples in the disc) keeps
  // the median robust while lifting 25 keypoints in a few microseconds (bench/depth_benchmark).
  int grid_samples_per_axis = 9;
  // Half-size of the window of the first pass (body depth), pixels.
  int body_depth_window_px = 2;
  // Depth clusters split where consecutive sorted depths differ by more than
  // cluster_gap_base_m + cluster_gap_per_m2 * z^2: 5 cm plus ~4x the structured-light
  // noise of Khoshelham & Elberink (2012), sigma_z = 1.425e-3 z^2, so noise and
  // quantisation steps (~2.9e-3 z^2 for Kinect v1) stay inside one cluster.
  double cluster_gap_base_m = 0.05;
  double cluster_gap_per_m2 = 0.006;
  // A cluster counts when it holds at least this fraction of the disc's valid samples
  // (and at least min_cluster_samples); smaller ones are flying pixels at edges.
  double min_cluster_fraction = 0.12;
  int min_cluster_samples = 3;
  // Depth range around the body depth in which a keypoint's surface may lie: arms reach
  // ~0.9 m in front of the trunk; 0.6 m behind covers the far side of a turned body.
  double max_in_front_of_body_m = 1.0;
  double max_behind_body_m = 0.6;
  // Hole filling: a disc with fewer valid samples than min_valid_samples is grown by
  // factors of 2 up to max_fill_radius_scale x its radius; a filled lift has its
  // confidence multiplied by filled_confidence_factor.
  int min_valid_samples = 4;
  double max_fill_radius_scale = 4.0;
  double filled_confidence_factor = 0.5;
  // Depth support that counts as full: the chosen cluster holding half the disc's samples
  // (the other half is background or other limbs at a silhouette edge).
  double full_support_fraction = 0.5;
  // Push each joint from the surface to its centre by its offset (SurfaceToCentreOffsets).
  bool compensate_surface_offset = true;

  bool IsValid(std::string* error) const;
};

enum class LiftStatus {
  kLifted,
  kLiftedFilled,     // lifted after growing the disc over a hole
  kNotDetected,      // detector confidence below the threshold
  kOccluded,         // detector confidence marks the joint as hidden (occluded_below_confidence)
  kOccludedEstimated,  // hidden; depth estimated from lifted skeleton neighbours
  kOutsideImage,     // keypoint pixel outside the image
  kNoDepth,          // no valid depth near the keypoint
  kBackgroundOnly,   // depth only outside the body's depth range (e.g. the wall)
};
std::string_view ToString(LiftStatus status);

struct LiftedKeypoints {
  Eigen::Matrix3Xd points;       // 3 x joints, in the keypoint camera's frame; NaN if missing
  Eigen::VectorXd confidences;   // 0 when missing
  Eigen::VectorXd surface_depth_m;  // the measured depth used (z), NaN if missing
  std::vector<LiftStatus> status;
  double body_depth_m = 0.0;     // 0 when no keypoint had depth
};

struct LiftSummary {
  int keypoints = 0;
  int lifted = 0;
  int filled = 0;
  int not_detected = 0;
  int occluded = 0;            // left missing
  int occluded_estimated = 0;  // depth from neighbours (counted in lifted as well)
  int outside_image = 0;
  int no_depth = 0;
  int background_only = 0;

  void Add(const LiftSummary& other);
  std::string BriefReport() const;
};

// Surface-to-centre offsets per joint of `layout`, metres: the radius of the body part at
// that joint (circumference / 2 pi, from ANSUR II mean circumferences, Gordon et al. 2014,
// "2012 Anthropometric Survey of U.S. Army Personnel"), by core joint; joints outside the
// common core get kDefaultSurfaceOffsetM. See docs/DEPTH.md for the table.
std::vector<double> SurfaceToCentreOffsets(const SkeletonLayout& layout);
inline constexpr double kDefaultSurfaceOffsetM = 0.03;  // hand/foot-sized parts

// Lifts one person's keypoints. Holds its scratch buffers: one lifter per thread.
class KeypointLifter {
 public:
  // `surface_offsets_m`: one per joint (SurfaceToCentreOffsets), or empty for none.
  // Throws InvalidArgument when the options are invalid.
  KeypointLifter(LiftOptions options, std::vector<double> surface_offsets_m);
  // For `layout`'s keypoints: SurfaceToCentreOffsets(layout) and the layout's tree for
  // occluded keypoints (LiftOptions::estimate_occluded_depth).
  KeypointLifter(LiftOptions options, const SkeletonLayout& layout);

  // `depth` must be in `camera`'s geometry (register first when keypoints come from a
  // colour camera). Returns points in `camera`'s frame.
  LiftedKeypoints Lift(const DepthImage& depth, const PinholeCamera& camera,
                       const Keypoints2D& keypoints, LiftSummary* summary = nullptr) const;

  const LiftOptions& options() const { return options_; }

 private:
  // Depth cluster selection over `samples_` (metres); returns the median of the chosen
  // cluster and its size, or 0 when none qualifies. `background_only` tells why.
  double SelectSurfaceDepth(double body_depth_m, int* cluster_size, bool* background_only) const;
  int GatherSamples(const DepthImage& depth, double u, double v, double radius_px) const;

  LiftOptions options_;
  std::vector<double> offsets_;
  std::vector<std::vector<int>> neighbours_;  // per joint: parent and children; empty = no layout
  mutable std::vector<float> samples_;
};

// Whether a joint with this status was lifted from the depth at its own pixel (kLifted,
// kLiftedFilled): only then is that depth the joint's own surface.
bool LiftedFromOwnDepth(LiftStatus status);

// One frame in the world frame of `calibration`: registers `depth` (depth-camera geometry)
// to the colour camera when the calibration has one (keypoints are then in colour pixels),
// lifts with `lifter` in the keypoint camera and moves the points by
// keypoint_camera_to_world(). The one per-frame step shared by LiftRecording (recorded
// folders) and the live session (stream::Session, keypoint + depth input).
struct WorldLiftedFrame {
  Eigen::Matrix3Xd positions;   // 3 x joints, world frame; NaN where confidences == 0
  Eigen::VectorXd confidences;  // as LiftedKeypoints::confidences
  std::vector<LiftStatus> status;  // as LiftedKeypoints::status
};
// Throws InvalidArgument when `depth` is not the depth camera's size or the keypoints do
// not match the lifter's surface offsets (KeypointLifter::Lift).
WorldLiftedFrame LiftFrameToWorld(const KeypointLifter& lifter, const CameraCalibration& calibration,
                                  const DepthImage& depth, const Keypoints2D& keypoints,
                                  LiftSummary* summary = nullptr);

// Lifts every frame of a recording into its world frame (the calibration's camera_to_world),
// registering depth to the colour camera when keypoints are in colour pixels. The motion
// has the recording's layout and rate; metadata says where it came from.
struct RecordingLiftOptions {
  LiftOptions lift;
  io::PersonSelection person = io::PersonSelection::kTracked;
  bool IsValid(std::string* error) const { return lift.IsValid(error); }
};
struct RecordingLiftSummary {
  LiftSummary keypoints;
  int frames = 0;
  double seconds = 0.0;
  // Per frame, per joint: how each joint was lifted (for E_d's per-joint targets,
  // recording_fit.h, and for error analysis).
  std::vector<std::vector<LiftStatus>> status;
};
Motion LiftRecording(const Recording& recording, const RecordingLiftOptions& options = {},
                     RecordingLiftSummary* summary = nullptr);

}  // namespace kinemo::depth
