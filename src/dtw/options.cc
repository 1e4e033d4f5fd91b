// Option validation, enum names and input validation shared by every DTW entry point.
#include <cmath>
#include <string>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw {

std::string_view ToString(LocalDistance distance) {
  switch (distance) {
    case LocalDistance::kEuclidean: return "euclidean";
    case LocalDistance::kSquaredEuclidean: return "sqeuclidean";
  }
  return "unknown";
}

LocalDistance LocalDistanceFromString(std::string_view name) {
  if (name == "euclidean") return LocalDistance::kEuclidean;
  if (name == "sqeuclidean" || name == "squared_euclidean") return LocalDistance::kSquaredEuclidean;
  throw InvalidArgument(
      fmt::format("unknown DTW local distance '{}' (expected euclidean or sqeuclidean)", name));
}

std::string_view ToString(WindowKind window) {
  switch (window) {
    case WindowKind::kNone: return "none";
    case WindowKind::kSakoeChiba: return "sakoe_chiba";
    case WindowKind::kItakura: return "itakura";
  }
  return "unknown";
}

WindowKind WindowKindFromString(std::string_view name) {
  if (name == "none") return WindowKind::kNone;
  if (name == "sakoe_chiba" || name == "band") return WindowKind::kSakoeChiba;
  if (name == "itakura") return WindowKind::kItakura;
  throw InvalidArgument(fmt::format(
      "unknown DTW window '{}' (expected none, sakoe_chiba or itakura)", name));
}

bool DtwOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string message) {
    if (error) *error = std::move(message);
    return false;
  };
  for (Eigen::Index k = 0; k < dimension_weights.size(); ++k) {
    const double w = dimension_weights[k];
    if (!std::isfinite(w) || w < 0.0)
      return fail(fmt::format("dimension_weights[{}] = {} (expected a finite value >= 0)", k, w));
  }
  if (window == WindowKind::kSakoeChiba) {
    if (band_fraction < 0.0 && band_radius_frames < 0)
      return fail(fmt::format("band_radius_frames = {} (expected >= 0)", band_radius_frames));
    if (!std::isfinite(band_fraction))
      return fail(fmt::format("band_fraction = {} (expected a finite value)", band_fraction));
  }
  if (window == WindowKind::kItakura && !(itakura_max_slope > 1.0 && std::isfinite(itakura_max_slope)))
    return fail(fmt::format("itakura_max_slope = {} (expected a finite value > 1)", itakura_max_slope));
  if (std::isnan(abandon_above))
    return fail("abandon_above is NaN (expected a number or +inf)");
  return true;
}

void ValidateSequence(const SequenceRef& sequence, std::string_view name) {
  if (sequence.rows() < 1)
    throw InvalidArgument(fmt::format("DTW: {} is empty (expected at least one frame)", name));
  if (sequence.cols() < 1)
    throw InvalidArgument(
        fmt::format("DTW: {} has no columns (expected at least one dimension)", name));
  // Column-major scan: cheap, and the first offending entry is reported precisely.
  for (Eigen::Index k = 0; k < sequence.cols(); ++k)
    for (Eigen::Index i = 0; i < sequence.rows(); ++i) {
      const double v = sequence(i, k);
      if (!std::isfinite(v))
        throw InvalidArgument(fmt::format(
            "DTW: {} row {}, column {} is {} (expected a finite number; handle missing values "
            "with dtw::ApplyMissingValuePolicy first)",
            name, i, k, v));
    }
}

namespace internal {

void ValidateOptionsOrThrow(const DtwOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("DTW options: " + error);
}

void ValidatePair(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options,
                  std::string_view name_a, std::string_view name_b) {
  ValidateOptionsOrThrow(options);
  ValidateSequence(a, name_a);
  ValidateSequence(b, name_b);
  if (a.cols() != b.cols())
    throw InvalidArgument(fmt::format(
        "DTW: dimension mismatch: {} has {} columns, {} has {} (expected equal dimensions)",
        name_a, a.cols(), name_b, b.cols()));
  if (options.dimension_weights.size() != 0 && options.dimension_weights.size() != a.cols())
    throw InvalidArgument(fmt::format(
        "DTW options: dimension_weights has {} entries but the sequences have {} columns",
        options.dimension_weights.size(), a.cols()));
}

}  // namespace internal
}  // namespace kinemo::dtw
