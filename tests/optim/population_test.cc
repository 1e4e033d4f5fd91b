#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/optim/mea.h"
#include "kinemo/optim/pso.h"
#include "kinemo/optim/test_functions.h"

namespace kinemo::optim {
namespace {

using ::testing::HasSubstr;

SearchSpace Box(int n, double half_width) {
  return {Eigen::VectorXd::Constant(n, -half_width), Eigen::VectorXd::Constant(n, half_width),
          {}};
}

// Both population methods run through one generic suite.
enum class Method { kPso, kMea };

GlobalSearchSummary RunMethod(Method method, const TestFunction& f, const SearchSpace& space,
                        std::uint64_t seed, const PopulationStopping& stopping,
                        Eigen::VectorXd* x) {
  auto objective = [&f](const Eigen::VectorXd& p) { return f.Value(p); };
  if (method == Method::kPso) {
    PsoOptions options;
    options.seed = seed;
    options.stopping = stopping;
    return MinimizePso(objective, space, options, x);
  }
  MeaOptions options;
  options.seed = seed;
  options.stopping = stopping;
  return MinimizeMea(objective, space, options, x);
}

class PopulationMethod : public ::testing::TestWithParam<Method> {};

TEST_P(PopulationMethod, ReachesTheSphereMinimumIn5D) {
  const TestFunction sphere(TestFunctionId::kSphere, 5);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(5, 50.0);
  const GlobalSearchSummary summary =
      RunMethod(GetParam(), sphere, Box(5, 100.0), 3,
          {.max_generations = 2000, .target_value = 1e-8}, &x);
  EXPECT_EQ(summary.termination_type, TerminationType::kTargetReached) << summary.BriefReport();
  EXPECT_LE(summary.final_value, 1e-8);
  EXPECT_NEAR(sphere.Value(x), summary.final_value, 1e-15);
  EXPECT_LE(summary.final_value, summary.initial_value);
}

TEST_P(PopulationMethod, FindsTheAckleyBasinIn2D) {
  // Ackley has a local minimum near every integer point; the global one is at 0.
  const TestFunction ackley(TestFunctionId::kAckley, 2);
  Eigen::VectorXd x = Eigen::Vector2d(20.0, -20.0);
  RunMethod(GetParam(), ackley, Box(2, 32.768), 5, {.max_generations = 300}, &x);
  EXPECT_LT(x.norm(), 1e-3);
}

TEST_P(PopulationMethod, SameSeedSameRunDifferentSeedDifferentRun) {
  const TestFunction rastrigin(TestFunctionId::kRastrigin, 6);
  Eigen::VectorXd a = Eigen::VectorXd::Constant(6, 2.5), b = a, c = a;
  const PopulationStopping stopping{.max_generations = 40};
  const auto sa = RunMethod(GetParam(), rastrigin, Box(6, 5.12), 11, stopping, &a);
  const auto sb = RunMethod(GetParam(), rastrigin, Box(6, 5.12), 11, stopping, &b);
  const auto sc = RunMethod(GetParam(), rastrigin, Box(6, 5.12), 12, stopping, &c);
  EXPECT_EQ(a, b);
  EXPECT_EQ(sa.final_value, sb.final_value);
  EXPECT_EQ(sa.evaluations, sb.evaluations);
  EXPECT_NE(a, c);
}

TEST_P(PopulationMethod, EvaluationBudgetIsExact) {
  const TestFunction sphere(TestFunctionId::kSphere, 4);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(4);
  long long calls = 0;
  auto counting = [&](const Eigen::VectorXd& p) {
    ++calls;
    return sphere.Value(p + Eigen::VectorXd::Constant(4, 3.0));
  };
  GlobalSearchSummary summary;
  const PopulationStopping stopping{.max_generations = 100000, .max_evaluations = 777};
  if (GetParam() == Method::kPso) {
    summary = MinimizePso(counting, Box(4, 10.0), PsoOptions{.stopping = stopping}, &x);
  } else {
    summary = MinimizeMea(counting, Box(4, 10.0), MeaOptions{.stopping = stopping}, &x);
  }
  EXPECT_EQ(summary.termination_type, TerminationType::kMaxEvaluations);
  EXPECT_EQ(summary.evaluations, 777);
  EXPECT_EQ(calls, 777);
}

TEST_P(PopulationMethod, SearchesOnlyTheActiveSubset) {
  // f depends on all 5 variables; only 1 and 3 may move, the rest stay at the base point.
  const TestFunction sphere(TestFunctionId::kSphere, 5);
  Eigen::VectorXd base(5);
  base << 7.0, 40.0, -2.0, -30.0, 0.5;
  Eigen::VectorXd x = base;
  SearchSpace space = Box(5, 100.0);
  space.active_variables = {1, 3};
  RunMethod(GetParam(), sphere, space, 4, {.max_generations = 300}, &x);
  EXPECT_EQ(x[0], base[0]);
  EXPECT_EQ(x[2], base[2]);
  EXPECT_EQ(x[4], base[4]);
  EXPECT_NEAR(x[1], 0.0, 1e-3);
  EXPECT_NEAR(x[3], 0.0, 1e-3);
}

TEST_P(PopulationMethod, StartPointIsNeverLost) {
  // The start is the global minimiser; with include_start_point the result keeps it.
  const TestFunction rastrigin(TestFunctionId::kRastrigin, 8);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(8);
  const auto summary = RunMethod(GetParam(), rastrigin, Box(8, 5.12), 9, {.max_generations = 5}, &x);
  EXPECT_EQ(summary.final_value, 0.0);
  EXPECT_EQ(x, Eigen::VectorXd::Zero(8));
}

INSTANTIATE_TEST_SUITE_P(PsoAndMea, PopulationMethod, ::testing::Values(Method::kPso, Method::kMea),
                         [](const auto& info) {
                           return info.param == Method::kPso ? std::string("Pso")
                                                             : std::string("Mea");
                         });

TEST(Pso, GenerationCallbackCountsSwarmEvaluations) {
  const TestFunction sphere(TestFunctionId::kSphere, 3);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  std::vector<GenerationSummary> seen;
  PsoOptions options{.swarm_size = 20,
                     .stopping = {.max_generations = 10},
                     .iteration_callback = [&](const GenerationSummary& g) {
                       seen.push_back(g);
                       return true;
                     }};
  const auto summary = MinimizePso([&](const Eigen::VectorXd& p) { return sphere.Value(p); },
                                   Box(3, 5.0), options, &x);
  ASSERT_EQ(seen.size(), 10u);
  for (int g = 0; g < 10; ++g) {
    EXPECT_EQ(seen[g].generation, g + 1);
    EXPECT_EQ(seen[g].evaluations, 20LL * (g + 2));  // initial swarm + g + 1 moves
    if (g > 0) {
      EXPECT_LE(seen[g].best_value, seen[g - 1].best_value);
    }
  }
  EXPECT_EQ(summary.termination_type, TerminationType::kMaxIterations);
}

TEST(Pso, ReflectingWallsKeepParticlesInTheBox) {
  const TestFunction sphere(TestFunctionId::kSphere, 3);
  // Minimum outside the box at (5, 5, 5): the best point is the box corner.
  auto shifted = [&](const Eigen::VectorXd& p) {
    return sphere.Value(p - Eigen::VectorXd::Constant(3, 5.0));
  };
  for (BoundaryHandling handling : {BoundaryHandling::kAbsorb, BoundaryHandling::kReflect}) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
    MinimizePso(shifted, Box(3, 1.0),
                PsoOptions{.boundary_handling = handling, .stopping = {.max_generations = 200}},
                &x);
    EXPECT_LE(x.maxCoeff(), 1.0) << ToString(handling);
    EXPECT_NEAR(x.minCoeff(), 1.0, 1e-3) << ToString(handling);
  }
}

TEST(Pso, InvalidOptionsAndSpacesAreRejectedWithAMessage) {
  std::string error;
  EXPECT_TRUE(PsoOptions{}.IsValid(&error));
  EXPECT_FALSE(PsoOptions{.swarm_size = 1}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("swarm_size"));
  EXPECT_FALSE(PsoOptions{.inertia = 1.2}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("inertia"));
  EXPECT_FALSE(PsoOptions{.velocity_clamp_fraction = 0.0}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("velocity_clamp_fraction"));
  EXPECT_FALSE(PsoOptions{.stopping = {.max_evaluations = -1}}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("max_evaluations"));

  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  auto f = [](const Eigen::VectorXd& p) { return p.squaredNorm(); };
  SearchSpace space = Box(3, 1.0);
  space.active_variables = {0, 3};
  auto summary = MinimizePso(f, space, PsoOptions{}, &x);
  EXPECT_EQ(summary.termination_type, TerminationType::kInvalidOptions);
  EXPECT_THAT(summary.message, HasSubstr("active variable 3 is outside"));
  space = Box(3, 1.0);
  space.upper[1] = std::numeric_limits<double>::infinity();
  summary = MinimizePso(f, space, PsoOptions{}, &x);
  EXPECT_THAT(summary.message, HasSubstr("variable 1 needs finite bounds"));
  summary = MinimizePso(f, Box(2, 1.0), PsoOptions{}, &x);
  EXPECT_THAT(summary.message, HasSubstr("expected 3"));
}

TEST(Mea, InvalidOptionsAreRejectedWithAMessage) {
  std::string error;
  EXPECT_TRUE(MeaOptions{}.IsValid(&error));
  EXPECT_FALSE(MeaOptions{.superior_subpopulations = 0}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("superior_subpopulations"));
  EXPECT_FALSE(MeaOptions{.subpopulation_size = 1}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("subpopulation_size"));
  EXPECT_FALSE(MeaOptions{.spread_contraction = 1.5}.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("spread_contraction"));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2);
  const auto summary = MinimizeMea([](const Eigen::VectorXd& p) { return p.squaredNorm(); },
                                   Box(2, 1.0), MeaOptions{.maturity_generations = 0}, &x);
  EXPECT_THAT(summary.message, HasSubstr("invalid MeaOptions: maturity_generations"));
}

TEST(Population, NanObjectiveCountsAsWorst) {
  // NaN on half the box: the methods must not pick a NaN point as the best.
  auto half_nan = [](const Eigen::VectorXd& p) {
    return p[0] < 0.0 ? std::nan("") : (p[0] - 0.5) * (p[0] - 0.5) + p[1] * p[1];
  };
  Eigen::VectorXd x = Eigen::Vector2d(0.9, 0.9);
  const auto summary = MinimizePso(half_nan, Box(2, 1.0), PsoOptions{}, &x);
  EXPECT_GE(x[0], 0.0);
  EXPECT_TRUE(std::isfinite(summary.final_value));
  Eigen::VectorXd y = Eigen::Vector2d(0.9, 0.9);
  const auto mea = MinimizeMea(half_nan, Box(2, 1.0), MeaOptions{}, &y);
  EXPECT_GE(y[0], 0.0);
  EXPECT_TRUE(std::isfinite(mea.final_value));
}

}  // namespace
}  // namespace kinemo::optim
