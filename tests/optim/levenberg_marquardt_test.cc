#include "kinemo/optim/levenberg_marquardt.h"

#include <gtest/gtest.h>

namespace kinemo::optim {
namespace {

// Rosenbrock in residual form: r = (10 (x1 - x0^2), 1 - x0), minimum 0 at (1, 1).
struct Rosenbrock2 {
  template <typename Vector, typename Residuals, typename Jacobian>
  bool operator()(const Vector& x, Residuals* r, Jacobian* jacobian) const {
    r->resize(2);
    (*r)[0] = 10.0 * (x[1] - x[0] * x[0]);
    (*r)[1] = 1.0 - x[0];
    if (jacobian != nullptr) {
      jacobian->resize(2, 2);
      *jacobian << -20.0 * x[0], 10.0, -1.0, 0.0;
    }
    return true;
  }
};

TEST(LevenbergMarquardt, SolvesRosenbrockDynamicAndFixed) {
  LevenbergMarquardt<> dynamic_solver;
  Eigen::VectorXd x(2);
  x << -1.2, 1.0;
  const LmSummary& summary = dynamic_solver.Solve(Rosenbrock2{}, &x);
  EXPECT_TRUE(IsConvergence(summary.termination_type)) << summary.BriefReport();
  EXPECT_NEAR(x[0], 1.0, 1e-6);
  EXPECT_NEAR(x[1], 1.0, 1e-6);

  LevenbergMarquardt<2, 2> fixed_solver;
  Eigen::Vector2d y(-1.2, 1.0);
  const LmSummary& fixed_summary = fixed_solver.Solve(Rosenbrock2{}, &y);
  EXPECT_EQ(fixed_summary.iterations, summary.iterations);
  EXPECT_NEAR(y[0], 1.0, 1e-6);
}

}  // namespace
}  // namespace kinemo::optim
