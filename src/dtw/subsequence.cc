// Subsequence (open-begin/open-end) DTW, batch and incremental (subsequence.h).
// One recursion serves both: ComputeSubsequenceProfile pushes the series through an
// IncrementalSubsequenceMatcher, so the batch and live answers cannot diverge.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/subsequence.h"

namespace kinemo::dtw {
namespace {

using internal::kInf;

DtwOptions AsDtwOptions(const SubsequenceOptions& options) {
  DtwOptions dtw;
  dtw.distance = options.distance;
  dtw.dimension_weights = options.dimension_weights;
  return dtw;
}

}  // namespace

bool SubsequenceOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string message) {
    if (error) *error = std::move(message);
    return false;
  };
  if (!AsDtwOptions(*this).IsValid(error)) return false;
  if (max_matches < 1) return fail(fmt::format("max_matches = {} (expected >= 1)", max_matches));
  if (min_match_frames < 1)
    return fail(fmt::format("min_match_frames = {} (expected >= 1)", min_match_frames));
  if (std::isnan(max_ranking_value)) return fail("max_ranking_value is NaN");
  return true;
}

IncrementalSubsequenceMatcher::IncrementalSubsequenceMatcher(const SequenceRef& query_template,
                                                             const SubsequenceOptions& options)
    : distance_(options.distance) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("subsequence DTW options: " + error);
  ValidateSequence(query_template, "template");
  if (options.dimension_weights.size() != 0 &&
      options.dimension_weights.size() != query_template.cols())
    throw InvalidArgument(fmt::format(
        "subsequence DTW options: dimension_weights has {} entries but the template has {} columns",
        options.dimension_weights.size(), query_template.cols()));
  sqrt_weights_ = internal::SqrtWeights(options.dimension_weights);
  // Row-major storage would be nicer for frame access, but m x d col-major with an explicit
  // stride keeps one code path with the batch helpers.
  template_ = internal::ScaleColumns(query_template, sqrt_weights_);
  const int m = template_length();
  cost_.assign(m, kInf);
  begin_.assign(m, 0);
  length_.assign(m, 0);
  scaled_frame_.resize(template_.cols());
}

void IncrementalSubsequenceMatcher::Reset() {
  std::fill(cost_.begin(), cost_.end(), kInf);
  frames_pushed_ = 0;
}

void IncrementalSubsequenceMatcher::ForbidStartsUpToNow() {
  std::fill(cost_.begin(), cost_.end(), kInf);
}

StreamingMatch IncrementalSubsequenceMatcher::Push(const Eigen::Ref<const Eigen::VectorXd>& frame) {
  const Eigen::Index d = template_.cols();
  if (frame.size() != d)
    throw InvalidArgument(fmt::format(
        "subsequence DTW: frame {} has {} values, the template has {} dimensions", frames_pushed_,
        frame.size(), d));
  for (Eigen::Index k = 0; k < d; ++k)
    if (!std::isfinite(frame[k]))
      throw InvalidArgument(fmt::format(
          "subsequence DTW: frame {} value {} is {} (expected a finite number)", frames_pushed_, k,
          frame[k]));
  scaled_frame_ = frame;
  if (sqrt_weights_.size() != 0) scaled_frame_.array() *= sqrt_weights_.array();

  const std::int64_t j = frames_pushed_;
  const int m = template_length();
  const double* tmpl = template_.data();
  const Eigen::Index stride = template_.rows();
  // Row 0: free start (U(-1, *) = 0, diagonal preferred on ties).
  double diag = cost_[0];  // U(0, j-1), becomes the diagonal of row 1
  std::int64_t diag_begin = begin_[0];
  int diag_length = length_[0];
  cost_[0] = internal::LocalCost(tmpl, stride, scaled_frame_.data(), 1, d, distance_);
  begin_[0] = j;
  length_[0] = 1;
  for (int i = 1; i < m; ++i) {
    const double left = cost_[i];  // U(i, j-1)
    const double up = cost_[i - 1];  // U(i-1, j), already updated
    const std::int64_t left_begin = begin_[i];
    const int left_length = length_[i];
    double best;
    std::int64_t best_begin;
    int best_length;
    // Tie order: diagonal, then up, then left.
    const bool up_wins = up <= left;
    const double best_ul = up_wins ? up : left;
    if (diag <= best_ul) {
      best = diag, best_begin = diag_begin, best_length = diag_length;
    } else if (up_wins) {
      best = up, best_begin = begin_[i - 1], best_length = length_[i - 1];
    } else {
      best = left, best_begin = left_begin, best_length = left_length;
    }
    diag = left;
    diag_begin = left_begin;
    diag_length = left_length;
    cost_[i] = internal::LocalCost(tmpl + i, stride, scaled_frame_.data(), 1, d, distance_) + best;
    begin_[i] = best_begin;
    length_[i] = best_length + 1;
  }
  ++frames_pushed_;
  StreamingMatch match;
  match.end = j;
  match.distance = cost_[m - 1];
  if (std::isfinite(match.distance)) {
    match.begin = begin_[m - 1];
    match.path_length = length_[m - 1];
    match.normalized_distance = match.distance / match.path_length;
  } else {
    match.begin = j;  // no match can end here yet (fewer frames than needed since Reset)
  }
  return match;
}

SubsequenceProfile ComputeSubsequenceProfile(const SequenceRef& query_template,
                                             const SequenceRef& series,
                                             const SubsequenceOptions& options) {
  internal::ValidatePair(query_template, series, AsDtwOptions(options), "template", "series");
  IncrementalSubsequenceMatcher matcher(query_template, options);
  const int n = static_cast<int>(series.rows());
  SubsequenceProfile profile;
  profile.distance.resize(n);
  profile.begin.resize(n);
  profile.path_length.resize(n);
  Eigen::VectorXd frame(series.cols());
  for (int j = 0; j < n; ++j) {
    frame = series.row(j).transpose();
    const StreamingMatch match = matcher.Push(frame);
    profile.distance[j] = match.distance;
    profile.begin[j] = static_cast<int>(match.begin);
    profile.path_length[j] = match.path_length;
  }
  return profile;
}

std::vector<SubsequenceMatch> FindSubsequenceMatches(const SequenceRef& query_template,
                                                     const SequenceRef& series,
                                                     const SubsequenceOptions& options) {
  const SubsequenceProfile profile = ComputeSubsequenceProfile(query_template, series, options);
  const int n = static_cast<int>(series.rows());
  auto ranking_value = [&](int j) {
    return options.ranking == MatchRanking::kDistance ? profile.distance[j]
                                                      : profile.distance[j] / profile.path_length[j];
  };
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int x, int y) { return ranking_value(x) < ranking_value(y); });
  std::vector<SubsequenceMatch> matches;
  // Kept intervals, for the overlap test (k is small: a linear scan is fine).
  for (int end : order) {
    if (static_cast<int>(matches.size()) >= options.max_matches) break;
    const double value = ranking_value(end);
    if (!std::isfinite(value) || value > options.max_ranking_value) break;
    const int begin = profile.begin[end];
    if (end - begin + 1 < options.min_match_frames) continue;
    bool overlaps = false;
    for (const SubsequenceMatch& kept : matches)
      if (begin <= kept.end && kept.begin <= end) overlaps = true;
    if (overlaps) continue;
    SubsequenceMatch match;
    match.begin = begin;
    match.end = end;
    match.distance = profile.distance[end];
    match.path_length = profile.path_length[end];
    match.normalized_distance = match.distance / match.path_length;
    matches.push_back(std::move(match));
  }
  if (options.compute_path) {
    // The optimal subsequence path ending at `end` is the optimal plain DTW path of the
    // template against series[begin..end] (a path that idles in template row 0 costs at
    // least the one starting where it leaves row 0).
    DtwOptions dtw = AsDtwOptions(options);
    dtw.compute_path = true;
    for (SubsequenceMatch& match : matches) {
      DtwResult r = internal::RunDtw(query_template,
                                     series.middleRows(match.begin, match.end - match.begin + 1),
                                     dtw, true);
      match.path = std::move(r.path);
      for (PathStep& step : match.path) step.j += match.begin;
    }
  }
  return matches;
}

}  // namespace kinemo::dtw
