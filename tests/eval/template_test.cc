// Template building and scoring on synthetic angle series with a known answer.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/template.h"
#include "kinemo/signal/filters.h"

namespace kinemo::eval {
namespace {

// The known movement: angle 0 rises 0 -> 80 -> 0 deg, angle 1 follows with half the range.
double Shape(double phase, int angle) {
  const double s = std::sin(std::numbers::pi * std::clamp(phase, 0.0, 1.0));
  return (angle == 0 ? 80.0 : 40.0) * s * s;
}

PreparedSeries Execution(int frames, int rest_frames, double noise_deg, std::mt19937* rng,
                         double amplitude = 1.0) {
  std::normal_distribution<double> noise(0.0, noise_deg);
  PreparedSeries s;
  s.names = {"left_shoulder_abduction", "left_elbow_flexion"};
  s.degrees.resize(frames + 2 * rest_frames, 2);
  for (int i = 0; i < s.degrees.rows(); ++i) {
    const double phase = static_cast<double>(i - rest_frames) / (frames - 1);
    for (int a = 0; a < 2; ++a) s.degrees(i, a) = amplitude * Shape(phase, a) + (noise_deg > 0 ? noise(*rng) : 0.0);
  }
  s.missing_fraction = Eigen::VectorXd::Zero(2);
  s.mean_confidence = Eigen::VectorXd::Ones(2);
  return s;
}

ActionSpec TwoAngleSpec(TemplateMethod method) {
  ActionSpec spec;
  spec.id = "synthetic";
  spec.angles = {{"left_shoulder_abduction", 1.0}, {"left_elbow_flexion", 1.0}};
  spec.filter.kind = signal::FilterKind::kNone;
  spec.template_build.method = method;
  spec.threshold.method = ThresholdMethod::kCorrectDistribution;
  return spec;
}

class TemplateBuild : public testing::TestWithParam<TemplateMethod> {};

TEST_P(TemplateBuild, RecoversKnownTemplateFromShiftedStretchedCopies) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> length(48, 75), rest(0, 6);
  std::vector<TrainingRecording> recs;
  for (int k = 0; k < 12; ++k)
    recs.push_back({Execution(length(rng), rest(rng), 1.0, &rng), true, fmt::format("s{:02d}", k % 4), fmt::format("e{:02d}", k), ""});
  TemplateBuildSummary summary;
  const MotionTemplate t = BuildTemplate(recs, TwoAngleSpec(GetParam()), &summary);
  EXPECT_EQ(summary.accepted + summary.rejected, 12);
  ASSERT_EQ(t.num_angles(), 2);
  // The template, compared with the noise-free movement on the template's own length,
  // matches within a couple of degrees (noise is 1 deg per sample).
  const PreparedSeries truth = Execution(t.num_frames(), 0, 0.0, nullptr);
  dtw::DtwOptions o;
  const double d = dtw::Dtw(truth.degrees, t.mean_deg, o).normalized_distance;
  EXPECT_LT(d, 2.5);
  EXPECT_NEAR(t.mean_deg.col(0).maxCoeff(), 80.0, 4.0);
  EXPECT_NEAR(t.rom_mean_deg[0], 80.0 * 0.98, 5.0);  // 95th-5th percentile of sin^2
  EXPECT_TRUE((t.band_deg.array() >= t.spec.template_build.min_band_deg).all());
}

// Failed before the fix: the distances to the medoid were read from a row pointer of a
// column-major matrix (column 0 from the medoid's row on), so an arbitrary recording was
// rejected and the outlier kept.
TEST_P(TemplateBuild, RejectsAnOutlierRecording) {
  std::mt19937 rng(11);
  std::vector<TrainingRecording> recs;
  for (int k = 0; k < 10; ++k) recs.push_back({Execution(60, 2, 1.0, &rng), true, "s01", fmt::format("e{:02d}", k), "ok"});
  recs.push_back({Execution(60, 2, 1.0, &rng, 0.2), true, "s01", "e99", "outlier"});  // barely moves
  TemplateBuildSummary summary;
  BuildTemplate(recs, TwoAngleSpec(GetParam()), &summary);
  EXPECT_EQ(summary.rejected, 1);
  EXPECT_THAT(summary.rejected_sources, testing::ElementsAre("outlier"));
  // The distance reported for each recording is its own (the outlier is the farthest).
  ASSERT_EQ(summary.distances_to_initial.size(), 11u);
  EXPECT_EQ(std::max_element(summary.distances_to_initial.begin(), summary.distances_to_initial.end()) -
                summary.distances_to_initial.begin(),
            10);
}

INSTANTIATE_TEST_SUITE_P(Methods, TemplateBuild, testing::Values(TemplateMethod::kDba, TemplateMethod::kBlend));

MotionTemplate SyntheticTemplate() {
  std::mt19937 rng(3);
  std::vector<TrainingRecording> recs;
  for (int k = 0; k < 8; ++k) recs.push_back({Execution(60 + k, 2, 1.0, &rng), true, "s01", fmt::format("e{:02d}", k), ""});
  return BuildTemplate(recs, TwoAngleSpec(TemplateMethod::kDba));
}

TEST(Score, ZeroForTheTemplateItselfAndGrowsWithInjectedErrors) {
  const MotionTemplate t = SyntheticTemplate();
  PreparedSeries same;
  same.names = t.angles;
  same.degrees = t.mean_deg;
  same.missing_fraction = Eigen::VectorXd::Zero(2);
  same.mean_confidence = Eigen::VectorXd::Ones(2);
  const Evaluation e0 = EvaluatePrepared(t, same);
  EXPECT_NEAR(e0.dk_weighted_sum, 0.0, 1e-9);
  EXPECT_TRUE(e0.standard);
  double previous_dk = 0, previous_score = e0.score;
  for (double error_deg : {5.0, 10.0, 20.0, 40.0}) {
    PreparedSeries bad = same;
    // The arm stops short: the top of the movement is cut by error_deg.
    const double top = t.mean_deg.col(0).maxCoeff();
    bad.degrees.col(0) = bad.degrees.col(0).cwiseMin(top - error_deg);
    const Evaluation e = EvaluatePrepared(t, bad);
    EXPECT_GT(e.dk_weighted_sum, previous_dk) << error_deg;
    EXPECT_GT(e.score, previous_score) << error_deg;
    previous_dk = e.dk_weighted_sum;
    previous_score = e.score;
    if (error_deg >= 20) {
      EXPECT_FALSE(e.standard) << error_deg;
      ASSERT_FALSE(e.feedback.empty());
      EXPECT_THAT(e.feedback.front(), testing::HasSubstr("left shoulder abduction"));
    }
  }
}

TEST(Score, MostlyMissingAngleIsFlaggedNotScored) {
  const MotionTemplate t = SyntheticTemplate();
  PreparedSeries s;
  s.names = t.angles;
  s.degrees = t.mean_deg;
  s.degrees.col(1).setConstant(-50.0);  // filled-in garbage for a missing angle
  s.missing_fraction = Eigen::Vector2d(0.0, 0.9);
  s.mean_confidence = Eigen::Vector2d(1.0, 0.1);
  const Evaluation e = EvaluatePrepared(t, s);
  ASSERT_EQ(e.warnings.size(), 1u);
  EXPECT_THAT(e.warnings[0], testing::HasSubstr("left elbow flexion is missing in 90% of frames"));
  EXPECT_TRUE(e.standard);  // the garbage did not count
}

TEST(TemplateJson, RoundTripsAndRejectsDamage) {
  const MotionTemplate t = SyntheticTemplate();
  const MotionTemplate back = ParseTemplateJson(TemplateToJson(t), "mem");
  EXPECT_EQ(back.angles, t.angles);
  EXPECT_LT((back.mean_deg - t.mean_deg).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(back.model.feature_names, t.model.feature_names);
  EXPECT_NEAR(back.model.omega, t.model.omega, 1e-12);
  EXPECT_THAT([] { ParseTemplateJson("{\"format\": \"kinemo.template\", \"version\": 7}", "t.json"); },
              testing::ThrowsMessage<ParseError>(testing::HasSubstr("version 7 is not supported")));
  EXPECT_THAT([] { ParseTemplateJson("{\"format\": ", "t.json"); },
              testing::ThrowsMessage<ParseError>(testing::HasSubstr("t.json")));
  std::string text = TemplateToJson(t);
  text.replace(text.find("\"band_deg\""), 10, "\"band_xxx\"");
  EXPECT_THAT([&] { ParseTemplateJson(text, "t.json"); },
              testing::ThrowsMessage<ParseError>(testing::HasSubstr("mean_deg/band_deg")));
}

TEST(ActionSpecJson, ParsesDefaultsAndRejectsUnknownAngle) {
  const ActionSpec s = ParseActionSpecJson(R"({"id": "x", "angles": ["left_knee_flexion", {"name": "trunk_flexion", "weight": 2}]})", "x.json");
  ASSERT_EQ(s.angles.size(), 2u);
  EXPECT_EQ(s.angles[1].weight, 2.0);
  EXPECT_EQ(s.filter.kind, signal::FilterKind::kButterworth);
  const ActionSpec back = ParseActionSpecJson(ActionSpecToJson(s), "back");
  EXPECT_EQ(back.angles[0].name, "left_knee_flexion");
  EXPECT_THAT([] { ParseActionSpecJson(R"({"id": "x", "angles": ["tail_wag"]})", "x.json"); },
              testing::ThrowsMessage<ParseError>(testing::HasSubstr("unknown angle 'tail_wag'")));
  EXPECT_THAT([] { ParseActionSpecJson(R"({"id": "x", "angles": ["trunk_flexion"], "filter": {"kind": "butterworth", "cutoff_hz": 20}})", "x.json"); },
              testing::ThrowsMessage<ParseError>(testing::HasSubstr("cutoff")));
}

// A planar (atan2) angle that moves across +-180 deg: unwrapping each recording on its own
// leaves it on either branch (features.h re-centres each series' median into [-180,
// 180)), so half the recordings read 100..180 deg and half -260..-180 deg for one and the
// same movement. Before branch alignment the template averaged the two branches and
// feedback reported ~180 deg deviations ("168 deg short of the template") for a perfect
// execution (scripts/demo.sh showed one).
TEST(Score, PlanarAngleOnTheOtherBranchIsTheSameMovement) {
  std::mt19937 rng(5);
  const auto on_branch = [&](int k, double turns) {
    PreparedSeries s = Execution(60 + k, 2, 1.0, &rng);
    s.degrees.col(0).array() += 100.0 + 360.0 * turns;  // 100 .. 180 deg (or -260 .. -180)
    return s;
  };
  std::vector<TrainingRecording> recs;
  for (int k = 0; k < 8; ++k)
    recs.push_back({on_branch(k, k % 2 == 0 ? 0.0 : -1.0), true, fmt::format("s{:02d}", k % 4), fmt::format("e{:02d}", k), ""});
  const MotionTemplate t = BuildTemplate(recs, TwoAngleSpec(TemplateMethod::kDba));
  // One branch throughout: the template's range is the movement's 80 deg, not ~360.
  EXPECT_NEAR(t.rom_mean_deg[0], 80.0 * 0.98, 5.0);
  EXPECT_LT(t.mean_deg.col(0).maxCoeff() - t.mean_deg.col(0).minCoeff(), 100.0);
  for (double turns : {0.0, -1.0, 1.0}) {
    const Evaluation e = EvaluatePrepared(t, on_branch(3, turns));
    for (const auto& a : e.angles) EXPECT_LT(std::abs(a.worst_deviation_deg), 15.0) << a.angle << " turns " << turns;
    for (const auto& f : e.feedback) EXPECT_THAT(f, testing::Not(testing::HasSubstr("short of"))) << turns;
    EXPECT_TRUE(e.standard) << turns;
  }
}

TEST(BuildTemplate, NeedsTwoCorrectRecordings) {
  std::mt19937 rng(1);
  std::vector<TrainingRecording> one = {{Execution(50, 0, 1.0, &rng), true, "s01", "e01", ""}};
  EXPECT_THAT([&] { BuildTemplate(one, TwoAngleSpec(TemplateMethod::kDba)); },
              testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("at least 2 are needed")));
}

}  // namespace
}  // namespace kinemo::eval
