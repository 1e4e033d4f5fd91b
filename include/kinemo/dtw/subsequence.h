// Open-begin / open-end ("subsequence") DTW: where inside a long recording does a template
// match best (Mueller, "Fundamentals of Music Processing", 2015, sec. 7.2.3; Sakurai et
// al., "Stream monitoring under the time warping distance", ICDE 2007). The basis of
// repetition segmentation (k best non-overlapping matches) and of live matching
// (IncrementalSubsequenceMatcher).
//
// Template q (m x d, rows = frames) against series s (N x d). Template frame i is row i of
// the DP, series frame j its column. The match may start at any column and end at any
// column: U(0, j) = u(0, j) (free start), U(i, j) = u(i, j) + min(U(i-1, j-1), U(i-1, j),
// U(i, j-1)) for i >= 1 (U(i, -1) = +inf), and the best match ending at column j costs
// U(m-1, j). Each cell carries the start column and the length K of its optimal path
// (ties: diagonal, then (i-1, j), then (i, j-1)), so matches are known without
// backtracking. Local distances and weights as in dtw.h; no global window.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw {

// How candidate matches are ordered when picking the k best.
enum class MatchRanking {
  kDistance,            // the DP's own objective U(m-1, j) (standard subsequence DTW)
  kNormalizedDistance,  // U(m-1, j) / K of the same optimal path (paper-style D/K)
};

struct SubsequenceOptions {
  LocalDistance distance = LocalDistance::kEuclidean;
  Eigen::VectorXd dimension_weights;  // as DtwOptions::dimension_weights
  MatchRanking ranking = MatchRanking::kDistance;
  // Number of non-overlapping matches to report (best first). Fewer are returned when the
  // series has no room for more or max_distance cuts the list.
  int max_matches = 1;
  // Matches whose ranking value exceeds this are not reported. +inf = no limit.
  double max_ranking_value = std::numeric_limits<double>::infinity();
  // Matches covering fewer series frames than this are not reported (1 = any). Repetition
  // counting uses e.g. half the template length to skip degenerate partial matches.
  int min_match_frames = 1;
  // Backtrack and return each match's warping path (template frame i, series frame j).
  bool compute_path = false;
  bool IsValid(std::string* error) const;
};

struct SubsequenceMatch {
  int begin = 0;  // first series frame of the match
  int end = 0;    // last series frame of the match (inclusive)
  double distance = 0.0;             // U(m-1, end)
  int path_length = 0;               // K
  double normalized_distance = 0.0;  // distance / K
  WarpingPath path;                  // (i, j) with j in [begin, end], when compute_path
};

// For every series column j: the best match of the whole template ending at j.
struct SubsequenceProfile {
  Eigen::VectorXd distance;      // N values U(m-1, j)
  std::vector<int> begin;        // N start columns
  std::vector<int> path_length;  // N path lengths K
};
SubsequenceProfile ComputeSubsequenceProfile(const SequenceRef& query_template,
                                             const SequenceRef& series,
                                             const SubsequenceOptions& options = {});

// The k best non-overlapping matches, best first: candidates (one per end column, with the
// start of its optimal path) are taken in ranking order and kept when their frame interval
// [begin, end] overlaps no kept match. Throws InvalidArgument on bad input.
std::vector<SubsequenceMatch> FindSubsequenceMatches(const SequenceRef& query_template,
                                                     const SequenceRef& series,
                                                     const SubsequenceOptions& options = {});

// The best match ending at the frame just pushed.
struct StreamingMatch {
  std::int64_t begin = 0;  // first frame of the match (frames counted from 0 since Reset)
  std::int64_t end = 0;    // the frame just pushed
  double distance = std::numeric_limits<double>::infinity();
  int path_length = 0;
  double normalized_distance = std::numeric_limits<double>::infinity();
};

// Subsequence DTW one frame at a time (SPRING-style, Sakurai et al. 2007): Push() costs
// O(m d) time and the state is O(m) memory, independent of how long the stream runs.
// The matches equal those of ComputeSubsequenceProfile on the frames pushed so far
// (tests check this). Not thread-safe; one matcher per stream.
class IncrementalSubsequenceMatcher {
 public:
  // Copies the template. Throws InvalidArgument on an invalid template or options
  // (max_matches, min_match_frames, compute_path and the ranking are not used here).
  explicit IncrementalSubsequenceMatcher(const SequenceRef& query_template,
                                         const SubsequenceOptions& options = {});

  // Consumes one frame (d values, finite; throws InvalidArgument otherwise) and returns the
  // best match of the template ending at it.
  StreamingMatch Push(const Eigen::Ref<const Eigen::VectorXd>& frame);

  // Forgets everything pushed so far: the next frame is frame 0 again and no later match
  // can start before it (use after accepting a match to keep matches disjoint).
  void Reset();
  // Like Reset() but keeps counting frames: later matches start after the last pushed
  // frame, and begin/end keep their stream-wide numbering.
  void ForbidStartsUpToNow();

  // The DP column of the frame just pushed, one entry per template frame i: the cost
  // U(i, j), the first frame and the length K of that cell's optimal path. Open-end
  // matching reads where in the template the stream currently is (argmin_i U(i,j) / K),
  // e.g. the live repetition progress of the stream module. Empty before the first Push.
  const std::vector<double>& column_costs() const { return cost_; }
  const std::vector<std::int64_t>& column_begins() const { return begin_; }
  const std::vector<int>& column_lengths() const { return length_; }

  int template_length() const { return static_cast<int>(template_.rows()); }
  int dimensions() const { return static_cast<int>(template_.cols()); }
  std::int64_t frames_pushed() const { return frames_pushed_; }

 private:
  Eigen::MatrixXd template_;  // scaled by sqrt(weights), m x d
  LocalDistance distance_;
  std::vector<double> cost_;      // U(i, j-1) for the last column, m values
  std::vector<std::int64_t> begin_;  // start frame of each cell's path
  std::vector<int> length_;       // path length of each cell's path
  std::int64_t frames_pushed_ = 0;
  Eigen::VectorXd scaled_frame_;
  Eigen::VectorXd sqrt_weights_;
};

}  // namespace kinemo::dtw
