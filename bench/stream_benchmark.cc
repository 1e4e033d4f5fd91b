// Per-frame latency of a live session (stream module): one Push() = input validation, the
// online skeleton fit (warm-started LM, fixed bone lengths), joint angles, One Euro filter,
// the incremental subsequence DTW step, and, at repetition ends, the eq. 13 evaluation of
// the repetition. Target (issue 8): p99 <= 1 ms per frame for a 25-joint skeleton, on one
// core.
//
// Data: a real 25-joint Kinect v2 recording from KERAAL (../shared/data/keraal, set
// KINEMO_KERAAL_FILE to use another), replayed in a loop, against the UI-PRMD m07 template
// built from the bundled data (the exercise need not match: every frame still runs the
// full pipeline, and repetition ends are forced by the bundled m07 replay below). Also the
// bundled 22-joint UI-PRMD m07 repetitions, where repetitions are found and scored.
// Reported counters over all timed frames (Google Benchmark's own time is the mean):
// p50_us, p99_us, max_us of wall-clock time per Push(), and p50_cpu_us, p99_cpu_us,
// max_cpu_us of this thread's CPU time per Push() (CLOCK_THREAD_CPUTIME_ID). On a shared
// machine the wall-clock tail is the scheduler's (time the thread waited for a core);
// the CPU-time percentiles are the work a frame costs on one core.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <vector>

#include <time.h>

#include <benchmark/benchmark.h>

#include "../tests/stream/live_test_data.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/stream/session.h"

namespace {

using kinemo::Motion;

double ThreadCpuMicroseconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return now.tv_sec * 1e6 + now.tv_nsec * 1e-3;
}

// Value at quantile q of sorted values.
double At(const std::vector<double>& sorted, double q) {
  return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(q * sorted.size()))];
}

std::shared_ptr<const kinemo::eval::MotionTemplate> ShoulderTemplate() {
  static const auto t = std::make_shared<const kinemo::eval::MotionTemplate>(
      kinemo::testing::BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json"));
  return t;
}

void RunSession(benchmark::State& state, const Motion& motion) {
  kinemo::stream::Session session(ShoulderTemplate(), motion.layout_ptr());
  std::vector<double> latencies_us, cpu_us;
  latencies_us.reserve(1 << 16);
  cpu_us.reserve(1 << 16);
  int f = 0;
  double offset_s = 0.0;
  const double period_s = 1.0 / 30.0;
  const double loop_s = motion.time_s(motion.num_frames() - 1) - motion.time_s(0) + period_s;
  // Warm-up: the bone-length frames and the first cold start are not steady state.
  constexpr int kWarmupFrames = 60;
  long repetitions = 0;
  const auto push = [&](bool timed) {
    kinemo::stream::FrameInput input;
    input.time_s = offset_s + motion.time_s(f) - motion.time_s(0);
    input.positions = motion.frame(f);
    input.confidences = motion.frame_confidences(f);
    const double cpu_start = ThreadCpuMicroseconds();
    const auto start = std::chrono::steady_clock::now();
    const kinemo::stream::FrameResult r = session.Push(input);
    const auto end = std::chrono::steady_clock::now();
    const double cpu_end = ThreadCpuMicroseconds();
    benchmark::DoNotOptimize(r.angles_deg.data());
    if (timed) {
      latencies_us.push_back(std::chrono::duration<double, std::micro>(end - start).count());
      cpu_us.push_back(cpu_end - cpu_start);
    }
    repetitions = r.repetitions;
    if (++f == motion.num_frames()) f = 0, offset_s += loop_s;
  };
  for (int i = 0; i < kWarmupFrames; ++i) push(false);
  for (auto _ : state) push(true);
  std::sort(latencies_us.begin(), latencies_us.end());
  std::sort(cpu_us.begin(), cpu_us.end());
  state.counters["p50_us"] = At(latencies_us, 0.50);
  state.counters["p99_us"] = At(latencies_us, 0.99);
  state.counters["max_us"] = latencies_us.back();
  state.counters["p50_cpu_us"] = At(cpu_us, 0.50);
  state.counters["p99_cpu_us"] = At(cpu_us, 0.99);
  state.counters["max_cpu_us"] = cpu_us.back();
  state.counters["joints"] = motion.num_joints();
  state.counters["repetitions"] = static_cast<double>(repetitions);
}

void BM_StreamPushKinectV2(benchmark::State& state) {
  const char* env = std::getenv("KINEMO_KERAAL_FILE");
  const std::filesystem::path file =
      env ? env
          : std::filesystem::path(KINEMO_TEST_DATA_DIR) /
                "../../shared/data/keraal/sample_G3/G3-Kinect-RTK-P1T1-Unknown-C-0.txt";
  if (!std::filesystem::exists(file)) {
    state.SkipWithError(("KERAAL Kinect v2 file not found: " + file.string() +
                         " (set KINEMO_KERAAL_FILE)").c_str());
    return;
  }
  static const Motion motion = kinemo::io::ReadMotion(file);
  RunSession(state, motion);
}
BENCHMARK(BM_StreamPushKinectV2)->Iterations(20000)->Unit(benchmark::kMicrosecond);

void BM_StreamPushUiPrmdRepetitions(benchmark::State& state) {
  static const Motion motion = kinemo::testing::Concatenate(
      {kinemo::testing::ReadUiPrmd("m07", 8, 1, true), kinemo::testing::ReadUiPrmd("m07", 9, 1, false),
       kinemo::testing::ReadUiPrmd("m07", 9, 2, true), kinemo::testing::ReadUiPrmd("m07", 8, 2, false)});
  RunSession(state, motion);
}
BENCHMARK(BM_StreamPushUiPrmdRepetitions)->Iterations(20000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
