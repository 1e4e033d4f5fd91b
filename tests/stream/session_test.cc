// The live session on real data: UI-PRMD repetitions of held-out subjects streamed frame by
// frame must be counted and judged like the same recordings evaluated offline.
#include "kinemo/stream/session.h"

#include <cmath>
#include <memory>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/depth/simulator.h"
#include "kinemo/eval/evaluate.h"
#include "live_test_data.h"

namespace kinemo::stream {
namespace {

using ::testing::HasSubstr;
using kinemo::testing::BuildTestTemplate;
using kinemo::testing::Concatenate;
using kinemo::testing::ReadUiPrmd;

struct Recorded {
  Motion motion;
  bool correct;
};

class SessionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    shoulder_ = std::make_shared<const eval::MotionTemplate>(
        BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json"));
    one_sided_ = std::make_shared<const eval::MotionTemplate>(
        BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json", /*mirror_to_active_side=*/false));
  }
  // The shipped m07 spec (either arm counts: mirror_to_active_side) and the same spec
  // made one-sided (only the training subjects' right arm counts).
  static std::shared_ptr<const eval::MotionTemplate> shoulder_, one_sided_;

  // Pushes every frame; returns the results and appends Finish() events to the last one.
  static std::vector<FrameResult> Replay(Session* session, const Motion& motion) {
    std::vector<FrameResult> results;
    for (int f = 0; f < motion.num_frames(); ++f) {
      FrameInput input;
      input.time_s = motion.time_s(f);
      input.positions = motion.frame(f);
      input.confidences = motion.frame_confidences(f);
      results.push_back(session->Push(input));
    }
    const std::vector<Event> finish = session->Finish();
    session_finish_events_ = finish.size();
    for (const auto& e : finish) results.back().events.push_back(e);
    return results;
  }
  static inline std::size_t session_finish_events_ = 0;  // events of the last Replay's Finish()
};
std::shared_ptr<const eval::MotionTemplate> SessionTest::shoulder_, SessionTest::one_sided_;

FrameInput InputOf(const Motion& motion, int f) {
  FrameInput input;
  input.time_s = motion.time_s(f);
  input.positions = motion.frame(f);
  input.confidences = motion.frame_confidences(f);
  return input;
}

// The segment of each live repetition runs from its movement's start minus the template's
// lead-in to its stop plus the lead-out (session.h), so it covers its recording and is
// scored on the same joints as offline; the verdicts must then be the offline ones.
TEST_F(SessionTest, CountsAndJudgesHeldOutRepetitionsLikeOfflineEvaluation) {
  // Held-out subjects s08 and s09: correct and incorrect executions, back to back. (s10
  // raises the other arm than the training subjects; see the next test.)
  std::vector<Recorded> parts;
  for (int s = 8; s <= 9; ++s)
    for (int e = 1; e <= 2; ++e) {
      parts.push_back({ReadUiPrmd("m07", s, e, true), true});
      parts.push_back({ReadUiPrmd("m07", s, e, false), false});
    }
  std::vector<Motion> motions;
  for (const auto& p : parts) motions.push_back(p.motion);
  const Motion stream = Concatenate(motions);

  Session session(shoulder_, stream.layout_ptr());
  const auto results = Replay(&session, stream);
  std::vector<RepetitionResult> reps;
  int started = 0, ended_before_finish = 0;
  for (std::size_t f = 0; f < results.size(); ++f)
    for (std::size_t k = 0; k < results[f].events.size(); ++k) {
      const Event& e = results[f].events[k];
      if (e.type == EventType::kRepetitionStarted) ++started;
      if (e.type != EventType::kRepetitionEnded) continue;
      reps.push_back(*e.repetition);
      // Replay appends Finish()'s events to the last frame's, after that frame's own.
      const bool from_finish = f + 1 == results.size() &&
                               k >= results[f].events.size() - session_finish_events_;
      if (!from_finish) ++ended_before_finish;
    }
  ASSERT_EQ(reps.size(), parts.size()) << "repetitions found";
  EXPECT_EQ(started, static_cast<int>(parts.size()));
  EXPECT_EQ(session.Summary().repetitions.size(), parts.size());
  // A frame's count is of the repetitions ended by then (Finish() may close the last).
  EXPECT_EQ(results.back().repetitions, ended_before_finish);

  // Each live repetition lies within its recording and gets the offline verdict.
  int frame = 0, agree_with_label = 0;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const int begin = frame, end = frame + parts[i].motion.num_frames() - 1;
    frame = end + 1;
    // The live segment lies in its recording (give or take the rest between recordings)
    // and covers the movement that offline counting (eval::SegmentRepetitions) finds in it;
    // the recording's rest beyond the template's lead-in and lead-out is not included.
    const int live_frames = reps[i].end_frame - reps[i].start_frame + 1;
    const int overlap = std::min(end, reps[i].end_frame) - std::max(begin, reps[i].start_frame) + 1;
    EXPECT_GT(overlap, 0.8 * live_frames)
        << "repetition " << i + 1 << " [" << reps[i].start_frame << ", " << reps[i].end_frame
        << "] vs recording [" << begin << ", " << end << "]";
    // The recording's movement: where the arm is above a quarter of its height, on the
    // offline (filtered) series of the raised arm's abduction.
    const eval::PreparedSeries series =
        eval::PrepareSeries(parts[i].motion, shoulder_->spec, {"right_shoulder_abduction"});
    const auto arm = series.degrees.col(0);
    const double quarter = arm[0] + 0.25 * (arm.maxCoeff() - arm[0]);
    int movement_begin = -1, movement_end = -1;
    for (int f = 0; f < arm.size(); ++f)
      if (arm[f] > quarter) movement_end = begin + f, movement_begin = movement_begin < 0 ? begin + f : movement_begin;
    EXPECT_LE(reps[i].start_frame, movement_begin) << "repetition " << i + 1;
    EXPECT_GE(reps[i].end_frame, movement_end) << "repetition " << i + 1;
    const eval::Evaluation offline = eval::Evaluate(*shoulder_, parts[i].motion);
    EXPECT_EQ(reps[i].verdict == Verdict::kStandard, offline.standard)
        << "repetition " << i + 1 << ": live score " << reps[i].score << ", offline "
        << offline.score << ", threshold " << offline.threshold;
    std::printf("repetition %zu: frames [%d, %d] of recording [%d, %d] (movement [%d, %d]), "
                "live score %.2f, offline %.2f\n",
                i + 1, reps[i].start_frame, reps[i].end_frame, begin, end, movement_begin,
                movement_end, reps[i].score, offline.score);
    agree_with_label += (reps[i].verdict == Verdict::kStandard) == parts[i].correct;
  }
  std::printf("live verdicts matching the dataset's labels: %d of %zu\n", agree_with_label,
              parts.size());
}

TEST_F(SessionTest, StandingStillOrMovingTheOtherArmIsNotARepetition) {
  // s10 performs m07 with the left arm; the one-sided template (s01-s07) moves the right.
  const Motion other_arm = ReadUiPrmd("m07", 10, 1, true);
  Session session(one_sided_, other_arm.layout_ptr());
  Replay(&session, other_arm);
  EXPECT_EQ(session.Summary().repetitions.size(), 0u);
  // Ten seconds of the first frame held still.
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  Session still(shoulder_, motion.layout_ptr());
  for (int f = 0; f < 300; ++f) {
    FrameInput input = InputOf(motion, 0);
    input.time_s = f / 30.0;
    EXPECT_EQ(still.Push(input).repetitions, 0);
  }
  EXPECT_TRUE(still.Finish().empty());
}

// A one-sided movement with ActionSpec::mirror_to_active_side: the session follows the
// main angle and its mirrored partner, so left-arm repetitions (s10) count as well as
// right-arm ones (s08), and each is judged as offline eval judges it (which mirrors it).
TEST_F(SessionTest, MirroredSpecCountsEitherSideAndJudgesLikeOfflineEvaluation) {
  const auto mirrored = std::make_shared<const eval::MotionTemplate>(
      BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json", /*mirror_to_active_side=*/true));
  ASSERT_TRUE(mirrored->spec.mirror_to_active_side);
  std::vector<Motion> parts = {ReadUiPrmd("m07", 10, 1, true), ReadUiPrmd("m07", 8, 1, true),
                               ReadUiPrmd("m07", 10, 2, true)};
  const Motion stream = Concatenate(parts);
  Session session(mirrored, stream.layout_ptr());
  Replay(&session, stream);
  const auto reps = session.Summary().repetitions;
  ASSERT_EQ(reps.size(), parts.size());
  int frame = 0;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const int begin = frame, end = frame + parts[i].num_frames() - 1;
    frame = end + 1;
    const int overlap = std::min(end, reps[i].end_frame) - std::max(begin, reps[i].start_frame) + 1;
    EXPECT_GT(overlap, 0.8 * (reps[i].end_frame - reps[i].start_frame + 1)) << "repetition " << i + 1;
    const eval::Evaluation offline = eval::Evaluate(*mirrored, parts[i]);
    EXPECT_EQ(reps[i].verdict == Verdict::kStandard, offline.standard)
        << "repetition " << i + 1 << ": live score " << reps[i].score << ", offline " << offline.score;
    EXPECT_EQ(reps[i].mirrored, i != 1) << "repetition " << i + 1 << ": s10 uses the left arm, s08 the right";
  }
  // Without mirroring the left-arm repetitions are not counted (the test above).
  Session one_sided(one_sided_, stream.layout_ptr());
  Replay(&one_sided, stream);
  EXPECT_EQ(one_sided.Summary().repetitions.size(), 1u);
}

// The duration limits of a repetition (SessionOptions::min_duration_fraction and
// max_duration_factor) on a real correct execution: played four times too fast it is a
// twitch; with the arm held at the top for ten seconds it is not a repetition either; at
// its own pace it is one.
TEST_F(SessionTest, TooFastOrTooLongMovementsAreNotRepetitions) {
  const Motion motion = ReadUiPrmd("m07", 9, 2, true);
  const auto count = [&](const std::vector<int>& frames) {
    Session session(shoulder_, motion.layout_ptr());
    int started = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      FrameInput input = InputOf(motion, frames[k]);
      input.time_s = static_cast<double>(k) / 30.0;
      for (const auto& e : session.Push(input).events) started += e.type == EventType::kRepetitionStarted;
    }
    session.Finish();
    return std::make_pair(started, static_cast<int>(session.Summary().repetitions.size()));
  };
  std::vector<int> normal, fast, held;
  for (int f = 0; f < motion.num_frames(); ++f) normal.push_back(f);
  // Leading and trailing rest at the normal pace, the movement at four times its speed.
  for (int f = 0; f < motion.num_frames(); f += 4) fast.push_back(f);
  for (int f = 0; f < 20; ++f) fast.insert(fast.begin(), 0), fast.push_back(motion.num_frames() - 1);
  // Up to the middle of the movement, held there for 10 s, then down.
  for (int f = 0; f < motion.num_frames(); ++f) {
    held.push_back(f);
    if (f == motion.num_frames() / 2)
      for (int k = 0; k < 300; ++k) held.push_back(f);
  }
  EXPECT_EQ(count(normal), std::make_pair(1, 1));
  const auto [fast_started, fast_counted] = count(fast);
  EXPECT_EQ(fast_started, 1);  // it did rise past half the range
  EXPECT_EQ(fast_counted, 0);
  EXPECT_EQ(count(held).second, 0);
}

TEST_F(SessionTest, ProgressRisesThroughARepetitionAndAnglesAreReported) {
  const Motion motion = ReadUiPrmd("m07", 9, 2, true);
  Session session(shoulder_, motion.layout_ptr());
  const auto results = Replay(&session, motion);
  ASSERT_EQ(results.size(), static_cast<std::size_t>(motion.num_frames()));
  double max_progress = 0.0;
  for (const auto& r : results) {
    ASSERT_EQ(r.angles_deg.size(), session.angle_names().size());
    ASSERT_EQ(r.joints.cols(), motion.num_joints());
    if (r.progress) {
      EXPECT_GE(*r.progress, 0.0);
      EXPECT_LE(*r.progress, 1.0);
      max_progress = std::max(max_progress, *r.progress);
    }
    EXPECT_TRUE(r.tracked);
    for (const double a : r.angles_deg) EXPECT_TRUE(std::isfinite(a));
  }
  EXPECT_GT(max_progress, 0.8);
  // The middle of the movement is further along than its first frames.
  ASSERT_TRUE(results[3].progress && results[results.size() / 2].progress);
  EXPECT_LT(*results[3].progress, *results[results.size() / 2].progress);
  EXPECT_EQ(session.Summary().repetitions.size(), 1u);
}

TEST_F(SessionTest, FittedSkeletonKeepsBoneLengthsFixed) {
  const Motion motion = ReadUiPrmd("m07", 8, 2, true);
  Session session(shoulder_, motion.layout_ptr());
  const auto results = Replay(&session, motion);
  // After the bone-length frames, every bone has one length (the input's stretch by up to
  // centimetres between frames is gone).
  const auto& bones = motion.layout().bones();
  for (const auto& bone : bones) {
    double lo = 1e9, hi = -1e9;
    for (std::size_t f = 30; f < results.size(); ++f) {
      const double length =
          (results[f].joints.col(bone.child) - results[f].joints.col(bone.parent)).norm();
      lo = std::min(lo, length);
      hi = std::max(hi, length);
    }
    EXPECT_LT(hi - lo, 1e-6) << motion.layout().joint_name(bone.child);
  }
  EXPECT_GT(results.back().fit_residual_m, 0.0);
  EXPECT_LT(results.back().fit_residual_m, 0.05);
}

TEST_F(SessionTest, ReportsTrackingLostAndRecovered) {
  const Motion motion = ReadUiPrmd("m07", 10, 2, true);
  Session session(shoulder_, motion.layout_ptr());
  std::vector<EventType> events;
  for (int f = 0; f < motion.num_frames(); ++f) {
    FrameInput input = InputOf(motion, f);
    if (f >= 40 && f < 60) input.confidences.setZero();  // the performer leaves the view
    const FrameResult r = session.Push(input);
    if (f >= 40 && f < 60) {
      EXPECT_FALSE(r.tracked);
      for (const double a : r.angles_deg) EXPECT_TRUE(std::isnan(a));
    }
    for (const auto& e : r.events)
      if (e.type == EventType::kTrackingLost || e.type == EventType::kTrackingRecovered) {
        events.push_back(e.type);
        EXPECT_EQ(e.frame, e.type == EventType::kTrackingLost ? 40 + 4 : 60);
      }
  }
  EXPECT_THAT(events, ::testing::ElementsAre(EventType::kTrackingLost, EventType::kTrackingRecovered));
}

TEST_F(SessionTest, IdenticalStreamsGiveIdenticalResultsInSeparateSessions) {
  const Motion a = ReadUiPrmd("m07", 8, 1, true);
  const Motion b = ReadUiPrmd("m07", 9, 1, false);
  Session alone(shoulder_, a.layout_ptr());
  Session first(shoulder_, a.layout_ptr()), second(shoulder_, b.layout_ptr());
  const int n = std::min(a.num_frames(), b.num_frames());
  for (int f = 0; f < n; ++f) {
    const FrameResult expected = alone.Push(InputOf(a, f));
    const FrameResult got = first.Push(InputOf(a, f));
    second.Push(InputOf(b, f));  // interleaved, must not affect `first`
    ASSERT_EQ(expected.angles_deg, got.angles_deg) << "frame " << f;
    ASSERT_TRUE(expected.joints.isApprox(got.joints)) << "frame " << f;
  }
}

TEST_F(SessionTest, MediaPipeLayoutIsFittedAsCoreSkeleton) {
  Session session(shoulder_, GetLayout("mediapipe33"));
  EXPECT_EQ(session.output_layout().id(), "core16");
  EXPECT_EQ(session.layout().id(), "mediapipe33");
}

TEST_F(SessionTest, RejectsBadFramesWithClearMessages) {
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  Session session(shoulder_, motion.layout_ptr());
  FrameInput input = InputOf(motion, 0);
  FrameInput wrong = input;
  wrong.positions.conservativeResize(3, 5);
  EXPECT_THAT([&] { session.Push(wrong); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("layout uiprmd22 has 22 joints")));
  wrong = input;
  wrong.confidences[3] = 1.5;
  EXPECT_THAT([&] { session.Push(wrong); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("confidence 1.5 outside [0, 1]")));
  wrong = input;
  wrong.positions(1, 2) = std::nan("");
  EXPECT_THAT([&] { session.Push(wrong); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("visible but its position")));
  session.Push(input);
  EXPECT_THAT([&] { session.Push(input); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("not after the previous")));
  // A missing joint may carry any position.
  FrameInput missing = InputOf(motion, 1);
  missing.confidences[5] = 0.0;
  missing.positions(0, 5) = std::nan("");
  EXPECT_NO_THROW(session.Push(missing));
}

// 2D keypoints + depth: a held-out correct execution rendered by the depth-camera
// simulator (Kinect v1 noise, shadows, dropouts, detector noise; depth module) and pushed
// frame by frame is lifted, fitted and judged; its angles stay within the template's own
// tolerance band of the angles the same session computes from the recording's 3D joints,
// and its one repetition is found.
TEST_F(SessionTest, KeypointsWithDepthAreLiftedAndCountedLikeTheJoints) {
  const Motion motion = ReadUiPrmd("m07", 9, 2, true);
  Session from_joints(shoulder_, motion.layout_ptr());
  std::vector<FrameResult> joint_results;
  for (int f = 0; f < motion.num_frames(); ++f) joint_results.push_back(from_joints.Push(InputOf(motion, f)));
  from_joints.Finish();
  EXPECT_EQ(from_joints.Summary().repetitions.size(), 1u);
  // Three renderings (noise, detector errors, body size drawn per seed), pooled: one
  // rendering's median moves by +-0.2 band from seed to seed.
  std::vector<double> band_fraction;  // |depth angle - joint angle| / template band, per sample
  for (std::uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    depth::SimulatorOptions camera;
    camera.distance_m = 2.5;     // a living-room distance inside the paper's 1.5-4 m
    camera.color_camera = true;  // keypoints in colour pixels: registration runs every frame
    camera.seed = seed;
    // The full VGA frame under the sanitizers too: at QVGA (half the resolution, as this test
    // once ran there to save time) the pooled median was 1.04 band, not the 0.94 of VGA; the
    // assertion is about the Kinect's VGA stream.
    depth::DepthCameraSimulator simulator(motion, camera);
    SessionOptions options;
    options.depth_input = DepthInputOptions{simulator.calibration(), {}};
    Session from_depth(shoulder_, motion.layout_ptr(), options);
    depth::LiftSummary lifted;
    int tracked_both = 0;
    for (int f = 0; f < motion.num_frames(); ++f) {
      KeypointFrameInput input;
      input.time_s = motion.time_s(f);
      simulator.RenderFrame(f, &input.depth, &input.keypoints);
      const FrameResult a = from_depth.Push(input, &lifted);
      const FrameResult& b = joint_results[f];
      ASSERT_EQ(a.joints.cols(), motion.num_joints());
      if (!a.tracked || !b.tracked) continue;
      ++tracked_both;
      for (std::size_t k = 0; k < a.angles_deg.size(); ++k)
        band_fraction.push_back(std::abs(a.angles_deg[k] - b.angles_deg[k]) /
                                shoulder_->band_deg.col(static_cast<int>(k)).mean());
    }
    from_depth.Finish();
    EXPECT_GT(lifted.lifted, lifted.keypoints / 2) << lifted.BriefReport();
    // Depth loses some wrist/hand keypoints at the raised arm (background-only lifts); the
    // repetition must still be covered by tracked frames, so most of them are required.
    EXPECT_GT(tracked_both, motion.num_frames() / 2);
    EXPECT_EQ(from_depth.Summary().repetitions.size(), 1u);
    std::printf("seed %d: %s\n", static_cast<int>(seed), lifted.BriefReport().c_str());
  }
  ASSERT_FALSE(band_fraction.empty());
  std::sort(band_fraction.begin(), band_fraction.end());
  const double median = band_fraction[band_fraction.size() / 2];
  std::printf("depth vs joints, 3 renderings: median |angle difference| = %.2f of the template's band\n", median);
  EXPECT_LT(median, 1.0);
}

TEST_F(SessionTest, KeypointFramesNeedACameraAndMatchingSizes) {
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  KeypointFrameInput input;
  input.keypoints = depth::Keypoints2D::Undetected(motion.num_joints());
  input.depth = depth::DepthImage(640, 480);
  Session plain(shoulder_, motion.layout_ptr());
  EXPECT_THAT([&] { plain.Push(input); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("need SessionOptions::depth_input")));
  depth::SimulatorOptions camera;
  depth::DepthCameraSimulator simulator(motion, camera);
  SessionOptions options;
  options.depth_input = DepthInputOptions{simulator.calibration(), {}};
  Session session(shoulder_, motion.layout_ptr(), options);
  KeypointFrameInput wrong = input;
  wrong.depth = depth::DepthImage(320, 240);
  EXPECT_THAT([&] { session.Push(wrong); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("depth image 320x240, the depth camera is 640x480")));
  wrong = input;
  wrong.keypoints = depth::Keypoints2D::Undetected(5);
  EXPECT_THAT([&] { session.Push(wrong); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("5 keypoints, layout uiprmd22 has 22")));
  // Nothing detected: an untracked frame, not an error.
  const FrameResult r = session.Push(input);
  EXPECT_FALSE(r.tracked);
  options.depth_input->calibration.depth_camera = depth::PinholeCamera();
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("no depth camera intrinsics"));
}

TEST(SessionOptionsTest, InvalidOptionsAreRejected) {
  std::string error;
  SessionOptions options;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.min_visible_fraction = 0.0;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("min_visible_fraction"));
  options = SessionOptions{};
  options.history_template_lengths = 1.0;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("history_template_lengths"));
}

TEST_F(SessionTest, LayoutWithoutTheNeededJointsIsRejected) {
  const auto layout = std::make_shared<const SkeletonLayout>(
      "two_joints", std::vector<std::string>{"a", "b"}, std::vector<int>{-1, 0});
  EXPECT_THAT([&] { Session session(shoulder_, layout); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("layout two_joints has no")));
}

}  // namespace
}  // namespace kinemo::stream
