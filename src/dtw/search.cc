// Nearest-template search (LB_Kim -> LB_Keogh -> early-abandoning DTW) and all-pairs
// matrices on std::thread (search.h).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <numeric>
#include <thread>

#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/lower_bounds.h"
#include "kinemo/dtw/search.h"

namespace kinemo::dtw {
namespace {

using internal::kInf;

bool NeighborLess(const Neighbor& x, const Neighbor& y) {
  return x.distance < y.distance || (x.distance == y.distance && x.index < y.index);
}

void ValidateSearchOptions(const SearchOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("search options: " + error);
}

// The current k best, sorted; threshold() is the k-th distance (+inf while fewer than k).
class TopK {
 public:
  explicit TopK(int k) : k_(k) {}
  double threshold() const { return static_cast<int>(best_.size()) < k_ ? kInf : best_.back().distance; }
  void Offer(const Neighbor& n) {
    auto it = std::lower_bound(best_.begin(), best_.end(), n, NeighborLess);
    best_.insert(it, n);
    if (static_cast<int>(best_.size()) > k_) best_.pop_back();
  }
  std::vector<Neighbor> Take() { return std::move(best_); }

 private:
  int k_;
  std::vector<Neighbor> best_;
};

}  // namespace

bool SearchOptions::IsValid(std::string* error) const {
  if (!dtw.IsValid(error)) return false;
  if (k < 1) {
    if (error) *error = fmt::format("k = {} (expected >= 1)", k);
    return false;
  }
  return true;
}

TemplateLibrary::TemplateLibrary(std::vector<Eigen::MatrixXd> templates)
    : templates_(std::move(templates)) {
  if (templates_.empty()) throw InvalidArgument("TemplateLibrary: no templates given");
  dimensions_ = static_cast<int>(templates_[0].cols());
  for (std::size_t t = 0; t < templates_.size(); ++t) {
    ValidateSequence(templates_[t], fmt::format("template {}", t));
    if (templates_[t].cols() != dimensions_)
      throw InvalidArgument(fmt::format("TemplateLibrary: template {} has {} columns, template 0 has {}",
                                        t, templates_[t].cols(), dimensions_));
  }
}

SearchResult TemplateLibrary::SearchBruteForce(const SequenceRef& query,
                                               const SearchOptions& options) const {
  ValidateSearchOptions(options);
  DtwOptions dtw = options.dtw;
  dtw.compute_path = false;
  dtw.abandon_above = kInf;
  TopK top(options.k);
  SearchResult result;
  result.summary.num_templates = size();
  for (int t = 0; t < size(); ++t) {
    internal::ValidatePair(query, templates_[t], dtw, "query", "template");
    const DtwResult r = internal::RunDtw(query, templates_[t], dtw, true);
    top.Offer({t, r.distance, r.path_length, r.normalized_distance});
    ++result.summary.full_dtw;
  }
  result.neighbors = top.Take();
  return result;
}

std::shared_ptr<const std::vector<Envelope>> TemplateLibrary::TemplateEnvelopes(
    int query_length, const DtwOptions& options) const {
  const EnvelopeKey key{query_length, static_cast<int>(options.window), options.band_radius_frames,
                        options.band_fraction, options.itakura_max_slope};
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    auto it = envelope_cache_.find(key);
    if (it != envelope_cache_.end()) return it->second;
  }
  auto envelopes = std::make_shared<std::vector<Envelope>>(templates_.size());
  for (std::size_t t = 0; t < templates_.size(); ++t) {
    const WarpingWindow window =
        ComputeWindow(query_length, static_cast<int>(templates_[t].rows()), options);
    internal::ComputeEnvelopeUnchecked(templates_[t], window, &(*envelopes)[t].lower,
                                       &(*envelopes)[t].upper);
  }
  // A handful of query lengths is typical (fixed-length windows); bound the memory anyway.
  constexpr std::size_t kMaxCachedQueryLengths = 16;
  std::lock_guard<std::mutex> lock(cache_mutex_);
  if (envelope_cache_.size() >= kMaxCachedQueryLengths) envelope_cache_.clear();
  envelope_cache_.emplace(key, envelopes);
  return envelopes;
}

SearchResult TemplateLibrary::Search(const SequenceRef& query, const SearchOptions& options) const {
  ValidateSearchOptions(options);
  DtwOptions dtw = options.dtw;
  dtw.compute_path = false;
  dtw.abandon_above = kInf;
  internal::ValidatePair(query, templates_[0], dtw, "query", "template 0");
  const int n = static_cast<int>(query.rows());
  const int count = size();
  const Eigen::MatrixXd query_copy = query;  // contiguous, reused for every bound
  const Eigen::VectorXd& weights = dtw.dimension_weights;

  // Stage 1 (LB_Kim) and stage 2a (LB_Keogh, query against each template's envelope) for
  // every template, then DTW in increasing bound order, so the nearest templates come
  // first and the k-th best distance tightens early.
  std::vector<double> kim(count, 0.0), keogh(count, 0.0);
  std::shared_ptr<const std::vector<Envelope>> envelopes;
  if (options.use_lb_keogh) envelopes = TemplateEnvelopes(n, dtw);
  for (int t = 0; t < count; ++t) {
    if (options.use_lb_kim) kim[t] = internal::LbKimUnchecked(query_copy, templates_[t], weights, dtw.distance);
    if (options.use_lb_keogh)
      keogh[t] = internal::LbKeoghUnchecked(query_copy, (*envelopes)[t].lower, (*envelopes)[t].upper,
                                            weights, dtw.distance, kInf);
  }
  std::vector<int> order(count);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
    return std::max(kim[x], keogh[x]) < std::max(kim[y], keogh[y]);
  });

  // Stage 2b: the reverse LB_Keogh (each template against the query's envelope), computed
  // only for templates that survive 2a; one query envelope per template length.
  std::map<int, Envelope> query_envelopes;
  TopK top(options.k);
  SearchResult result;
  result.summary.num_templates = count;
  for (int t : order) {
    const double threshold = top.threshold();
    // Strictly greater: a template whose bound equals the k-th distance may still tie it,
    // and ties are broken by index exactly as in the brute force.
    if (kim[t] > threshold) {
      ++result.summary.pruned_by_lb_kim;
      continue;
    }
    if (keogh[t] > threshold) {
      ++result.summary.pruned_by_lb_keogh;
      continue;
    }
    const int m = static_cast<int>(templates_[t].rows());
    if (options.use_lb_keogh && threshold < kInf) {
      auto it = query_envelopes.find(m);
      if (it == query_envelopes.end()) {
        const WarpingWindow window = internal::TransposeWindow(ComputeWindow(n, m, dtw));
        Envelope env;
        internal::ComputeEnvelopeUnchecked(query_copy, window, &env.lower, &env.upper);
        it = query_envelopes.emplace(m, std::move(env)).first;
      }
      const double reverse = internal::LbKeoghUnchecked(templates_[t], it->second.lower,
                                                        it->second.upper, weights, dtw.distance,
                                                        threshold);
      if (reverse > threshold) {
        ++result.summary.pruned_by_lb_keogh;
        continue;
      }
    }
    DtwOptions run = dtw;
    if (options.use_early_abandoning) run.abandon_above = threshold;
    const DtwResult r = internal::RunDtw(query_copy, templates_[t], run, true);
    if (r.abandoned) {
      ++result.summary.abandoned_dtw;
      continue;
    }
    ++result.summary.full_dtw;
    top.Offer({t, r.distance, r.path_length, r.normalized_distance});
  }
  result.neighbors = top.Take();
  return result;
}

bool AllPairsOptions::IsValid(std::string* error) const {
  if (!dtw.IsValid(error)) return false;
  if (num_threads < 0) {
    if (error) *error = fmt::format("num_threads = {} (expected >= 0)", num_threads);
    return false;
  }
  return true;
}

namespace {

// Runs job(0..num_jobs-1) on a small pool; the first exception is rethrown.
template <typename Job>
void ParallelFor(int num_jobs, int num_threads, const Job& job) {
  if (num_threads <= 0) num_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  num_threads = std::max(1, std::min(num_threads, num_jobs));
  std::atomic<int> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (int i; (i = next.fetch_add(1)) < num_jobs;) {
      try {
        job(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = num_jobs;
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < num_threads; ++t) threads.emplace_back(worker);
  worker();
  for (std::thread& thread : threads) thread.join();
  if (failure) std::rethrow_exception(failure);
}

AllPairsResult PairsImpl(const std::vector<Eigen::MatrixXd>& rows,
                         const std::vector<Eigen::MatrixXd>& cols, bool symmetric,
                         const AllPairsOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("all-pairs options: " + error);
  DtwOptions dtw = options.dtw;
  dtw.compute_path = false;
  dtw.abandon_above = kInf;
  const int nr = static_cast<int>(rows.size()), nc = static_cast<int>(cols.size());
  auto check_set = [&](const std::vector<Eigen::MatrixXd>& set, const char* what) {
    for (std::size_t i = 0; i < set.size(); ++i) {
      ValidateSequence(set[i], fmt::format("{} {}", what, i));
      const auto& first = rows.empty() ? set[0] : rows[0];
      if (set[i].cols() != first.cols())
        throw InvalidArgument(fmt::format("all-pairs DTW: {} {} has {} columns, expected {}", what, i,
                                          set[i].cols(), first.cols()));
    }
  };
  check_set(rows, "sequence");
  if (!symmetric) check_set(cols, "column sequence");
  if (nr > 0 && dtw.dimension_weights.size() != 0 && dtw.dimension_weights.size() != rows[0].cols())
    throw InvalidArgument("all-pairs DTW: dimension_weights size differs from the sequences' columns");

  std::vector<std::pair<int, int>> jobs;
  for (int i = 0; i < nr; ++i)
    for (int j = symmetric ? i + 1 : 0; j < nc; ++j) jobs.emplace_back(i, j);
  AllPairsResult result;
  result.distance = Eigen::MatrixXd::Zero(nr, nc);
  result.normalized_distance = Eigen::MatrixXd::Zero(nr, nc);
  result.path_length = Eigen::MatrixXi::Zero(nr, nc);
  if (symmetric)
    for (int i = 0; i < nr; ++i) result.path_length(i, i) = static_cast<int>(rows[i].rows());
  ParallelFor(static_cast<int>(jobs.size()), options.num_threads, [&](int job) {
    const auto [i, j] = jobs[job];
    const DtwResult r = internal::RunDtw(rows[i], cols[j], dtw, true);
    // Distinct (i, j) per job: no two threads write the same entries.
    result.distance(i, j) = r.distance;
    result.normalized_distance(i, j) = r.normalized_distance;
    result.path_length(i, j) = r.path_length;
    if (symmetric) {
      result.distance(j, i) = r.distance;
      result.normalized_distance(j, i) = r.normalized_distance;
      result.path_length(j, i) = r.path_length;
    }
  });
  return result;
}

}  // namespace

AllPairsResult AllPairsDtw(const std::vector<Eigen::MatrixXd>& sequences,
                           const AllPairsOptions& options) {
  return PairsImpl(sequences, sequences, true, options);
}

AllPairsResult CrossDtw(const std::vector<Eigen::MatrixXd>& rows,
                        const std::vector<Eigen::MatrixXd>& cols, const AllPairsOptions& options) {
  return PairsImpl(rows, cols, false, options);
}

}  // namespace kinemo::dtw
