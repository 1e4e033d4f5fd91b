// Speed of the skeleton fit (issue: warm-started 17-joint frame <= 25 us median single
// thread; cold start <= 2 ms). Run: build/<dir>/bench/fit_benchmark
// --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// The sequence: a Human3.6M-17 skeleton with adult bone lengths moving smoothly (every
// anatomical angle a sinusoid, body turning), observed with 2 cm Gaussian noise per axis,
// 300 frames (10 s at 30 Hz) of one smooth periodic motion. Frames are fitted in order
// (warm start from the previous one), cycling.
#include <cmath>
#include <random>

#include <benchmark/benchmark.h>

#include "kinemo/fit/fitter.h"

namespace {

using namespace kinemo;
using namespace kinemo::fit;

std::shared_ptr<const KinematicModel> H36mModel() {
  auto layout = GetLayout("h36m17");
  // pelvis rhip rknee rankle lhip lknee lankle spine thorax neck_nose head lsh lel lwr rsh rel rwr
  const std::vector<double> lengths = {0,    0.12, 0.43, 0.42, 0.12, 0.43, 0.42, 0.23, 0.25,
                                       0.12, 0.12, 0.16, 0.28, 0.25, 0.16, 0.28, 0.25};
  return std::make_shared<const KinematicModel>(layout, lengths);
}

struct Sequence {
  std::vector<Eigen::Matrix3Xd> observed;
};

Sequence MakeSequence(const KinematicModel& model, int frames, double noise_m, double turn_rad) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, noise_m);
  std::uniform_real_distribution<double> phase(0, 6.28);
  std::vector<double> phases(model.num_angles());
  for (double& p : phases) p = phase(rng);
  Sequence seq;
  FkResult fk;
  for (int f = 0; f < frames; ++f) {
    Pose pose = model.RestPose();
    // One period over the sequence so that cycling through it stays smooth (no jump).
    const double t = 2.0 * 3.14159265358979 * f / frames;
    for (int a = 0; a < model.num_angles(); ++a) {
      const AngleDof& dof = model.angle(a);
      if (!dof.has_limit) continue;
      const double mid = 0.5 * (std::max(dof.lower_rad, -1.0) + std::min(dof.upper_rad, 1.2));
      pose.angles[a] = mid + 0.4 * std::sin(2.0 * t + phases[a]);  // 2 cycles per sequence
    }
    pose.root_rotation =
        Eigen::AngleAxisd(turn_rad * std::sin(t), Eigen::Vector3d::UnitY()).toRotationMatrix();
    pose.root_translation = Eigen::Vector3d(0.2 * std::sin(t), 0.9, 3.0);
    ForwardKinematics(model, pose, &fk);
    Eigen::Matrix3Xd p(3, model.num_joints());
    for (int j = 0; j < model.num_joints(); ++j)
      for (int k = 0; k < 3; ++k) p(k, j) = fk.position[j][k] + noise(rng);
    seq.observed.push_back(p);
  }
  return seq;
}

void BM_WarmStartedFrame(benchmark::State& state) {
  auto model = H36mModel();
  const Sequence seq = MakeSequence(*model, 300, 0.02, 1.5);
  FitOptions options;
  if (state.range(0) > 0) options.function_tolerance = std::pow(10.0, -state.range(0));
  FrameFitter fitter(model, options);
  fitter.FitNext({&seq.observed[0], nullptr, nullptr});
  std::size_t f = 1;
  long iterations = 0, frames = 0, cold = 0;
  for (auto _ : state) {
    const auto& s = fitter.FitNext({&seq.observed[f], nullptr, nullptr});
    benchmark::DoNotOptimize(s.final_cost);
    iterations += s.iterations;
    cold += s.cold_start;
    ++frames;
    if (++f == seq.observed.size()) f = 1;
  }
  state.counters["lm_iterations"] = static_cast<double>(iterations) / frames;
  state.counters["cold_starts"] = static_cast<double>(cold);
  state.counters["dofs"] = model->num_dofs();
}
// Argument: 0 = default options, k > 0 = function_tolerance 10^-k.
BENCHMARK(BM_WarmStartedFrame)->Arg(0)->Arg(2)->Arg(3)->Arg(4)->Unit(benchmark::kMicrosecond);

void BM_ColdStart(benchmark::State& state) {
  auto model = H36mModel();
  const Sequence seq = MakeSequence(*model, 64, 0.02, 6.28);
  FitOptions options;
  options.cold_start = static_cast<ColdStartStrategy>(state.range(0));
  FrameFitter fitter(model, options);
  std::size_t f = 0;
  long iterations = 0, runs = 0;
  for (auto _ : state) {
    const auto& s = fitter.ColdStart({&seq.observed[f], nullptr, nullptr});
    benchmark::DoNotOptimize(s.final_cost);
    iterations += s.iterations;
    ++runs;
    if (++f == seq.observed.size()) f = 0;
  }
  state.SetLabel(std::string(ToString(options.cold_start)));
  state.counters["lm_iterations"] = static_cast<double>(iterations) / runs;
}
BENCHMARK(BM_ColdStart)
    ->Arg(static_cast<int>(ColdStartStrategy::kZeroPose))
    ->Arg(static_cast<int>(ColdStartStrategy::kYawStarts))
    ->Arg(static_cast<int>(ColdStartStrategy::kTorsoAlignment))
    ->Arg(static_cast<int>(ColdStartStrategy::kTorsoLimbs))
    ->Arg(static_cast<int>(ColdStartStrategy::kLmPso))
    ->Arg(static_cast<int>(ColdStartStrategy::kPsoRootRotation))
    ->Unit(benchmark::kMicrosecond);

// The batch mode on the whole 300-frame sequence (online pass, bone-length refinement,
// batch solve). Argument: the BatchSolver (0 = joint LM, 1 = block descent).
void BM_BatchRecording(benchmark::State& state) {
  auto model = H36mModel();
  const Sequence seq = MakeSequence(*model, 300, 0.02, 1.5);
  Motion motion(model->layout_ptr(), 30);
  for (const auto& frame : seq.observed) motion.AppendFrame(frame);
  FitOptions options;
  options.mode = FitMode::kBatch;
  options.batch_solver = static_cast<BatchSolver>(state.range(0));
  int batch_iterations = 0;
  for (auto _ : state) {
    const FitResult r = FitMotion(motion, options);
    benchmark::DoNotOptimize(r.batch_final_cost);
    batch_iterations = r.batch_iterations;
  }
  state.SetLabel(std::string(ToString(options.batch_solver)));
  state.counters["frames"] = static_cast<double>(seq.observed.size());
  state.counters["batch_lm_iterations"] = batch_iterations;
}
BENCHMARK(BM_BatchRecording)
    ->Arg(static_cast<int>(BatchSolver::kJointLm))
    ->Arg(static_cast<int>(BatchSolver::kBlockCoordinateDescent))
    ->Unit(benchmark::kMillisecond);

void BM_ForwardKinematics(benchmark::State& state) {
  auto model = H36mModel();
  Pose pose = model->RestPose();
  pose.angles.setConstant(0.2);
  FkResult fk;
  for (auto _ : state) {
    ForwardKinematics(*model, pose, &fk);
    benchmark::DoNotOptimize(fk.position[13]);
  }
}
BENCHMARK(BM_ForwardKinematics)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
