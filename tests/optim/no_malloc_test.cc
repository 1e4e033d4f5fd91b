// Repeated solves reuse the solver's workspace: once the sizes are known, a solve makes no
// heap allocation through Eigen (EIGEN_RUNTIME_NO_MALLOC turns one into an assertion).
// eigen_assert is redefined so the guard also works in Release builds (where Eigen's own
// assertions are compiled out): a violation is counted, and the tests check the count.
#include <atomic>
namespace {
std::atomic<int> eigen_assertion_failures{0};
}  // namespace
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(condition) ((condition) ? (void)0 : (void)++eigen_assertion_failures)
#include <gtest/gtest.h>

#include "kinemo/optim/levenberg_marquardt.h"

namespace kinemo::optim {
namespace {

// A smooth 12-residual, 6-parameter problem: r_i = sin(a_i . x) + (x_i mod) - y_i.
struct SmoothProblem {
  Eigen::MatrixXd a;
  Eigen::VectorXd y;
  SmoothProblem() : a(12, 6), y(12) {
    for (int i = 0; i < 12; ++i) {
      for (int j = 0; j < 6; ++j) a(i, j) = std::cos(1.0 + i * 0.7 + j * 1.3);
      y[i] = 0.3 * std::sin(0.5 * i);
    }
  }
  template <typename V, typename R, typename J>
  bool operator()(const V& x, R* r, J* jacobian) const {
    for (int i = 0; i < 12; ++i) {
      const double t = a.row(i).dot(x);
      (*r)[i] = std::sin(t) + 0.1 * t - y[i];
      if (jacobian != nullptr) jacobian->row(i) = (std::cos(t) + 0.1) * a.row(i);
    }
    return true;
  }
};

TEST(LevenbergMarquardtWorkspace, GuardDetectsAnAllocation) {
  // The check below can fail: an allocation while the guard is on is counted.
  const int before = eigen_assertion_failures;
  Eigen::internal::set_is_malloc_allowed(false);
  Eigen::VectorXd allocated(100);
  Eigen::internal::set_is_malloc_allowed(true);
  allocated.setZero();
  EXPECT_GT(eigen_assertion_failures, before);
}

template <typename Solver>
void SolveTwiceSecondWithoutAllocation(Solver& solver, typename Solver::ParameterVector x0) {
  SmoothProblem problem;
  typename Solver::ParameterVector x = x0;
  solver.Solve(problem, &x);  // sizes the workspace
  x = x0;
  const int before = eigen_assertion_failures;
  Eigen::internal::set_is_malloc_allowed(false);
  const LmSummary& summary = solver.Solve(problem, &x);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(eigen_assertion_failures, before) << "Eigen allocated during a repeated solve";
  EXPECT_GE(summary.iterations, 2);
  EXPECT_LT(summary.final_cost, summary.initial_cost);
}

TEST(LevenbergMarquardtWorkspace, DynamicSizesDoNotAllocateAfterTheFirstSolve) {
  // The problem writes into pre-sized outputs; resize it once up front.
  LevenbergMarquardt<> solver;
  Eigen::VectorXd x0 = Eigen::VectorXd::Constant(6, 0.4);
  // The dynamic problem must size its outputs; SmoothProblem writes entries, so wrap it.
  struct Sized {
    SmoothProblem inner;
    bool operator()(const Eigen::VectorXd& x, Eigen::VectorXd* r, Eigen::MatrixXd* j) const {
      r->resize(12);
      if (j != nullptr) j->resize(12, 6);
      return inner(x, r, j);
    }
  } sized;
  Eigen::VectorXd x = x0;
  solver.Solve(sized, &x);
  x = x0;
  const int before = eigen_assertion_failures;
  Eigen::internal::set_is_malloc_allowed(false);
  const LmSummary& summary = solver.Solve(sized, &x);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(eigen_assertion_failures, before) << "Eigen allocated during a repeated solve";
  EXPECT_GE(summary.iterations, 2);
  EXPECT_LT(summary.final_cost, summary.initial_cost);
}

TEST(LevenbergMarquardtWorkspace, FixedSizesDoNotAllocate) {
  LevenbergMarquardt<12, 6> solver;
  SolveTwiceSecondWithoutAllocation(solver, Eigen::Matrix<double, 6, 1>::Constant(0.4));
}

}  // namespace
}  // namespace kinemo::optim
