// Live streaming session: one performer doing one exercise, fed one frame at a time.
//
// Per pushed frame (3D joints in a registered layout, metres, +Y up, confidence 0 =
// missing; or 2D keypoints + a depth image, lifted to 3D first by the depth module,
// METHOD.md steps 1-2) the session returns, for that same frame:
//   - the fitted skeleton (online fitter of the `fit` module, warm-started from the
//     previous frame; fixed bone lengths once estimated, METHOD.md step 3),
//   - the current joint-angle values of the exercise's template (eval features, smoothed
//     with the One Euro filter of the `signal` module, Casiez et al. CHI 2012),
//   - the progress through the current repetition (where the live angles sit on the
//     template's time axis, from the incremental subsequence DTW of the `dtw` module),
//   - events: repetition started / ended (with its score, verdict and feedback, eq. 13
//     scoring of the `eval` module on the segment), tracking lost / recovered.
//
// Repetitions are segmented by the movement's start and stop on the template's main angle
// (the angle that drives the warping path with the largest range of motion in units of its
// tolerance band, e.g. right shoulder abduction for UI-PRMD m07), with the hysteresis of
// eval::SegmentRepetitions' cycles method; each segment is then scored by eval::Evaluate
// exactly as `kinemo eval` scores a recording (same joints, filter, DTW and threshold), so
// a live verdict is the offline verdict of the same frames. For a one-sided movement
// (ActionSpec::mirror_to_active_side) the main angle's mirrored partner is followed too
// and each repetition belongs to the side that first passes `enter_share` (decided on that
// frame; the other side waits until the repetition has ended); eval::Evaluate mirrors a
// left-side segment as it mirrors a recording.
//
// Latency: results are causal. A repetition is reported started when its main angle has
// risen past `enter_share` of its training range (its start frame, found by looking
// back, precedes that frame), and ended once the angle is back at rest plus the template's
// own closing rest time (`lead-out`, from the template: about 0.2 s for m07), because a
// segment includes the rest that a recorded repetition includes. Nothing else looks ahead.
// A movement that turns out too short (a twitch) or too long to be a repetition
// (min_duration_fraction, max_duration_factor) has had its started event but gets no
// ended one; the next started event begins the next attempt.
//
// Thread safety: a Session is not thread-safe (callers serialise Push per session, as the
// server does with one mutex per session); different sessions share nothing mutable and
// can run on different threads. The template is shared read-only.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/layout.h"
#include "kinemo/depth/camera.h"
#include "kinemo/depth/depth_image.h"
#include "kinemo/depth/keypoints.h"
#include "kinemo/depth/lifting.h"

namespace kinemo::eval {
struct MotionTemplate;
}

namespace kinemo::stream {

// Input of 2D keypoints + depth images (Session::Push(const KeypointFrameInput&)): the
// camera set-up and how keypoints are lifted (depth::KeypointLifter, docs/DEPTH.md).
struct DepthInputOptions {
  // Intrinsics of the depth camera (and of the colour camera the keypoints were detected
  // in, when present: depth is then registered to it every frame), and camera_to_world,
  // the depth camera's pose in the world frame the template's angles assume (+Y up).
  depth::CameraCalibration calibration;
  depth::LiftOptions lift;
};

struct SessionOptions {
  // A frame is "tracked" when at least this fraction of the template's angle inputs
  // (the joints its angles need) are visible. Below it the frame produces no angles and,
  // after `lost_after_frames` such frames in a row, a tracking-lost event. 1.0 = every
  // joint; the default tolerates one of a few joints flickering (Kinect self-occlusion).
  double min_visible_fraction = 0.75;
  // Consecutive untracked frames before "tracking_lost" (5 frames = 1/6 s at 30 Hz: short
  // flicker is bridged by the filter, longer gaps are reported).
  int lost_after_frames = 5;
  // One Euro filter on the angle series (Casiez et al. 2012, their recommended starting
  // point for slow human motion: min cutoff 1 Hz, beta small). Cut-off in Hz, beta in
  // s/rad-ish units of the derivative cutoff rule.
  bool smooth_angles = true;
  double one_euro_min_cutoff_hz = 1.0;
  double one_euro_beta = 0.05;
  double one_euro_derivative_cutoff_hz = 1.0;
  // Run the online skeleton fitter on every frame (METHOD.md step 3). Off: angles come
  // from the raw joints (useful for already-clean optical mocap).
  bool fit_skeleton = true;
  // Frames used to estimate the subject's bone lengths before the fitter starts (the
  // fitter needs fixed lengths; median over the first confident frames). 15 = 0.5 s.
  int bone_length_frames = 15;
  // Repetition segmentation on the main angle (eval::MainAngle; see the top of this file),
  // in shares of the main angle's range of motion over every training repetition, correct
  // and incorrect (MotionTemplate::repetition_rom_deg: a poor repetition is still one),
  // above the rest level (the lowest filtered value since the previous repetition). A movement is
  // confirmed when the angle rises above `enter_share`, is on its way back below
  // `exit_share`, and has stopped when it is back within `rest_share`; its start is the
  // last frame before the confirmation within `rest_share` of rest. 0.5 / 0.25 are
  // eval::RepetitionOptions' enter/exit shares (a movement must reach half that range, as
  // offline counting requires). 0.1: the boundaries sit where the movement
  // leaves rest; Kinect v2 angle noise (a few degrees) is well below a tenth of a range
  // of motion of 100+ degrees, and the same share measured on the template gives the rest
  // it keeps before and after the movement (its lead-in and lead-out), which every
  // segment gets too, so it looks like the recorded repetitions the template came from.
  double enter_share = 0.5;
  double exit_share = 0.25;
  double rest_share = 0.1;
  // A movement (its start to its stop) must last at least this fraction of the template's
  // movement (its typical duration less its lead-in and lead-out; the share is
  // eval::RepetitionOptions::min_length_share: a twitch is not a repetition), and at most
  // this multiple of the template's typical duration (people do move slower than the
  // template, but an arm held up for minutes is not a repetition).
  double min_duration_fraction = 0.3;
  double max_duration_factor = 2.5;
  // Which joints a repetition is scored on. false (default): the pushed joints (for
  // layouts fitted as core16, converted as ToCoreLayout does), i.e. what `kinemo eval`
  // sees when the same frames are evaluated offline, so live and offline verdicts agree.
  // true: the fitted skeleton (smoother for noisy depth input, but a different signal
  // from the offline evaluation of the recorded joints, and from the raw joints the
  // bundled templates were built on: on the 8 held-out m07 recordings of tests/stream the
  // fitted-joint verdicts matched the offline ones for 4 of 8, the pushed joints' for 8).
  bool score_fitted_joints = false;
  // Frames older than this many template lengths are forgotten (bounded memory for
  // sessions that run for hours).
  double history_template_lengths = 4.0;
  // Set to accept frames of 2D keypoints + depth; absent = 3D frames only.
  std::optional<DepthInputOptions> depth_input;

  bool IsValid(std::string* error) const;
};

// One joint frame as pushed by a client.
struct FrameInput {
  double time_s = 0.0;
  Eigen::Matrix3Xd positions;    // 3 x num_joints of the session's layout, metres
  Eigen::VectorXd confidences;   // num_joints in [0, 1]; 0 = missing (position ignored)
};

// One frame of 2D keypoints + depth, as a depth camera with a 2D keypoint detector gives
// it (keypoints in the session layout's joint order, e.g. OpenPose BODY_25 = kinect_v2).
struct KeypointFrameInput {
  double time_s = 0.0;
  depth::Keypoints2D keypoints;  // pixels of calibration.keypoint_camera(); confidence 0 = undetected
  depth::DepthImage depth;       // in the depth camera's geometry (its width x height)
};

enum class Verdict { kStandard, kNotStandard };
// "standard" / "not standard": the one spelling of a verdict in every output (the
// `kinemo eval --json` document, the CLI, the REST API and the web page).
std::string_view ToString(Verdict verdict);

struct RepetitionResult {
  int index = 0;           // 1-based
  int start_frame = 0;     // session frame indices, inclusive
  int end_frame = 0;
  double start_time_s = 0.0;
  double end_time_s = 0.0;
  double score = 0.0;      // eq. 13 DTW value against the template
  double threshold = 0.0;  // the template's omega
  Verdict verdict = Verdict::kNotStandard;
  // Done with the left side of a one-sided movement and judged as its mirror image
  // (eval::Evaluation::mirrored); the feedback names the side actually used.
  bool mirrored = false;
  std::vector<std::string> feedback;  // human-readable, most important first
};

enum class EventType { kRepetitionStarted, kRepetitionEnded, kTrackingLost, kTrackingRecovered };
std::string_view ToString(EventType type);  // "repetition_started", ...

struct Event {
  EventType type = EventType::kRepetitionStarted;
  int frame = 0;          // the frame the event refers to (may precede the current one)
  double time_s = 0.0;
  std::optional<RepetitionResult> repetition;  // for kRepetitionEnded
};

struct FrameResult {
  int frame = 0;           // 0-based index of this frame in the session
  double time_s = 0.0;
  bool tracked = false;    // enough joints to compute the angles
  // Fitted (or, without fitting or before the bone lengths are known, the input) joints
  // in output_layout(); NaN for joints nothing could place.
  Eigen::Matrix3Xd joints;
  // Current angle values in degrees, in the order of Session::angle_names(); NaN when
  // not tracked.
  std::vector<double> angles_deg;
  // Position on the template's time axis of the best match ending at this frame, in
  // [0, 1]; nullopt when no match is under way.
  std::optional<double> progress;
  int repetitions = 0;     // repetitions completed so far
  std::vector<Event> events;
  double fit_residual_m = 0.0;  // RMS joint residual of the fit (0 without fitting)
};

struct SessionSummary {
  std::string action;
  std::string layout;
  int frames = 0;
  int tracked_frames = 0;
  std::vector<RepetitionResult> repetitions;
};

class Session {
 public:
  // `exercise_template` is shared read-only; `layout` is the layout of pushed frames.
  // Throws InvalidArgument when the options are invalid or the layout lacks a joint the
  // template's angles need.
  Session(std::shared_ptr<const eval::MotionTemplate> exercise_template, LayoutPtr layout,
          const SessionOptions& options = {});
  ~Session();
  Session(Session&&) noexcept;
  Session& operator=(Session&&) noexcept;

  // Processes one frame. Throws InvalidArgument on wrong sizes, non-finite visible
  // positions, confidences outside [0, 1] or a time not after the previous frame's.
  FrameResult Push(const FrameInput& frame);
  // Lifts the keypoints to 3D in the world frame (depth::KeypointLifter: per-keypoint
  // depth cluster, surface-to-centre offset; joints without usable depth are missing and
  // the fitter bridges them), then processes the frame as Push(FrameInput) does. Throws
  // InvalidArgument when the session has no depth_input, or on a keypoint count other
  // than the layout's joints, a depth image of another size than the depth camera's, or
  // any error Push(FrameInput) reports. `lift_summary` (optional) accumulates the lift
  // statuses.
  FrameResult Push(const KeypointFrameInput& frame, depth::LiftSummary* lift_summary = nullptr);

  // Ends the stream: a repetition back at rest but still in its lead-out, or still
  // returning to rest, is closed and scored on the frames so far and returned as events
  // (e.g. when a recording is replayed to its end). A movement that has not started its
  // way back is not a completed repetition and is dropped.
  std::vector<Event> Finish();

  const std::vector<std::string>& angle_names() const;
  // The layout of pushed frames, and of FrameResult::joints: the same, except for
  // layouts whose root is not the pelvis (e.g. mediapipe33, rooted at the nose), which
  // are fitted and returned as the core16 skeleton (fit::ModelSkeleton::kAuto).
  const SkeletonLayout& layout() const;
  const SkeletonLayout& output_layout() const;
  SessionSummary Summary() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kinemo::stream
