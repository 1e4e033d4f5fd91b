#include "kinemo/signal/filters.h"

#include <cmath>
#include <limits>
#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"

namespace kinemo::signal {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTol = 1e-9;

Series Column(std::initializer_list<double> values) {
  Series s(values.size(), 1);
  int i = 0;
  for (double v : values) s(i++, 0) = v;
  return s;
}

Series Sine(double f_hz, double rate_hz, int n, double amplitude = 1.0) {
  Series s(n, 1);
  for (int i = 0; i < n; ++i) s(i, 0) = amplitude * std::sin(2 * std::numbers::pi * f_hz * i / rate_hz);
  return s;
}

// Amplitude of the middle part (away from the edges) of a filtered sine.
double MiddleAmplitude(const Series& s) {
  const int n = static_cast<int>(s.rows());
  return s.col(0).segment(n / 4, n / 2).cwiseAbs().maxCoeff();
}

TEST(MovingAverage, CenteredMatchesHandComputedValues) {
  const Series x = Column({1, 2, 3, 4, 10});
  MovingWindowOptions o{.window_frames = 3};
  const Series y = MovingAverage(x, o);
  EXPECT_NEAR(y(0, 0), 1.5, kTol);  // truncated window: (1 + 2) / 2
  EXPECT_NEAR(y(1, 0), 2.0, kTol);
  EXPECT_NEAR(y(2, 0), 3.0, kTol);
  EXPECT_NEAR(y(3, 0), 17.0 / 3, kTol);
  EXPECT_NEAR(y(4, 0), 7.0, kTol);
}

TEST(MovingAverage, CausalUsesOnlyPastFrames) {
  const Series x = Column({0, 0, 0, 9, 0});
  MovingWindowOptions o{.window_frames = 3, .alignment = WindowAlignment::kCausal};
  const Series y = MovingAverage(x, o);
  EXPECT_NEAR(y(2, 0), 0.0, kTol);  // the spike at frame 3 is not seen before it happens
  EXPECT_NEAR(y(3, 0), 3.0, kTol);
  EXPECT_NEAR(y(4, 0), 3.0, kTol);
}

TEST(MovingMedian, RemovesSingleFrameSpike) {
  const Series x = Column({1, 1, 50, 1, 1});
  const Series y = MovingMedian(x, {.window_frames = 3});
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(y(i, 0), 1.0, kTol) << i;
}

TEST(MovingWindow, MissingSamplesSkipOrPropagate) {
  const Series x = Column({1, kNaN, 3, 5, 7});
  const Series skip = MovingAverage(x, {.window_frames = 3, .missing = MissingPolicy::kSkip});
  EXPECT_TRUE(std::isnan(skip(1, 0)));  // never invents the missing sample
  EXPECT_NEAR(skip(2, 0), 4.0, kTol);   // (3 + 5) / 2
  const Series prop = MovingAverage(x, {.window_frames = 3, .missing = MissingPolicy::kPropagate});
  EXPECT_TRUE(std::isnan(prop(0, 0)));
  EXPECT_TRUE(std::isnan(prop(2, 0)));
  EXPECT_NEAR(prop(3, 0), 5.0, kTol);
}

TEST(MovingWindow, RejectsInvalidWidthWithMessage) {
  EXPECT_THAT([] { MovingAverage(Column({1, 2}), {.window_frames = 0}); },
              testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("window_frames must be >= 1")));
}

TEST(Butterworth, DesignHasUnitDcGainAndHalfPowerAtCutoff) {
  for (int order : {1, 2, 3, 4, 6}) {
    ButterworthOptions o{.cutoff_hz = 4.0, .rate_hz = 50.0, .order = order};
    const auto sections = DesignButterworthLowPass(o);
    EXPECT_NEAR(ButterworthMagnitude(sections, 0.0, 50.0), 1.0, 1e-12) << order;
    EXPECT_NEAR(ButterworthMagnitude(sections, 4.0, 50.0), 1.0 / std::sqrt(2.0), 1e-9) << order;
    // Monotone fall-off above the cutoff, steeper for higher orders.
    EXPECT_LT(ButterworthMagnitude(sections, 12.0, 50.0), ButterworthMagnitude(sections, 8.0, 50.0));
  }
}

TEST(Butterworth, FiltFiltFrequencyResponseIsSquaredMagnitudeWithZeroPhase) {
  const double rate = 100.0;
  ButterworthOptions o{.cutoff_hz = 5.0, .rate_hz = rate, .order = 2};
  const auto sections = DesignButterworthLowPass(o);
  for (double f : {1.0, 3.0, 5.0, 8.0, 15.0}) {
    const Series x = Sine(f, rate, 2000);
    const Series y = ButterworthFiltFilt(x, o);
    const double h = ButterworthMagnitude(sections, f, rate);
    EXPECT_NEAR(MiddleAmplitude(y), h * h, 0.01) << f << " Hz";
    // Zero phase: the filtered sine is in phase with the input (correlation sign and peak
    // position agree); check the sample-wise ratio in the middle.
    const int mid = 1000 + static_cast<int>(std::lround(rate / (4 * f)));  // near a peak
    if (h * h > 0.1) {
      EXPECT_NEAR(y(mid, 0) / x(mid, 0), h * h, 0.02) << f << " Hz";
    }
  }
}

TEST(Butterworth, EdgePaddingKeepsLinearTrendWithoutTransient) {
  Series x(60, 1);
  for (int i = 0; i < 60; ++i) x(i, 0) = 2.0 + 0.5 * i;
  const Series y = ButterworthFiltFilt(x, {.cutoff_hz = 3.0, .rate_hz = 30.0});
  // Odd reflection continues the line through both ends; what remains is the small start-up
  // transient of the steady-state initial conditions (which assume a constant, not a ramp):
  // under 0.1% of the 29.5-unit range, ends included.
  const double padded_error = (y - x).cwiseAbs().maxCoeff();
  EXPECT_LT(padded_error, 0.03);
  // Without padding the ends bend visibly.
  const Series unpadded = ButterworthFiltFilt(x, {.cutoff_hz = 3.0, .rate_hz = 30.0, .padding_per_order = 0});
  EXPECT_GT((unpadded - x).cwiseAbs().maxCoeff(), 5 * padded_error);
}

TEST(Butterworth, MissingSamplesSplitTheSeriesAndStayMissing) {
  Series x = Sine(1.0, 30.0, 90);
  x(40, 0) = kNaN;
  const Series y = ButterworthFiltFilt(x, {.cutoff_hz = 3.0, .rate_hz = 30.0});
  EXPECT_TRUE(std::isnan(y(40, 0)));
  EXPECT_TRUE(y.col(0).head(40).allFinite());
  EXPECT_TRUE(y.col(0).tail(49).allFinite());
}

TEST(Butterworth, RejectsCutoffAboveNyquist) {
  EXPECT_THAT([] { ButterworthFiltFilt(Column({1, 2, 3}), {.cutoff_hz = 20.0, .rate_hz = 30.0}); },
              testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("cutoff_hz must be in")));
}

TEST(OneEuro, ConstantSignalPassesAndStepIsFollowedWithLag) {
  OneEuroFilter f(1, {.min_cutoff_hz = 1.0, .beta = 0.0});
  Eigen::VectorXd v(1);
  v << 5.0;
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(f.Filter(v, i / 30.0)[0], 5.0, kTol);
  v << 6.0;
  const double first = f.Filter(v, 10 / 30.0)[0];
  EXPECT_GT(first, 5.0);
  EXPECT_LT(first, 6.0);
  // With beta = 0 it is a first-order low-pass: alpha = 1 / (1 + tau / dt).
  const double tau = 1.0 / (2 * std::numbers::pi * 1.0), dt = 1 / 30.0;
  EXPECT_NEAR(first, 5.0 + 1.0 / (1.0 + tau / dt), 1e-9);
}

TEST(OneEuro, HigherBetaReducesLagOnFastMotion) {
  const Series ramp = [] {
    Series s(60, 1);
    for (int i = 0; i < 60; ++i) s(i, 0) = 3.0 * i;  // 90 units/s
    return s;
  }();
  const Series slow = OneEuroFilterSeries(ramp, 30.0, {.min_cutoff_hz = 1.0, .beta = 0.0});
  const Series fast = OneEuroFilterSeries(ramp, 30.0, {.min_cutoff_hz = 1.0, .beta = 0.1});
  EXPECT_LT(std::abs(fast(59, 0) - ramp(59, 0)), 0.5 * std::abs(slow(59, 0) - ramp(59, 0)));
}

TEST(OneEuro, MissingChannelKeepsStateAndTimeMustIncrease) {
  OneEuroFilter f(2);
  Eigen::VectorXd v(2);
  v << 1.0, kNaN;
  const auto out = f.Filter(v, 0.0);
  EXPECT_NEAR(out[0], 1.0, kTol);
  EXPECT_TRUE(std::isnan(out[1]));
  v << 1.0, 2.0;
  EXPECT_NEAR(f.Filter(v, 0.1)[1], 2.0, kTol);  // first present sample of channel 1
  EXPECT_THAT([&] { f.Filter(v, 0.1); }, testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("does not increase")));
}

TEST(FillGaps, InterpolatesShortGapsOnly) {
  const Series x = Column({0, kNaN, 2, kNaN, kNaN, kNaN, 6, kNaN});
  const Series y = FillGaps(x, 2);
  EXPECT_NEAR(y(1, 0), 1.0, kTol);
  EXPECT_TRUE(std::isnan(y(3, 0)));  // gap of 3 > 2
  EXPECT_TRUE(std::isnan(y(7, 0)));  // trailing: no right neighbour
}

TEST(Resample, ToRateAndLengthInterpolateLinearly) {
  const Series x = Column({0, 10, 20, 30});
  const Series y = ResampleToRate(x, {0.0, 0.1, 0.2, 0.3}, 20.0);  // 10 Hz -> 20 Hz
  ASSERT_EQ(y.rows(), 7);
  EXPECT_NEAR(y(1, 0), 5.0, kTol);
  EXPECT_NEAR(y(6, 0), 30.0, kTol);
  const Series z = ResampleToLength(x, 7);
  EXPECT_NEAR(z(3, 0), 15.0, kTol);
  Series gap = Column({0, kNaN, 20});
  const Series g = ResampleToLength(gap, 5);
  EXPECT_TRUE(std::isnan(g(1, 0)));  // between a present and a missing sample
  EXPECT_NEAR(g(0, 0), 0.0, kTol);
  EXPECT_THAT([&] { ResampleToRate(x, {0.0, 0.2, 0.1, 0.3}, 10.0); },
              testing::ThrowsMessage<InvalidArgument>(testing::HasSubstr("not finite and increasing")));
}

TEST(ApplyFilter, DispatchesByKindAndNamesRoundTrip) {
  for (FilterKind k : {FilterKind::kNone, FilterKind::kMovingAverage, FilterKind::kMovingMedian,
                       FilterKind::kButterworth, FilterKind::kOneEuro}) {
    EXPECT_EQ(FilterKindFromString(ToString(k)), k);
    FilterOptions o;
    o.kind = k;
    const Series x = Sine(0.5, 30.0, 90, 10.0);
    const Series y = ApplyFilter(x, o, 30.0);
    ASSERT_EQ(y.rows(), 90);
    // A slow sine passes every filter nearly unchanged in the middle.
    EXPECT_NEAR(MiddleAmplitude(y), 10.0, 1.5) << ToString(k);
  }
  EXPECT_THROW(FilterKindFromString("kalman"), InvalidArgument);
}

}  // namespace
}  // namespace kinemo::signal
