// The generic suite: every DTW variant against the O(n m) references of reference.h on
// thousands of random inputs (n, m in 1..200, d in 1..75, n != m, lengths 1).
#include <functional>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "kinemo/dtw/dtw.h"
#include "kinemo/dtw/lower_bounds.h"
#include "kinemo/dtw/search.h"
#include "kinemo/dtw/subsequence.h"
#include "reference.h"

namespace kinemo::dtw::testing {
namespace {

struct Shape {
  int n, m, d;
};

// Sizes: a quarter degenerate (1..4 frames), the rest up to 200; d mostly small, up to 75.
Shape RandomShape(std::mt19937& rng, int max_length = 200) {
  auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  auto length = [&] { return uniform(0, 3) == 0 ? uniform(1, 4) : uniform(1, max_length); };
  const int pick = uniform(0, 19);
  const int d = pick < 9 ? 1 : pick < 14 ? uniform(2, 8) : pick < 18 ? uniform(9, 30) : uniform(31, 75);
  return {length(), length(), d};
}

struct Variant {
  std::string name;
  // Options for one random case.
  std::function<DtwOptions(std::mt19937&, const Shape&)> make_options;
  bool distance_only = false;  // DtwDistance instead of Dtw
};

Eigen::VectorXd RandomWeights(std::mt19937& rng, int d) {
  std::uniform_real_distribution<double> u(0.0, 2.0);
  Eigen::VectorXd w(d);
  for (int k = 0; k < d; ++k) w[k] = u(rng);
  return w;
}

std::vector<Variant> AllVariants() {
  auto plain = [](LocalDistance dist, bool path) {
    return [=](std::mt19937&, const Shape&) {
      DtwOptions o;
      o.distance = dist;
      o.compute_path = path;
      return o;
    };
  };
  std::vector<Variant> v;
  v.push_back({"FullEuclideanDistanceOnly", plain(LocalDistance::kEuclidean, false), true});
  v.push_back({"FullEuclidean", plain(LocalDistance::kEuclidean, false)});
  v.push_back({"FullEuclideanWithPath", plain(LocalDistance::kEuclidean, true)});
  v.push_back({"FullSquaredDistanceOnly", plain(LocalDistance::kSquaredEuclidean, false), true});
  v.push_back({"FullSquaredWithPath", plain(LocalDistance::kSquaredEuclidean, true)});
  v.push_back({"WeightedWithPath", [](std::mt19937& rng, const Shape& s) {
                 DtwOptions o;
                 o.dimension_weights = RandomWeights(rng, s.d);
                 o.compute_path = true;
                 return o;
               }});
  for (bool path : {false, true}) {
    v.push_back({path ? "BandRadiusWithPath" : "BandRadius", [path](std::mt19937& rng, const Shape&) {
                   DtwOptions o;
                   o.window = WindowKind::kSakoeChiba;
                   o.band_radius_frames = std::uniform_int_distribution<int>(0, 25)(rng);
                   o.compute_path = path;
                   return o;
                 }});
    v.push_back({path ? "BandFractionWithPath" : "BandFraction", [path](std::mt19937& rng, const Shape&) {
                   DtwOptions o;
                   o.window = WindowKind::kSakoeChiba;
                   o.band_fraction = std::uniform_real_distribution<double>(0.0, 0.3)(rng);
                   o.distance = LocalDistance::kSquaredEuclidean;
                   o.compute_path = path;
                   return o;
                 }});
    v.push_back({path ? "ItakuraWithPath" : "Itakura", [path](std::mt19937& rng, const Shape&) {
                   DtwOptions o;
                   o.window = WindowKind::kItakura;
                   o.itakura_max_slope = std::uniform_real_distribution<double>(1.2, 3.0)(rng);
                   o.compute_path = path;
                   return o;
                 }});
  }
  v.push_back({"BandDistanceOnly", [](std::mt19937& rng, const Shape&) {
                 DtwOptions o;
                 o.window = WindowKind::kSakoeChiba;
                 o.band_radius_frames = std::uniform_int_distribution<int>(0, 25)(rng);
                 return o;
               }, true});
  return v;
}

class DtwVariantTest : public ::testing::TestWithParam<Variant> {};

constexpr int kCasesPerVariant = 300 / kCaseScale;

TEST_P(DtwVariantTest, MatchesReferenceOnRandomInputs) {
  const Variant& variant = GetParam();
  std::mt19937 rng(20240501u + std::hash<std::string>{}(variant.name) % 1000);
  for (int c = 0; c < kCasesPerVariant; ++c) {
    // Window searches in the reference are slow for very long sequences; the kernels'
    // strips are 16 rows, so 120 still covers many strips.
    const Shape s = RandomShape(rng, variant.name.find("Band") != std::string::npos ? 120 : 200);
    const DtwOptions options = variant.make_options(rng, s);
    const Eigen::MatrixXd a = RandomSequence(rng, s.n, s.d), b = RandomSequence(rng, s.m, s.d);
    const RefResult ref = ReferenceDtw(a, b, options);
    SCOPED_TRACE(::testing::Message() << variant.name << " case " << c << ": n=" << s.n
                                      << " m=" << s.m << " d=" << s.d);
    ASSERT_TRUE(std::isfinite(ref.distance));
    if (variant.distance_only) {
      EXPECT_TRUE(Near(DtwDistance(a, b, options), ref.distance))
          << DtwDistance(a, b, options) << " vs " << ref.distance;
      continue;
    }
    const DtwResult r = Dtw(a, b, options);
    ASSERT_TRUE(Near(r.distance, ref.distance)) << r.distance << " vs " << ref.distance;
    EXPECT_EQ(r.path_length, ref.path_length);
    EXPECT_TRUE(Near(r.normalized_distance, ref.distance / ref.path_length));
    EXPECT_EQ(r.num_cells, ref.num_cells);
    EXPECT_FALSE(r.abandoned);
    if (options.compute_path) {
      EXPECT_TRUE(ValidPath(r.path, a, b, options, r.distance));
      EXPECT_EQ(static_cast<int>(r.path.size()), r.path_length);
      EXPECT_EQ(r.path, ref.path);
    } else {
      EXPECT_TRUE(r.path.empty());
    }
    // Symmetry (the windows are symmetric except Itakura's discrete repair).
    if (options.window != WindowKind::kItakura) {
      const DtwResult t = Dtw(b, a, options);
      EXPECT_TRUE(Near(t.distance, r.distance));
      EXPECT_EQ(t.path_length, r.path_length);
    }
  }
}

TEST_P(DtwVariantTest, IdentityIsZeroAlongTheDiagonal) {
  const Variant& variant = GetParam();
  std::mt19937 rng(7u);
  for (int c = 0; c < 20; ++c) {
    const Shape s = RandomShape(rng);
    DtwOptions options = variant.make_options(rng, s);
    const Eigen::MatrixXd a = RandomSequence(rng, s.n, s.d);
    if (variant.distance_only) {
      EXPECT_EQ(DtwDistance(a, a, options), 0.0);
      continue;
    }
    const DtwResult r = Dtw(a, a, options);
    EXPECT_EQ(r.distance, 0.0);
    EXPECT_EQ(r.path_length, s.n);
    if (options.compute_path) {
      for (int i = 0; i < s.n; ++i) EXPECT_EQ(r.path[i], (PathStep{i, i}));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllVariants, DtwVariantTest, ::testing::ValuesIn(AllVariants()),
                         [](const auto& info) { return info.param.name; });

TEST(DtwEarlyAbandon, AbandonsOnlyWhenTheDistanceExceedsTheBound) {
  std::mt19937 rng(99u);
  int abandoned = 0;
  for (int c = 0; c < 400 / kCaseScale; ++c) {
    const Shape s = RandomShape(rng);
    const Eigen::MatrixXd a = RandomSequence(rng, s.n, s.d), b = RandomSequence(rng, s.m, s.d);
    DtwOptions options;
    const double truth = ReferenceDtw(a, b, options).distance;
    options.abandon_above = truth * std::uniform_real_distribution<double>(0.3, 1.5)(rng);
    const DtwResult r = Dtw(a, b, options);
    if (r.abandoned) {
      ++abandoned;
      EXPECT_GT(truth, options.abandon_above * (1 - kRelativeTolerance));
      EXPECT_TRUE(std::isinf(r.distance));
    } else {
      EXPECT_TRUE(Near(r.distance, truth));
    }
    if (truth <= options.abandon_above * (1 - kRelativeTolerance)) {
      EXPECT_FALSE(r.abandoned);
    }
  }
  // The bound is really used: over half the cases draw a bound below the truth.
  EXPECT_GT(abandoned, 50 / kCaseScale);
}

TEST(DtwPerGroupReference, EachGroupWarpsSeparately) {
  std::mt19937 rng(5u);
  for (int c = 0; c < 100 / kCaseScale; ++c) {
    Shape s = RandomShape(rng);
    s.d = std::uniform_int_distribution<int>(2, 12)(rng);
    const Eigen::MatrixXd a = RandomSequence(rng, s.n, s.d), b = RandomSequence(rng, s.m, s.d);
    std::vector<DimensionGroup> groups;
    for (int k = 0; k < s.d; k += 3) {
      DimensionGroup g;
      for (int c2 = k; c2 < std::min(s.d, k + 3); ++c2) g.columns.push_back(c2);
      groups.push_back(g);
    }
    std::vector<double> weights;
    for (std::size_t g = 0; g < groups.size(); ++g) weights.push_back(0.5 + g);
    DtwOptions options;
    options.window = WindowKind::kSakoeChiba;
    options.band_fraction = 0.2;
    const GroupedDtwResult r = DtwPerGroup(a, b, groups, options, weights);
    ASSERT_EQ(r.groups.size(), groups.size());
    double expected_sum = 0;
    for (std::size_t g = 0; g < groups.size(); ++g) {
      Eigen::MatrixXd ga(s.n, groups[g].columns.size()), gb(s.m, groups[g].columns.size());
      for (std::size_t k = 0; k < groups[g].columns.size(); ++k) {
        ga.col(k) = a.col(groups[g].columns[k]);
        gb.col(k) = b.col(groups[g].columns[k]);
      }
      const RefResult ref = ReferenceDtw(ga, gb, options);
      EXPECT_TRUE(Near(r.groups[g].distance, ref.distance));
      EXPECT_EQ(r.groups[g].path_length, ref.path_length);
      expected_sum += weights[g] * ref.distance / ref.path_length;
    }
    EXPECT_TRUE(Near(r.weighted_normalized_sum, expected_sum));
  }
}

TEST(LowerBounds, NeverExceedTheTrueDistance) {
  std::mt19937 rng(11u);
  const std::vector<Variant> variants = AllVariants();
  int tight = 0;
  for (int c = 0; c < 1500 / kCaseScale; ++c) {
    const Shape s = RandomShape(rng, 120);
    const Variant& variant = variants[c % variants.size()];
    DtwOptions options = variant.make_options(rng, s);
    if (c % 3 == 0) options.dimension_weights = RandomWeights(rng, s.d);
    const Eigen::MatrixXd a = RandomSequence(rng, s.n, s.d), b = RandomSequence(rng, s.m, s.d);
    const double truth = ReferenceDtw(a, b, options).distance;
    const double slack = kRelativeTolerance * std::max(1.0, truth);
    SCOPED_TRACE(::testing::Message() << variant.name << " case " << c);
    EXPECT_LE(LbKim(a, b, options), truth + slack);
    const WarpingWindow window = ComputeWindow(s.n, s.m, options);
    const double keogh = LbKeogh(a, ComputeEnvelope(b, window), options);
    EXPECT_LE(keogh, truth + slack);
    const double symmetric = LbKeoghSymmetric(a, b, options);
    EXPECT_LE(symmetric, truth + slack);
    EXPECT_GE(symmetric, keogh);
    if (symmetric > 0.5 * truth) ++tight;
  }
  EXPECT_GT(tight, 100);  // the bounds are not trivially zero
}

TEST(LowerBounds, EnvelopeMatchesBruteForceMinMax) {
  std::mt19937 rng(12u);
  for (int c = 0; c < 200; ++c) {
    const Shape s = RandomShape(rng, 80);
    DtwOptions options;
    options.window = c % 2 ? WindowKind::kSakoeChiba : WindowKind::kItakura;
    options.band_radius_frames = c % 7;
    const Eigen::MatrixXd b = RandomSequence(rng, s.m, s.d);
    const WarpingWindow w = ComputeWindow(s.n, s.m, options);
    const Envelope e = ComputeEnvelope(b, w);
    for (int i = 0; i < s.n; ++i) {
      const auto rows = b.middleRows(w.row_begin[i], w.row_end[i] - w.row_begin[i] + 1);
      EXPECT_EQ(e.lower.row(i), rows.colwise().minCoeff());
      EXPECT_EQ(e.upper.row(i), rows.colwise().maxCoeff());
    }
  }
}

TEST(Search, EqualsBruteForce) {
  std::mt19937 rng(13u);
  int pruned_total = 0, templates_total = 0;
  for (int trial = 0; trial < 40 / kCaseScale; ++trial) {
    const int d = std::uniform_int_distribution<int>(1, 10)(rng);
    const int count = std::uniform_int_distribution<int>(1, 40)(rng);
    std::vector<Eigen::MatrixXd> templates;
    for (int t = 0; t < count; ++t)
      templates.push_back(RandomSequence(rng, std::uniform_int_distribution<int>(1, 90)(rng), d));
    const TemplateLibrary library(templates);
    SearchOptions options;
    options.k = std::uniform_int_distribution<int>(1, 4)(rng);
    if (trial % 3 == 1) {
      options.dtw.window = WindowKind::kSakoeChiba;
      options.dtw.band_fraction = 0.1;
    } else if (trial % 3 == 2) {
      options.dtw.window = WindowKind::kItakura;
    }
    if (trial % 2) options.dtw.distance = LocalDistance::kSquaredEuclidean;
    for (int q = 0; q < 5; ++q) {
      // Half the queries are noisy copies of a template, so pruning has something to do.
      Eigen::MatrixXd query = RandomSequence(rng, std::uniform_int_distribution<int>(1, 90)(rng), d);
      if (q % 2 == 0) {
        query = templates[std::uniform_int_distribution<int>(0, count - 1)(rng)];
        query += 0.05 * RandomSequence(rng, query.rows(), d);
      }
      const SearchResult fast = library.Search(query, options);
      const SearchResult brute = library.SearchBruteForce(query, options);
      ASSERT_EQ(fast.neighbors.size(), brute.neighbors.size());
      for (std::size_t k = 0; k < fast.neighbors.size(); ++k) {
        EXPECT_EQ(fast.neighbors[k].index, brute.neighbors[k].index);
        EXPECT_TRUE(Near(fast.neighbors[k].distance, brute.neighbors[k].distance));
        EXPECT_EQ(fast.neighbors[k].path_length, brute.neighbors[k].path_length);
      }
      const SearchSummary& sum = fast.summary;
      EXPECT_EQ(sum.pruned_by_lb_kim + sum.pruned_by_lb_keogh + sum.abandoned_dtw + sum.full_dtw, count);
      pruned_total += count - sum.full_dtw;
      templates_total += count;
    }
  }
  EXPECT_GT(pruned_total, templates_total / 4);
}

TEST(AllPairs, MatchesReferenceAndIsSymmetric) {
  std::mt19937 rng(14u);
  std::vector<Eigen::MatrixXd> set;
  for (int s = 0; s < 9; ++s) set.push_back(RandomSequence(rng, 5 + 7 * s, 3));
  AllPairsOptions options;
  options.num_threads = 3;
  const AllPairsResult r = AllPairsDtw(set, options);
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j) {
      const RefResult ref = ReferenceDtw(set[i], set[j], options.dtw);
      EXPECT_TRUE(Near(r.distance(i, j), ref.distance));
      EXPECT_EQ(r.path_length(i, j), ref.path_length);
      EXPECT_EQ(r.distance(i, j), r.distance(j, i));
    }
  const std::vector<Eigen::MatrixXd> rows(set.begin(), set.begin() + 4);
  const AllPairsResult cross = CrossDtw(rows, set, options);
  ASSERT_EQ(cross.distance.rows(), 4);
  ASSERT_EQ(cross.distance.cols(), 9);
  EXPECT_TRUE(cross.distance.isApprox(r.distance.topRows(4), 1e-12));
}

TEST(Subsequence, ProfileMatchesReference) {
  std::mt19937 rng(15u);
  for (int c = 0; c < 300 / kCaseScale; ++c) {
    const Shape s = RandomShape(rng);
    SubsequenceOptions options;
    if (c % 2) options.distance = LocalDistance::kSquaredEuclidean;
    if (c % 3 == 0) options.dimension_weights = RandomWeights(rng, s.d);
    DtwOptions ref_options;
    ref_options.distance = options.distance;
    ref_options.dimension_weights = options.dimension_weights;
    const Eigen::MatrixXd q = RandomSequence(rng, s.n, s.d), series = RandomSequence(rng, s.m, s.d);
    const SubsequenceProfile ref = ReferenceSubsequence(q, series, ref_options);
    const SubsequenceProfile p = ComputeSubsequenceProfile(q, series, options);
    SCOPED_TRACE(::testing::Message() << "case " << c << " m=" << s.n << " N=" << s.m << " d=" << s.d);
    for (int j = 0; j < s.m; ++j) {
      ASSERT_TRUE(Near(p.distance[j], ref.distance[j])) << j;
      if (std::isfinite(ref.distance[j])) {
        EXPECT_EQ(p.begin[j], ref.begin[j]) << j;
        EXPECT_EQ(p.path_length[j], ref.path_length[j]) << j;
      }
    }
  }
}

TEST(Subsequence, IncrementalMatcherEqualsBatchProfile) {
  std::mt19937 rng(16u);
  for (int c = 0; c < 100 / kCaseScale; ++c) {
    const Shape s = RandomShape(rng);
    const Eigen::MatrixXd q = RandomSequence(rng, s.n, s.d), series = RandomSequence(rng, s.m, s.d);
    const SubsequenceProfile ref = ReferenceSubsequence(q, series, DtwOptions{});
    IncrementalSubsequenceMatcher matcher(q);
    for (int j = 0; j < s.m; ++j) {
      const StreamingMatch m = matcher.Push(series.row(j).transpose());
      ASSERT_TRUE(Near(m.distance, ref.distance[j]));
      EXPECT_EQ(m.end, j);
      if (std::isfinite(m.distance)) {
        EXPECT_EQ(m.begin, ref.begin[j]);
        EXPECT_EQ(m.path_length, ref.path_length[j]);
        EXPECT_TRUE(Near(m.normalized_distance, ref.distance[j] / ref.path_length[j]));
      }
    }
    EXPECT_EQ(matcher.frames_pushed(), s.m);
  }
}

TEST(Subsequence, KBestMatchesEqualGreedySelectionOnTheReference) {
  std::mt19937 rng(17u);
  for (int c = 0; c < 100 / kCaseScale; ++c) {
    const Shape s = RandomShape(rng);
    const Eigen::MatrixXd q = RandomSequence(rng, std::max(1, s.n / 4), s.d);
    const Eigen::MatrixXd series = RandomSequence(rng, s.m, s.d);
    SubsequenceOptions options;
    options.max_matches = 1 + c % 5;
    options.min_match_frames = 1 + c % 3;
    options.ranking = c % 2 ? MatchRanking::kNormalizedDistance : MatchRanking::kDistance;
    options.compute_path = c % 4 == 0;
    const SubsequenceProfile ref = ReferenceSubsequence(q, series, DtwOptions{});
    // The greedy rule of subsequence.h, written out on the reference profile.
    std::vector<int> order(s.m);
    for (int j = 0; j < s.m; ++j) order[j] = j;
    auto value = [&](int j) {
      return options.ranking == MatchRanking::kDistance ? ref.distance[j] : ref.distance[j] / ref.path_length[j];
    };
    std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return value(x) < value(y); });
    std::vector<std::pair<int, int>> expected;
    for (int j : order) {
      if (static_cast<int>(expected.size()) == options.max_matches || !std::isfinite(value(j))) break;
      if (j - ref.begin[j] + 1 < options.min_match_frames) continue;
      bool overlap = false;
      for (auto [b, e] : expected) overlap |= ref.begin[j] <= e && b <= j;
      if (!overlap) expected.push_back({ref.begin[j], j});
    }
    const std::vector<SubsequenceMatch> matches = FindSubsequenceMatches(q, series, options);
    ASSERT_EQ(matches.size(), expected.size());
    for (std::size_t k = 0; k < matches.size(); ++k) {
      EXPECT_EQ(matches[k].begin, expected[k].first);
      EXPECT_EQ(matches[k].end, expected[k].second);
      EXPECT_TRUE(Near(matches[k].distance, ref.distance[matches[k].end]));
      if (options.compute_path) {
        ASSERT_FALSE(matches[k].path.empty());
        EXPECT_EQ(matches[k].path.front(), (PathStep{0, matches[k].begin}));
        EXPECT_EQ(matches[k].path.back(), (PathStep{static_cast<int>(q.rows()) - 1, matches[k].end}));
        double cost = 0;
        for (const PathStep& st : matches[k].path) cost += RefCost(q, st.i, series, st.j, DtwOptions{});
        EXPECT_TRUE(Near(cost, matches[k].distance));
      }
    }
  }
}

}  // namespace
}  // namespace kinemo::dtw::testing
