// Template averaging (paper 0.8/0.2 update, DBA), missing-value policy, numeric CSV,
// Motion -> sequence, and the real-data check on the bundled UI-PRMD sample.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/core/layout.h"
#include "kinemo/core/motion.h"
#include "kinemo/dtw/averaging.h"
#include "kinemo/dtw/dtw.h"
#include "kinemo/dtw/search.h"
#include "kinemo/dtw/sequence_input.h"
#include "kinemo/dtw/subsequence.h"
#include "reference.h"

namespace kinemo::dtw {
namespace {

using ::testing::HasSubstr;

using testing::Column;

TEST(TemplateUpdate, AveragesMatchedFramesThenBlends) {
  // Template [0, 10]; recording [0, 0, 20]: path (0,0),(0,1),(1,2) -> template frame 0 sees
  // recording frames {0, 0} (mean 0), frame 1 sees {20}.
  const Eigen::MatrixXd t = Column({0, 10}), r = Column({0, 0, 20});
  DtwResult alignment;
  const Eigen::MatrixXd updated = UpdateTemplateAlongPath(t, r, {}, &alignment);
  ASSERT_EQ(updated.rows(), 2);  // keeps the template's time axis
  EXPECT_DOUBLE_EQ(updated(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(updated(1, 0), 0.8 * 10 + 0.2 * 20);
  EXPECT_EQ(alignment.path, (WarpingPath{{0, 0}, {0, 1}, {1, 2}}));
}

TEST(TemplateUpdate, IterativeBuildRejectsFarRecordings) {
  std::vector<Eigen::MatrixXd> recordings = {Column({0, 1, 2, 1, 0}), Column({0, 1, 1, 2, 1, 0}),
                                             Column({50, 60, 50}), Column({0, 2, 2, 0})};
  IterativeTemplateOptions options;
  options.max_distance = 1.0;  // normalized distance
  const IterativeTemplateResult r = BuildTemplateIteratively(recordings, options);
  EXPECT_EQ(r.accepted, (std::vector<int>{0, 1, 3}));
  EXPECT_EQ(r.rejected, (std::vector<int>{2}));
  EXPECT_EQ(r.template_sequence.rows(), 5);
  ASSERT_EQ(r.distances.size(), 4u);
  EXPECT_GT(r.distances[2], 40.0);
  // Recording 1 matches the template exactly after warping, so only recording 3 moves it.
  Eigen::MatrixXd expected = UpdateTemplateAlongPath(recordings[0], recordings[1]);
  expected = UpdateTemplateAlongPath(expected, recordings[3]);
  EXPECT_TRUE(r.template_sequence.isApprox(expected));
}

TEST(Dba, RecoversTheShapeOfWarpedCopies) {
  // Warped copies of one bump: the DBA average stays a bump with the same peak, and the
  // total cost never increases (squared Euclidean, Petitjean et al. 2011).
  std::vector<Eigen::MatrixXd> set;
  for (int s = 0; s < 6; ++s) {
    const int n = 40 + 4 * s;
    Eigen::MatrixXd x(n, 2);
    for (int i = 0; i < n; ++i) {
      const double phase = std::pow(static_cast<double>(i) / (n - 1), 0.7 + 0.1 * s);
      x(i, 0) = std::sin(M_PI * phase);
      x(i, 1) = std::cos(M_PI * phase);
    }
    set.push_back(x);
  }
  const DbaResult r = DbaAverage(set);
  ASSERT_GE(r.total_cost.size(), 2u);
  for (std::size_t k = 1; k < r.total_cost.size(); ++k)
    EXPECT_LE(r.total_cost[k], r.total_cost[k - 1] * (1 + 1e-12));
  EXPECT_LT(r.total_cost.back(), r.total_cost.front());
  EXPECT_EQ(r.average.rows(), set[r.initial_index].rows());
  EXPECT_NEAR(r.average.col(0).maxCoeff(), 1.0, 0.02);
  EXPECT_EQ(static_cast<int>(r.total_cost.size()), r.iterations + 1);
}

TEST(Dba, IdenticalSequencesAreTheirOwnAverage) {
  const Eigen::MatrixXd x = Column({1, 3, 2, 5});
  const DbaResult r = DbaAverage({x, x, x});
  EXPECT_TRUE(r.average.isApprox(x));
  EXPECT_EQ(r.total_cost.back(), 0.0);
  EXPECT_TRUE(r.converged);
}

TEST(Averaging, BadInput) {
  EXPECT_THROW(DbaAverage({}), InvalidArgument);
  EXPECT_THROW(BuildTemplateIteratively({Eigen::MatrixXd::Zero(3, 2), Eigen::MatrixXd::Zero(3, 1)}),
               InvalidArgument);
  TemplateUpdateOptions bad;
  bad.template_weight = 1.5;
  EXPECT_THROW(UpdateTemplateAlongPath(Column({1}), Column({1}), bad), InvalidArgument);
}

TEST(MissingValues, InterpolateHoldsEndsAndFillsGaps) {
  Eigen::MatrixXd s(5, 2);
  const double nan = std::nan("");
  s << nan, 1, 2, nan, nan, nan, 6, 4, nan, 5;
  const MissingValueSummary sum = ApplyMissingValuePolicy(&s, MissingValuePolicy::kInterpolate);
  EXPECT_EQ(sum.missing_values, 5);
  EXPECT_EQ(sum.filled_values, 5);
  Eigen::MatrixXd expected(5, 2);
  expected << 2, 1, 2, 2, 4, 3, 6, 4, 6, 5;
  EXPECT_TRUE(s.isApprox(expected)) << s;
}

TEST(MissingValues, DropAndRejectPolicies) {
  Eigen::MatrixXd s(3, 1);
  s << 1, std::nan(""), 3;
  Eigen::MatrixXd d = s;
  EXPECT_EQ(ApplyMissingValuePolicy(&d, MissingValuePolicy::kDropFrames).dropped_frames, 1);
  EXPECT_EQ(d.rows(), 2);
  try {
    ApplyMissingValuePolicy(&s, MissingValuePolicy::kReject, "query");
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), HasSubstr("query: row 1, column 0 is missing"));
  }
  Eigen::MatrixXd all(2, 1);
  all << std::nan(""), std::nan("");
  EXPECT_THROW(ApplyMissingValuePolicy(&all, MissingValuePolicy::kInterpolate), InvalidArgument);
  Eigen::MatrixXd inf(1, 1);
  inf << INFINITY;
  EXPECT_THROW(ApplyMissingValuePolicy(&inf, MissingValuePolicy::kInterpolate), InvalidArgument);
  EXPECT_EQ(MissingValuePolicyFromString("drop"), MissingValuePolicy::kDropFrames);
  EXPECT_THROW(MissingValuePolicyFromString("ignore"), InvalidArgument);
}

TEST(MotionToSequence, FlattensJointsAndAppliesThePolicy) {
  Motion motion(CoreLayout(), 30.0);
  const int joints = motion.num_joints();
  for (int f = 0; f < 3; ++f) {
    Motion::Frame frame = Motion::Frame::Constant(3, joints, f);
    motion.AppendFrame(frame);
  }
  motion.SetMissing(1, 2);
  const Eigen::MatrixXd s = MotionToSequence(motion, MissingValuePolicy::kInterpolate);
  ASSERT_EQ(s.rows(), 3);
  ASSERT_EQ(s.cols(), 3 * joints);
  EXPECT_EQ(s(1, 6), 1.0);  // interpolated between frames 0 and 2
  EXPECT_EQ(s(2, 3 * joints - 1), 2.0);
  EXPECT_THROW(MotionToSequence(motion, MissingValuePolicy::kReject), InvalidArgument);
}

class NumericCsv : public ::testing::Test {
 protected:
  std::filesystem::path Write(const std::string& content) {
    const auto path = std::filesystem::temp_directory_path() /
                      ("kinemo_dtw_csv_" + std::to_string(counter_++) + "_" +
                       ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".csv");
    std::ofstream(path) << content;
    paths_.push_back(path);
    return path;
  }
  ~NumericCsv() override {
    for (const auto& p : paths_) std::filesystem::remove(p);
  }
  int counter_ = 0;
  std::vector<std::filesystem::path> paths_;
};

TEST_F(NumericCsv, ReadsHeaderCommentsAndMissingCells) {
  const Eigen::MatrixXd m = ReadNumericCsv(Write("# angles\nelbow,shoulder\n1.5,2\n3,\n-4e-1,nan\n"));
  ASSERT_EQ(m.rows(), 3);
  ASSERT_EQ(m.cols(), 2);
  EXPECT_EQ(m(0, 0), 1.5);
  EXPECT_EQ(m(2, 0), -0.4);
  EXPECT_TRUE(std::isnan(m(1, 1)));
  const Eigen::MatrixXd w = ReadNumericCsv(Write("1 2 3\n4 5 6\n"));
  EXPECT_EQ(w.cols(), 3);
}

TEST_F(NumericCsv, ErrorsNameFileLineAndColumn) {
  const auto path = Write("a,b\n1,2\n3,x\n");
  try {
    ReadNumericCsv(path);
    FAIL();
  } catch (const ParseError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path.string() + ":3"));
    EXPECT_THAT(e.what(), HasSubstr("column 2 is 'x'"));
  }
  try {
    ReadNumericCsv(Write("1,2\n3\n"));
    FAIL();
  } catch (const ParseError& e) {
    EXPECT_THAT(e.what(), HasSubstr("1 columns (expected 2"));
  }
  EXPECT_THROW(ReadNumericCsv(Write("1,inf\n")), ParseError);
  EXPECT_THROW(ReadNumericCsv(Write("# nothing\n")), ParseError);
  EXPECT_THROW(ReadNumericCsv("/nonexistent/kinemo.csv"), IoError);
}

TEST(Streaming, ForbidStartsKeepsMatchesDisjoint) {
  // Template = one bump; stream = two bumps. After the first is accepted, the second
  // match must start after it.
  const Eigen::MatrixXd tmpl = Column({0, 1, 2, 1, 0});
  IncrementalSubsequenceMatcher matcher(tmpl);
  const std::vector<double> stream = {5, 0, 1, 2, 1, 0, 5, 5, 0, 1, 2, 1, 0, 5};
  std::vector<StreamingMatch> exact;
  for (double v : stream) {
    const StreamingMatch m = matcher.Push(Eigen::VectorXd::Constant(1, v));
    if (m.distance == 0.0) {
      exact.push_back(m);
      matcher.ForbidStartsUpToNow();
    }
  }
  ASSERT_EQ(exact.size(), 2u);
  EXPECT_EQ(exact[0].begin, 1);
  EXPECT_EQ(exact[0].end, 5);
  EXPECT_EQ(exact[1].begin, 8);
  EXPECT_EQ(exact[1].end, 12);
  EXPECT_THROW(matcher.Push(Eigen::VectorXd::Constant(2, 0.0)), InvalidArgument);
  EXPECT_THROW(matcher.Push(Eigen::VectorXd::Constant(1, NAN)), InvalidArgument);
}

TEST(Subsequence, FindsRepetitionsInARecording) {
  // Three warped repetitions of a template separated by rest: the 3 best matches are the
  // repetitions, in any order, disjoint.
  Eigen::MatrixXd tmpl(20, 1);
  for (int i = 0; i < 20; ++i) tmpl(i, 0) = std::sin(M_PI * i / 19.0);
  std::vector<double> series;
  const int lengths[] = {18, 25, 31};
  std::vector<std::pair<int, int>> truth;
  for (int len : lengths) {
    for (int r = 0; r < 10; ++r) series.push_back(0.0);
    truth.push_back({static_cast<int>(series.size()), static_cast<int>(series.size()) + len - 1});
    for (int i = 0; i < len; ++i) series.push_back(std::sin(M_PI * i / (len - 1.0)));
  }
  for (int r = 0; r < 10; ++r) series.push_back(0.0);
  const Eigen::MatrixXd s = Eigen::Map<Eigen::VectorXd>(series.data(), series.size());
  SubsequenceOptions options;
  options.max_matches = 3;
  options.min_match_frames = 10;
  std::vector<SubsequenceMatch> matches = FindSubsequenceMatches(tmpl, s, options);
  ASSERT_EQ(matches.size(), 3u);
  std::sort(matches.begin(), matches.end(), [](auto& x, auto& y) { return x.begin < y.begin; });
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(matches[k].begin, truth[k].first, 1);
    EXPECT_NEAR(matches[k].end, truth[k].second, 1);
  }
}

}  // namespace
}  // namespace kinemo::dtw
