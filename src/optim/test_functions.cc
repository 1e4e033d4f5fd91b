#include "kinemo/optim/test_functions.h"

#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "kinemo/core/error.h"

namespace kinemo::optim {
namespace {

constexpr double kPi = std::numbers::pi;
// Griewank's quadratic scale (Griewank 1981).
constexpr double kGriewankDivisor = 4000.0;
// Rastrigin amplitude A = 10 (Rastrigin 1974; Muhlenbein et al. 1991).
constexpr double kRastriginAmplitude = 10.0;
// Ackley constants a = 20, b = 0.2, c = 2 pi (Ackley 1987; Back 1996).
constexpr double kAckleyA = 20.0;
constexpr double kAckleyB = 0.2;

struct StandardBox {
  double lower, upper;
};

StandardBox StandardBounds(TestFunctionId id) {
  switch (id) {
    case TestFunctionId::kSphere: return {-100.0, 100.0};
    case TestFunctionId::kRosenbrock: return {-30.0, 30.0};
    case TestFunctionId::kGriewank: return {-600.0, 600.0};
    case TestFunctionId::kRastrigin: return {-5.12, 5.12};
    case TestFunctionId::kAckley: return {-32.768, 32.768};
  }
  return {-1.0, 1.0};
}

// Griewank: f and its gradient; the product over j != i uses prefix/suffix products so a
// zero cosine is handled without dividing.
double GriewankValue(const Eigen::VectorXd& x, Eigen::VectorXd* gradient) {
  const Eigen::Index n = x.size();
  double sum = 0.0, product = 1.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    sum += x[i] * x[i];
    product *= std::cos(x[i] / std::sqrt(static_cast<double>(i + 1)));
  }
  if (gradient != nullptr) {
    gradient->resize(n);
    Eigen::VectorXd prefix(n + 1), suffix(n + 1);
    prefix[0] = 1.0;
    suffix[n] = 1.0;
    for (Eigen::Index i = 0; i < n; ++i)
      prefix[i + 1] = prefix[i] * std::cos(x[i] / std::sqrt(static_cast<double>(i + 1)));
    for (Eigen::Index i = n; i-- > 0;)
      suffix[i] = suffix[i + 1] * std::cos(x[i] / std::sqrt(static_cast<double>(i + 1)));
    for (Eigen::Index i = 0; i < n; ++i) {
      const double root = std::sqrt(static_cast<double>(i + 1));
      (*gradient)[i] = 2.0 * x[i] / kGriewankDivisor +
                       std::sin(x[i] / root) / root * prefix[i] * suffix[i + 1];
    }
  }
  return 1.0 + sum / kGriewankDivisor - product;
}

double AckleyValue(const Eigen::VectorXd& x, Eigen::VectorXd* gradient) {
  const double n = static_cast<double>(x.size());
  const double rms = std::sqrt(x.squaredNorm() / n);
  double cosine_mean = 0.0;
  for (Eigen::Index i = 0; i < x.size(); ++i) cosine_mean += std::cos(2.0 * kPi * x[i]);
  cosine_mean /= n;
  const double first = kAckleyA * std::exp(-kAckleyB * rms);
  const double second = std::exp(cosine_mean);
  if (gradient != nullptr) {
    gradient->resize(x.size());
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      const double radial = rms > 0.0 ? first * kAckleyB * x[i] / (n * rms) : 0.0;
      (*gradient)[i] = radial + second * 2.0 * kPi * std::sin(2.0 * kPi * x[i]) / n;
    }
  }
  return -first - second + kAckleyA + std::numbers::e;
}

}  // namespace

const char* ToString(TestFunctionId id) {
  switch (id) {
    case TestFunctionId::kSphere: return "sphere";
    case TestFunctionId::kRosenbrock: return "rosenbrock";
    case TestFunctionId::kGriewank: return "griewank";
    case TestFunctionId::kRastrigin: return "rastrigin";
    case TestFunctionId::kAckley: return "ackley";
  }
  return "unknown";
}

bool FromString(std::string_view text, TestFunctionId* id) {
  for (TestFunctionId candidate : AllTestFunctions()) {
    if (text == ToString(candidate)) {
      *id = candidate;
      return true;
    }
  }
  return false;
}

std::vector<TestFunctionId> AllTestFunctions() {
  return {TestFunctionId::kSphere, TestFunctionId::kRosenbrock, TestFunctionId::kGriewank,
          TestFunctionId::kRastrigin, TestFunctionId::kAckley};
}

TestFunction::TestFunction(TestFunctionId id, int dimension)
    : TestFunction(id, dimension, StandardBounds(id).lower, StandardBounds(id).upper) {}

TestFunction::TestFunction(TestFunctionId id, int dimension, double lower, double upper)
    : id_(id), dimension_(dimension), lower_(lower), upper_(upper) {
  if (dimension < 2)
    throw InvalidArgument(fmt::format("TestFunction: dimension must be >= 2, got {}",
                                            dimension));
  if (!(lower < upper) || !std::isfinite(lower) || !std::isfinite(upper))
    throw InvalidArgument(
        fmt::format("TestFunction: need finite lower < upper, got [{}, {}]", lower, upper));
}

std::string TestFunction::name() const {
  const StandardBox standard = StandardBounds(id_);
  if (standard.lower == lower_ && standard.upper == upper_) return ToString(id_);
  return fmt::format("{}[{:g},{:g}]", ToString(id_), lower_, upper_);
}

BoxBounds<> TestFunction::bounds() const {
  return {Eigen::VectorXd::Constant(dimension_, lower_),
          Eigen::VectorXd::Constant(dimension_, upper_)};
}

Eigen::VectorXd TestFunction::Minimizer() const {
  return id_ == TestFunctionId::kRosenbrock ? Eigen::VectorXd::Ones(dimension_)
                                            : Eigen::VectorXd::Zero(dimension_);
}

double TestFunction::Value(const Eigen::VectorXd& x) const {
  switch (id_) {
    case TestFunctionId::kSphere: return x.squaredNorm();
    case TestFunctionId::kRosenbrock: {
      double f = 0.0;
      for (int i = 0; i + 1 < dimension_; ++i) {
        const double a = x[i + 1] - x[i] * x[i];
        const double b = 1.0 - x[i];
        f += 100.0 * a * a + b * b;
      }
      return f;
    }
    case TestFunctionId::kGriewank: return GriewankValue(x, nullptr);
    case TestFunctionId::kRastrigin: {
      double f = kRastriginAmplitude * dimension_;
      for (int i = 0; i < dimension_; ++i)
        f += x[i] * x[i] - kRastriginAmplitude * std::cos(2.0 * kPi * x[i]);
      return f;
    }
    case TestFunctionId::kAckley: return AckleyValue(x, nullptr);
  }
  return 0.0;
}

int TestFunction::NumResiduals() const {
  switch (id_) {
    case TestFunctionId::kSphere: return dimension_;
    case TestFunctionId::kRosenbrock: return 2 * (dimension_ - 1);
    case TestFunctionId::kGriewank: return 1;
    case TestFunctionId::kRastrigin: return 2 * dimension_;
    case TestFunctionId::kAckley: return 1;
  }
  return 0;
}

double TestFunction::ValueFromCost(double cost) const {
  return id_ == TestFunctionId::kAckley ? std::sqrt(2.0 * cost) : 2.0 * cost;
}

double TestFunction::CostFromValue(double value) const {
  return id_ == TestFunctionId::kAckley ? 0.5 * value * value : 0.5 * value;
}

bool TestFunction::operator()(const Eigen::VectorXd& x, Eigen::VectorXd* residuals,
                              Eigen::MatrixXd* jacobian) const {
  const int n = dimension_;
  if (x.size() != n) return false;
  residuals->resize(NumResiduals());
  if (jacobian != nullptr) {
    jacobian->resize(NumResiduals(), n);
    jacobian->setZero();
  }
  switch (id_) {
    case TestFunctionId::kSphere:
      *residuals = x;
      if (jacobian != nullptr) jacobian->diagonal().setOnes();
      break;
    case TestFunctionId::kRosenbrock:
      for (int i = 0; i + 1 < n; ++i) {
        (*residuals)[2 * i] = 10.0 * (x[i + 1] - x[i] * x[i]);
        (*residuals)[2 * i + 1] = 1.0 - x[i];
        if (jacobian != nullptr) {
          (*jacobian)(2 * i, i) = -20.0 * x[i];
          (*jacobian)(2 * i, i + 1) = 10.0;
          (*jacobian)(2 * i + 1, i) = -1.0;
        }
      }
      break;
    case TestFunctionId::kGriewank:
    case TestFunctionId::kAckley: {
      Eigen::VectorXd gradient;
      const bool griewank = id_ == TestFunctionId::kGriewank;
      const double f = griewank ? GriewankValue(x, jacobian ? &gradient : nullptr)
                                : AckleyValue(x, jacobian ? &gradient : nullptr);
      // Rounding can give f slightly below 0 at the minimiser; clamp for sqrt.
      const double value = std::max(f, 0.0);
      if (griewank) {
        const double root = std::sqrt(value);
        (*residuals)[0] = root;
        // d sqrt(f) = grad f / (2 sqrt f); at f = 0 (the minimiser) the gradient is 0 too.
        if (jacobian != nullptr && root > 0.0) jacobian->row(0) = gradient.transpose() / (2.0 * root);
      } else {
        (*residuals)[0] = value;
        if (jacobian != nullptr) jacobian->row(0) = gradient.transpose();
      }
      break;
    }
    case TestFunctionId::kRastrigin: {
      const double amplitude = std::sqrt(2.0 * kRastriginAmplitude);
      for (int i = 0; i < n; ++i) {
        (*residuals)[2 * i] = x[i];
        (*residuals)[2 * i + 1] = amplitude * std::sin(kPi * x[i]);
        if (jacobian != nullptr) {
          (*jacobian)(2 * i, i) = 1.0;
          (*jacobian)(2 * i + 1, i) = amplitude * kPi * std::cos(kPi * x[i]);
        }
      }
      break;
    }
  }
  return x.allFinite();
}

}  // namespace kinemo::optim
