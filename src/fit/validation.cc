#include "kinemo/fit/validation.h"

#include <cmath>
#include <random>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::fit {

bool CorruptionOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "CorruptionOptions." + m;
    return false;
  };
  auto fraction = [](double v) { return v >= 0.0 && v <= 1.0; };
  if (!(bone_stretch_sigma >= 0.0 && bone_stretch_sigma < 0.5)) return fail("bone_stretch_sigma must be in [0, 0.5)");
  if (!(noise_sigma_m >= 0.0 && std::isfinite(noise_sigma_m))) return fail("noise_sigma_m must be >= 0");
  if (!fraction(outlier_fraction)) return fail("outlier_fraction must be in [0, 1]");
  if (!fraction(missing_fraction)) return fail("missing_fraction must be in [0, 1]");
  if (!(outlier_min_m >= 0.0 && outlier_max_m >= outlier_min_m && std::isfinite(outlier_max_m)))
    return fail("outlier range must satisfy 0 <= outlier_min_m <= outlier_max_m");
  return true;
}

Motion CorruptMotion(const Motion& clean, const CorruptionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(error);
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const SkeletonLayout& layout = clean.layout();
  Motion out(clean.layout_ptr(), clean.rate_hz());
  out.metadata = clean.metadata;
  out.Reserve(clean.num_frames());
  for (int f = 0; f < clean.num_frames(); ++f) {
    Motion::Frame p = clean.frame(f);
    Eigen::VectorXd c = clean.frame_confidences(f);
    // Stretch: rebuild the tree with scaled bones.
    Motion::Frame stretched = p;
    for (int j : layout.topological_order()) {
      const int parent = layout.parent(j);
      if (parent < 0) continue;
      const double scale = 1.0 + options.bone_stretch_sigma * normal(rng);
      stretched.col(j) = stretched.col(parent) + scale * (p.col(j) - p.col(parent));
    }
    for (int j = 0; j < layout.num_joints(); ++j) {
      Eigen::Vector3d q = stretched.col(j);
      for (int k = 0; k < 3; ++k) q[k] += options.noise_sigma_m * normal(rng);
      if (uniform(rng) < options.outlier_fraction) {
        const Eigen::Vector3d dir = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
        q += dir * (options.outlier_min_m + (options.outlier_max_m - options.outlier_min_m) * uniform(rng));
      }
      if (uniform(rng) < options.missing_fraction) {
        q.setConstant(std::nan(""));
        c[j] = 0.0;
      }
      p.col(j) = q;
    }
    out.AppendFrame(p, c, clean.time_s(f));
  }
  return out;
}

Motion ToH36m17(const Motion& motion) {
  auto h36m = GetLayout("h36m17");
  const SkeletonLayout& layout = motion.layout();
  for (int c = 0; c < kNumCoreJoints; ++c)
    if (!layout.core(static_cast<CoreJoint>(c)).available())
      throw InvalidArgument(fmt::format("h36m17 conversion: layout '{}' has no {} joint",
                                        layout.id(), ToString(static_cast<CoreJoint>(c))));
  using C = CoreJoint;
  // h36m17 order: pelvis right_hip right_knee right_ankle left_hip left_knee left_ankle
  // spine thorax neck_nose head left_shoulder left_elbow left_wrist right_shoulder
  // right_elbow right_wrist; -1 = neck_nose (midpoint of neck and head).
  const int kMid = -1;
  const std::vector<int> source = {
      int(C::kPelvis),       int(C::kRightHip),   int(C::kRightKnee), int(C::kRightAnkle),
      int(C::kLeftHip),      int(C::kLeftKnee),   int(C::kLeftAnkle), int(C::kSpine),
      int(C::kNeck),         kMid,                int(C::kHead),      int(C::kLeftShoulder),
      int(C::kLeftElbow),    int(C::kLeftWrist),  int(C::kRightShoulder), int(C::kRightElbow),
      int(C::kRightWrist)};
  Motion out(h36m, motion.rate_hz());
  out.metadata = motion.metadata;
  out.Reserve(motion.num_frames());
  for (int f = 0; f < motion.num_frames(); ++f) {
    Motion::Frame p = Motion::Frame::Constant(3, 17, std::nan(""));
    Eigen::VectorXd c = Eigen::VectorXd::Zero(17);
    for (int i = 0; i < 17; ++i) {
      std::optional<Eigen::Vector3d> q;
      if (source[i] == kMid) {
        const auto a = motion.CorePosition(f, C::kNeck), b = motion.CorePosition(f, C::kHead);
        if (a && b) q = 0.5 * (*a + *b);
      } else {
        q = motion.CorePosition(f, static_cast<C>(source[i]));
      }
      if (q) {
        p.col(i) = *q;
        c[i] = 1.0;
      }
    }
    out.AppendFrame(p, c, motion.time_s(f));
  }
  return out;
}

double MeanJointError(const Motion& estimate, const Motion& truth, const Motion* only) {
  if (estimate.num_frames() != truth.num_frames() || estimate.num_joints() != truth.num_joints())
    throw InvalidArgument("MeanJointError: motions differ in frames or joints");
  double sum = 0.0;
  long count = 0;
  for (int f = 0; f < truth.num_frames(); ++f)
    for (int j = 0; j < truth.num_joints(); ++j) {
      if (estimate.is_missing(f, j) || truth.is_missing(f, j)) continue;
      if (only && only->is_missing(f, j)) continue;
      sum += (estimate.position(f, j) - truth.position(f, j)).norm();
      ++count;
    }
  return count ? sum / count : std::nan("");
}

double MeanBoneLengthCv(const Motion& motion) {
  const auto stats = ComputeBoneLengthStats(motion);
  double sum = 0.0;
  int count = 0;
  for (const auto& s : stats)
    if (s.samples > 1 && s.mean_m > 1e-3) {
      sum += s.coefficient_of_variation;
      ++count;
    }
  return count ? sum / count : std::nan("");
}

double MeanJointAcceleration(const Motion& motion) {
  const double rate = motion.rate_hz() > 0 ? motion.rate_hz() : motion.EstimatedRateHz();
  double sum = 0.0;
  long count = 0;
  for (int f = 1; f + 1 < motion.num_frames(); ++f)
    for (int j = 0; j < motion.num_joints(); ++j) {
      if (motion.is_missing(f - 1, j) || motion.is_missing(f, j) || motion.is_missing(f + 1, j))
        continue;
      sum += (motion.position(f + 1, j) - 2 * motion.position(f, j) + motion.position(f - 1, j)).norm();
      ++count;
    }
  return count ? sum / count * rate * rate : std::nan("");
}

}  // namespace kinemo::fit
