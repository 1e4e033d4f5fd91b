// Fitting a whole recording: model calibration, the online pass, the batch sweeps, and
// the mapping of the fitted skeleton back into the input layout.
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/fit/fitter.h"

namespace kinemo::fit {
namespace {

constexpr double kRadToDeg = 180.0 / AngleDof::kPi;

bool RootedAtPelvis(const SkeletonLayout& layout) {
  const auto& pelvis = layout.core(CoreJoint::kPelvis);
  return pelvis.available() && !pelvis.is_midpoint() && pelvis.joint_a == layout.root();
}

// The mean of two poses (angles and translation averaged, rotations by the midpoint of
// the geodesic): the smoothness target of a frame between two neighbours.
void MeanPose(const Pose& a, const Pose& b, Pose* out) {
  out->angles = 0.5 * (a.angles + b.angles);
  out->root_translation = 0.5 * (a.root_translation + b.root_translation);
  const Eigen::AngleAxisd half(a.root_rotation.transpose() * b.root_rotation);
  out->root_rotation =
      a.root_rotation * Eigen::AngleAxisd(0.5 * half.angle(), half.axis()).toRotationMatrix();
}

// The core-16 motion of `motion`. Layouts without a spine joint (COCO, OpenPose,
// MediaPipe) get a virtual spine at the midpoint of pelvis and neck (their lumbar bend is
// then not observed and the pose prior holds it). Any other core joint the layout lacks
// makes the core-16 model impossible: InvalidArgument naming it.
Motion CoreMotionForFit(const Motion& motion) {
  Motion core = ToCoreLayout(motion);
  const SkeletonLayout& layout = motion.layout();
  for (int c = 0; c < kNumCoreJoints; ++c) {
    const auto joint = static_cast<CoreJoint>(c);
    if (layout.core(joint).available() || joint == CoreJoint::kSpine) continue;
    throw InvalidArgument(fmt::format(
        "fit: layout '{}' has no {} joint, which the core-16 skeleton model needs", layout.id(),
        ToString(joint)));
  }
  if (!layout.core(CoreJoint::kSpine).available()) {
    const int spine = static_cast<int>(CoreJoint::kSpine);
    const int pelvis = static_cast<int>(CoreJoint::kPelvis);
    const int neck = static_cast<int>(CoreJoint::kNeck);
    for (int f = 0; f < core.num_frames(); ++f)
      if (!core.is_missing(f, pelvis) && !core.is_missing(f, neck))
        core.SetPosition(f, spine, 0.5 * (core.position(f, pelvis) + core.position(f, neck)),
                         std::min(core.confidence(f, pelvis), core.confidence(f, neck)));
  }
  return core;
}

}  // namespace

std::vector<std::string> AngleColumnNames(const KinematicModel& model) {
  std::vector<std::string> names = {"root.yaw", "root.pitch", "root.roll",
                                    "root.tx",  "root.ty",    "root.tz"};
  for (const auto& a : model.angles()) names.push_back(a.name);
  return names;
}

Eigen::VectorXd AngleRow(const KinematicModel& model, const Pose& pose) {
  Eigen::VectorXd row(6 + model.num_angles());
  row.head<3>() = RootYawPitchRoll(pose.root_rotation) * kRadToDeg;
  row.segment<3>(3) = pose.root_translation;
  row.tail(model.num_angles()) = pose.angles * kRadToDeg;
  return row;
}

FitResult FitMotion(const Motion& motion, const FitOptions& options,
                    const std::vector<const DepthObservation*>* depth) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(error);
  if (!motion.layout_ptr() || motion.empty())
    throw InvalidArgument("fit: the motion has no frames");
  if (depth && static_cast<int>(depth->size()) != motion.num_frames())
    throw InvalidArgument(fmt::format("fit: {} depth observations for {} frames", depth->size(),
                                      motion.num_frames()));
  const auto start = std::chrono::steady_clock::now();
  const SkeletonLayout& input_layout = motion.layout();
  bool use_input = false;
  switch (options.skeleton) {
    case ModelSkeleton::kAuto: use_input = RootedAtPelvis(input_layout); break;
    case ModelSkeleton::kInputLayout:
      if (!RootedAtPelvis(input_layout))
        throw InvalidArgument(fmt::format(
            "fit: layout '{}' is rooted at '{}', not at the pelvis; use the core16 skeleton",
            input_layout.id(), input_layout.joint_name(input_layout.root())));
      use_input = true;
      break;
    case ModelSkeleton::kCore16: use_input = false; break;
  }
  const Motion model_motion = use_input ? motion : CoreMotionForFit(motion);
  FitResult result;
  result.model = std::make_shared<const KinematicModel>(
      BuildKinematicModel(model_motion, options.model, &result.model_summary));
  const KinematicModel& model = *result.model;
  const int frames = motion.num_frames();
  const int joints = model.num_joints();

  FrameFitter fitter(result.model, options);
  result.poses.resize(frames);
  result.frames.resize(frames);
  std::vector<Eigen::Matrix3Xd> observed(frames);
  std::vector<Eigen::VectorXd> confidences(frames);
  std::vector<bool> ok(frames, false);
  for (int f = 0; f < frames; ++f) {
    observed[f] = model_motion.frame(f);
    confidences[f] = model_motion.frame_confidences(f);
    FrameObservation obs{&observed[f], &confidences[f], depth ? (*depth)[f] : nullptr};
    const FrameFitSummary& s = fitter.FitNext(obs);
    result.frames[f] = s;
    ok[f] = s.fitted();
    result.poses[f] = fitter.pose();
    if (s.cold_start) ++result.cold_starts;
  }
  // Batch: block coordinate descent on the whole-recording energy sum_f E_f + w_S sum_f
  // |x_f - x_{f-1}|^2: each frame re-solved with both neighbours as smoothness target
  // (k neighbours at weight w_S equal one target, their mean, at weight k w_S), sweeping
  // forward and backward alternately.
  if (options.mode == FitMode::kBatch && frames > 1) {
    const auto batch_start = std::chrono::steady_clock::now();
    Pose target = model.RestPose();
    for (int sweep = 0; sweep < options.batch_sweeps; ++sweep) {
      for (int k = 0; k < frames; ++k) {
        const int f = sweep % 2 == 0 ? k : frames - 1 - k;
        if (!ok[f]) continue;
        const bool has_prev = f > 0 && ok[f - 1];
        const bool has_next = f + 1 < frames && ok[f + 1];
        double scale = 0.0;
        if (has_prev && has_next) {
          MeanPose(result.poses[f - 1], result.poses[f + 1], &target);
          scale = 2.0;
        } else if (has_prev || has_next) {
          target = result.poses[has_prev ? f - 1 : f + 1];
          scale = 1.0;
        }
        FrameObservation obs{&observed[f], &confidences[f], depth ? (*depth)[f] : nullptr};
        const FrameFitSummary& s =
            fitter.FitFrom(result.poses[f], obs, scale > 0 ? &target : nullptr, scale);
        if (!s.fitted()) continue;
        result.poses[f] = fitter.pose();
        FrameFitSummary& record = result.frames[f];
        const int iterations = record.iterations + s.iterations;
        const bool cold = record.cold_start, lost = record.tracking_lost;
        const double time = record.time_s + s.time_s;
        record = s;
        record.iterations = iterations;
        record.cold_start = cold;
        record.tracking_lost = lost;
        record.time_s = time;
      }
    }
    result.batch_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - batch_start).count();
  }

  // Back into the input layout.
  Motion fitted(motion.layout_ptr(), motion.rate_hz());
  fitted.metadata = motion.metadata;
  fitted.Reserve(frames);
  const int input_joints = input_layout.num_joints();
  // Input joint -> model joint (or -1), and nearest modelled ancestor for the others.
  std::vector<int> model_of(input_joints, -1), anchor(input_joints, -1);
  for (int i = 0; i < input_joints; ++i) {
    if (use_input) {
      model_of[i] = i;
      continue;
    }
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const auto& src = input_layout.core(static_cast<CoreJoint>(c));
      if (src.available() && !src.is_midpoint() && src.joint_a == i) model_of[i] = c;
    }
  }
  for (int i = 0; i < input_joints; ++i)
    for (int a = input_layout.parent(i); a >= 0 && model_of[i] < 0; a = input_layout.parent(a))
      if (model_of[a] >= 0) {
        anchor[i] = a;
        break;
      }
  FkResult fk;
  double error_sum = 0.0;
  int error_count = 0;
  for (int f = 0; f < frames; ++f) {
    Motion::Frame out = Motion::Frame::Constant(3, input_joints, std::nan(""));
    Eigen::VectorXd conf = Eigen::VectorXd::Zero(input_joints);
    if (ok[f]) {
      ForwardKinematics(model, result.poses[f], &fk);
      for (int i = 0; i < input_joints; ++i) {
        if (model_of[i] >= 0) {
          out.col(i) = fk.position[model_of[i]];
          conf[i] = 1.0;
          if (!motion.is_missing(f, i)) {
            error_sum += (fk.position[model_of[i]] - motion.position(f, i)).norm();
            ++error_count;
          }
        } else if (anchor[i] >= 0 && !motion.is_missing(f, i) && !motion.is_missing(f, anchor[i])) {
          out.col(i) = motion.position(f, i) - motion.position(f, anchor[i]) +
                       fk.position[model_of[anchor[i]]];
          conf[i] = motion.confidence(f, i);
        }
      }
    } else {
      ++result.failed_frames;
    }
    fitted.AppendFrame(out, conf, motion.time_s(f));
  }
  (void)joints;
  result.fitted = std::move(fitted);
  result.mpjpe_to_input_m = error_count ? error_sum / error_count : 0.0;
  result.total_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace kinemo::fit
