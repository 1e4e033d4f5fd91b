// Hand-worked examples, windows, and bad input (messages asserted).
#include <cmath>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"
#include "reference.h"

namespace kinemo::dtw {
namespace {

using ::testing::HasSubstr;

using testing::Column;

DtwOptions WithPath() {
  DtwOptions o;
  o.compute_path = true;
  return o;
}

TEST(DtwExample, RepeatedFrameCostsNothing) {
  // b repeats a's middle frame: warping absorbs it, D = 0, K = 4.
  const DtwResult r = Dtw(Column({1, 2, 3}), Column({1, 2, 2, 3}), WithPath());
  EXPECT_EQ(r.distance, 0.0);
  EXPECT_EQ(r.path_length, 4);
  EXPECT_EQ(r.path, (WarpingPath{{0, 0}, {1, 1}, {1, 2}, {2, 3}}));
  EXPECT_EQ(r.normalized_distance, 0.0);
}

TEST(DtwExample, SingleFrameAgainstMany) {
  // Every frame of a must match b's only frame: D = sum |a_i - 1|.
  const DtwResult r = Dtw(Column({0, 0, 0}), Column({1}), WithPath());
  EXPECT_EQ(r.distance, 3.0);
  EXPECT_EQ(r.path_length, 3);
  EXPECT_EQ(r.normalized_distance, 1.0);
  EXPECT_EQ(r.path, (WarpingPath{{0, 0}, {1, 0}, {2, 0}}));
}

TEST(DtwExample, TieBreaksPreferTheDiagonal) {
  // u = |a_i - b_j|: rows [0 2], [1 1], [2 0]. U(2,1) = 0 + min(U(1,0) = 1 (diagonal),
  // U(1,1) = 1 (up), U(2,0) = 3): a tie, the diagonal wins.
  const DtwResult r = Dtw(Column({0, 1, 2}), Column({0, 2}), WithPath());
  EXPECT_EQ(r.distance, 1.0);
  EXPECT_EQ(r.path, (WarpingPath{{0, 0}, {1, 0}, {2, 1}}));
}

TEST(DtwExample, MultivariateEuclideanAndSquared) {
  Eigen::MatrixXd a(1, 2), b(1, 2);
  a << 0, 0;
  b << 3, 4;
  EXPECT_EQ(DtwDistance(a, b), 5.0);
  DtwOptions sq;
  sq.distance = LocalDistance::kSquaredEuclidean;
  EXPECT_EQ(DtwDistance(a, b, sq), 25.0);
  DtwOptions weighted;
  weighted.dimension_weights = Eigen::Vector2d(4.0, 0.0);  // sqrt(4 * 9) = 6
  EXPECT_EQ(DtwDistance(a, b, weighted), 6.0);
}

TEST(DtwExample, BandForcesTheDiagonal) {
  const Eigen::MatrixXd a = Column({1, 2, 3, 4}), b = Column({2, 3, 4, 5});
  EXPECT_EQ(DtwDistance(a, b), 2.0);  // 1->2, 2->2, 3->3, 4->4, 4->5
  DtwOptions band;
  band.window = WindowKind::kSakoeChiba;
  band.band_radius_frames = 0;
  EXPECT_EQ(DtwDistance(a, b, band), 4.0);  // only the diagonal
  band.band_radius_frames = 1;
  EXPECT_EQ(DtwDistance(a, b, band), 2.0);
}

TEST(DtwExample, PaperNormalisedDistance) {
  // D / K of eq. 13: a constant offset of 0.5 over 5 aligned frames gives D/K = 0.5.
  const DtwResult r = Dtw(Column({0, 1, 2, 3, 4}), Column({0.5, 1.5, 2.5, 3.5, 4.5}));
  EXPECT_DOUBLE_EQ(r.distance, 2.5);
  EXPECT_EQ(r.path_length, 5);
  EXPECT_DOUBLE_EQ(r.normalized_distance, 0.5);
}

TEST(DtwWindow, BandForEqualLengthsIsTheClassicSakoeChiba) {
  DtwOptions o;
  o.window = WindowKind::kSakoeChiba;
  o.band_radius_frames = 3;
  const WarpingWindow w = ComputeWindow(20, 20, o);
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) EXPECT_EQ(w.Contains(i, j), std::abs(i - j) <= 3) << i << "," << j;
  o.band_fraction = 0.1;  // ceil(0.1 * 1000) = 100
  const WarpingWindow w2 = ComputeWindow(1000, 1000, o);
  EXPECT_EQ(w2.row_begin[500], 400);
  EXPECT_EQ(w2.row_end[500], 600);
  EXPECT_EQ(w2.num_cells, 1000L * 201 - 100L * 101);
}

TEST(DtwWindow, BandIsSymmetricAndAlwaysAdmitsAPath) {
  std::mt19937 rng(3u);
  for (int c = 0; c < 500; ++c) {
    const int n = std::uniform_int_distribution<int>(1, 60)(rng);
    const int m = std::uniform_int_distribution<int>(1, 60)(rng);
    DtwOptions o;
    o.window = WindowKind::kSakoeChiba;
    o.band_radius_frames = std::uniform_int_distribution<int>(0, 10)(rng);
    const WarpingWindow w = ComputeWindow(n, m, o), t = ComputeWindow(m, n, o);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) ASSERT_EQ(w.Contains(i, j), t.Contains(j, i));
    // The reference widens one step at a time; it must land on the same cell set.
    const testing::RefWindow ref = testing::MakeRefWindow(n, m, o);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) ASSERT_EQ(w.Contains(i, j), static_cast<bool>(ref.allowed[i][j]));
  }
}

TEST(DtwWindow, ItakuraParallelogram) {
  DtwOptions o;
  o.window = WindowKind::kItakura;  // slope 2
  const WarpingWindow w = ComputeWindow(11, 11, o);
  EXPECT_EQ(w.row_begin[0], 0);
  EXPECT_EQ(w.row_end[0], 0);  // y <= 2x at x = 0 (repair keeps it connected)
  EXPECT_TRUE(w.Contains(5, 5));
  EXPECT_TRUE(w.Contains(4, 2));   // y = x/2 exactly: on the boundary
  EXPECT_FALSE(w.Contains(4, 1));  // below y = x/2
  EXPECT_FALSE(w.Contains(2, 5));  // above y = 2x
  EXPECT_EQ(w.row_end[10], 10);
  // Lengths more than a factor s apart: no cell satisfies all four lines near the
  // corners, the repair still yields a usable window.
  const WarpingWindow thin = ComputeWindow(5, 40, o);
  EXPECT_EQ(thin.row_begin[0], 0);
  EXPECT_EQ(thin.row_end[4], 39);
  for (int i = 0; i + 1 < 5; ++i) EXPECT_LE(thin.row_begin[i + 1], thin.row_end[i] + 1);
}

TEST(DtwErrors, DimensionMismatch) {
  try {
    DtwDistance(Eigen::MatrixXd::Zero(3, 2), Eigen::MatrixXd::Zero(4, 3));
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), HasSubstr("dimension mismatch"));
    EXPECT_THAT(e.what(), HasSubstr("2 columns"));
    EXPECT_THAT(e.what(), HasSubstr("3"));
  }
}

TEST(DtwErrors, EmptySequence) {
  EXPECT_THROW(
      {
        try {
          DtwDistance(Eigen::MatrixXd(0, 2), Eigen::MatrixXd::Zero(4, 2));
        } catch (const InvalidArgument& e) {
          EXPECT_THAT(e.what(), HasSubstr("first sequence is empty"));
          throw;
        }
      },
      InvalidArgument);
  EXPECT_THROW(DtwDistance(Eigen::MatrixXd::Zero(3, 0), Eigen::MatrixXd::Zero(3, 0)), InvalidArgument);
}

TEST(DtwErrors, NonFiniteValuesNameRowAndColumn) {
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(5, 3);
  b(4, 2) = std::nan("");
  try {
    Dtw(Eigen::MatrixXd::Zero(5, 3), b);
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), HasSubstr("second sequence row 4, column 2 is nan"));
  }
  b(4, 2) = INFINITY;
  EXPECT_THROW(Dtw(Eigen::MatrixXd::Zero(5, 3), b), InvalidArgument);
}

TEST(DtwErrors, InvalidOptions) {
  DtwOptions o;
  o.dimension_weights = Eigen::Vector2d(1.0, -1.0);
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("dimension_weights[1]"));
  EXPECT_THROW(DtwDistance(Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Zero(2, 2), o), InvalidArgument);
  DtwOptions wrong_size;
  wrong_size.dimension_weights = Eigen::Vector3d(1, 1, 1);
  EXPECT_THROW(DtwDistance(Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Zero(2, 2), wrong_size),
               InvalidArgument);
  DtwOptions itakura;
  itakura.window = WindowKind::kItakura;
  itakura.itakura_max_slope = 1.0;
  EXPECT_FALSE(itakura.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("itakura_max_slope"));
  DtwOptions band;
  band.window = WindowKind::kSakoeChiba;
  band.band_radius_frames = -2;
  EXPECT_FALSE(band.IsValid(&error));
  EXPECT_THROW(LocalDistanceFromString("manhattan"), InvalidArgument);
  EXPECT_EQ(LocalDistanceFromString(ToString(LocalDistance::kSquaredEuclidean)),
            LocalDistance::kSquaredEuclidean);
  EXPECT_EQ(WindowKindFromString(ToString(WindowKind::kItakura)), WindowKind::kItakura);
}

TEST(DtwErrors, PathForAHugeFullMatrixIsRefusedWithAHint) {
  const Eigen::MatrixXd a = Eigen::MatrixXd::Zero(20000, 1), b = Eigen::MatrixXd::Zero(20000, 1);
  try {
    Dtw(a, b, WithPath());
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), HasSubstr("Sakoe-Chiba band"));
  }
}

TEST(DtwLong, DistanceOnlyHandlesLongSequencesWithABand) {
  // 50 000 frames each: distance-only memory is O(min(n, m)); a shifted copy costs little.
  const int n = 50000;
  Eigen::MatrixXd a(n, 1), b(n, 1);
  for (int i = 0; i < n; ++i) {
    a(i, 0) = std::sin(i * 0.01);
    b(i, 0) = std::sin((i - 5) * 0.01);
  }
  DtwOptions band;
  band.window = WindowKind::kSakoeChiba;
  band.band_radius_frames = 20;
  const DtwResult r = Dtw(a, b, band);
  EXPECT_LT(r.normalized_distance, 0.01);
  EXPECT_GE(r.path_length, n);
  band.compute_path = true;
  const DtwResult p = Dtw(a, b, band);
  EXPECT_TRUE(testing::Near(p.distance, r.distance));
  EXPECT_EQ(p.path_length, r.path_length);
}

}  // namespace
}  // namespace kinemo::dtw
