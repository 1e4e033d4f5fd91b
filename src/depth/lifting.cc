#include "kinemo/depth/lifting.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::depth {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Radius (circumference / 2 pi, rounded to 5 mm) of the body part at each core joint, from
// ANSUR II mean circumferences and depths (Gordon et al. 2014), men and women averaged.
// Trunk joints use half the trunk depth (chest depth ~0.25 m, waist ~0.22 m, buttock
// depth ~0.24 m): Kinect-style trunk joints lie mid-body.
double CoreJointRadiusM(CoreJoint joint) {
  switch (joint) {
    case CoreJoint::kPelvis: return 0.12;  // buttock depth / 2
    case CoreJoint::kSpine: return 0.12;   // mean of waist and chest depth / 2
    case CoreJoint::kNeck: return 0.06;
    case CoreJoint::kHead: return 0.09;   // head circumference ~0.57 m
    case CoreJoint::kLeftShoulder:
    case CoreJoint::kRightShoulder: return 0.05;  // biceps circumference ~0.31 m
    case CoreJoint::kLeftElbow:
    case CoreJoint::kRightElbow: return 0.04;     // forearm ~0.27 m
    case CoreJoint::kLeftWrist:
    case CoreJoint::kRightWrist: return 0.025;    // wrist ~0.165 m
    case CoreJoint::kLeftHip:
    case CoreJoint::kRightHip: return 0.08;       // upper thigh ~0.58 m, joint inside the pelvis
    case CoreJoint::kLeftKnee:
    case CoreJoint::kRightKnee: return 0.055;     // knee ~0.38 m
    case CoreJoint::kLeftAnkle:
    case CoreJoint::kRightAnkle: return 0.035;    // ankle ~0.23 m
  }
  return kDefaultSurfaceOffsetM;
}

// The lower median: with an even count it leans to the nearer depth, i.e. to the body
// rather than to the background behind it.
double Median(std::vector<double>& values) {
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>((values.size() - 1) / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

}  // namespace

bool LiftOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (!(min_detector_confidence >= 0.0 && min_detector_confidence < 1.0))
    return fail("min_detector_confidence must be in [0, 1)");
  if (!(occluded_below_confidence >= 0.0 && occluded_below_confidence <= 1.0))
    return fail("occluded_below_confidence must be in [0, 1]");
  if (!(sample_radius_m > 0.0)) return fail("sample_radius_m must be positive");
  if (!(min_sample_radius_px >= 0.5 && max_sample_radius_px >= min_sample_radius_px))
    return fail("need 0.5 <= min_sample_radius_px <= max_sample_radius_px");
  if (grid_samples_per_axis < 1 || grid_samples_per_axis > 64) return fail("grid_samples_per_axis must be in [1, 64]");
  if (body_depth_window_px < 0 || body_depth_window_px > 32) return fail("body_depth_window_px must be in [0, 32]");
  if (!(cluster_gap_base_m > 0.0 && cluster_gap_per_m2 >= 0.0)) return fail("cluster gaps must be positive");
  if (!(min_cluster_fraction > 0.0 && min_cluster_fraction <= 1.0)) return fail("min_cluster_fraction must be in (0, 1]");
  if (min_cluster_samples < 1) return fail("min_cluster_samples must be >= 1");
  if (!(max_in_front_of_body_m > 0.0 && max_behind_body_m > 0.0)) return fail("body depth range must be positive");
  if (min_valid_samples < 1) return fail("min_valid_samples must be >= 1");
  if (!(max_fill_radius_scale >= 1.0)) return fail("max_fill_radius_scale must be >= 1");
  if (!(occluded_estimate_confidence_factor > 0.0 && occluded_estimate_confidence_factor <= 1.0))
    return fail("occluded_estimate_confidence_factor must be in (0, 1]");
  if (!(filled_confidence_factor > 0.0 && filled_confidence_factor <= 1.0))
    return fail("filled_confidence_factor must be in (0, 1]");
  if (!(full_support_fraction > 0.0 && full_support_fraction <= 1.0))
    return fail("full_support_fraction must be in (0, 1]");
  return true;
}

bool LiftedFromOwnDepth(LiftStatus status) {
  return status == LiftStatus::kLifted || status == LiftStatus::kLiftedFilled;
}

std::string_view ToString(LiftStatus status) {
  switch (status) {
    case LiftStatus::kLifted: return "lifted";
    case LiftStatus::kLiftedFilled: return "lifted_filled";
    case LiftStatus::kNotDetected: return "not_detected";
    case LiftStatus::kOccluded: return "occluded";
    case LiftStatus::kOccludedEstimated: return "occluded_estimated";
    case LiftStatus::kOutsideImage: return "outside_image";
    case LiftStatus::kNoDepth: return "no_depth";
    case LiftStatus::kBackgroundOnly: return "background_only";
  }
  return "unknown";
}

void LiftSummary::Add(const LiftSummary& o) {
  keypoints += o.keypoints;
  lifted += o.lifted;
  filled += o.filled;
  not_detected += o.not_detected;
  occluded += o.occluded;
  occluded_estimated += o.occluded_estimated;
  outside_image += o.outside_image;
  no_depth += o.no_depth;
  background_only += o.background_only;
}

std::string LiftSummary::BriefReport() const {
  return fmt::format(
      "{} keypoints: {} lifted ({} after hole filling, {} occluded with depth from their neighbours), "
      "{} not detected, {} occluded and left missing, {} outside the image, {} without depth, {} on "
      "background only",
      keypoints, lifted, filled, occluded_estimated, not_detected, occluded, outside_image, no_depth,
      background_only);
}

std::vector<double> SurfaceToCentreOffsets(const SkeletonLayout& layout) {
  std::vector<double> offsets(layout.num_joints(), kDefaultSurfaceOffsetM);
  for (int c = 0; c < kNumCoreJoints; ++c) {
    const auto& source = layout.core(static_cast<CoreJoint>(c));
    // A midpoint core joint (e.g. COCO's pelvis) has no keypoint of its own.
    if (source.available() && !source.is_midpoint())
      offsets[source.joint_a] = CoreJointRadiusM(static_cast<CoreJoint>(c));
  }
  return offsets;
}

KeypointLifter::KeypointLifter(LiftOptions options, std::vector<double> surface_offsets_m)
    : options_(options), offsets_(std::move(surface_offsets_m)) {
  std::string error;
  if (!options_.IsValid(&error)) throw InvalidArgument("LiftOptions: " + error);
  for (double o : offsets_)
    if (!(o >= 0.0 && o < 1.0)) throw InvalidArgument("surface offsets must be in [0, 1) m");
  const int n = options_.grid_samples_per_axis;
  samples_.reserve(static_cast<std::size_t>(n) * n * 16);
}

KeypointLifter::KeypointLifter(LiftOptions options, const SkeletonLayout& layout)
    : KeypointLifter(options, SurfaceToCentreOffsets(layout)) {
  neighbours_.resize(layout.num_joints());
  for (int j = 0; j < layout.num_joints(); ++j) {
    if (layout.parent(j) >= 0) neighbours_[j].push_back(layout.parent(j));
    for (int c : layout.children(j)) neighbours_[j].push_back(c);
  }
}

int KeypointLifter::GatherSamples(const DepthImage& depth, double u, double v, double radius_px) const {
  samples_.clear();
  const int n = options_.grid_samples_per_axis;
  const double step = n > 1 ? 2.0 * radius_px / (n - 1) : 0.0;
  const double r2 = radius_px * radius_px * (1.0 + 1e-9);
  const float units = static_cast<float>(depth.units_m());
  for (int iy = 0; iy < n; ++iy) {
    const double dy = n > 1 ? -radius_px + iy * step : 0.0;
    const int y = static_cast<int>(std::lround(v + dy));
    if (y < 0 || y >= depth.height()) continue;
    for (int ix = 0; ix < n; ++ix) {
      const double dx = n > 1 ? -radius_px + ix * step : 0.0;
      if (dx * dx + dy * dy > r2) continue;
      const int x = static_cast<int>(std::lround(u + dx));
      if (x < 0 || x >= depth.width()) continue;
      const std::uint16_t raw = depth.raw(x, y);
      if (raw != 0) samples_.push_back(raw * units);
    }
  }
  return static_cast<int>(samples_.size());
}

double KeypointLifter::SelectSurfaceDepth(double body_depth_m, int* cluster_size, bool* background_only) const {
  *cluster_size = 0;
  *background_only = false;
  std::sort(samples_.begin(), samples_.end());
  const int n = static_cast<int>(samples_.size());
  const int min_support = std::max(options_.min_cluster_samples,
                                   static_cast<int>(std::ceil(options_.min_cluster_fraction * n)));
  const double near_limit = body_depth_m - options_.max_in_front_of_body_m;
  const double far_limit = body_depth_m + options_.max_behind_body_m;
  int begin = 0;
  bool any_cluster = false;
  while (begin < n) {
    int end = begin + 1;
    while (end < n) {
      const double z = samples_[end - 1];
      const double gap = options_.cluster_gap_base_m + options_.cluster_gap_per_m2 * z * z;
      if (samples_[end] - samples_[end - 1] > gap) break;
      ++end;
    }
    const int size = end - begin;
    if (size >= min_support) {
      any_cluster = true;
      const double median = samples_[begin + size / 2];
      if (median >= near_limit && median <= far_limit) {
        *cluster_size = size;
        return median;  // front-most qualifying cluster: the body at this keypoint
      }
    }
    begin = end;
  }
  *background_only = any_cluster;
  return 0.0;
}

LiftedKeypoints KeypointLifter::Lift(const DepthImage& depth, const PinholeCamera& camera,
                                     const Keypoints2D& keypoints, LiftSummary* summary) const {
  if (depth.width() != camera.width() || depth.height() != camera.height())
    throw InvalidArgument(fmt::format("KeypointLifter: depth image {}x{} does not match the camera {}x{}",
                                      depth.width(), depth.height(), camera.width(), camera.height()));
  const int joints = keypoints.num_joints();
  if (!offsets_.empty() && static_cast<int>(offsets_.size()) != joints)
    throw InvalidArgument(fmt::format("KeypointLifter: {} keypoints but {} surface offsets", joints,
                                      offsets_.size()));
  LiftedKeypoints out;
  out.points = Eigen::Matrix3Xd::Constant(3, joints, kNaN);
  out.confidences = Eigen::VectorXd::Zero(joints);
  out.surface_depth_m = Eigen::VectorXd::Constant(joints, kNaN);
  out.status.assign(joints, LiftStatus::kNotDetected);
  LiftSummary local;
  local.keypoints = joints;

  // Pass 1: the body's depth, median over keypoints of a small-window median each.
  std::vector<double> window_depths;
  window_depths.reserve(joints);
  std::vector<double> window;
  const int w = options_.body_depth_window_px;
  for (int j = 0; j < joints; ++j) {
    if (!(keypoints.confidences[j] >= options_.min_detector_confidence) || keypoints.confidences[j] <= 0.0) continue;
    const Eigen::Vector2d p = keypoints.pixels.col(j);
    if (!p.allFinite() || !camera.Contains(p)) {
      out.status[j] = LiftStatus::kOutsideImage;
      continue;
    }
    window.clear();
    const int u = static_cast<int>(std::lround(p.x())), v = static_cast<int>(std::lround(p.y()));
    for (int y = std::max(0, v - w); y <= std::min(depth.height() - 1, v + w); ++y)
      for (int x = std::max(0, u - w); x <= std::min(depth.width() - 1, u + w); ++x)
        if (const auto raw = depth.raw(x, y); raw != 0) window.push_back(raw * depth.units_m());
    if (!window.empty()) window_depths.push_back(Median(window));
  }
  if (!window_depths.empty()) out.body_depth_m = Median(window_depths);

  // Pass 2: per keypoint, clustered depth in a disc scaled with the body's distance.
  for (int j = 0; j < joints; ++j) {
    if (!(keypoints.confidences[j] >= options_.min_detector_confidence) || keypoints.confidences[j] <= 0.0) {
      ++local.not_detected;
      continue;
    }
    if (out.status[j] == LiftStatus::kOutsideImage) {
      ++local.outside_image;
      continue;
    }
    if (keypoints.confidences[j] < options_.occluded_below_confidence) {
      out.status[j] = LiftStatus::kOccluded;  // pass 3 may estimate its depth
      continue;
    }
    if (out.body_depth_m <= 0.0) {
      out.status[j] = LiftStatus::kNoDepth;
      ++local.no_depth;
      continue;
    }
    const Eigen::Vector2d p = keypoints.pixels.col(j);
    const double base_radius =
        std::clamp(options_.sample_radius_m * std::max(camera.fx(), camera.fy()) / out.body_depth_m,
                   options_.min_sample_radius_px, options_.max_sample_radius_px);
    double radius = base_radius;
    bool filled = false;
    int valid = GatherSamples(depth, p.x(), p.y(), radius);
    while (valid < options_.min_valid_samples && radius * 2.0 <= base_radius * options_.max_fill_radius_scale + 1e-9) {
      radius *= 2.0;
      filled = true;
      valid = GatherSamples(depth, p.x(), p.y(), radius);
    }
    if (valid < options_.min_valid_samples) {
      out.status[j] = LiftStatus::kNoDepth;
      ++local.no_depth;
      continue;
    }
    int cluster_size = 0;
    bool background_only = false;
    const double surface_z = SelectSurfaceDepth(out.body_depth_m, &cluster_size, &background_only);
    if (cluster_size == 0) {
      out.status[j] = background_only ? LiftStatus::kBackgroundOnly : LiftStatus::kNoDepth;
      ++(background_only ? local.background_only : local.no_depth);
      continue;
    }
    Eigen::Vector3d point = camera.BackProject(p, surface_z);
    if (options_.compensate_surface_offset && !offsets_.empty())
      point += offsets_[j] * point.normalized();  // from the skin to the joint, along the ray
    out.points.col(j) = point;
    out.surface_depth_m[j] = surface_z;
    const double support = std::min(1.0, static_cast<double>(cluster_size) / valid / options_.full_support_fraction);
    out.confidences[j] = keypoints.confidences[j] * support * (filled ? options_.filled_confidence_factor : 1.0);
    out.status[j] = filled ? LiftStatus::kLiftedFilled : LiftStatus::kLifted;
    ++local.lifted;
    local.filled += filled;
  }
  // Pass 3: occluded keypoints at their lifted neighbours' depth (never in front of the
  // occluder). In rounds, each using only the joints settled before it, so chains of
  // occluded joints (a trunk turned away, arms over the hips) are reached from their
  // nearest lifted joint and the result does not depend on joint order.
  const bool estimate = options_.estimate_occluded_depth && static_cast<int>(neighbours_.size()) == joints;
  std::vector<double> neighbour_z;
  std::vector<int> settled_in_round(joints, -1);
  for (int j = 0; j < joints; ++j)
    if (out.status[j] == LiftStatus::kLifted || out.status[j] == LiftStatus::kLiftedFilled) settled_in_round[j] = 0;
  for (int round = 1; estimate; ++round) {
    bool changed = false;
    for (int j = 0; j < joints; ++j) {
      if (out.status[j] != LiftStatus::kOccluded) continue;
      neighbour_z.clear();
      for (int k : neighbours_[j])
        if (settled_in_round[k] >= 0 && settled_in_round[k] < round) neighbour_z.push_back(out.points(2, k));
      if (neighbour_z.empty()) continue;
      const Eigen::Vector2d p = keypoints.pixels.col(j);
      const double offset = offsets_.empty() ? 0.0 : offsets_[j];
      double z = Median(neighbour_z);
      if (out.body_depth_m > 0.0) {
        const double radius =
            std::clamp(options_.sample_radius_m * std::max(camera.fx(), camera.fy()) / out.body_depth_m,
                       options_.min_sample_radius_px, options_.max_sample_radius_px);
        int cluster_size = 0;
        bool background_only = false;
        if (GatherSamples(depth, p.x(), p.y(), radius) >= options_.min_valid_samples) {
          const double occluder_z = SelectSurfaceDepth(out.body_depth_m, &cluster_size, &background_only);
          if (cluster_size > 0) z = std::max(z, occluder_z + offset);
        }
      }
      out.points.col(j) = camera.BackProject(p, z);
      out.confidences[j] = keypoints.confidences[j] * options_.occluded_estimate_confidence_factor;
      out.status[j] = LiftStatus::kOccludedEstimated;
      settled_in_round[j] = round;
      ++local.lifted;
      ++local.occluded_estimated;
      changed = true;
    }
    if (!changed) break;
  }
  for (int j = 0; j < joints; ++j) local.occluded += out.status[j] == LiftStatus::kOccluded;
  if (summary) summary->Add(local);
  return out;
}

WorldLiftedFrame LiftFrameToWorld(const KeypointLifter& lifter, const CameraCalibration& calibration,
                                  const DepthImage& depth, const Keypoints2D& keypoints, LiftSummary* summary) {
  const PinholeCamera& depth_camera = calibration.depth_camera;
  if (depth.width() != depth_camera.width() || depth.height() != depth_camera.height())
    throw InvalidArgument(fmt::format("depth image {}x{}, the depth camera is {}x{}", depth.width(), depth.height(),
                                      depth_camera.width(), depth_camera.height()));
  // Depth looked up at colour-image keypoints must be in the colour camera's geometry.
  const LiftedKeypoints lifted =
      calibration.color_camera
          ? lifter.Lift(RegisterDepthToColor(depth, depth_camera, *calibration.color_camera, calibration.depth_to_color),
                        *calibration.color_camera, keypoints, summary)
          : lifter.Lift(depth, depth_camera, keypoints, summary);
  const RigidTransform world_T_camera = calibration.keypoint_camera_to_world();
  WorldLiftedFrame frame;
  frame.positions = Eigen::Matrix3Xd::Constant(3, lifted.points.cols(), kNaN);
  frame.confidences = lifted.confidences;
  frame.status = lifted.status;
  for (int j = 0; j < lifted.points.cols(); ++j)
    if (lifted.confidences[j] > 0.0) frame.positions.col(j) = world_T_camera * Eigen::Vector3d(lifted.points.col(j));
  return frame;
}

Motion LiftRecording(const Recording& recording, const RecordingLiftOptions& options,
                     RecordingLiftSummary* summary) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("RecordingLiftOptions: " + error);
  const auto start = std::chrono::steady_clock::now();
  const RecordingInfo& info = recording.info();
  const KeypointLifter lifter(options.lift, *info.layout);
  Motion motion(info.layout, info.rate_hz);
  motion.Reserve(recording.num_frames());
  RecordingLiftSummary local;
  Keypoints2D previous;
  for (int f = 0; f < recording.num_frames(); ++f) {
    const Keypoints2D keypoints =
        recording.ReadKeypoints(f, options.person, previous.num_joints() > 0 ? &previous : nullptr);
    if ((keypoints.confidences.array() > 0.0).any()) previous = keypoints;
    const WorldLiftedFrame lifted =
        LiftFrameToWorld(lifter, info.calibration, recording.ReadDepth(f), keypoints, &local.keypoints);
    motion.AppendFrame(lifted.positions, lifted.confidences, f / info.rate_hz);
    local.status.push_back(lifted.status);
  }
  local.frames = recording.num_frames();
  local.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  motion.metadata.source_file = recording.directory().string();
  motion.metadata.source_format = "kinemo-recording";
  for (const char* key : {"subject", "action", "repetition", "label"}) {
    auto it = info.metadata.find(key);
    if (it == info.metadata.end()) continue;
    if (std::string_view(key) == "subject") motion.metadata.subject = it->second;
    if (std::string_view(key) == "action") motion.metadata.action = it->second;
    if (std::string_view(key) == "repetition") motion.metadata.repetition = it->second;
    if (std::string_view(key) == "label") motion.metadata.label = it->second;
  }
  if (summary) *summary = local;
  return motion;
}

}  // namespace kinemo::depth
