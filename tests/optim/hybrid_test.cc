#include "kinemo/optim/hybrid.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/optim/test_functions.h"

namespace kinemo::optim {
namespace {

Eigen::VectorXd RandomStart(const TestFunction& f, std::uint64_t seed) {
  RandomSource random(seed);
  Eigen::VectorXd x(f.dimension());
  for (int i = 0; i < f.dimension(); ++i) x[i] = random.Uniform(f.lower(), f.upper());
  return x;
}

HybridSummary Solve(const TestFunction& f, GlobalStage stage, std::uint64_t seed,
                    Eigen::VectorXd* x, std::vector<HybridProgress>* progress = nullptr) {
  HybridOptions options;
  options.global_stage = stage;
  options.seed = seed;
  options.target_value = 1e-8;
  options.pso.stopping.max_generations = 30;
  options.mea.stopping.max_generations = 30;
  options.lm.absolute_cost_tolerance = f.CostFromValue(1e-8);
  options.cost_to_objective = [&f](double cost) { return f.ValueFromCost(cost); };
  if (progress != nullptr)
    options.progress_callback = [progress](const HybridProgress& p) { progress->push_back(p); };
  return SolveHybrid(f, [&f](const Eigen::VectorXd& p) { return f.Value(p); }, f.bounds(),
                     options, x);
}

class EveryStage : public ::testing::TestWithParam<GlobalStage> {};

TEST_P(EveryStage, SolvesSphereAndCountsConsistently) {
  const TestFunction sphere(TestFunctionId::kSphere, 10);
  Eigen::VectorXd x = RandomStart(sphere, 5);
  std::vector<HybridProgress> progress;
  const HybridSummary summary = Solve(sphere, GetParam(), 5, &x, &progress);
  EXPECT_EQ(summary.termination_type, TerminationType::kTargetReached) << summary.BriefReport();
  EXPECT_LT(sphere.Value(x), 1e-8);
  EXPECT_DOUBLE_EQ(summary.final_value, sphere.Value(x));
  long long iterations = 0, evaluations = 1;  // the start point's value
  for (const HybridRound& round : summary.round_summaries) {
    iterations += round.global.generations + round.local.iterations;
    evaluations += round.global.evaluations + round.local.residual_evaluations;
  }
  EXPECT_EQ(summary.iterations, iterations);
  EXPECT_EQ(summary.evaluations, evaluations);
  ASSERT_FALSE(progress.empty());
  for (std::size_t i = 1; i < progress.size(); ++i) {
    EXPECT_LE(progress[i].best_value, progress[i - 1].best_value);
    EXPECT_GE(progress[i].iterations, progress[i - 1].iterations);
  }
  EXPECT_EQ(progress.back().iterations, summary.iterations);
}

TEST_P(EveryStage, SeededRunsAreReproducible) {
  const TestFunction rosenbrock(TestFunctionId::kRosenbrock, 10);
  Eigen::VectorXd a = RandomStart(rosenbrock, 8), b = a;
  const HybridSummary sa = Solve(rosenbrock, GetParam(), 21, &a);
  const HybridSummary sb = Solve(rosenbrock, GetParam(), 21, &b);
  EXPECT_EQ(a, b);
  EXPECT_EQ(sa.iterations, sb.iterations);
  EXPECT_EQ(sa.evaluations, sb.evaluations);
  EXPECT_EQ(sa.final_value, sb.final_value);
}

INSTANTIATE_TEST_SUITE_P(AllStages, EveryStage,
                         ::testing::Values(GlobalStage::kNone, GlobalStage::kPso,
                                           GlobalStage::kMea, GlobalStage::kRandomStart),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(SolveHybrid, NoGlobalStageIsPlainLm) {
  const TestFunction rosenbrock(TestFunctionId::kRosenbrock, 10);
  Eigen::VectorXd hybrid = RandomStart(rosenbrock, 2), plain = hybrid;
  HybridOptions options;
  options.global_stage = GlobalStage::kNone;
  const HybridSummary summary = SolveHybrid(
      rosenbrock, [&](const Eigen::VectorXd& p) { return rosenbrock.Value(p); },
      rosenbrock.bounds(), options, &hybrid);
  LevenbergMarquardt<> lm(options.lm);
  const BoxBounds<> box = rosenbrock.bounds();
  const LmSummary& direct = lm.Solve(rosenbrock, &plain, &box);
  EXPECT_EQ(summary.rounds, 1);
  EXPECT_EQ(hybrid, plain);
  EXPECT_EQ(summary.iterations, direct.iterations);
}

TEST(SolveHybrid, GlobalStageMovesOnlyTheChosenVariables) {
  // Record every point the objective sees: in the global stage only variables 0 and 1 may
  // differ from the start.
  const TestFunction sphere(TestFunctionId::kSphere, 6);
  Eigen::VectorXd x = Eigen::VectorXd::Constant(6, 20.0);
  const Eigen::VectorXd start = x;
  bool moved_inactive = false;
  bool in_global = true;
  HybridOptions options;
  options.global_variables = {0, 1};
  options.max_rounds = 1;
  options.pso.stopping.max_generations = 5;
  options.progress_callback = [&](const HybridProgress& p) { in_global = !p.in_local_stage; };
  auto objective = [&](const Eigen::VectorXd& p) {
    if (in_global && (p.tail(4) - start.tail(4)).norm() > 0.0) moved_inactive = true;
    return sphere.Value(p);
  };
  const HybridSummary summary = SolveHybrid(sphere, objective, sphere.bounds(), options, &x);
  EXPECT_FALSE(moved_inactive);
  EXPECT_LT(sphere.Value(x), 1e-8);  // LM then moves everything
  EXPECT_EQ(summary.round_summaries.at(0).global.generations, 5);
}

TEST(SolveHybrid, InvalidOptionsAreRejectedWithAMessage) {
  std::string error;
  HybridOptions options;
  EXPECT_TRUE(options.IsValid(&error));
  options.max_rounds = 0;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, ::testing::HasSubstr("max_rounds"));
  options.max_rounds = 3;
  options.pso.swarm_size = 0;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, ::testing::HasSubstr("pso: swarm_size"));
  options.pso.swarm_size = 10;
  options.global_variables = {9};
  const TestFunction sphere(TestFunctionId::kSphere, 3);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  const HybridSummary summary = SolveHybrid(
      sphere, [&](const Eigen::VectorXd& p) { return sphere.Value(p); }, sphere.bounds(),
      options, &x);
  EXPECT_EQ(summary.termination_type, TerminationType::kInvalidOptions);
  EXPECT_THAT(summary.message, ::testing::HasSubstr("active variable 9"));
}

}  // namespace
}  // namespace kinemo::optim
