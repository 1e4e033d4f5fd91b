#include "kinemo/stream/session.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <optional>

#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/core/motion.h"
#include "kinemo/dtw/subsequence.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/features.h"
#include "kinemo/eval/template.h"
#include "kinemo/fit/fitter.h"
#include "kinemo/fit/kinematic_model.h"
#include "kinemo/signal/filters.h"

namespace kinemo::stream {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Attempts at estimating bone lengths before giving up on fitting (each after another
// `bone_length_frames` frames): a performer who stays half out of view for that long
// gets raw joints rather than a skeleton built on a guess.
constexpr int kMaxModelAttempts = 10;
// A template whose main angle moves less than this has no movement to segment: below
// the few degrees of Kinect angle noise, a rest level and a movement cannot be told apart.
constexpr double kMinRangeOfMotionDeg = 5.0;
// Keeps the band normalisation finite for a template angle that never moves.
constexpr double kMinBandDeg = 1e-3;

bool Fail(std::string* error, const std::string& message) {
  if (error) *error = message;
  return false;
}

// A frame kept for scoring repetitions at their end.
struct HistoryFrame {
  int frame = 0;
  double time_s = 0.0;
  Eigen::Matrix3Xd joints;       // the joints scored (SessionOptions::score_fitted_joints), output layout; NaN = missing
  Eigen::VectorXd confidences;   // output layout; 0 = missing
  // Unfiltered main angle of each side (Session::Impl::sides), oriented to rise; NaN =
  // untracked or no such side.
  std::array<double, 2> main_deg{kNaN, kNaN};
};

// Where the main angle is in the movement (segmentation state machine, see session.h).
enum class Phase {
  kIdle,       // at rest; the rest level follows the lowest value
  kMoving,     // above enter_share: a repetition is under way
  kReturning,  // below exit_share on the way back
  kClosing,    // back within rest_share: collecting the lead-out
};

// One sample of the angle stream on the template's uniform time grid (spec rate).
struct GridSample {
  std::int64_t index = 0;  // grid index since the session start
  double time_s = 0.0;
  Eigen::VectorXd degrees;
};

}  // namespace

std::string_view ToString(Verdict verdict) {
  return verdict == Verdict::kStandard ? "standard" : "not standard";
}

std::string_view ToString(EventType type) {
  switch (type) {
    case EventType::kRepetitionStarted: return "repetition_started";
    case EventType::kRepetitionEnded: return "repetition_ended";
    case EventType::kTrackingLost: return "tracking_lost";
    case EventType::kTrackingRecovered: return "tracking_recovered";
  }
  return "unknown";
}

bool SessionOptions::IsValid(std::string* error) const {
  if (!(min_visible_fraction > 0.0 && min_visible_fraction <= 1.0))
    return Fail(error, "min_visible_fraction must be in (0, 1]");
  if (lost_after_frames < 1) return Fail(error, "lost_after_frames must be >= 1");
  if (!(one_euro_min_cutoff_hz > 0.0) || !(one_euro_beta >= 0.0) ||
      !(one_euro_derivative_cutoff_hz > 0.0))
    return Fail(error, "One Euro settings: cutoffs must be > 0 and beta >= 0");
  if (bone_length_frames < 1) return Fail(error, "bone_length_frames must be >= 1");
  if (!(rest_share > 0.0 && rest_share < exit_share && exit_share < enter_share && enter_share <= 1.0))
    return Fail(error, fmt::format("need 0 < rest_share < exit_share < enter_share <= 1, got {}, {} "
                                   "and {}",
                                   rest_share, exit_share, enter_share));
  if (!(min_duration_fraction > 0.0) || !(max_duration_factor > min_duration_fraction))
    return Fail(error, "need 0 < min_duration_fraction < max_duration_factor");
  if (!(history_template_lengths >= max_duration_factor))
    return Fail(error, "history_template_lengths must be >= max_duration_factor (a repetition "
                       "must fit in the history to be scored)");
  if (depth_input) {
    std::string lift_error;
    if (!depth_input->lift.IsValid(&lift_error)) return Fail(error, "depth_input.lift: " + lift_error);
    if (!depth_input->calibration.depth_camera.valid())
      return Fail(error, "depth_input.calibration: no depth camera intrinsics");
  }
  return true;
}

struct Session::Impl {
  Impl(std::shared_ptr<const eval::MotionTemplate> t, LayoutPtr input_layout,
       const SessionOptions& session_options);

  FrameResult Push(const FrameInput& input);
  FrameInput Lift(const KeypointFrameInput& input, depth::LiftSummary* summary) const;
  std::vector<Event> Finish();

  // Steps of Push.
  void Validate(const FrameInput& input) const;
  void Fit(const FrameInput& input, FrameResult* result, Eigen::Matrix3Xd* observed,
           Eigen::VectorXd* observed_confidences);
  void TryBuildModel();
  bool ComputeAngles(const Eigen::Matrix3Xd& joints, const Eigen::VectorXd& confidences,
                     Eigen::VectorXd* degrees);
  void FeedGrid(double time_s, const Eigen::VectorXd& degrees);
  void MatchSample(const GridSample& sample, bool live);
  void UpdateProgress();
  // Segmentation on the main angle (filtered and raw, oriented to rise) of the frame just
  // added to the history.
  // (one value per side; sides beyond num_sides are ignored).
  void Segment(const std::array<double, 2>& filtered_deg, const std::array<double, 2>& raw_deg,
               std::vector<Event>* events);
  void StartRepetition(int side, std::vector<Event>* events);
  // Scores the frames from the repetition's lead-in up to `end_frame` (inclusive); the
  // movement itself (without lead-in and lead-out) ended at `stop_s`.
  void CloseRepetition(int end_frame, double stop_s, std::vector<Event>* events);
  double Level(double share) const { return Level(active_side, share); }
  double Level(int side, double share) const { return sides[side].rest_deg + share * segment_range_deg; }
  void TrimHistory(double now_s);

  std::shared_ptr<const eval::MotionTemplate> tmpl;
  LayoutPtr layout;         // of pushed frames
  LayoutPtr output_layout;  // of fitted joints
  bool to_core = false;     // input converted to core16 before fitting
  SessionOptions options;
  std::vector<std::string> angle_names;
  std::vector<int> needed_joints;  // input-layout joints the angles need

  // 2D keypoints + depth input (when options.depth_input is set).
  std::optional<depth::KeypointLifter> lifter;

  // Fitting.
  Motion length_buffer;  // first frames (output layout) for bone lengths
  int model_attempts = 0;
  std::optional<fit::FrameFitter> fitter;

  // Angles.
  std::optional<signal::OneEuroFilter> filter;
  Eigen::VectorXd last_degrees;  // unwrapped, unfiltered; empty before the first
  std::vector<bool> held;        // per angle: undefined at the pose, last value held
  std::vector<bool> has_branch;  // per angle: eval::AngleInfo::branch_low_deg is set
  eval::AngleFeatureOptions angle_options;
  Motion angle_frame;  // one-frame scratch motion for eval::ComputeAngles

  // The template's time grid and the matcher on it.
  double grid_dt_s = 0.0;
  std::int64_t next_grid = 0;
  double grid_origin_s = 0.0;
  std::optional<double> previous_time_s;          // of the previous frame
  std::optional<double> previous_tracked_time_s;  // of the previous tracked frame
  Eigen::VectorXd previous_degrees;  // filtered, at previous_tracked_time_s
  std::optional<dtw::IncrementalSubsequenceMatcher> matcher;
  std::deque<GridSample> grid_history;
  int max_match_samples = 1;  // grid samples kept for replays after a repetition
  std::optional<double> progress;

  // Segmentation (session.h): the template's main angle and its rest before and after the
  // movement, then the state of the current movement.
  int main_angle = 0;
  bool main_rises = true;       // false: the movement lowers the angle (it is negated)
  // The sides followed: the main angle, and for a one-sided movement
  // (ActionSpec::mirror_to_active_side) also its mirrored counterpart (eval's
  // MirrorAngleName), since the performer may use either side; each repetition belongs to
  // the side that starts it, and the other side waits until it has ended. The template's
  // main-angle statistics (range, lead-in/out) serve both sides, as eval mirrors a
  // left-side recording onto the template's side before comparing.
  struct Side {
    int angle = 0;
    double sign = 1.0;  // orients the angle to rise (main_rises and the mirror's sign)
    double rest_deg = std::numeric_limits<double>::infinity();
  };
  std::array<Side, 2> sides;
  int num_sides = 1;
  int active_side = 0;  // the side of the current repetition (when phase != kIdle)
  double main_range_deg = 0.0;     // range of motion of correct executions
  double segment_range_deg = 0.0;  // of every training repetition: the levels' scale
  double lead_in_s = 0.0, lead_out_s = 0.0;
  double typical_s = 0.0;       // the template's typical duration
  double movement_s = 0.0;      // the part of it between lead-in and lead-out
  Phase phase = Phase::kIdle;
  int start_frame = 0;
  double start_time_s = 0.0;
  double stop_time_s = 0.0;
  int returning_min_frame = 0;
  double returning_min_time_s = 0.0;
  double returning_min_deg = 0.0;
  int last_segment_end = -1;  // last frame of the previous scored repetition

  // History and state.
  std::deque<HistoryFrame> history;
  int frames = 0, tracked_frames = 0;
  int untracked_run = 0;
  bool lost = false;
  std::vector<RepetitionResult> repetitions;
};

Session::Impl::Impl(std::shared_ptr<const eval::MotionTemplate> t, LayoutPtr input_layout,
                    const SessionOptions& session_options)
    : tmpl(std::move(t)), layout(std::move(input_layout)), options(session_options) {
  if (!tmpl) throw InvalidArgument("stream session: no template");
  if (!layout) throw InvalidArgument("stream session: no layout");
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("stream session options: " + error);
  if (tmpl->num_frames() < 2 || tmpl->num_angles() < 1)
    throw InvalidArgument(fmt::format("stream session: template '{}' has {} frames and {} "
                                      "angles; it cannot be matched",
                                      tmpl->spec.id, tmpl->num_frames(), tmpl->num_angles()));
  angle_names = tmpl->angles;
  if (options.depth_input) {
    lifter.emplace(options.depth_input->lift, *layout);
  }

  // Which input joints the angles need (to tell tracked from untracked frames), and a
  // clear error now when the layout cannot provide them.
  std::vector<bool> needed(layout->num_joints(), false);
  has_branch.assign(angle_names.size(), false);
  for (const auto& info : eval::AngleCatalogue()) {
    const auto named = std::find(angle_names.begin(), angle_names.end(), info.name);
    if (named == angle_names.end()) continue;
    has_branch[named - angle_names.begin()] = info.branch_low_deg.has_value();
    for (const CoreJoint joint : info.joints) {
      const CoreJointSource& source = layout->core(joint);
      if (!source.available())
        throw InvalidArgument(fmt::format("layout {} has no {} joint, which angle {} of action "
                                          "'{}' needs",
                                          layout->id(), ToString(joint), info.name, tmpl->spec.id));
      needed[source.joint_a] = true;
      if (source.is_midpoint()) needed[source.joint_b] = true;
    }
  }
  for (int j = 0; j < layout->num_joints(); ++j)
    if (needed[j]) needed_joints.push_back(j);

  // The fitted tree: the input layout when it is rooted at its pelvis, else core16 (as
  // fit::ModelSkeleton::kAuto decides for whole recordings).
  const CoreJointSource& pelvis = layout->core(CoreJoint::kPelvis);
  to_core = !(pelvis.available() && !pelvis.is_midpoint() && pelvis.joint_a == layout->root());
  output_layout = to_core ? CoreLayout() : layout;
  length_buffer = Motion(output_layout);
  angle_frame = Motion(output_layout);

  if (options.smooth_angles) {
    signal::OneEuroOptions one_euro;
    one_euro.min_cutoff_hz = options.one_euro_min_cutoff_hz;
    one_euro.beta = options.one_euro_beta;
    one_euro.derivative_cutoff_hz = options.one_euro_derivative_cutoff_hz;
    filter.emplace(tmpl->num_angles(), one_euro);
  }

  // The matcher works in band units: each angle's deviation is divided by the template's
  // mean tolerance band for it and weighted by the template's alignment weight (the
  // weights eval uses for its shared warping path), normalised to sum 1. A per-frame
  // distance of 1 is then "one band off, on average over the weighted angles", so the
  // progress does not depend on the exercise's range of motion.
  const int d = tmpl->num_angles();
  Eigen::VectorXd weights = Eigen::VectorXd::Ones(d);
  if (tmpl->alignment_weights.size() == d && tmpl->alignment_weights.sum() > 0.0)
    weights = tmpl->alignment_weights.cwiseMax(0.0);
  weights /= weights.sum();
  for (int a = 0; a < d; ++a) {
    const double band = std::max(kMinBandDeg, tmpl->band_deg.col(a).mean());
    weights[a] /= band * band;
  }
  dtw::SubsequenceOptions match_options;
  match_options.distance = dtw::LocalDistance::kEuclidean;
  match_options.dimension_weights = weights;
  matcher.emplace(tmpl->mean_deg, match_options);

  const double rate_hz = tmpl->spec.rate_hz;
  grid_dt_s = 1.0 / rate_hz;
  const double typical = tmpl->typical_frames > 0 ? tmpl->typical_frames : tmpl->num_frames();
  max_match_samples = static_cast<int>(std::ceil(options.max_duration_factor * typical));
  typical_s = typical / rate_hz;

  // The main angle: eval's (MainAngle), so live and offline counting time repetitions on
  // the same angle. Its levels are shares of the range of every training repetition,
  // correct or not (MotionTemplate::repetition_rom_deg), as eval::SegmentRepetitions'.
  main_angle = eval::MainAngle(*tmpl);
  main_range_deg = tmpl->rom_mean_deg[main_angle];
  segment_range_deg = eval::RepetitionRangeDeg(*tmpl, main_angle);
  const auto main = tmpl->mean_deg.col(main_angle);
  if (!(std::min(main_range_deg, segment_range_deg) >= kMinRangeOfMotionDeg))
    throw InvalidArgument(fmt::format("stream session: the main angle {} of template '{}' moves "
                                      "{:.1f} degrees; at least {} are needed to segment "
                                      "repetitions",
                                      angle_names[main_angle], tmpl->spec.id,
                                      std::min(main_range_deg, segment_range_deg),
                                      kMinRangeOfMotionDeg));
  main_rises = eval::AngleRises(*tmpl, main_angle);
  // The template's own rest before and after the movement (frames within rest_share of its
  // first / last value), in seconds of a typical execution.
  const int m = tmpl->num_frames();
  const double sign = main_rises ? 1.0 : -1.0;
  const double margin = options.rest_share * main_range_deg;
  int lead_in = 0, lead_out = 0;
  while (lead_in < m - 1 && sign * (main[lead_in] - main[0]) <= margin) ++lead_in;
  while (lead_out < m - 1 && sign * (main[m - 1 - lead_out] - main[m - 1]) <= margin) ++lead_out;
  const double template_frame_s = typical / m / rate_hz;
  lead_in_s = lead_in * template_frame_s;
  lead_out_s = lead_out * template_frame_s;
  sides[0].angle = main_angle;
  sides[0].sign = sign;
  if (tmpl->spec.mirror_to_active_side) {
    double mirror_sign = 1.0;
    const std::string mirrored = eval::MirrorAngleName(angle_names[main_angle], &mirror_sign);
    const auto it = std::find(angle_names.begin(), angle_names.end(), mirrored);
    if (it != angle_names.end() && it - angle_names.begin() != main_angle) {
      sides[1].angle = static_cast<int>(it - angle_names.begin());
      sides[1].sign = sign * mirror_sign;
      num_sides = 2;
    }
  }
  movement_s = std::max(grid_dt_s, typical_s - lead_in_s - lead_out_s);
}

void Session::Impl::Validate(const FrameInput& input) const {
  const int n = layout->num_joints();
  if (input.positions.cols() != n || input.confidences.size() != n)
    throw InvalidArgument(fmt::format("frame {}: {} positions and {} confidences, layout {} has "
                                      "{} joints",
                                      frames, input.positions.cols(), input.confidences.size(),
                                      layout->id(), n));
  if (!std::isfinite(input.time_s))
    throw InvalidArgument(fmt::format("frame {}: time is not a finite number", frames));
  if (previous_time_s && !(input.time_s > *previous_time_s))
    throw InvalidArgument(fmt::format("frame {}: time {} s is not after the previous frame's {} s",
                                      frames, input.time_s, *previous_time_s));
  for (int j = 0; j < n; ++j) {
    const double c = input.confidences[j];
    if (!(c >= 0.0 && c <= 1.0))
      throw InvalidArgument(fmt::format("frame {}: joint {} ({}) confidence {} outside [0, 1]",
                                        frames, j, layout->joint_name(j), c));
    if (c > 0.0 && !input.positions.col(j).allFinite())
      throw InvalidArgument(fmt::format("frame {}: joint {} ({}) is visible but its position is "
                                        "not finite",
                                        frames, j, layout->joint_name(j)));
  }
}

FrameInput Session::Impl::Lift(const KeypointFrameInput& input,
                               depth::LiftSummary* summary) const {
  if (!lifter)
    throw InvalidArgument("stream session: 2D keypoint + depth frames need "
                          "SessionOptions::depth_input (the camera calibration)");
  const depth::CameraCalibration& calibration = options.depth_input->calibration;
  const int n = layout->num_joints();
  if (input.keypoints.num_joints() != n || input.keypoints.pixels.cols() != n)
    throw InvalidArgument(fmt::format("frame {}: {} keypoints, layout {} has {} joints", frames,
                                      input.keypoints.num_joints(), layout->id(), n));
  const depth::PinholeCamera& depth_camera = calibration.depth_camera;
  if (input.depth.width() != depth_camera.width() || input.depth.height() != depth_camera.height())
    throw InvalidArgument(fmt::format("frame {}: depth image {}x{}, the depth camera is {}x{}",
                                      frames, input.depth.width(), input.depth.height(),
                                      depth_camera.width(), depth_camera.height()));
  for (int j = 0; j < n; ++j) {
    const double c = input.keypoints.confidences[j];
    if (!(c >= 0.0 && c <= 1.0))
      throw InvalidArgument(fmt::format("frame {}: keypoint {} ({}) confidence {} outside [0, 1]",
                                        frames, j, layout->joint_name(j), c));
    if (c > 0.0 && !input.keypoints.pixels.col(j).allFinite())
      throw InvalidArgument(fmt::format("frame {}: keypoint {} ({}) is detected but its pixel is "
                                        "not finite",
                                        frames, j, layout->joint_name(j)));
  }
  // The same per-frame lifting as depth::LiftRecording (registration, lift, world frame).
  depth::WorldLiftedFrame lifted =
      depth::LiftFrameToWorld(*lifter, calibration, input.depth, input.keypoints, summary);
  FrameInput frame;
  frame.time_s = input.time_s;
  frame.positions = std::move(lifted.positions);
  frame.confidences = std::move(lifted.confidences);
  return frame;
}

void Session::Impl::TryBuildModel() {
  ++model_attempts;
  try {
    fit::KinematicModel model = fit::BuildKinematicModel(length_buffer);
    fit::FitOptions fit_options;
    fitter.emplace(std::make_shared<const fit::KinematicModel>(std::move(model)), fit_options);
    length_buffer = Motion(output_layout);  // no longer needed
  } catch (const InvalidArgument&) {
    // Too few confident frames for some bone: keep collecting (see kMaxModelAttempts).
    if (model_attempts >= kMaxModelAttempts) length_buffer = Motion(output_layout);
  }
}

void Session::Impl::Fit(const FrameInput& input, FrameResult* result, Eigen::Matrix3Xd* observed_out,
                        Eigen::VectorXd* confidences_out) {
  // The frame in the output layout (core16 conversion where needed).
  Eigen::Matrix3Xd& observed = *observed_out;
  Eigen::VectorXd& confidences = *confidences_out;
  observed = input.positions;
  confidences = input.confidences;
  for (int j = 0; j < confidences.size(); ++j)
    if (confidences[j] <= 0.0) observed.col(j).setConstant(kNaN);
  if (to_core) {
    Motion one(layout);
    one.AppendFrame(observed, confidences, 0.0);
    const Motion core = ToCoreLayout(one);
    observed = core.frame(0);
    confidences = core.frame_confidences(0);
  }
  result->joints = observed;
  result->fit_residual_m = 0.0;
  if (!options.fit_skeleton) return;
  if (!fitter) {
    if (model_attempts < kMaxModelAttempts) {
      length_buffer.AppendFrame(observed, confidences, input.time_s);
      if (length_buffer.num_frames() % options.bone_length_frames == 0) TryBuildModel();
    }
    if (!fitter) return;
  }
  fit::FrameObservation observation;
  observation.positions = &observed;
  observation.confidences = &confidences;
  const fit::FrameFitSummary& summary = fitter->FitNext(observation);
  if (!summary.fitted()) return;  // raw joints for this frame
  const fit::FkResult& fk = fitter->fk();
  for (int j = 0; j < result->joints.cols(); ++j) result->joints.col(j) = fk.position[j];
  result->fit_residual_m = summary.rms_residual_m;
}

bool Session::Impl::ComputeAngles(const Eigen::Matrix3Xd& joints,
                                  const Eigen::VectorXd& confidences, Eigen::VectorXd* degrees) {
  angle_frame = Motion(output_layout);
  angle_frame.AppendFrame(joints, confidences, 0.0);
  const eval::AngleSeries series = eval::ComputeAngles(angle_frame, angle_names, angle_options);
  *degrees = series.degrees.row(0).transpose();
  // An angle undefined at this pose (features.h: NaN although its joints were seen, e.g.
  // shoulder flexion with the arm sideways) holds its last value (or the template's
  // first) instead of making the frame untracked, as eval fills it from its neighbours.
  if (held.size() != static_cast<size_t>(degrees->size())) held.assign(degrees->size(), false);
  for (int a = 0; a < degrees->size(); ++a) {
    const bool undefined = !std::isfinite((*degrees)[a]) && series.confidence(0, a) > 0.0;
    if (!undefined) continue;
    (*degrees)[a] = last_degrees.size() ? last_degrees[a] : tmpl->mean_deg(0, a);
    held[a] = true;
  }
  if (!degrees->allFinite()) return false;
  // Planar angles come in (-180, 180], or on an angle's declared branch; keep each
  // continuous with the previous frame (or, at the start, nearest to the template's first
  // frame), as eval unwraps whole series. An angle with a declared branch that resumes
  // after an undefined stretch stays on its branch, as eval restarts it there.
  for (int a = 0; a < degrees->size(); ++a) {
    const bool resumes = held[a] && series.confidence(0, a) > 0.0 &&
                         std::isfinite(series.degrees(0, a));
    if (resumes) {
      held[a] = false;
      if (has_branch[a]) continue;
    }
    const double reference = last_degrees.size() ? last_degrees[a] : tmpl->mean_deg(0, a);
    (*degrees)[a] += 360.0 * std::round((reference - (*degrees)[a]) / 360.0);
  }
  last_degrees = *degrees;
  return true;
}

FrameResult Session::Impl::Push(const FrameInput& input) {
  Validate(input);
  FrameResult result;
  result.frame = frames;
  result.time_s = input.time_s;
  Eigen::Matrix3Xd observed;  // the pushed joints in the output layout, NaN = missing
  Eigen::VectorXd observed_confidences;
  Fit(input, &result, &observed, &observed_confidences);

  // Tracked: enough of the joints the angles need are visible in the input.
  int visible = 0;
  for (const int j : needed_joints) visible += input.confidences[j] > 0.0;
  const bool enough = needed_joints.empty() ||
                      visible >= options.min_visible_fraction * needed_joints.size();
  // Angles come from the fitted joints where the input saw them (fitted positions of
  // unobserved joints are shown but not used, so eval's confidence-aware scoring still
  // sees them missing).
  Eigen::VectorXd confidences = observed_confidences;
  Eigen::Matrix3Xd scored_joints = result.joints;
  for (int j = 0; j < scored_joints.cols(); ++j)
    if (confidences[j] <= 0.0 || !scored_joints.col(j).allFinite()) {
      scored_joints.col(j).setConstant(kNaN);
      confidences[j] = 0.0;
    }

  Eigen::VectorXd degrees;
  result.tracked = enough && ComputeAngles(scored_joints, confidences, &degrees);
  std::array<double, 2> raw_main_deg{kNaN, kNaN};
  if (result.tracked)
    for (int s = 0; s < num_sides; ++s) raw_main_deg[s] = sides[s].sign * degrees[sides[s].angle];
  if (options.score_fitted_joints) {
    history.push_back({frames, input.time_s, std::move(scored_joints), std::move(confidences),
                       raw_main_deg});
  } else {
    history.push_back({frames, input.time_s, std::move(observed), std::move(observed_confidences),
                       raw_main_deg});
  }
  if (result.tracked) {
    if (filter) degrees = filter->Filter(degrees, input.time_s);
    result.angles_deg.assign(degrees.data(), degrees.data() + degrees.size());
    ++tracked_frames;
    untracked_run = 0;
    if (lost) {
      lost = false;
      result.events.push_back({EventType::kTrackingRecovered, frames, input.time_s, std::nullopt});
    }
    FeedGrid(input.time_s, degrees);
    std::array<double, 2> filtered_main_deg{kNaN, kNaN};
    for (int s = 0; s < num_sides; ++s) filtered_main_deg[s] = sides[s].sign * degrees[sides[s].angle];
    Segment(filtered_main_deg, raw_main_deg, &result.events);
  } else {
    result.angles_deg.assign(angle_names.size(), kNaN);
    if (++untracked_run == options.lost_after_frames) {
      lost = true;
      result.events.push_back({EventType::kTrackingLost, frames, input.time_s, std::nullopt});
    }
  }
  result.progress = progress;

  TrimHistory(input.time_s);
  previous_time_s = input.time_s;
  ++frames;
  result.repetitions = static_cast<int>(repetitions.size());
  return result;
}

void Session::Impl::FeedGrid(double time_s, const Eigen::VectorXd& degrees) {
  // Linear interpolation of the (filtered) angles onto the template's uniform time grid,
  // so the matcher sees the template's rate whatever the camera delivers. A gap in
  // tracking restarts the grid at the next tracked frame (no interpolation across it).
  const bool contiguous =
      previous_tracked_time_s &&
      time_s - *previous_tracked_time_s <= options.lost_after_frames * grid_dt_s;
  if (!contiguous) {
    grid_origin_s = time_s - next_grid * grid_dt_s;
    GridSample sample{next_grid++, time_s, degrees};
    MatchSample(sample, true);
  } else {
    while (grid_origin_s + next_grid * grid_dt_s <= time_s) {
      const double t = grid_origin_s + next_grid * grid_dt_s;
      const double w =
          (t - *previous_tracked_time_s) / (time_s - *previous_tracked_time_s);
      GridSample sample{next_grid++, t, (1.0 - w) * previous_degrees + w * degrees};
      MatchSample(sample, true);
    }
  }
  previous_degrees = degrees;
  previous_tracked_time_s = time_s;
}

void Session::Impl::MatchSample(const GridSample& sample, bool live) {
  if (live) {
    grid_history.push_back(sample);
    while (!grid_history.empty() &&
           grid_history.front().index < sample.index - 2 * max_match_samples)
      grid_history.pop_front();
  }
  matcher->Push(sample.degrees);
  if (live) UpdateProgress();
}

void Session::Impl::UpdateProgress() {
  // Open-end DTW: the template frame i whose prefix best explains the stream so far
  // (lowest path-normalised cost U(i, now) / K) is where the performer is in the movement.
  const auto& costs = matcher->column_costs();
  const auto& lengths = matcher->column_lengths();
  int best = -1;
  double best_cost = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < costs.size(); ++i) {
    if (!std::isfinite(costs[i]) || lengths[i] <= 0) continue;
    const double normalized = costs[i] / lengths[i];
    if (normalized < best_cost) best_cost = normalized, best = static_cast<int>(i);
  }
  if (best < 0) {
    progress.reset();
    return;
  }
  progress = static_cast<double>(best) / (tmpl->num_frames() - 1);
}

void Session::Impl::Segment(const std::array<double, 2>& filtered_sides,
                            const std::array<double, 2>& raw_sides, std::vector<Event>* events) {
  // Decisions on the filtered angle (one noisy frame does not start or end a movement),
  // boundaries on the raw one (the filter lags; the segment must start where the
  // movement does, as a recorded repetition does).
  const HistoryFrame& now = history.back();
  if (phase == Phase::kIdle) {
    // Every side follows its rest; the side furthest past its start level (if any) starts
    // the repetition, decided on this frame alone (no look-ahead).
    int starting = -1;
    double furthest = 0.0;
    for (int s = 0; s < num_sides; ++s) {
      sides[s].rest_deg = std::min(sides[s].rest_deg, filtered_sides[s]);
      const double past = filtered_sides[s] - Level(s, options.enter_share);
      if (past > furthest) furthest = past, starting = s;
    }
    if (starting >= 0) StartRepetition(starting, events);
    return;
  }
  const double filtered_deg = filtered_sides[active_side];
  const double raw_deg = raw_sides[active_side];
  switch (phase) {
    case Phase::kIdle:
      break;  // handled above
    case Phase::kMoving:
      if (filtered_deg < Level(options.exit_share)) {
        phase = Phase::kReturning;
        returning_min_deg = raw_deg;
        returning_min_frame = now.frame;
        returning_min_time_s = now.time_s;
      }
      break;
    case Phase::kReturning:
      if (raw_deg < returning_min_deg) {
        returning_min_deg = raw_deg;
        returning_min_frame = now.frame;
        returning_min_time_s = now.time_s;
      }
      if (raw_deg <= Level(options.rest_share)) {
        phase = Phase::kClosing;
        stop_time_s = now.time_s;
      } else if (filtered_deg > Level(options.enter_share)) {
        // The next repetition began before this one came back to rest: this one ends at
        // its lowest point in between, and the next starts just after (same side).
        const int side = active_side;
        CloseRepetition(returning_min_frame, returning_min_time_s, events);
        StartRepetition(side, events);
        return;
      }
      break;
    case Phase::kClosing:
      if (now.time_s >= stop_time_s + lead_out_s) {
        CloseRepetition(now.frame, stop_time_s, events);
        // The rest levels of the next repetition start afresh.
        for (int s = 0; s < num_sides; ++s) sides[s].rest_deg = filtered_sides[s];
        return;
      }
      if (filtered_deg > Level(options.enter_share)) {  // started again within the lead-out
        const int side = active_side;
        CloseRepetition(now.frame - 1, stop_time_s, events);
        StartRepetition(side, events);
        return;
      }
      break;
  }
  // An arm held up (or a movement that never comes back) for longer than any repetition
  // is not one: forget it and look for the next.
  if (phase != Phase::kIdle &&
      now.time_s - start_time_s > options.max_duration_factor * typical_s) {
    phase = Phase::kIdle;
    for (int s = 0; s < num_sides; ++s) sides[s].rest_deg = filtered_sides[s];
  }
}

void Session::Impl::StartRepetition(int side, std::vector<Event>* events) {
  // The movement's start: the last frame before now within rest_share of rest (looking
  // back, never before the previous repetition's last frame).
  active_side = side;
  const double rest_level = Level(options.rest_share);
  start_frame = history.back().frame;
  start_time_s = history.back().time_s;
  for (auto it = history.rbegin(); it != history.rend() && it->frame > last_segment_end; ++it) {
    start_frame = it->frame;
    start_time_s = it->time_s;
    const double deg = it->main_deg[side];
    if (std::isfinite(deg) && deg <= rest_level) break;
  }
  phase = Phase::kMoving;
  events->push_back({EventType::kRepetitionStarted, start_frame, start_time_s, std::nullopt});
}

void Session::Impl::CloseRepetition(int end_frame, double stop_s, std::vector<Event>* events) {
  phase = Phase::kIdle;
  RepetitionResult rep;
  rep.index = static_cast<int>(repetitions.size()) + 1;
  Motion segment(output_layout, tmpl->spec.rate_hz);
  // The lead-in (the template's rest before its movement), within half a frame.
  const double begin_s = start_time_s - lead_in_s - 0.5 * grid_dt_s;
  for (const auto& h : history) {
    if (h.frame <= last_segment_end || h.time_s < begin_s || h.frame > end_frame) continue;
    if (segment.empty()) rep.start_frame = h.frame, rep.start_time_s = h.time_s;
    rep.end_frame = h.frame;
    rep.end_time_s = h.time_s;
    segment.AppendFrame(h.joints, h.confidences, h.time_s);
  }
  // Too short to be a repetition (a twitch that crossed enter_share): not counted. The
  // movement is compared with the template's (the rest around both is not movement).
  if (segment.num_frames() < 3 || stop_s - start_time_s < options.min_duration_fraction * movement_s)
    return;
  last_segment_end = rep.end_frame;
  segment.metadata.action = tmpl->spec.id;
  segment.metadata.source_file = fmt::format("live repetition {}", rep.index);
  try {
    const eval::Evaluation evaluation = eval::Evaluate(*tmpl, segment);
    rep.score = evaluation.score;
    rep.threshold = evaluation.threshold;
    rep.verdict = evaluation.standard ? Verdict::kStandard : Verdict::kNotStandard;
    rep.mirrored = evaluation.mirrored;
    rep.feedback = evaluation.feedback;
    for (const auto& w : evaluation.warnings) rep.feedback.push_back(w);
  } catch (const Error& e) {
    // Counted (it was performed) but not judged: say why instead of inventing a score.
    rep.score = kNaN;
    rep.threshold = tmpl->active_model().omega;
    rep.verdict = Verdict::kNotStandard;
    rep.feedback = {std::string("could not be scored: ") + e.what()};
  }
  events->push_back({EventType::kRepetitionEnded, rep.end_frame, rep.end_time_s, rep});
  repetitions.push_back(std::move(rep));

  // Progress restarts with the next repetition: the matcher begins just after this one's
  // end and is given the grid samples that followed it (the next movement's start).
  matcher->Reset();
  const double end_s = repetitions.back().end_time_s;
  for (const auto& sample : grid_history)
    if (sample.time_s > end_s) MatchSample(sample, false);
  UpdateProgress();
}

void Session::Impl::TrimHistory(double now_s) {
  const double keep_s = options.history_template_lengths * tmpl->num_frames() * grid_dt_s;
  while (!history.empty() && history.front().time_s < now_s - keep_s) history.pop_front();
}

std::vector<Event> Session::Impl::Finish() {
  std::vector<Event> events;
  if ((phase == Phase::kReturning || phase == Phase::kClosing) && !history.empty())
    CloseRepetition(history.back().frame,
                    phase == Phase::kClosing ? stop_time_s : history.back().time_s, &events);
  phase = Phase::kIdle;
  return events;
}

Session::Session(std::shared_ptr<const eval::MotionTemplate> exercise_template, LayoutPtr layout,
                 const SessionOptions& options)
    : impl_(std::make_unique<Impl>(std::move(exercise_template), std::move(layout), options)) {}
Session::~Session() = default;
Session::Session(Session&&) noexcept = default;
Session& Session::operator=(Session&&) noexcept = default;

FrameResult Session::Push(const FrameInput& frame) { return impl_->Push(frame); }
FrameResult Session::Push(const KeypointFrameInput& frame, depth::LiftSummary* lift_summary) {
  return impl_->Push(impl_->Lift(frame, lift_summary));
}
std::vector<Event> Session::Finish() { return impl_->Finish(); }
const std::vector<std::string>& Session::angle_names() const { return impl_->angle_names; }
const SkeletonLayout& Session::layout() const { return *impl_->layout; }
const SkeletonLayout& Session::output_layout() const { return *impl_->output_layout; }

SessionSummary Session::Summary() const {
  SessionSummary summary;
  summary.action = impl_->tmpl->spec.id;
  summary.layout = impl_->layout->id();
  summary.frames = impl_->frames;
  summary.tracked_frames = impl_->tracked_frames;
  summary.repetitions = impl_->repetitions;
  return summary;
}

}  // namespace kinemo::stream
