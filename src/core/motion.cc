#include "kinemo/core/motion.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

Motion::Motion(LayoutPtr layout, double rate_hz) : layout_(std::move(layout)) {
  if (!layout_) throw InvalidArgument("motion: null skeleton layout");
  set_rate_hz(rate_hz);
}

void Motion::set_rate_hz(double rate_hz) {
  if (!std::isfinite(rate_hz) || rate_hz < 0.0)
    throw InvalidArgument(fmt::format("motion: frame rate must be finite and >= 0, got {}", rate_hz));
  rate_hz_ = rate_hz;
}

double Motion::EstimatedRateHz() const {
  if (rate_hz_ > 0.0) return rate_hz_;
  if (num_frames() < 2) return 0.0;
  const double span = times_.back() - times_.front();
  return span > 0.0 ? (num_frames() - 1) / span : 0.0;
}

double Motion::duration_s() const {
  if (times_.empty()) return 0.0;
  const double rate = EstimatedRateHz();
  // The last frame lasts one period, so N frames at R Hz last N / R seconds.
  return times_.back() - times_.front() + (rate > 0.0 ? 1.0 / rate : 0.0);
}

void Motion::Reserve(int num_frames) {
  if (num_frames <= 0) return;
  positions_.reserve(static_cast<std::size_t>(num_frames) * num_joints() * 3);
  confidences_.reserve(static_cast<std::size_t>(num_frames) * num_joints());
  times_.reserve(num_frames);
}

void Motion::AppendFrame(const Frame& positions, const Eigen::VectorXd& confidences,
                         double time_s) {
  if (!layout_) throw InvalidArgument("motion: AppendFrame on a motion without a layout");
  const int n = num_joints();
  if (positions.cols() != n)
    throw InvalidArgument(fmt::format("motion: frame has {} joints, layout '{}' has {}",
                                      positions.cols(), layout_->id(), n));
  if (confidences.size() != 0 && confidences.size() != n)
    throw InvalidArgument(
        fmt::format("motion: frame has {} confidences for {} joints", confidences.size(), n));
  if (time_s < 0.0) {
    if (times_.empty()) time_s = 0.0;
    else time_s = times_.back() + (rate_hz_ > 0.0 ? 1.0 / rate_hz_ : 1.0);
  }
  if (!std::isfinite(time_s))
    throw InvalidArgument(fmt::format("motion: frame {} has a non-finite time", num_frames()));
  if (!times_.empty() && time_s < times_.back())
    throw InvalidArgument(fmt::format("motion: frame {} time {} s is before the previous frame's {} s",
                                      num_frames(), time_s, times_.back()));
  for (int j = 0; j < n; ++j) {
    double c = confidences.size() ? confidences[j] : 1.0;
    const bool finite = positions.col(j).allFinite();
    if (!std::isfinite(c)) c = 0.0;
    c = std::clamp(c, 0.0, 1.0);
    if (!finite || c <= 0.0) {
      positions_.insert(positions_.end(), {kNaN, kNaN, kNaN});
      confidences_.push_back(0.0);
    } else {
      positions_.insert(positions_.end(), {positions(0, j), positions(1, j), positions(2, j)});
      confidences_.push_back(c);
    }
  }
  times_.push_back(time_s);
}

int Motion::Offset(int frame, int joint) const {
  KINEMO_CHECK_MSG(frame >= 0 && frame < num_frames(), fmt::format("frame {}", frame));
  KINEMO_CHECK_MSG(joint >= 0 && joint < num_joints(), fmt::format("joint {}", joint));
  return frame * num_joints() + joint;
}

Eigen::Vector3d Motion::position(int frame, int joint) const {
  const int o = Offset(frame, joint);
  return {positions_[3 * o], positions_[3 * o + 1], positions_[3 * o + 2]};
}

double Motion::confidence(int frame, int joint) const { return confidences_[Offset(frame, joint)]; }

double Motion::time_s(int frame) const {
  KINEMO_CHECK(frame >= 0 && frame < num_frames());
  return times_[frame];
}

Eigen::Map<const Motion::Frame> Motion::frame(int frame) const {
  KINEMO_CHECK(frame >= 0 && frame < num_frames());
  return Eigen::Map<const Frame>(positions_.data() + 3 * frame * num_joints(), 3, num_joints());
}

Eigen::Map<const Eigen::VectorXd> Motion::frame_confidences(int frame) const {
  KINEMO_CHECK(frame >= 0 && frame < num_frames());
  return Eigen::Map<const Eigen::VectorXd>(confidences_.data() + frame * num_joints(),
                                           num_joints());
}

void Motion::SetPosition(int frame, int joint, const Eigen::Vector3d& position, double confidence) {
  const int o = Offset(frame, joint);
  if (!position.allFinite() || !std::isfinite(confidence) || confidence <= 0.0) {
    SetMissing(frame, joint);
    return;
  }
  positions_[3 * o] = position.x();
  positions_[3 * o + 1] = position.y();
  positions_[3 * o + 2] = position.z();
  confidences_[o] = std::min(confidence, 1.0);
}

void Motion::SetMissing(int frame, int joint) {
  const int o = Offset(frame, joint);
  positions_[3 * o] = positions_[3 * o + 1] = positions_[3 * o + 2] = kNaN;
  confidences_[o] = 0.0;
}

void Motion::SetTime(int frame, double time_s) {
  KINEMO_CHECK(frame >= 0 && frame < num_frames());
  if (!std::isfinite(time_s)) throw InvalidArgument("motion: non-finite frame time");
  times_[frame] = time_s;
}

std::optional<Eigen::Vector3d> Motion::CorePosition(int frame, CoreJoint joint) const {
  const CoreJointSource& s = layout_->core(joint);
  if (!s.available() || is_missing(frame, s.joint_a)) return std::nullopt;
  if (!s.is_midpoint()) return position(frame, s.joint_a);
  if (is_missing(frame, s.joint_b)) return std::nullopt;
  return 0.5 * (position(frame, s.joint_a) + position(frame, s.joint_b));
}

int Motion::CountMissing() const {
  int count = 0;
  for (double c : confidences_) count += c <= 0.0;
  return count;
}

std::vector<int> Motion::MissingPerJoint() const {
  std::vector<int> counts(num_joints(), 0);
  for (int f = 0; f < num_frames(); ++f)
    for (int j = 0; j < num_joints(); ++j) counts[j] += is_missing(f, j);
  return counts;
}

Motion Motion::Slice(int begin, int end) const {
  if (begin < 0 || end > num_frames() || begin > end)
    throw InvalidArgument(fmt::format("motion: slice [{}, {}) outside [0, {})", begin, end,
                                      num_frames()));
  Motion out(layout_, rate_hz_);
  out.metadata = metadata;
  if (static_cast<int>(metadata.frame_labels.size()) == num_frames())
    out.metadata.frame_labels.assign(metadata.frame_labels.begin() + begin,
                                     metadata.frame_labels.begin() + end);
  else
    out.metadata.frame_labels.clear();
  out.Reserve(end - begin);
  for (int f = begin; f < end; ++f)
    out.AppendFrame(frame(f), frame_confidences(f), times_[f]);
  return out;
}

Motion ToCoreLayout(const Motion& motion) {
  Motion out(CoreLayout(), motion.rate_hz());
  out.metadata = motion.metadata;
  out.Reserve(motion.num_frames());
  Motion::Frame positions(3, kNumCoreJoints);
  Eigen::VectorXd confidences(kNumCoreJoints);
  for (int f = 0; f < motion.num_frames(); ++f) {
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto joint = static_cast<CoreJoint>(c);
      const auto p = motion.CorePosition(f, joint);
      const CoreJointSource& s = motion.layout().core(joint);
      if (p) {
        positions.col(c) = *p;
        confidences[c] = s.is_midpoint()
                             ? std::min(motion.confidence(f, s.joint_a), motion.confidence(f, s.joint_b))
                             : motion.confidence(f, s.joint_a);
      } else {
        positions.col(c).setConstant(kNaN);
        confidences[c] = 0.0;
      }
    }
    out.AppendFrame(positions, confidences, motion.time_s(f));
  }
  return out;
}

std::vector<BoneLengthStats> ComputeBoneLengthStats(const Motion& motion) {
  std::vector<BoneLengthStats> stats;
  if (motion.num_joints() == 0) return stats;
  for (const Bone& bone : motion.layout().bones()) {
    BoneLengthStats s;
    s.bone = bone;
    double sum = 0.0, sum_sq = 0.0;
    for (int f = 0; f < motion.num_frames(); ++f) {
      if (motion.is_missing(f, bone.parent) || motion.is_missing(f, bone.child)) continue;
      const double length = (motion.position(f, bone.child) - motion.position(f, bone.parent)).norm();
      sum += length;
      sum_sq += length * length;
      ++s.samples;
    }
    if (s.samples > 0) {
      s.mean_m = sum / s.samples;
      const double variance = std::max(0.0, sum_sq / s.samples - s.mean_m * s.mean_m);
      s.coefficient_of_variation = s.mean_m > 0.0 ? std::sqrt(variance) / s.mean_m : 0.0;
    }
    stats.push_back(s);
  }
  return stats;
}

}  // namespace kinemo
