#include "kinemo/signal/filters.h"

#include <algorithm>
#include <array>
#include <limits>
#include <cmath>
#include <complex>
#include <numbers>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::signal {
namespace {

bool IsPresent(double v) { return std::isfinite(v); }

template <typename Options>
void ThrowIfInvalid(const Options& options, const char* what) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(fmt::format("{}: {}", what, error));
}

// Window [first, last] of frame i for a window of w frames, truncated to [0, n).
void WindowBounds(int i, int n, const MovingWindowOptions& o, int* first, int* last) {
  if (o.alignment == WindowAlignment::kCentered) {
    *first = i - (o.window_frames - 1) / 2;
    *last = i + o.window_frames / 2;
  } else {
    *first = i - o.window_frames + 1;
    *last = i;
  }
  *first = std::max(*first, 0);
  *last = std::min(*last, n - 1);
}

enum class WindowStatistic { kMean, kMedian };

Series MovingWindow(const Series& input, const MovingWindowOptions& options,
                    WindowStatistic statistic) {
  ThrowIfInvalid(options, "moving window filter");
  const int n = static_cast<int>(input.rows());
  Series out(input.rows(), input.cols());
  std::vector<double> window;
  window.reserve(options.window_frames);
  for (int c = 0; c < input.cols(); ++c) {
    for (int i = 0; i < n; ++i) {
      if (!IsPresent(input(i, c))) {
        out(i, c) = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      int first = 0, last = 0;
      WindowBounds(i, n, options, &first, &last);
      window.clear();
      bool any_missing = false;
      for (int k = first; k <= last; ++k) {
        if (IsPresent(input(k, c)))
          window.push_back(input(k, c));
        else
          any_missing = true;
      }
      if (any_missing && options.missing == MissingPolicy::kPropagate) {
        out(i, c) = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      if (statistic == WindowStatistic::kMean) {
        double sum = 0;
        for (double v : window) sum += v;
        out(i, c) = sum / static_cast<double>(window.size());
      } else {
        const size_t mid = window.size() / 2;
        std::nth_element(window.begin(), window.begin() + mid, window.end());
        double median = window[mid];
        if (window.size() % 2 == 0) {
          median = 0.5 * (median + *std::max_element(window.begin(), window.begin() + mid));
        }
        out(i, c) = median;
      }
    }
  }
  return out;
}

// Direct form II transposed, one section; z holds the two state values.
double StepSection(const BiquadSection& s, double x, double* z) {
  const double y = s.b0 * x + z[0];
  z[0] = s.b1 * x - s.a1 * y + z[1];
  z[1] = s.b2 * x - s.a2 * y;
  return y;
}

// Runs the cascade over `x` in place, starting from the steady state of a constant input
// equal to x[0] (scipy's lfilter_zi * x[0]), so the output starts without a transient.
void CascadeInPlace(const std::vector<BiquadSection>& sections, std::vector<double>* x) {
  if (x->empty()) return;
  std::vector<std::array<double, 2>> state(sections.size());
  double level = (*x)[0];
  for (size_t k = 0; k < sections.size(); ++k) {
    const auto& s = sections[k];
    const double gain = (s.b0 + s.b1 + s.b2) / (1.0 + s.a1 + s.a2);
    const double y = gain * level;
    state[k][1] = s.b2 * level - s.a2 * y;
    state[k][0] = s.b1 * level - s.a1 * y + state[k][1];
    level = y;
  }
  for (double& v : *x) {
    double y = v;
    for (size_t k = 0; k < sections.size(); ++k) y = StepSection(sections[k], y, state[k].data());
    v = y;
  }
}

void FiltFiltRun(const std::vector<BiquadSection>& sections, int padding, const double* in,
                 int n, double* out) {
  if (n < 2) {
    for (int i = 0; i < n; ++i) out[i] = in[i];
    return;
  }
  const int pad = std::min(padding, n - 1);
  std::vector<double> x;
  x.reserve(n + 2 * pad);
  // Odd (point) reflection about the end samples keeps value and slope continuous.
  for (int k = pad; k >= 1; --k) x.push_back(2.0 * in[0] - in[k]);
  for (int i = 0; i < n; ++i) x.push_back(in[i]);
  for (int k = 1; k <= pad; ++k) x.push_back(2.0 * in[n - 1] - in[n - 1 - k]);
  CascadeInPlace(sections, &x);
  std::reverse(x.begin(), x.end());
  CascadeInPlace(sections, &x);
  std::reverse(x.begin(), x.end());
  for (int i = 0; i < n; ++i) out[i] = x[pad + i];
}

}  // namespace

std::string_view ToString(WindowAlignment alignment) {
  return alignment == WindowAlignment::kCentered ? "centered" : "causal";
}
WindowAlignment WindowAlignmentFromString(std::string_view name) {
  if (name == "centered" || name == "centred") return WindowAlignment::kCentered;
  if (name == "causal") return WindowAlignment::kCausal;
  throw InvalidArgument(fmt::format("unknown window alignment '{}' (expected centered or causal)", name));
}

std::string_view ToString(MissingPolicy policy) {
  return policy == MissingPolicy::kSkip ? "skip" : "propagate";
}
MissingPolicy MissingPolicyFromString(std::string_view name) {
  if (name == "skip") return MissingPolicy::kSkip;
  if (name == "propagate") return MissingPolicy::kPropagate;
  throw InvalidArgument(fmt::format("unknown missing-value policy '{}' (expected skip or propagate)", name));
}

bool MovingWindowOptions::IsValid(std::string* error) const {
  if (window_frames < 1) {
    if (error) *error = fmt::format("window_frames must be >= 1, got {}", window_frames);
    return false;
  }
  return true;
}

Series MovingAverage(const Series& input, const MovingWindowOptions& options) {
  return MovingWindow(input, options, WindowStatistic::kMean);
}
Series MovingMedian(const Series& input, const MovingWindowOptions& options) {
  return MovingWindow(input, options, WindowStatistic::kMedian);
}

bool ButterworthOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string message) {
    if (error) *error = std::move(message);
    return false;
  };
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) return fail(fmt::format("rate_hz must be > 0, got {}", rate_hz));
  if (!(cutoff_hz > 0) || !(cutoff_hz < 0.5 * rate_hz))
    return fail(fmt::format("cutoff_hz must be in (0, rate/2 = {}), got {}", 0.5 * rate_hz, cutoff_hz));
  if (order < 1 || order > 8) return fail(fmt::format("order must be in 1..8, got {}", order));
  if (padding_per_order < 0) return fail(fmt::format("padding_per_order must be >= 0, got {}", padding_per_order));
  return true;
}

std::vector<BiquadSection> DesignButterworthLowPass(const ButterworthOptions& options) {
  ThrowIfInvalid(options, "Butterworth low-pass");
  const double fs = options.rate_hz;
  const int order = options.order;
  // Pre-warped analog cutoff so the digital -3 dB point lands exactly on cutoff_hz.
  const double warped = 2.0 * fs * std::tan(std::numbers::pi * options.cutoff_hz / fs);
  std::vector<BiquadSection> sections;
  for (int k = 0; k < order / 2; ++k) {
    // Analog prototype pole in the left half plane, upper of a conjugate pair.
    const double theta = std::numbers::pi * (2.0 * k + order + 1) / (2.0 * order);
    const std::complex<double> s = warped * std::complex<double>(std::cos(theta), std::sin(theta));
    const std::complex<double> z = (2.0 * fs + s) / (2.0 * fs - s);
    BiquadSection sec;
    sec.a1 = -2.0 * z.real();
    sec.a2 = std::norm(z);
    const double gain = (1.0 + sec.a1 + sec.a2) / 4.0;  // unit gain at DC; zeros at z = -1
    sec.b0 = gain;
    sec.b1 = 2.0 * gain;
    sec.b2 = gain;
    sections.push_back(sec);
  }
  if (order % 2 == 1) {
    const double pole = (2.0 * fs - warped) / (2.0 * fs + warped);
    BiquadSection sec;
    sec.a1 = -pole;
    sec.b0 = sec.b1 = (1.0 - pole) / 2.0;
    sections.push_back(sec);
  }
  return sections;
}

double ButterworthMagnitude(const std::vector<BiquadSection>& sections, double f_hz, double rate_hz) {
  const double w = 2.0 * std::numbers::pi * f_hz / rate_hz;
  const std::complex<double> z1 = std::polar(1.0, -w), z2 = std::polar(1.0, -2.0 * w);
  std::complex<double> h = 1.0;
  for (const auto& s : sections) h *= (s.b0 + s.b1 * z1 + s.b2 * z2) / (1.0 + s.a1 * z1 + s.a2 * z2);
  return std::abs(h);
}

Series ButterworthFiltFilt(const Series& input, const ButterworthOptions& options) {
  const auto sections = DesignButterworthLowPass(options);
  const int padding = options.padding_per_order * (options.order + 1);
  const int n = static_cast<int>(input.rows());
  Series out = Series::Constant(input.rows(), input.cols(), std::numeric_limits<double>::quiet_NaN());
  std::vector<double> run;
  for (int c = 0; c < input.cols(); ++c) {
    int i = 0;
    while (i < n) {
      if (!IsPresent(input(i, c))) {
        ++i;
        continue;
      }
      int end = i;
      run.clear();
      while (end < n && IsPresent(input(end, c))) run.push_back(input(end++, c));
      std::vector<double> filtered(run.size());
      FiltFiltRun(sections, padding, run.data(), static_cast<int>(run.size()), filtered.data());
      for (int k = i; k < end; ++k) out(k, c) = filtered[k - i];
      i = end;
    }
  }
  return out;
}

bool OneEuroOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string message) {
    if (error) *error = std::move(message);
    return false;
  };
  if (!(min_cutoff_hz > 0) || !std::isfinite(min_cutoff_hz))
    return fail(fmt::format("min_cutoff_hz must be > 0, got {}", min_cutoff_hz));
  if (!(beta >= 0) || !std::isfinite(beta)) return fail(fmt::format("beta must be >= 0, got {}", beta));
  if (!(derivative_cutoff_hz > 0) || !std::isfinite(derivative_cutoff_hz))
    return fail(fmt::format("derivative_cutoff_hz must be > 0, got {}", derivative_cutoff_hz));
  return true;
}

OneEuroFilter::OneEuroFilter(int channels, const OneEuroOptions& options) : options_(options) {
  ThrowIfInvalid(options, "One Euro filter");
  if (channels < 1) throw InvalidArgument(fmt::format("One Euro filter: channels must be >= 1, got {}", channels));
  value_ = Eigen::VectorXd::Zero(channels);
  derivative_ = Eigen::VectorXd::Zero(channels);
  last_time_s_ = Eigen::VectorXd::Constant(channels, std::numeric_limits<double>::quiet_NaN());
}

void OneEuroFilter::Reset() {
  value_.setZero();
  derivative_.setZero();
  last_time_s_.setConstant(std::numeric_limits<double>::quiet_NaN());
}

Eigen::VectorXd OneEuroFilter::Filter(const Eigen::VectorXd& sample, double time_s) {
  if (sample.size() != value_.size())
    throw InvalidArgument(fmt::format("One Euro filter: sample has {} channels, expected {}",
                                      sample.size(), value_.size()));
  if (!std::isfinite(time_s)) throw InvalidArgument("One Euro filter: time is not finite");
  // Smoothing factor of an exponential low-pass with cutoff fc at step dt (Casiez eq. 1-2).
  auto alpha = [](double cutoff_hz, double dt) {
    const double tau = 1.0 / (2.0 * std::numbers::pi * cutoff_hz);
    return 1.0 / (1.0 + tau / dt);
  };
  Eigen::VectorXd out(sample.size());
  for (int c = 0; c < sample.size(); ++c) {
    if (!IsPresent(sample[c])) {
      out[c] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    if (std::isnan(last_time_s_[c])) {
      value_[c] = sample[c];
      derivative_[c] = 0.0;
    } else {
      const double dt = time_s - last_time_s_[c];
      if (!(dt > 0))
        throw InvalidArgument(fmt::format("One Euro filter: time {} s does not increase (previous {} s)",
                                          time_s, last_time_s_[c]));
      const double raw_derivative = (sample[c] - value_[c]) / dt;
      derivative_[c] += alpha(options_.derivative_cutoff_hz, dt) * (raw_derivative - derivative_[c]);
      const double cutoff = options_.min_cutoff_hz + options_.beta * std::abs(derivative_[c]);
      value_[c] += alpha(cutoff, dt) * (sample[c] - value_[c]);
    }
    last_time_s_[c] = time_s;
    out[c] = value_[c];
  }
  return out;
}

Series OneEuroFilterSeries(const Series& input, double rate_hz, const OneEuroOptions& options) {
  if (!(rate_hz > 0)) throw InvalidArgument(fmt::format("One Euro filter: rate_hz must be > 0, got {}", rate_hz));
  Series out(input.rows(), input.cols());
  if (input.cols() == 0) return out;
  OneEuroFilter filter(static_cast<int>(input.cols()), options);
  for (int i = 0; i < input.rows(); ++i) out.row(i) = filter.Filter(input.row(i).transpose(), i / rate_hz).transpose();
  return out;
}

Series FillGaps(const Series& input, int max_gap_frames) {
  if (max_gap_frames < 0) throw InvalidArgument(fmt::format("FillGaps: max_gap_frames must be >= 0, got {}", max_gap_frames));
  Series out = input;
  const int n = static_cast<int>(input.rows());
  for (int c = 0; c < input.cols(); ++c) {
    int last_present = -1;
    for (int i = 0; i < n; ++i) {
      if (!IsPresent(input(i, c))) continue;
      const int gap = i - last_present - 1;
      if (last_present >= 0 && gap > 0 && gap <= max_gap_frames) {
        for (int k = last_present + 1; k < i; ++k) {
          const double t = static_cast<double>(k - last_present) / (i - last_present);
          out(k, c) = (1 - t) * input(last_present, c) + t * input(i, c);
        }
      }
      last_present = i;
    }
  }
  return out;
}

namespace {
// Linear interpolation of column c at fractional row position `pos`.
double InterpolateAt(const Series& input, int c, double pos) {
  const int n = static_cast<int>(input.rows());
  int i0 = static_cast<int>(std::floor(pos));
  i0 = std::clamp(i0, 0, n - 1);
  const int i1 = std::min(i0 + 1, n - 1);
  const double t = pos - i0;
  if (t <= 1e-12) return input(i0, c);  // NaN stays NaN
  if (t >= 1.0 - 1e-12) return input(i1, c);
  return (1 - t) * input(i0, c) + t * input(i1, c);  // NaN if either is missing
}
}  // namespace

Series ResampleToRate(const Series& input, const std::vector<double>& times_s, double rate_hz) {
  if (static_cast<Eigen::Index>(times_s.size()) != input.rows())
    throw InvalidArgument(fmt::format("ResampleToRate: {} times for {} frames", times_s.size(), input.rows()));
  if (!(rate_hz > 0) || !std::isfinite(rate_hz))
    throw InvalidArgument(fmt::format("ResampleToRate: rate_hz must be > 0, got {}", rate_hz));
  for (size_t i = 0; i < times_s.size(); ++i) {
    if (!std::isfinite(times_s[i]) || (i > 0 && !(times_s[i] > times_s[i - 1])))
      throw InvalidArgument(fmt::format("ResampleToRate: time {} ({}) is not finite and increasing", i, times_s[i]));
  }
  if (input.rows() <= 1) return input;
  const double t0 = times_s.front(), t1 = times_s.back();
  // A tiny tolerance keeps the last sample when the span is an exact multiple of 1/rate.
  const int count = static_cast<int>(std::floor((t1 - t0) * rate_hz + 1e-9)) + 1;
  Series out(count, input.cols());
  size_t j = 0;
  for (int k = 0; k < count; ++k) {
    const double t = t0 + k / rate_hz;
    while (j + 2 < times_s.size() && times_s[j + 1] <= t) ++j;
    const double span = times_s[j + 1] - times_s[j];
    const double pos = j + std::clamp((t - times_s[j]) / span, 0.0, 1.0);
    for (int c = 0; c < input.cols(); ++c) out(k, c) = InterpolateAt(input, c, pos);
  }
  return out;
}

Series ResampleToLength(const Series& input, int num_frames) {
  if (num_frames < 1) throw InvalidArgument(fmt::format("ResampleToLength: num_frames must be >= 1, got {}", num_frames));
  if (input.rows() == 0) throw InvalidArgument("ResampleToLength: empty series");
  Series out(num_frames, input.cols());
  const double scale = num_frames > 1 ? static_cast<double>(input.rows() - 1) / (num_frames - 1) : 0.0;
  for (int k = 0; k < num_frames; ++k)
    for (int c = 0; c < input.cols(); ++c) out(k, c) = InterpolateAt(input, c, k * scale);
  return out;
}

std::string_view ToString(FilterKind kind) {
  switch (kind) {
    case FilterKind::kNone: return "none";
    case FilterKind::kMovingAverage: return "moving_average";
    case FilterKind::kMovingMedian: return "moving_median";
    case FilterKind::kButterworth: return "butterworth";
    case FilterKind::kOneEuro: return "one_euro";
  }
  return "none";
}

FilterKind FilterKindFromString(std::string_view name) {
  for (FilterKind k : {FilterKind::kNone, FilterKind::kMovingAverage, FilterKind::kMovingMedian,
                       FilterKind::kButterworth, FilterKind::kOneEuro})
    if (ToString(k) == name) return k;
  throw InvalidArgument(fmt::format(
      "unknown filter '{}' (expected none, moving_average, moving_median, butterworth, one_euro)", name));
}

bool FilterOptions::IsValid(std::string* error) const {
  switch (kind) {
    case FilterKind::kNone: return true;
    case FilterKind::kMovingAverage:
    case FilterKind::kMovingMedian: return window.IsValid(error);
    case FilterKind::kButterworth: {
      // The rate is supplied at ApplyFilter time; check the rest with a placeholder that
      // admits any cutoff, and the cutoff against the real rate there.
      ButterworthOptions b = butterworth;
      b.rate_hz = std::max(b.rate_hz, 2.0 * b.cutoff_hz + 1.0);
      return b.IsValid(error);
    }
    case FilterKind::kOneEuro: return one_euro.IsValid(error);
  }
  return true;
}

Series ApplyFilter(const Series& input, const FilterOptions& options, double rate_hz) {
  ThrowIfInvalid(options, "filter");
  switch (options.kind) {
    case FilterKind::kNone: return input;
    case FilterKind::kMovingAverage: return MovingAverage(input, options.window);
    case FilterKind::kMovingMedian: return MovingMedian(input, options.window);
    case FilterKind::kButterworth: {
      ButterworthOptions b = options.butterworth;
      b.rate_hz = rate_hz;
      return ButterworthFiltFilt(input, b);
    }
    case FilterKind::kOneEuro: return OneEuroFilterSeries(input, rate_hz, options.one_euro);
  }
  return input;
}

}  // namespace kinemo::signal
