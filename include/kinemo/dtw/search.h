// Nearest-template search with lower bounds and early abandoning (exact: returns what a
// brute-force loop over Dtw() returns), and the all-pairs distance matrix (multi-threaded).
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <tuple>
#include <vector>

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"
#include "kinemo/dtw/lower_bounds.h"

namespace kinemo::dtw {

struct SearchOptions {
  DtwOptions dtw;  // compute_path and abandon_above are managed by the search
  int k = 1;       // number of nearest templates to return
  // Cascade (Rakthanmanon et al., "Searching and mining trillions of time series
  // subsequences under DTW", KDD 2012): LB_Kim, then LB_Keogh in both directions, then
  // DTW that abandons once it exceeds the current k-th best. Each stage can be switched
  // off (for measurements); the result does not change.
  bool use_lb_kim = true;
  bool use_lb_keogh = true;
  bool use_early_abandoning = true;
  bool IsValid(std::string* error) const;
};

struct Neighbor {
  int index = -1;  // into the template library
  double distance = 0.0;
  int path_length = 0;
  double normalized_distance = 0.0;
};

struct SearchSummary {
  int num_templates = 0;
  int pruned_by_lb_kim = 0;
  int pruned_by_lb_keogh = 0;
  int abandoned_dtw = 0;  // DTW started but abandoned early
  int full_dtw = 0;       // DTW run to the end
  // Fraction of templates never given a complete DTW: (pruned + abandoned) / templates.
  double pruning_rate() const {
    return num_templates == 0 ? 0.0
                              : 1.0 - static_cast<double>(full_dtw) / num_templates;
  }
};

struct SearchResult {
  std::vector<Neighbor> neighbors;  // nearest first, min(k, templates) entries; ties by index
  SearchSummary summary;
};

// An immutable template library; Search() is const and thread-safe. The templates' LB_Keogh
// envelopes depend on the query length and the window; they are computed on first use
// and cached (a few recent query lengths), as in the UCR suite.
class TemplateLibrary {
 public:
  // Every template must be valid (ValidateSequence) and have the same number of columns.
  // Throws InvalidArgument otherwise.
  explicit TemplateLibrary(std::vector<Eigen::MatrixXd> templates);

  int size() const { return static_cast<int>(templates_.size()); }
  int dimensions() const { return dimensions_; }
  const Eigen::MatrixXd& at(int index) const { return templates_.at(index); }

  // The k nearest templates to `query` by DTW distance (ranking by D, not D/K; D/K is
  // reported). Exact.
  SearchResult Search(const SequenceRef& query, const SearchOptions& options = {}) const;
  // The same answer by plain Dtw() on every template (the reference, and the baseline the
  // benchmark compares with).
  SearchResult SearchBruteForce(const SequenceRef& query, const SearchOptions& options = {}) const;

 private:
  // (query length, window kind, band radius, band fraction, Itakura slope).
  using EnvelopeKey = std::tuple<int, int, int, double, double>;
  std::shared_ptr<const std::vector<Envelope>> TemplateEnvelopes(int query_length,
                                                                 const DtwOptions& options) const;

  std::vector<Eigen::MatrixXd> templates_;
  int dimensions_ = 0;
  mutable std::mutex cache_mutex_;
  mutable std::map<EnvelopeKey, std::shared_ptr<const std::vector<Envelope>>> envelope_cache_;
};

struct AllPairsOptions {
  DtwOptions dtw;       // compute_path is ignored
  int num_threads = 0;  // 0 = std::thread::hardware_concurrency()
  bool IsValid(std::string* error) const;
};
struct AllPairsResult {
  Eigen::MatrixXd distance;             // symmetric, zero diagonal
  Eigen::MatrixXd normalized_distance;  // D / K
  Eigen::MatrixXi path_length;
};
// DTW between every pair of sequences (each computed once, mirrored).
AllPairsResult AllPairsDtw(const std::vector<Eigen::MatrixXd>& sequences,
                           const AllPairsOptions& options = {});
// DTW of every row sequence against every column sequence (queries x templates).
AllPairsResult CrossDtw(const std::vector<Eigen::MatrixXd>& rows,
                        const std::vector<Eigen::MatrixXd>& cols,
                        const AllPairsOptions& options = {});

}  // namespace kinemo::dtw
