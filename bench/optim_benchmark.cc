// optim benchmarks (issue 4, numbers in docs/ARCHITECTURE.md and the closing note).
//
//   <build>/bench/optim_benchmark [--benchmark_filter=...]
//
// 1. LM iteration overhead vs the linear algebra itself, on a dense problem the size of the
//    fitter's (122 residuals, 54 parameters): BM_LmIteration (a whole LM iteration, forced
//    by zero tolerances, per iteration) against its parts BM_LmEvaluate (residuals +
//    Jacobian), BM_LmNormalEquations (J^T J rank update + J^T r) and BM_LmDampedSolve
//    (damped copy + Cholesky + solve). Overhead = iteration - sum of parts.
// 2. PSO evaluations per second on Sphere and Rastrigin (30-D, 50 particles, 200
//    generations) for MinimizePso, a plain hand-written global-best PSO loop with the same
//    update rule, and pagmo2's pso (Debian libpagmo-dev, when found at configure time).
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "kinemo/optim/levenberg_marquardt.h"
#include "kinemo/optim/pso.h"
#include "kinemo/optim/test_functions.h"

#ifdef KINEMO_HAVE_PAGMO
#include <pagmo/algorithms/pso.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#endif

namespace {

using kinemo::optim::LevenbergMarquardt;
using kinemo::optim::LmOptions;

constexpr int kResiduals = 122;
constexpr int kParameters = 54;

// A smooth dense problem: r_i = sin(a_i . x) + 0.1 a_i . x - y_i (every residual depends on
// every parameter, the worst case for the dense normal equations).
struct DenseProblem {
  Eigen::MatrixXd a;
  Eigen::VectorXd y;
  DenseProblem() : a(kResiduals, kParameters), y(kResiduals) {
    for (int i = 0; i < kResiduals; ++i) {
      for (int j = 0; j < kParameters; ++j) a(i, j) = 0.2 * std::cos(1.0 + 0.37 * i + 1.91 * j);
      y[i] = 0.5 * std::sin(0.3 * i);
    }
  }
  template <typename V, typename R, typename J>
  bool operator()(const V& x, R* r, J* jacobian) const {
    if constexpr (R::RowsAtCompileTime == Eigen::Dynamic) r->resize(kResiduals);
    if constexpr (J::RowsAtCompileTime == Eigen::Dynamic)
      if (jacobian != nullptr) jacobian->resize(kResiduals, kParameters);
    for (int i = 0; i < kResiduals; ++i) {
      const double t = a.row(i).dot(x);
      (*r)[i] = std::sin(t) + 0.1 * t - y[i];
      if (jacobian != nullptr) jacobian->row(i) = (std::cos(t) + 0.1) * a.row(i);
    }
    return true;
  }
};

// Zero tolerances so the solver runs exactly max_iterations iterations.
LmOptions ForcedIterations(int iterations) {
  LmOptions options;
  options.max_iterations = iterations;
  options.gradient_tolerance = 0.0;
  options.parameter_tolerance = 0.0;
  options.function_tolerance = 0.0;
  return options;
}

template <int kR, int kP>
void BM_LmIteration(benchmark::State& state) {
  constexpr int kIterations = 10;
  DenseProblem problem;
  LevenbergMarquardt<kR, kP> solver(ForcedIterations(kIterations));
  using Vector = typename LevenbergMarquardt<kR, kP>::ParameterVector;
  // Far from the solution so that (almost) every step is accepted.
  const Vector start = Vector::Constant(kParameters, 3.0);
  long long iterations = 0, accepted = 0;
  for (auto _ : state) {
    Vector x = start;
    const auto& summary = solver.Solve(problem, &x);
    iterations += summary.iterations;
    accepted += summary.successful_iterations;
    benchmark::DoNotOptimize(x.data());
  }
  // Shown in seconds by the library; the value is microseconds of CPU per LM iteration.
  state.counters["us_per_iteration"] = benchmark::Counter(
      static_cast<double>(iterations) * 1e-6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  // Accepted steps cost evaluate + normal equations + solve; rejected ones evaluate + solve.
  state.counters["accepted_fraction"] =
      static_cast<double>(accepted) / static_cast<double>(std::max(1LL, iterations));
}
BENCHMARK(BM_LmIteration<Eigen::Dynamic, Eigen::Dynamic>)->Name("BM_LmIteration/dynamic");
BENCHMARK(BM_LmIteration<kResiduals, kParameters>)->Name("BM_LmIteration/fixed_122x54");

void BM_LmEvaluate(benchmark::State& state) {
  DenseProblem problem;
  Eigen::VectorXd x = Eigen::VectorXd::Constant(kParameters, 0.3), r(kResiduals);
  Eigen::MatrixXd j(kResiduals, kParameters);
  for (auto _ : state) {
    problem(x, &r, &j);
    benchmark::DoNotOptimize(j.data());
  }
}
BENCHMARK(BM_LmEvaluate);

void BM_LmNormalEquations(benchmark::State& state) {
  DenseProblem problem;
  Eigen::VectorXd x = Eigen::VectorXd::Constant(kParameters, 0.3), r(kResiduals), g(kParameters);
  Eigen::MatrixXd j(kResiduals, kParameters), jtj(kParameters, kParameters);
  problem(x, &r, &j);
  for (auto _ : state) {
    jtj.setZero();
    jtj.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
    g.noalias() = j.transpose() * r;
    benchmark::DoNotOptimize(jtj.data());
    benchmark::DoNotOptimize(g.data());
  }
}
BENCHMARK(BM_LmNormalEquations);

void BM_LmDampedSolve(benchmark::State& state) {
  DenseProblem problem;
  Eigen::VectorXd x = Eigen::VectorXd::Constant(kParameters, 0.3), r(kResiduals), g(kParameters),
                  h(kParameters);
  Eigen::MatrixXd j(kResiduals, kParameters), jtj(kParameters, kParameters),
      damped(kParameters, kParameters);
  problem(x, &r, &j);
  jtj.setZero();
  jtj.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
  g.noalias() = j.transpose() * r;
  for (auto _ : state) {
    damped.triangularView<Eigen::Lower>() = jtj;
    damped.diagonal() += 1e-3 * jtj.diagonal();
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>, Eigen::Lower> cholesky(damped);
    h = -g;
    cholesky.solveInPlace(h);
    benchmark::DoNotOptimize(h.data());
  }
}
BENCHMARK(BM_LmDampedSolve);

// ---------------------------------------------------------------------------------------
// PSO throughput.

constexpr int kPsoDimension = 30;
constexpr int kSwarm = 50;
constexpr int kGenerations = 200;

kinemo::optim::TestFunction PsoFunction(int index) {
  return kinemo::optim::TestFunction(
      index == 0 ? kinemo::optim::TestFunctionId::kSphere : kinemo::optim::TestFunctionId::kRastrigin,
      kPsoDimension);
}

void BM_PsoKinemo(benchmark::State& state) {
  const auto f = PsoFunction(static_cast<int>(state.range(0)));
  kinemo::optim::PsoOptions options;
  options.swarm_size = kSwarm;
  options.stopping.max_generations = kGenerations;
  options.include_start_point = false;
  const kinemo::optim::SearchSpace space{f.bounds().lower, f.bounds().upper, {}};
  long long evaluations = 0;
  for (auto _ : state) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(kPsoDimension);
    const auto summary =
        kinemo::optim::MinimizePso([&f](const Eigen::VectorXd& p) { return f.Value(p); }, space,
                                   options, &x);
    evaluations += summary.evaluations;
    benchmark::DoNotOptimize(x.data());
  }
  state.SetItemsProcessed(evaluations);
  state.SetLabel(f.name());
}
BENCHMARK(BM_PsoKinemo)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The reference: the same global-best update written as a plain loop over std::vector.
void BM_PsoPlainLoop(benchmark::State& state) {
  const auto f = PsoFunction(static_cast<int>(state.range(0)));
  const int n = kPsoDimension;
  const double lower = f.lower(), upper = f.upper(), vmax = 0.5 * (upper - lower);
  long long evaluations = 0;
  for (auto _ : state) {
    kinemo::optim::RandomSource random(1);
    std::vector<double> x(kSwarm * n), v(kSwarm * n), p(kSwarm * n), pv(kSwarm), g(n);
    Eigen::VectorXd point(n);
    double gv = INFINITY;
    auto value = [&](const double* position) {
      for (int d = 0; d < n; ++d) point[d] = position[d];
      ++evaluations;
      return f.Value(point);
    };
    for (int i = 0; i < kSwarm; ++i) {
      for (int d = 0; d < n; ++d) {
        x[i * n + d] = random.Uniform(lower, upper);
        v[i * n + d] = 0.5 * (random.Uniform(lower, upper) - x[i * n + d]);
        p[i * n + d] = x[i * n + d];
      }
      pv[i] = value(&x[i * n]);
      if (pv[i] < gv) {
        gv = pv[i];
        for (int d = 0; d < n; ++d) g[d] = x[i * n + d];
      }
    }
    for (int generation = 0; generation < kGenerations; ++generation) {
      for (int i = 0; i < kSwarm; ++i) {
        for (int d = 0; d < n; ++d) {
          const int k = i * n + d;
          double speed = 0.7298 * v[k] + 1.49618 * random.Uniform() * (p[k] - x[k]) +
                         1.49618 * random.Uniform() * (g[d] - x[k]);
          speed = std::clamp(speed, -vmax, vmax);
          double next = x[k] + speed;
          if (next < lower || next > upper) {
            next = std::clamp(next, lower, upper);
            speed = 0.0;
          }
          v[k] = speed;
          x[k] = next;
        }
        const double fx = value(&x[i * n]);
        if (fx < pv[i]) {
          pv[i] = fx;
          for (int d = 0; d < n; ++d) p[i * n + d] = x[i * n + d];
        }
      }
      for (int i = 0; i < kSwarm; ++i) {
        if (pv[i] < gv) {
          gv = pv[i];
          for (int d = 0; d < n; ++d) g[d] = p[i * n + d];
        }
      }
    }
    benchmark::DoNotOptimize(gv);
  }
  state.SetItemsProcessed(evaluations);
  state.SetLabel(f.name());
}
BENCHMARK(BM_PsoPlainLoop)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

#ifdef KINEMO_HAVE_PAGMO
struct PagmoTestProblem {
  kinemo::optim::TestFunction function = PsoFunction(0);
  pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    return {function.Value(Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size())))};
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {pagmo::vector_double(kPsoDimension, function.lower()),
            pagmo::vector_double(kPsoDimension, function.upper())};
  }
};

void BM_PsoPagmo(benchmark::State& state) {
  PagmoTestProblem user_problem{PsoFunction(static_cast<int>(state.range(0)))};
  // Same rule as ours: variant 1 (inertia weight w, c1, c2), global best (neighb_type 1),
  // Vmax = 0.5 of the range, Clerc & Kennedy's constants.
  pagmo::algorithm algorithm(pagmo::pso(kGenerations, 0.7298, 1.49618, 1.49618, 0.5, 1u, 1u, 4u,
                                        false, 1u));
  long long evaluations = 0;
  for (auto _ : state) {
    pagmo::population population(pagmo::problem(user_problem), kSwarm, 1u);
    population = algorithm.evolve(population);
    evaluations += static_cast<long long>(population.get_problem().get_fevals());
    benchmark::DoNotOptimize(population.champion_f());
  }
  state.SetItemsProcessed(evaluations);
  state.SetLabel(user_problem.function.name());
}
BENCHMARK(BM_PsoPagmo)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
#endif

}  // namespace

BENCHMARK_MAIN();
