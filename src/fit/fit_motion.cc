// Fitting a whole recording: model calibration, the online pass, the batch sweeps, and
// the mapping of the fitted skeleton back into the input layout.
#include <algorithm>
#include <chrono>
#include <cmath>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/fit/fitter.h"

#include "bone_lengths_internal.h"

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

// Bone lengths re-estimated against a fit (FitOptions::bone_length_refinements): per
// bone, the median over confident frames of the observed bone vector projected on the
// fitted bone direction, then left/right averaging as in BuildKinematicModel. Why: the
// length of a noisy bone vector is biased upwards, E|b + n| ~ |b| + s^2/|b| for noise of
// variance s^2 per axis (2 x 2 cm noise at both ends: +8 mm on a 10 cm bone), while its
// projection on the true direction is not; the fitted direction stands in for the true
// one (its own error shortens the projections a little: -0.9 mm against +1.4 mm for the
// plain median in the test BoneLengthRefinementRemovesTheNoiseBiasOfTheLengths). Outlier
// joints (20-50 cm) only lengthen bones, which shifts a plain median too; both estimates
// are medians, so both are robust to a few percent of them. Rest directions are kept.
KinematicModel RefineBoneLengths(const KinematicModel& model, const std::vector<Pose>& poses,
                                 const std::vector<bool>& ok, const Motion& motion,
                                 const ModelOptions& options) {
  const SkeletonLayout& layout = model.layout();
  const int n = model.num_joints();
  std::vector<std::vector<double>> samples(n);
  auto confident = [&](int f, int j) {
    return motion.confidence(f, j) >= options.min_confidence && !motion.is_missing(f, j);
  };
  FkResult fk;
  for (int f = 0; f < motion.num_frames(); ++f) {
    if (!ok[f]) continue;
    ForwardKinematics(model, poses[f], &fk);
    for (const Bone& b : layout.bones()) {
      if (!confident(f, b.parent) || !confident(f, b.child)) continue;
      const Eigen::Vector3d fitted = fk.position[b.child] - fk.position[b.parent];
      if (fitted.norm() <= 0) continue;
      samples[b.child].push_back(
          (motion.position(f, b.child) - motion.position(f, b.parent)).dot(fitted.normalized()));
    }
  }
  std::vector<double> lengths(n, 0.0);
  std::vector<Eigen::Vector3d> directions(n, Eigen::Vector3d::Zero());
  for (int j = 0; j < n; ++j) {
    const ModelJoint& mj = model.joint(j);
    if (mj.parent < 0) continue;
    lengths[j] = mj.bone_length_m;
    directions[j] = mj.offset / mj.bone_length_m;
    auto& s = samples[j];
    if (s.empty()) continue;
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    // A projection median at or below zero means the fit is not trustworthy for this
    // bone: keep the first estimate.
    if (s[s.size() / 2] > 0) lengths[j] = s[s.size() / 2];
  }
  if (options.symmetric_bone_lengths) {
    lengths = internal::AverageMirroredBoneLengths(layout, lengths);
  }
  return KinematicModel(model.layout_ptr(), lengths, directions);
}

// The joint batch solve (BatchSolver::kJointLm): minimises
//   E = sum_f E_data,f(x_f) + 1/2 sum_f |D(x_{f-1}, x_f)|^2_Wv
//       + 1/2 sum_f |D(x_f, x_{f+1}) - D(x_{f-1}, x_f)|^2_Wa
// over all frames' poses at once, D the tangent difference of two poses in solver-DoF
// order (translation, root rotation vector as the Y-X-Z local increments, angles), Wv the
// velocity weights of the online E_S (smoothness_weight, translation_smoothness_weight)
// and Wa the acceleration weights. Velocity terms link frames f-1 and f when both were
// fitted; acceleration terms need three consecutive fitted frames.
class JointBatchSolver {
 public:
  JointBatchSolver(const KinematicModel& model, const FitOptions& options, FrameFitter* fitter,
                   const std::vector<FrameObservation>& observations, const std::vector<bool>& ok)
      : model_(model), options_(options), fitter_(*fitter), obs_(observations), n_(model.num_dofs()) {
    const int frames = static_cast<int>(ok.size());
    block_.assign(frames, -1);
    for (int f = 0; f < frames; ++f)
      if (ok[f]) {
        block_[f] = static_cast<int>(frame_of_block_.size());
        frame_of_block_.push_back(f);
      }
    wv_.resize(n_);
    wa_.resize(n_);
    wv_.setConstant(options.smoothness_weight);
    wa_.setConstant(options.acceleration_weight);
    wv_.head<3>().setConstant(options.translation_smoothness_weight);
    wa_.head<3>().setConstant(options.translation_acceleration_weight);
  }

  // The IK loss of the data terms: > 0 Tukey's biweight of that scale, 0 the fit's
  // ik_loss (FitOptions::batch_redescending_scale_m).
  void set_tukey_scale(double tukey_m) { tukey_m_ = tukey_m; }

  // Refines `poses` (the online fit) in place; fills the batch fields of `result`.
  void Solve(std::vector<Pose>* poses, FitResult* result) {
    const int blocks = static_cast<int>(frame_of_block_.size());
    result->batch_message = "no frames to refine";
    if (blocks == 0 || options_.batch_max_iterations == 0) return;
    const long size = static_cast<long>(blocks) * n_;
    Eigen::VectorXd g(size), delta(size), diagonal(size);
    Eigen::SparseMatrix<double> h(size, size), a(size, size);
    std::vector<Pose> trial = *poses;
    double cost = Assemble(*poses, &h, &g);
    result->batch_initial_cost = cost;
    result->batch_final_cost = cost;
    if (!std::isfinite(cost)) {
      result->batch_message = "energy is not finite after the online pass";
      return;
    }
    constexpr double kMinDiagonal = 1e-6;  // as the per-frame LM (Ceres min_lm_diagonal)
    constexpr double kMinGainRatio = 1e-3;
    constexpr double kMaxDamping = 1e32;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> ldlt;
    bool analysed = false;
    diagonal = h.diagonal();
    double mu = options_.initial_damping * std::max(diagonal.maxCoeff(), kMinDiagonal);
    double nu = 2.0;
    result->batch_message = "reached batch_max_iterations";
    for (int it = 0; it < options_.batch_max_iterations; ++it) {
      ++result->batch_iterations;
      a = h;
      for (long d = 0; d < size; ++d) a.coeffRef(d, d) += mu * std::max(diagonal[d], kMinDiagonal);
      if (!analysed) {
        ldlt.analyzePattern(a);
        analysed = true;
      }
      ldlt.factorize(a);
      if (ldlt.info() != Eigen::Success) {
        mu *= nu;
        nu *= 2;
        if (mu > kMaxDamping) {
          result->batch_message = "damped normal equations not positive definite";
          break;
        }
        continue;
      }
      delta = ldlt.solve(-g);
      if (!delta.allFinite()) {
        result->batch_message = "step is not finite";
        break;
      }
      if (delta.lpNorm<Eigen::Infinity>() <= options_.parameter_tolerance) {
        result->batch_message = "step below parameter_tolerance";
        break;
      }
      for (int b = 0; b < blocks; ++b) {
        const int f = frame_of_block_[b];
        trial[f] = (*poses)[f];
        ApplyIncrement(model_, delta.data() + static_cast<long>(b) * n_, &trial[f]);
        const Eigen::Quaterniond q(trial[f].root_rotation);
        trial[f].root_rotation = q.normalized().toRotationMatrix();
      }
      const double trial_cost = Cost(trial);
      const double predicted =
          -delta.dot(g) - 0.5 * delta.dot(h.selfadjointView<Eigen::Lower>() * delta);
      const double gain = predicted > 0 ? (cost - trial_cost) / predicted : -1.0;
      if (std::isfinite(trial_cost) && gain > kMinGainRatio) {
        const double decrease = cost - trial_cost;
        for (int f : frame_of_block_) std::swap((*poses)[f], trial[f]);
        cost = trial_cost;
        mu *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * gain - 1.0, 3));
        nu = 2.0;
        if (decrease <= options_.batch_function_tolerance * cost) {
          result->batch_message = "energy decrease below batch_function_tolerance";
          break;
        }
        Assemble(*poses, &h, &g);
        diagonal = h.diagonal();
      } else {
        mu *= nu;
        nu *= 2;
        if (mu > kMaxDamping) {
          result->batch_message = "no acceptable step";
          break;
        }
      }
    }
    result->batch_final_cost = cost;
  }

 private:
  // Tangent difference D(x_a, x_b) in solver-DoF order (see the class comment).
  void Difference(const Pose& a, const Pose& b, Eigen::VectorXd* d) const {
    d->resize(n_);
    d->head<3>() = b.root_translation - a.root_translation;
    const Eigen::AngleAxisd rel(a.root_rotation.transpose() * b.root_rotation);
    const Eigen::Vector3d phi = rel.angle() * rel.axis();
    // DoF 3 turns about local Y, 4 about X, 5 about Z (ApplyIncrement).
    (*d)[3] = phi.y();
    (*d)[4] = phi.x();
    (*d)[5] = phi.z();
    d->tail(n_ - 6) = b.angles - a.angles;
  }

  bool Linked(int f) const { return f > 0 && block_[f] >= 0 && block_[f - 1] >= 0; }

  double SmoothnessCost(const std::vector<Pose>& poses) const {
    const int frames = static_cast<int>(block_.size());
    double sum = 0.0;
    Eigen::VectorXd d0, d1;
    for (int f = 1; f < frames; ++f) {
      if (!Linked(f)) continue;
      Difference(poses[f - 1], poses[f], &d1);
      sum += d1.cwiseAbs2().dot(wv_);
      if (f + 1 < frames && Linked(f + 1) && wa_.maxCoeff() > 0) {
        Difference(poses[f], poses[f + 1], &d0);
        sum += (d0 - d1).cwiseAbs2().dot(wa_);
      }
    }
    return 0.5 * sum;
  }

  double Cost(const std::vector<Pose>& poses) {
    double sum = SmoothnessCost(poses);
    for (int f : frame_of_block_)
      sum += fitter_.DataTerms(poses[f], obs_[f], nullptr, nullptr, nullptr, tukey_m_);
    return sum;
  }

  // Gauss-Newton system of E at `poses` (lower triangle of h); returns E. The tangent
  // difference is linearised as D + delta_b - delta_a (exact for translation and angles;
  // for the root rotation to first order in the inter-frame rotation, which at 30 Hz is a
  // few degrees: the step is then slightly off the Gauss-Newton one, and the gain-ratio
  // test of LM, evaluated on the exact energy, keeps the iteration descending).
  double Assemble(const std::vector<Pose>& poses, Eigen::SparseMatrix<double>* h,
                  Eigen::VectorXd* g) {
    const int frames = static_cast<int>(block_.size());
    triplets_.clear();
    g->setZero();
    double cost = SmoothnessCost(poses);
    for (int f : frame_of_block_) {
      cost += fitter_.DataTerms(poses[f], obs_[f], &hf_, &gf_, nullptr, tukey_m_);
      const long o = static_cast<long>(block_[f]) * n_;
      g->segment(o, n_) += gf_;
      for (int c = 0; c < n_; ++c)
        for (int r = c; r < n_; ++r) triplets_.emplace_back(o + r, o + c, hf_(r, c));
    }
    // Adds w c_i c_j to block (i, j) (diagonal within the block) for the lower triangle.
    auto couple = [&](int bi, int bj, const Eigen::VectorXd& w, double c) {
      const long oi = static_cast<long>(bi) * n_, oj = static_cast<long>(bj) * n_;
      for (int d = 0; d < n_; ++d) triplets_.emplace_back(oi + d, oj + d, c * w[d]);
    };
    Eigen::VectorXd d0, d1;
    const bool acceleration = wa_.maxCoeff() > 0;
    for (int f = 1; f < frames; ++f) {
      if (!Linked(f)) continue;
      const int p = block_[f - 1], q = block_[f];
      Difference(poses[f - 1], poses[f], &d1);
      // r = d1 + delta_q - delta_p.
      const Eigen::VectorXd wr = wv_.cwiseProduct(d1);
      g->segment(static_cast<long>(q) * n_, n_) += wr;
      g->segment(static_cast<long>(p) * n_, n_) -= wr;
      couple(q, q, wv_, 1.0);
      couple(p, p, wv_, 1.0);
      couple(q, p, wv_, -1.0);
      if (!acceleration || f + 1 >= frames || !Linked(f + 1)) continue;
      // r = D(x_f, x_{f+1}) - D(x_{f-1}, x_f) + delta_s - 2 delta_q + delta_p.
      const int s = block_[f + 1];
      Difference(poses[f], poses[f + 1], &d0);
      const Eigen::VectorXd ar = wa_.cwiseProduct(d0 - d1);
      const int idx[3] = {p, q, s};
      const double coef[3] = {1.0, -2.0, 1.0};
      for (int i = 0; i < 3; ++i) {
        g->segment(static_cast<long>(idx[i]) * n_, n_) += coef[i] * ar;
        for (int j = 0; j <= i; ++j) couple(idx[i], idx[j], wa_, coef[i] * coef[j]);
      }
    }
    h->setFromTriplets(triplets_.begin(), triplets_.end());
    return cost;
  }

  const KinematicModel& model_;
  const FitOptions& options_;
  FrameFitter& fitter_;
  const std::vector<FrameObservation>& obs_;
  const int n_;
  double tukey_m_ = 0.0;
  std::vector<int> block_;           // frame -> block index, -1 when not fitted
  std::vector<int> frame_of_block_;
  Eigen::VectorXd wv_, wa_;
  Eigen::MatrixXd hf_;
  Eigen::VectorXd gf_;
  std::vector<Eigen::Triplet<double>> triplets_;
};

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
  // E_d's per-joint targets are indexed in the input layout (DepthObservation::JointDepth):
  // the core-16 model's joint c is the input's source of core joint c, or none (-1) for a
  // midpoint or a spine built between pelvis and neck.
  std::vector<int> depth_joints;
  if (!use_input) {
    depth_joints.assign(kNumCoreJoints, -1);
    for (int c = 0; c < kNumCoreJoints; ++c) {
      const CoreJointSource& source = input_layout.core(static_cast<CoreJoint>(c));
      if (source.available() && !source.is_midpoint()) depth_joints[c] = source.joint_a;
    }
  }
  const std::vector<int>* depth_joint_map = use_input ? nullptr : &depth_joints;
  FitResult result;
  result.model = std::make_shared<const KinematicModel>(
      BuildKinematicModel(model_motion, options.model, &result.model_summary));
  const int frames = motion.num_frames();

  FrameFitter fitter(result.model, options);
  result.poses.resize(frames);
  std::vector<Eigen::Matrix3Xd> observed(frames);
  std::vector<Eigen::VectorXd> confidences(frames);
  std::vector<bool> ok(frames, false);
  for (int f = 0; f < frames; ++f) {
    observed[f] = model_motion.frame(f);
    confidences[f] = model_motion.frame_confidences(f);
  }
  auto online_pass = [&] {
    result.frames.assign(frames, FrameFitSummary{});
    result.cold_starts = 0;
    for (int f = 0; f < frames; ++f) {
      FrameObservation obs{&observed[f], &confidences[f], depth ? (*depth)[f] : nullptr, depth_joint_map};
      const FrameFitSummary& s = fitter.FitNext(obs);
      result.frames[f] = s;
      ok[f] = s.fitted();
      result.poses[f] = fitter.pose();
      if (s.cold_start) ++result.cold_starts;
    }
  };
  // Bone lengths are re-estimated against the online fit (against the batch fit instead:
  // the same MPJPE on the tuning clip, 16.4 mm, at twice the batch time), then the
  // recording is refitted with the new model.
  online_pass();
  for (int round = 0; round < options.bone_length_refinements; ++round) {
    result.model = std::make_shared<const KinematicModel>(
        RefineBoneLengths(*result.model, result.poses, ok, model_motion, options.model));
    fitter = FrameFitter(result.model, options);
    online_pass();
  }
  const KinematicModel& model = *result.model;
  // Batch: the joint solve (JointBatchSolver), or block coordinate descent on the
  // whole-recording energy sum_f E_f + w_S sum_f |x_f - x_{f-1}|^2: each frame re-solved
  // with both neighbours as smoothness target (k neighbours at weight w_S equal one
  // target, their mean, at weight k w_S), sweeping forward and backward alternately.
  if (options.mode == FitMode::kBatch && frames > 1 &&
      options.batch_solver == BatchSolver::kJointLm) {
    const auto batch_start = std::chrono::steady_clock::now();
    std::vector<FrameObservation> obs(frames);
    for (int f = 0; f < frames; ++f)
      obs[f] = FrameObservation{&observed[f], &confidences[f], depth ? (*depth)[f] : nullptr, depth_joint_map};
    JointBatchSolver solver(model, options, &fitter, obs, ok);
    solver.Solve(&result.poses, &result);
    if (options.batch_redescending_scale_m > 0) {
      // The graduated second solve (FitOptions::batch_redescending_scale_m): iterations
      // add up; the initial cost stays that of the first solve's energy, the final one is
      // the redescending energy's.
      const double initial_cost = result.batch_initial_cost;
      solver.set_tukey_scale(options.batch_redescending_scale_m);
      solver.Solve(&result.poses, &result);
      result.batch_initial_cost = initial_cost;
    }
    for (int f = 0; f < frames; ++f) {
      if (!ok[f]) continue;
      FrameFitSummary& record = result.frames[f];
      record.final_cost = fitter.DataTerms(result.poses[f], obs[f], nullptr, nullptr, &record);
    }
    result.batch_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - batch_start).count();
  } else if (options.mode == FitMode::kBatch && frames > 1) {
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
        FrameObservation obs{&observed[f], &confidences[f], depth ? (*depth)[f] : nullptr, depth_joint_map};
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
  result.fitted = std::move(fitted);
  result.mpjpe_to_input_m = error_count ? error_sum / error_count : 0.0;
  result.total_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace kinemo::fit
