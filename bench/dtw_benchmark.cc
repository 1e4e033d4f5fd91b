// DTW engine benchmarks (issue 3). Single thread, double precision. ns_per_cell = wall
// time per DP cell (cells = n*m, or the band's cell count). Run:
//   build/release/bench/dtw_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "kinemo/dtw/dtw.h"
#include "kinemo/dtw/search.h"
#include "kinemo/dtw/subsequence.h"

namespace {

using kinemo::dtw::DtwOptions;

// A random walk (smooth, like motion features), fixed seed.
Eigen::MatrixXd RandomWalk(int rows, int cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd s(rows, cols);
  for (int k = 0; k < cols; ++k) {
    double x = 0.0;
    for (int i = 0; i < rows; ++i) s(i, k) = (x += normal(rng));
  }
  return s;
}

void SetCellCounter(benchmark::State& state, std::int64_t cells) {
  // (seconds per iteration) / (cells * 1e-9) = ns per cell.
  state.counters["ns_per_cell"] = benchmark::Counter(
      static_cast<double>(cells) * 1e-9,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["cells"] = static_cast<double>(cells);
}

// Distance only, the comparison every competitor's "distance" call makes.
void RunDistance(benchmark::State& state, int n, int m, int d, const DtwOptions& options) {
  const Eigen::MatrixXd a = RandomWalk(n, d, 1), b = RandomWalk(m, d, 2);
  const std::int64_t cells = kinemo::dtw::ComputeWindow(n, m, options).num_cells;
  for (auto _ : state) benchmark::DoNotOptimize(kinemo::dtw::DtwDistance(a, b, options));
  SetCellCounter(state, cells);
}

DtwOptions Band(double fraction) {
  DtwOptions o;
  o.window = kinemo::dtw::WindowKind::kSakoeChiba;
  o.band_fraction = fraction;
  return o;
}

// The minimum over repetitions is reported next to mean/median: on a shared machine it is
// the least disturbed estimate (use --benchmark_repetitions=N).
double MinOf(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

// ---- The four required cases ----------------------------------------------------------
void BM_Univariate1000Full(benchmark::State& state) { RunDistance(state, 1000, 1000, 1, {}); }
void BM_Univariate1000Band10(benchmark::State& state) { RunDistance(state, 1000, 1000, 1, Band(0.1)); }
void BM_D3_500Full(benchmark::State& state) { RunDistance(state, 500, 500, 3, {}); }
void BM_D75_500Full(benchmark::State& state) { RunDistance(state, 500, 500, 75, {}); }
BENCHMARK(BM_Univariate1000Full)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_Univariate1000Band10)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_D3_500Full)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_D75_500Full)->ComputeStatistics("min", MinOf);

// ---- What the extras cost: K tracking (Dtw), the path, squared distance ---------------
void BM_Univariate1000FullWithPathLength(benchmark::State& state) {
  const Eigen::MatrixXd a = RandomWalk(1000, 1, 1), b = RandomWalk(1000, 1, 2);
  for (auto _ : state) benchmark::DoNotOptimize(kinemo::dtw::Dtw(a, b).path_length);
  SetCellCounter(state, 1000 * 1000);
}
void BM_Univariate1000FullWithPath(benchmark::State& state) {
  const Eigen::MatrixXd a = RandomWalk(1000, 1, 1), b = RandomWalk(1000, 1, 2);
  DtwOptions o;
  o.compute_path = true;
  for (auto _ : state) benchmark::DoNotOptimize(kinemo::dtw::Dtw(a, b, o).path.size());
  SetCellCounter(state, 1000 * 1000);
}
void BM_D3_500FullSquared(benchmark::State& state) {
  DtwOptions o;
  o.distance = kinemo::dtw::LocalDistance::kSquaredEuclidean;
  RunDistance(state, 500, 500, 3, o);
}
void BM_D75_500FullWithPath(benchmark::State& state) {
  const Eigen::MatrixXd a = RandomWalk(500, 75, 1), b = RandomWalk(500, 75, 2);
  DtwOptions o;
  o.compute_path = true;
  for (auto _ : state) benchmark::DoNotOptimize(kinemo::dtw::Dtw(a, b, o).path.size());
  SetCellCounter(state, 500 * 500);
}
void BM_Univariate100Full(benchmark::State& state) { RunDistance(state, 100, 100, 1, {}); }
void BM_Univariate10000Band10(benchmark::State& state) {
  RunDistance(state, 10000, 10000, 1, Band(0.1));
}
BENCHMARK(BM_Univariate1000FullWithPathLength)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_Univariate1000FullWithPath)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_D3_500FullSquared)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_D75_500FullWithPath)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_Univariate100Full)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_Univariate10000Band10)->ComputeStatistics("min", MinOf);

// Incremental subsequence matcher: one frame against a 100-frame d=8 template.
void BM_IncrementalPush_m100_d8(benchmark::State& state) {
  const Eigen::MatrixXd tmpl = RandomWalk(100, 8, 3), stream = RandomWalk(4096, 8, 4);
  kinemo::dtw::IncrementalSubsequenceMatcher matcher(tmpl);
  int f = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(matcher.Push(stream.row(f).transpose()).distance);
    f = (f + 1) & 4095;
  }
  SetCellCounter(state, 100);
}
BENCHMARK(BM_IncrementalPush_m100_d8)->ComputeStatistics("min", MinOf);

// ---- Nearest-template search: 100 templates of 100 frames x d = 8 ----------------------
// 10 classes (random-walk prototypes) x 10 members (time-warped, noisy copies); queries are
// new members of random classes, as in recognising an action against a template library.
struct SearchFixture {
  std::vector<Eigen::MatrixXd> templates;
  std::vector<Eigen::MatrixXd> queries;
  SearchFixture() {
    constexpr int kClasses = 10, kMembers = 10, kLength = 100, kDims = 8, kQueries = 50;
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> warp(0.7, 1.4);
    std::normal_distribution<double> noise(0.0, 0.3);
    std::vector<Eigen::MatrixXd> prototypes;
    for (int c = 0; c < kClasses; ++c) prototypes.push_back(RandomWalk(4 * kLength, kDims, 100 + c));
    auto member = [&](int c) {
      const double gamma = warp(rng);  // t -> t^gamma: a non-linear time warp
      Eigen::MatrixXd m(kLength, kDims);
      for (int i = 0; i < kLength; ++i) {
        const double t = std::pow(i / (kLength - 1.0), gamma) * (4 * kLength - 1);
        m.row(i) = prototypes[c].row(static_cast<int>(t));
        for (int k = 0; k < kDims; ++k) m(i, k) += noise(rng);
      }
      return m;
    };
    for (int c = 0; c < kClasses; ++c)
      for (int k = 0; k < kMembers; ++k) templates.push_back(member(c));
    for (int q = 0; q < kQueries; ++q) queries.push_back(member(q % kClasses));
  }
};
const SearchFixture& Fixture() {
  static const SearchFixture fixture;
  return fixture;
}

kinemo::dtw::SearchOptions SearchBand() {
  kinemo::dtw::SearchOptions o;
  o.dtw.window = kinemo::dtw::WindowKind::kSakoeChiba;
  o.dtw.band_fraction = 0.1;
  return o;
}

void RunSearch(benchmark::State& state, bool brute, const kinemo::dtw::SearchOptions& options) {
  const SearchFixture& f = Fixture();
  const kinemo::dtw::TemplateLibrary library(f.templates);
  std::size_t q = 0;
  double pruned = 0, searches = 0;
  for (auto _ : state) {
    const auto r = brute ? library.SearchBruteForce(f.queries[q], options)
                         : library.Search(f.queries[q], options);
    benchmark::DoNotOptimize(r.neighbors.data());
    pruned += r.summary.pruning_rate();
    searches += 1;
    q = (q + 1) % f.queries.size();
  }
  state.counters["queries_per_s"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["pruning_rate"] = pruned / searches;
}
void BM_SearchFullWindowLowerBounds(benchmark::State& state) { RunSearch(state, false, {}); }
void BM_SearchFullWindowBruteForce(benchmark::State& state) { RunSearch(state, true, {}); }
void BM_SearchBand10LowerBounds(benchmark::State& state) { RunSearch(state, false, SearchBand()); }
void BM_SearchBand10BruteForce(benchmark::State& state) { RunSearch(state, true, SearchBand()); }
BENCHMARK(BM_SearchFullWindowLowerBounds)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_SearchFullWindowBruteForce)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_SearchBand10LowerBounds)->ComputeStatistics("min", MinOf);
BENCHMARK(BM_SearchBand10BruteForce)->ComputeStatistics("min", MinOf);

// Speed-up of the cascade over the brute-force loop on the same 50 queries (and a check
// that both return the same nearest template).
void BM_SearchSpeedupOverBruteForce(benchmark::State& state) {
  const SearchFixture& f = Fixture();
  const kinemo::dtw::TemplateLibrary library(f.templates);
  const bool band = state.range(0) != 0;
  const kinemo::dtw::SearchOptions options = band ? SearchBand() : kinemo::dtw::SearchOptions{};
  double fast_s = 0, brute_s = 0, pruned = 0;
  int mismatches = 0, runs = 0;
  for (auto _ : state) {
    for (const auto& query : f.queries) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto fast = library.Search(query, options);
      const auto t1 = std::chrono::steady_clock::now();
      const auto brute = library.SearchBruteForce(query, options);
      const auto t2 = std::chrono::steady_clock::now();
      fast_s += std::chrono::duration<double>(t1 - t0).count();
      brute_s += std::chrono::duration<double>(t2 - t1).count();
      pruned += fast.summary.pruning_rate();
      mismatches += fast.neighbors[0].index != brute.neighbors[0].index;
      ++runs;
    }
  }
  state.counters["speedup"] = brute_s / fast_s;
  state.counters["pruning_rate"] = pruned / runs;
  state.counters["mismatches"] = mismatches;
}
BENCHMARK(BM_SearchSpeedupOverBruteForce)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
