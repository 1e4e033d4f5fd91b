// Evaluation speed (issue 6 target: one 300-frame recording against a template, from a
// parsed motion to a verdict, <= 1 ms). Uses the bundled UI-PRMD shoulder-abduction
// recordings: the template is built from s01-s08; the evaluated recording is a held-out
// repetition (s09 e01, incorrect) resampled in time to 300 frames (a 10 s execution at
// 30 Hz), so the DTW cost is that of a real 300-frame recording.
#include <filesystem>

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/features.h"
#include "kinemo/eval/recognition.h"
#include "kinemo/eval/template.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/signal/filters.h"

namespace {

namespace fs = std::filesystem;
using namespace kinemo;
const fs::path kData = fs::path(KINEMO_TEST_DATA_DIR) / "ui-prmd";

Motion Read(int subject, int rep, bool correct) {
  const std::string name = fmt::format("m07_s{:02d}_e{:02d}_positions{}.txt.gz", subject, rep, correct ? "" : "_inc");
  return io::ReadMotion(kData / (correct ? "Segmented_Movements" : "Incorrect_Segmented_Movements") / "Kinect" /
                        "Positions" / name);
}

// A slower execution of the same repetition: joint positions resampled to `frames`.
Motion Stretch(const Motion& m, int frames) {
  Motion out(m.layout_ptr(), m.rate_hz());
  for (int k = 0; k < frames; ++k) {
    const double pos = static_cast<double>(k) * (m.num_frames() - 1) / (frames - 1);
    const int i0 = static_cast<int>(pos), i1 = std::min(i0 + 1, m.num_frames() - 1);
    const double t = pos - i0;
    out.AppendFrame((1 - t) * m.frame(i0) + t * m.frame(i1));
  }
  return out;
}

struct Fixture {
  eval::MotionTemplate tmpl;
  Motion motion;
  Fixture() {
    const eval::ActionSpec spec =
        eval::LoadActionSpec(fs::path(KINEMO_TEST_DATA_DIR) / ".." / "actions" / "uiprmd_m07_shoulder_abduction.json");
    std::vector<std::string> angles;
    for (const auto& a : spec.angles) angles.push_back(a.name);
    std::vector<eval::TrainingRecording> recs;
    for (int s = 1; s <= 8; ++s)
      for (int e = 1; e <= 2; ++e)
        for (bool c : {true, false})
          recs.push_back({eval::PrepareSeries(Read(s, e, c), spec, angles), c, fmt::format("s{:02d}", s),
                          fmt::format("e{:02d}", e), ""});
    tmpl = eval::BuildTemplate(recs, spec);
    motion = Stretch(Read(9, 1, false), 300);
  }
};

const Fixture& Get() {
  static const Fixture f;
  return f;
}

// The target: parsed motion (300 frames) -> angles -> filter -> DTW -> score -> verdict.
void BM_EvaluateParsedMotion300(benchmark::State& state) {
  const Fixture& f = Get();
  for (auto _ : state) {
    const eval::Evaluation e = eval::Evaluate(f.tmpl, f.motion);
    benchmark::DoNotOptimize(e.standard);
  }
  state.counters["template_frames"] = f.tmpl.num_frames();
  state.counters["angles"] = f.tmpl.num_angles();
}
BENCHMARK(BM_EvaluateParsedMotion300)->Unit(benchmark::kMicrosecond);

// Exemplar recognition (recognition.h): one bundled recording against the 32 correct and
// incorrect m07 recordings of s01-s08 as exemplars, with the lower-bound search.
void BM_ExemplarRecognize(benchmark::State& state) {
  static const std::vector<Motion> motions = [] {
    std::vector<Motion> v;
    for (int s = 1; s <= 8; ++s)
      for (int e = 1; e <= 2; ++e)
        for (bool c : {true, false}) v.push_back(Read(s, e, c));
    return v;
  }();
  std::vector<eval::LabelledRecording> exemplars;
  for (const auto& m : motions) exemplars.push_back({"m07", &m, ""});
  const eval::ExemplarRecognizer recognizer(exemplars);
  const Motion query = Read(9, 1, true);
  for (auto _ : state) {
    const eval::ExemplarMatch m = recognizer.Recognize(query);
    benchmark::DoNotOptimize(m.best);
  }
  state.counters["exemplars"] = recognizer.size();
}
BENCHMARK(BM_ExemplarRecognize)->Unit(benchmark::kMicrosecond);

void BM_AnglesOnly300(benchmark::State& state) {
  const Fixture& f = Get();
  for (auto _ : state) benchmark::DoNotOptimize(eval::ComputeAngles(f.motion, f.tmpl.angles).degrees.data());
}
BENCHMARK(BM_AnglesOnly300)->Unit(benchmark::kMicrosecond);

void BM_PrepareSeries300(benchmark::State& state) {
  const Fixture& f = Get();
  for (auto _ : state) benchmark::DoNotOptimize(eval::PrepareSeries(f.motion, f.tmpl.spec, f.tmpl.angles).degrees.data());
}
BENCHMARK(BM_PrepareSeries300)->Unit(benchmark::kMicrosecond);

void BM_ButterworthFiltFilt300x11(benchmark::State& state) {
  const Eigen::MatrixXd x = Eigen::MatrixXd::Random(300, 11);
  for (auto _ : state) benchmark::DoNotOptimize(signal::ButterworthFiltFilt(x, {.cutoff_hz = 3.0, .rate_hz = 30.0}).data());
}
BENCHMARK(BM_ButterworthFiltFilt300x11)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
