// Filters for joint and joint-angle time series (METHOD.md step 5 and beyond).
//
// Every filter works on a matrix of samples: one row per frame, one column per channel
// (e.g. one joint angle per column). Missing samples are NaN. What each filter does with
// them is part of its contract (see MissingPolicy and each function); no filter ever turns
// a missing sample into a made-up number unless asked to (FillGaps).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace kinemo::signal {

// Rows = frames, columns = channels. NaN = missing.
using Series = Eigen::MatrixXd;

// Where the sliding window sits relative to the output frame.
enum class WindowAlignment {
  kCentered,  // frames [i - w/2, i + w/2]: zero lag, needs future frames (offline)
  kCausal,    // frames [i - w + 1, i]: only past frames (live use), lags by (w - 1) / 2
};
std::string_view ToString(WindowAlignment alignment);
WindowAlignment WindowAlignmentFromString(std::string_view name);  // throws InvalidArgument

// What a filter does with missing (NaN) samples.
enum class MissingPolicy {
  // The output is missing wherever the input is; elsewhere only present samples are
  // used (a window average over the present samples in the window).
  kSkip,
  // The output is missing wherever any sample the filter would use is missing.
  kPropagate,
};
std::string_view ToString(MissingPolicy policy);
MissingPolicy MissingPolicyFromString(std::string_view name);  // throws InvalidArgument

// The paper's sliding-window filter with adjustable width (METHOD.md step 5).
struct MovingWindowOptions {
  // Window width in frames, >= 1. 5 frames = 0.17 s at 30 Hz: wide enough to remove the
  // frame-to-frame jitter of Kinect joints, narrow against a 2-4 s repetition.
  int window_frames = 5;
  WindowAlignment alignment = WindowAlignment::kCentered;
  MissingPolicy missing = MissingPolicy::kSkip;

  bool IsValid(std::string* error) const;
};

// Moving average. Near the ends the window is truncated to the frames that exist (no
// padding, so no invented samples). Throws InvalidArgument on invalid options.
Series MovingAverage(const Series& input, const MovingWindowOptions& options = {});
// Moving median (robust to single-frame spikes such as Kinect joint swaps).
Series MovingMedian(const Series& input, const MovingWindowOptions& options = {});

// Zero-phase Butterworth low-pass, run forward and backward (filtfilt), the biomechanics
// default (Winter, Biomechanics and Motor Control of Human Movement, 4th ed., ch. 3).
struct ButterworthOptions {
  // Cutoff in Hz; must be below the Nyquist frequency rate_hz / 2. 6 Hz is Winter's
  // usual choice for whole-body kinematics.
  double cutoff_hz = 6.0;
  // Sampling rate of the series in Hz.
  double rate_hz = 30.0;
  // Order of the single pass (1-8); the zero-phase result has twice the attenuation in
  // dB. 2 passes of a 2nd-order filter = the classic "4th-order zero-lag" filter.
  int order = 2;
  // Samples of odd (point-reflected) padding at each end, in units of the filter order,
  // to suppress edge transients (scipy's filtfilt default is 3 * (order + 1) samples).
  int padding_per_order = 3;

  bool IsValid(std::string* error) const;
};

// Second-order sections (b0 b1 b2 a1 a2, a0 = 1) of a digital Butterworth low-pass via
// the bilinear transform with pre-warping (the -3 dB point of one pass is exactly at the
// cutoff). Odd orders end with a first-order section (b2 = a2 = 0).
struct BiquadSection {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};
std::vector<BiquadSection> DesignButterworthLowPass(const ButterworthOptions& options);
// |H(f)| of one pass of the designed filter at frequency `f_hz`.
double ButterworthMagnitude(const std::vector<BiquadSection>& sections, double f_hz,
                            double rate_hz);

// Zero-phase low-pass of each column. Missing samples split a column into runs of present
// samples; each run is filtered on its own (with its own edge padding, shortened for
// short runs); missing samples stay missing.
Series ButterworthFiltFilt(const Series& input, const ButterworthOptions& options = {});

// One Euro filter (Casiez, Roussel, Vogel, CHI 2012): an adaptive low-pass for live
// streams, smooth when still, responsive when moving. Causal, one sample at a time.
struct OneEuroOptions {
  // Cutoff at zero speed in Hz (jitter when still vs lag). Casiez et al. suggest starting
  // at 1 Hz and tuning.
  double min_cutoff_hz = 1.0;
  // Cutoff increase per unit of speed (units of the signal per second); 0 = a fixed
  // low-pass at min_cutoff_hz. The value is signal-dependent; 0.007 suits degrees.
  double beta = 0.007;
  // Cutoff of the derivative's low-pass in Hz (Casiez et al.: 1 Hz).
  double derivative_cutoff_hz = 1.0;

  bool IsValid(std::string* error) const;
};

class OneEuroFilter {
 public:
  // `channels` values per sample. Throws InvalidArgument on invalid options.
  OneEuroFilter(int channels, const OneEuroOptions& options = {});

  // Filters one sample taken at `time_s` (strictly increasing). Missing channels (NaN)
  // give NaN and leave that channel's state untouched, so the next present sample
  // continues from the last one seen. Throws InvalidArgument on a wrong size or a time
  // that does not increase.
  Eigen::VectorXd Filter(const Eigen::VectorXd& sample, double time_s);
  void Reset();

 private:
  OneEuroOptions options_;
  Eigen::VectorXd value_, derivative_;
  Eigen::VectorXd last_time_s_;  // per channel; NaN before the first sample
};

// Offline convenience: the One Euro filter over a series sampled at `rate_hz`.
Series OneEuroFilterSeries(const Series& input, double rate_hz, const OneEuroOptions& options = {});

// Linear interpolation over gaps of at most `max_gap_frames` missing samples between two
// present ones; longer gaps and missing samples at either end stay missing.
Series FillGaps(const Series& input, int max_gap_frames);

// Resamples a series with sample times `times_s` (increasing) onto a uniform grid at
// `rate_hz` from times_s.front() to times_s.back(), by linear interpolation. An output
// sample between a present and a missing input sample is missing.
Series ResampleToRate(const Series& input, const std::vector<double>& times_s, double rate_hz);
// Resamples to exactly `num_frames` frames spanning the same interval (linear).
Series ResampleToLength(const Series& input, int num_frames);

// The kind of filter an action spec asks for, by name ("none", "moving_average",
// "moving_median", "butterworth", "one_euro"), and the one entry point that applies it.
enum class FilterKind { kNone, kMovingAverage, kMovingMedian, kButterworth, kOneEuro };
std::string_view ToString(FilterKind kind);
FilterKind FilterKindFromString(std::string_view name);  // throws InvalidArgument

struct FilterOptions {
  FilterKind kind = FilterKind::kButterworth;
  MovingWindowOptions window;
  ButterworthOptions butterworth;
  OneEuroOptions one_euro;

  bool IsValid(std::string* error) const;
};

// Applies the filter of `options` to a series sampled at `rate_hz` (which overrides the
// rate inside the Butterworth options).
Series ApplyFilter(const Series& input, const FilterOptions& options, double rate_hz);

}  // namespace kinemo::signal
