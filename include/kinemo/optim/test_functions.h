// Benchmark functions for the optimiser comparison (METHOD.md section 3, Fig. 4: Sphere,
// Rosenbrock, Griewank; plus Rastrigin and Ackley). Each has a scalar form f(x) >= 0 with
// global minimum 0 (for PSO / MEA and for judging success) and a residual form r(x) with
// an analytic Jacobian for Levenberg-Marquardt:
//
//   Sphere      f = sum x_i^2;                  r_i = x_i                      (f = |r|^2)
//   Rosenbrock  f = sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2, i < n-1;
//               r = (10 (x_{i+1} - x_i^2), 1 - x_i) per i                      (f = |r|^2)
//   Griewank    f = 1 + sum x_i^2 / 4000 - prod cos(x_i / sqrt(i+1));  r = sqrt(f)
//   Rastrigin   f = 10 n + sum x_i^2 - 10 cos(2 pi x_i) = sum x_i^2 + 20 sin^2(pi x_i);
//               r = (x_i, sqrt(20) sin(pi x_i)) per i                          (f = |r|^2)
//   Ackley      f = -20 exp(-0.2 sqrt(mean x^2)) - exp(mean cos(2 pi x)) + 20 + e;
//               r = f (one residual)                                           (f = r)
//
// Why these residual forms: Sphere and Rosenbrock are the textbook least-squares forms
// (More, Garbow & Hillstrom 1981). Griewank and Ackley are not sums of squares; both are
// >= 0 with the same minimiser, so any r with r^2 monotone in f works. Griewank uses
// sqrt(f) (near 0, f is quadratic, so sqrt(f) grows like |x| and a Gauss-Newton step lands
// on the minimiser). Ackley near 0 grows like |x| already, so r = f has that property
// (sqrt(f) would be a |x|^(1/2) cusp that Gauss-Newton overshoots). Rastrigin's identity
// 1 - cos(2t) = 2 sin^2(t) makes it an exact sum of squares.
// Standard bounds: Sphere [-100, 100], Rosenbrock [-30, 30] (also [-5, 10]), Griewank
// [-600, 600], Rastrigin [-5.12, 5.12], Ackley [-32.768, 32.768] (Yao, Liu & Lin 1999,
// "Evolutionary programming made faster", Table I; Surjanovic & Bingham's library).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/optim/types.h"

namespace kinemo::optim {

enum class TestFunctionId { kSphere, kRosenbrock, kGriewank, kRastrigin, kAckley };
const char* ToString(TestFunctionId id);  // "sphere", "rosenbrock", ...
bool FromString(std::string_view text, TestFunctionId* id);
std::vector<TestFunctionId> AllTestFunctions();

// One test function in a given dimension with a search box. Immutable; the residual form
// is an LM problem (operator()) and the scalar form is Value().
class TestFunction {
 public:
  // The function with its standard bounds. dimension >= 2 (Rosenbrock needs pairs).
  TestFunction(TestFunctionId id, int dimension);
  // The function on a custom box [lower, upper]^n.
  TestFunction(TestFunctionId id, int dimension, double lower, double upper);

  TestFunctionId id() const { return id_; }
  int dimension() const { return dimension_; }
  // "rosenbrock", or "rosenbrock[-5,10]" for non-standard bounds.
  std::string name() const;
  double lower() const { return lower_; }
  double upper() const { return upper_; }
  BoxBounds<> bounds() const;
  // The global minimiser (zeros, or ones for Rosenbrock); f there is 0.
  Eigen::VectorXd Minimizer() const;

  // Scalar form f(x) >= 0 (to rounding).
  double Value(const Eigen::VectorXd& x) const;
  int NumResiduals() const;
  // Residual form for LM; jacobian may be null. Always returns true for finite x.
  bool operator()(const Eigen::VectorXd& x, Eigen::VectorXd* residuals,
                  Eigen::MatrixXd* jacobian) const;
  // f from an LM cost 1/2 |r|^2 (f = 2 cost, or sqrt(2 cost) for Ackley).
  double ValueFromCost(double cost) const;
  // The inverse: the LM cost at which f equals `value` (for absolute_cost_tolerance).
  double CostFromValue(double value) const;

 private:
  TestFunctionId id_;
  int dimension_;
  double lower_, upper_;
};

}  // namespace kinemo::optim
