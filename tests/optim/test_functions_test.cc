#include "kinemo/optim/test_functions.h"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "kinemo/optim/levenberg_marquardt.h"

namespace kinemo::optim {
namespace {

// One generic suite over every function and both benchmark dimensions.
class EveryTestFunction
    : public ::testing::TestWithParam<std::tuple<TestFunctionId, int>> {
 protected:
  TestFunction function() const {
    return TestFunction(std::get<0>(GetParam()), std::get<1>(GetParam()));
  }
  // Points spread over the box, away from the minimiser.
  std::vector<Eigen::VectorXd> SamplePoints(const TestFunction& f, double box_fraction) const {
    RandomSource random(17);
    std::vector<Eigen::VectorXd> points;
    for (int k = 0; k < 5; ++k) {
      Eigen::VectorXd x(f.dimension());
      for (int i = 0; i < f.dimension(); ++i)
        x[i] = box_fraction * random.Uniform(f.lower(), f.upper());
      points.push_back(x);
    }
    return points;
  }
};

TEST_P(EveryTestFunction, MinimumIsZeroAtTheMinimiser) {
  const TestFunction f = function();
  EXPECT_NEAR(f.Value(f.Minimizer()), 0.0, 1e-12);
  Eigen::VectorXd r;
  ASSERT_TRUE(f(f.Minimizer(), &r, nullptr));
  EXPECT_NEAR(r.norm(), 0.0, 1e-7);
  for (const Eigen::VectorXd& x : SamplePoints(f, 1.0)) EXPECT_GT(f.Value(x), 0.0);
}

TEST_P(EveryTestFunction, ResidualFormReproducesTheScalarForm) {
  const TestFunction f = function();
  for (const Eigen::VectorXd& x : SamplePoints(f, 0.5)) {
    Eigen::VectorXd r;
    ASSERT_TRUE(f(x, &r, nullptr));
    ASSERT_EQ(r.size(), f.NumResiduals());
    const double value = f.Value(x);
    EXPECT_NEAR(f.ValueFromCost(0.5 * r.squaredNorm()), value, 1e-9 * std::max(1.0, value));
    EXPECT_NEAR(f.CostFromValue(value), 0.5 * r.squaredNorm(), 1e-9 * std::max(1.0, value));
  }
}

TEST_P(EveryTestFunction, AnalyticJacobianMatchesCentralDifferences) {
  const TestFunction f = function();
  for (double fraction : {0.001, 0.05, 0.5}) {
    for (const Eigen::VectorXd& x : SamplePoints(f, fraction)) {
      const JacobianCheck check = CheckJacobian(f, x);
      ASSERT_TRUE(check.evaluated);
      EXPECT_LT(check.max_scaled_error, 1e-6)
          << f.name() << " at row " << check.worst_row << " column " << check.worst_column;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    AllFunctions, EveryTestFunction,
    ::testing::Combine(::testing::ValuesIn(AllTestFunctions()), ::testing::Values(2, 10, 30)),
    [](const auto& info) {
      return std::string(ToString(std::get<0>(info.param))) + "_" +
             std::to_string(std::get<1>(info.param));
    });

TEST(TestFunction, KnownValues) {
  // Rastrigin at x = 0.5 per coordinate: 10 n + n (0.25 - 10 cos(pi)) = n (20.25).
  const TestFunction rastrigin(TestFunctionId::kRastrigin, 4);
  EXPECT_NEAR(rastrigin.Value(Eigen::VectorXd::Constant(4, 0.5)), 4 * 20.25, 1e-12);
  // Rosenbrock at the origin: (n - 1) terms of (1 - 0)^2.
  const TestFunction rosenbrock(TestFunctionId::kRosenbrock, 5);
  EXPECT_NEAR(rosenbrock.Value(Eigen::VectorXd::Zero(5)), 4.0, 1e-12);
  // Ackley at x = 1 per coordinate: -20 exp(-0.2) - exp(1) + 20 + e = 20 (1 - exp(-0.2)).
  const TestFunction ackley(TestFunctionId::kAckley, 3);
  EXPECT_NEAR(ackley.Value(Eigen::VectorXd::Ones(3)), 20.0 * (1.0 - std::exp(-0.2)), 1e-12);
}

TEST(TestFunction, NamesBoundsAndErrors) {
  EXPECT_EQ(TestFunction(TestFunctionId::kSphere, 10).name(), "sphere");
  EXPECT_EQ(TestFunction(TestFunctionId::kGriewank, 10).upper(), 600.0);
  EXPECT_EQ(TestFunction(TestFunctionId::kRosenbrock, 10, -5.0, 10.0).name(),
            "rosenbrock[-5,10]");
  TestFunctionId id;
  EXPECT_TRUE(FromString("ackley", &id));
  EXPECT_EQ(id, TestFunctionId::kAckley);
  EXPECT_FALSE(FromString("himmelblau", &id));
  EXPECT_THROW(TestFunction(TestFunctionId::kSphere, 1), InvalidArgument);
  try {
    TestFunction(TestFunctionId::kSphere, 3, 1.0, -1.0);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("lower < upper"));
  }
}

}  // namespace
}  // namespace kinemo::optim
