// Joint-angle features (METHOD.md step 4, paper eqs. 11-12, and anatomical angles in body
// planes), computed from any layout through the common 16-joint core (CoreJoint), so that
// body size and position drop out.
//
// Angles are defined by name so that action specs (actions/*.json) can list them; the
// catalogue is AngleCatalogue(). Conventions (docs/CONVENTIONS.md): degrees at this edge,
// +Y up. Trunk frame per frame: `up` = pelvis -> neck, `right` = left -> right shoulder
// (thorax) or left -> right hip (pelvis) made orthogonal to `up`, `forward` = up x right.
//
// Missing data: an angle is missing (NaN, confidence 0) in a frame where any joint it needs
// is missing or below `min_confidence` - never a number computed from a guessed joint.
// Undefined at a pose: an upper-arm angle measured in a body plane (shoulder flexion, the
// plane of elevation) is NaN while the arm's projection onto that plane is shorter than
// half the arm, with the joints' confidence kept (> 0), so callers can tell "not seen"
// from "seen, but the angle means nothing here" (eval fills such frames from their
// neighbours, the live session holds the last value).
// Planar angles (atan2) are unwrapped over time, so a series never jumps by 360 deg; an
// angle with a declared branch (AngleInfo::branch_low_deg) restarts on that branch after
// every gap instead of being carried across it.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/layout.h"
#include "kinemo/core/motion.h"

namespace kinemo::eval {

// Joint-angle time series: one row per frame, one column per named angle.
struct AngleSeries {
  std::vector<std::string> names;
  Eigen::MatrixXd degrees;     // frames x angles, NaN = missing or undefined at the pose
  // frames x angles: min confidence of the joints used; 0 = missing. NaN degrees with a
  // confidence > 0 = undefined at this pose (the joints were seen).
  Eigen::MatrixXd confidence;
  std::vector<double> times_s;
  double rate_hz = 0.0;

  int num_frames() const { return static_cast<int>(degrees.rows()); }
  int num_angles() const { return static_cast<int>(degrees.cols()); }
  // Column of `name`, or -1.
  int IndexOf(std::string_view name) const;
};

struct AngleInfo {
  std::string name;         // e.g. "left_shoulder_abduction"
  std::string description;  // what 0 and positive mean
  std::vector<CoreJoint> joints;  // core joints it needs
  // Planar angles whose 360-deg seam lies outside the joint's anatomical range: every run
  // of present frames (the whole series, or the part after a gap) starts in
  // (branch_low_deg, branch_low_deg + 360] and is unwrapped within the run. Without one,
  // a series is unwrapped across gaps and its median put in (-180, 180].
  std::optional<double> branch_low_deg;
};

// Every named angle, in a stable order:
//   {left,right}_elbow_flexion      180 - angle at the elbow (eq. 11); 0 = straight arm
//   {left,right}_shoulder_elevation angle between upper arm and trunk-down (eq. 12); 0 = arm
//                                   hanging, 90 = horizontal, 180 = overhead
//   {left,right}_shoulder_abduction upper arm in the thorax frontal plane; + = outward
//   {left,right}_shoulder_flexion   upper arm in the thorax sagittal plane; + = forward;
//                                   undefined while the arm is within 30 deg of the
//                                   trunk's left-right axis; branch (-90, 270]
//   {left,right}_hip_flexion        thigh in the pelvis sagittal plane; + = forward
//   {left,right}_hip_abduction      thigh in the pelvis frontal plane; + = outward
//   {left,right}_knee_flexion       180 - angle at the knee; 0 = straight leg
//   trunk_flexion                   trunk vs world vertical in the pelvis sagittal plane; + = forward lean
//   trunk_lateral_lean              trunk vs world vertical in the pelvis frontal plane; + = to the right
//   trunk_rotation                  shoulder line vs hip line about the trunk axis
//   neck_flexion                    neck->head vs trunk up in the sagittal plane; + = forward
//   {left,right}_shoulder_plane_of_elevation  raised upper arm's direction in the thorax
//                                   transverse plane; 0 = sideways, +90 = forward; undefined
//                                   below 30 deg of elevation
// Also accepted: "angle:<a>,<b>,<c>" with core joint names = the angle at b between a and c.
const std::vector<AngleInfo>& AngleCatalogue();
// Names of AngleCatalogue() in order.
std::vector<std::string> AngleCatalogueNames();
// True when `name` is a catalogue angle or a valid "angle:a,b,c".
bool IsKnownAngle(std::string_view name);

// The angle that `name` becomes when the body is mirrored left <-> right: left_X <-> right_X
// (every sided catalogue angle is measured outward/forward on its own side, so the pair
// maps onto each other), and `*sign` = -1 for the signed lateral trunk angles
// (trunk_lateral_lean, trunk_rotation), +1 otherwise. Any other name maps to itself.
std::string MirrorAngleName(std::string_view name, double* sign);

struct AngleFeatureOptions {
  // Joints with a confidence below this are treated as missing. Kinect reports 0.5 for
  // "inferred" joints; 0.3 keeps them while dropping joints a 2D detector barely saw.
  double min_confidence = 0.3;
  // Bones shorter than this (metres) make an angle undefined (coincident joints).
  double min_bone_length_m = 0.01;

  bool IsValid(std::string* error) const;
};

// The named angles of every frame of `motion` (any layout with the needed core joints).
// Throws InvalidArgument for an unknown angle name, naming it and listing the catalogue,
// and when the layout does not provide a joint an angle needs.
AngleSeries ComputeAngles(const Motion& motion, const std::vector<std::string>& names,
                          const AngleFeatureOptions& options = {});

// The angle at `b` between the rays b->a and b->c in degrees (paper eqs. 11-12), or
// nullopt when a ray is shorter than `min_length`.
std::optional<double> AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c, double min_length = 1e-9);

// Removes 360-degree jumps between consecutive present samples of each column (in place),
// then shifts each column by a multiple of 360 so its median lies in (-180, 180].
void UnwrapDegrees(Eigen::MatrixXd* degrees);

}  // namespace kinemo::eval
