// Motion: a sequence of frames of 3D joint positions of one skeleton layout.
//
// Units and axes (docs/CONVENTIONS.md): metres, right-handed, +Y up. Readers convert.
// A missing joint is explicit: confidence 0 and position NaN. Visible joints have a
// confidence in (0, 1] and finite positions.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/layout.h"

namespace kinemo {

struct MotionMetadata {
  std::string subject;      // e.g. "s01"
  std::string action;       // e.g. "m01" or "squat"
  std::string repetition;   // e.g. "e03"
  std::string label;        // "correct", "incorrect", or empty when unknown
  std::string source_file;  // where the motion was read from
  std::string source_format;
  std::map<std::string, std::string> extra;  // anything else a format carries
  // Per-frame annotations carried by the file (e.g. the MediaPipe CSV's "label" column:
  // correct/error codes or movement phases). Empty, or exactly one entry per frame;
  // Motion::Slice cuts it along with the frames.
  std::vector<std::string> frame_labels;
};

class Motion {
 public:
  using Frame = Eigen::Matrix3Xd;  // 3 x num_joints, one column per joint

  Motion() = default;
  // An empty motion of `layout`; `rate_hz` > 0 is the nominal frame rate, 0 if unknown.
  explicit Motion(LayoutPtr layout, double rate_hz = 0.0);

  const SkeletonLayout& layout() const { return *layout_; }
  const LayoutPtr& layout_ptr() const { return layout_; }
  int num_frames() const { return static_cast<int>(times_.size()); }
  int num_joints() const { return layout_ ? layout_->num_joints() : 0; }
  bool empty() const { return times_.empty(); }

  // Nominal rate; when 0, EstimatedRateHz() derives one from the frame times.
  double rate_hz() const { return rate_hz_; }
  void set_rate_hz(double rate_hz);
  double EstimatedRateHz() const;
  double duration_s() const;

  // Appends a frame. `positions` is 3 x num_joints; `confidences` num_joints values in
  // [0, 1] (empty = all 1). Joints with a non-finite position or confidence 0 are stored
  // as missing. `time_s` < 0 means "previous + 1/rate" (or the frame index when no rate).
  // Throws InvalidArgument on wrong sizes or a time that goes backwards.
  void AppendFrame(const Frame& positions, const Eigen::VectorXd& confidences = {},
                   double time_s = -1.0);
  void Reserve(int num_frames);

  // Access; frame and joint indices are checked.
  Eigen::Vector3d position(int frame, int joint) const;
  double confidence(int frame, int joint) const;
  bool is_missing(int frame, int joint) const { return confidence(frame, joint) <= 0.0; }
  double time_s(int frame) const;
  const std::vector<double>& times() const { return times_; }
  // 3 x num_joints view of one frame.
  Eigen::Map<const Frame> frame(int frame) const;
  Eigen::Map<const Eigen::VectorXd> frame_confidences(int frame) const;

  void SetPosition(int frame, int joint, const Eigen::Vector3d& position, double confidence = 1.0);
  void SetMissing(int frame, int joint);
  void SetTime(int frame, double time_s);

  // The position of a core joint (midpoints computed), or nullopt when not provided by
  // the layout or missing in this frame.
  std::optional<Eigen::Vector3d> CorePosition(int frame, CoreJoint joint) const;

  // Number of missing (frame, joint) entries, and per joint.
  int CountMissing() const;
  std::vector<int> MissingPerJoint() const;

  // Frames [begin, end) as a new motion with the same layout and metadata.
  Motion Slice(int begin, int end) const;

  MotionMetadata metadata;

 private:
  int Offset(int frame, int joint) const;

  LayoutPtr layout_;
  double rate_hz_ = 0.0;
  std::vector<double> positions_;    // frame-major, 3 per joint
  std::vector<double> confidences_;  // frame-major
  std::vector<double> times_;
};

// Converts a motion to the core16 layout (midpoints where the layout has no such joint);
// core joints the source layout lacks are missing in every frame.
Motion ToCoreLayout(const Motion& motion);

// Per-bone length statistics over frames where both ends are visible.
struct BoneLengthStats {
  Bone bone;
  double mean_m = 0.0;
  double coefficient_of_variation = 0.0;  // std / mean; 0 for a rigid bone
  int samples = 0;
};
std::vector<BoneLengthStats> ComputeBoneLengthStats(const Motion& motion);

}  // namespace kinemo
