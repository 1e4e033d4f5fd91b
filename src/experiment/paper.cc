#include "kinemo/experiment/paper.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <atomic>
#include <exception>
#include <fstream>
#include <mutex>
#include <thread>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"
#include "kinemo/core/svg_plot.h"
#include "kinemo/depth/depth_observation.h"
#include "kinemo/depth/lifting.h"
#include "kinemo/depth/recording_fit.h"
#include "kinemo/depth/simulator.h"
#include "kinemo/dtw/averaging.h"
#include "kinemo/dtw/dtw.h"
#include "kinemo/eval/action_spec.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/features.h"
#include "kinemo/eval/template.h"
#include "kinemo/eval/uiprmd_experiment.h"
#include "kinemo/fit/fitter.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/io/text.h"
#include "kinemo/optim/comparison.h"
#include "kinemo/signal/filters.h"
#include <fmt/ranges.h>

namespace kinemo::experiment {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// CPU time of the whole process (every thread; std::clock on Linux): on a shared machine
// wall time depends on the other work, CPU time much less.
double CpuSeconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

// CPU time of the calling thread (POSIX CLOCK_THREAD_CPUTIME_ID).
double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

const std::vector<std::string> kSectionIds = {"optimizers", "accuracy", "time",
                                              "distance",   "ablation", "beyond"};

// The paper's actions and the UI-PRMD movements that stand for them (issue 9): squat ->
// m01 deep squat, lateral raise -> m07 standing shoulder abduction; m05 and m10 have no
// counterpart in the paper. Paper accuracies from METHOD.md section 3.
struct PaperAction {
  const char* paper_name;
  const char* movement;  // "" = no public recordings here
  const char* paper_accuracy;
};
const PaperAction kPaperActions[] = {
    {"squat", "m01", "99.35%"},
    {"lateral raise", "m07", "96.58% (abstract: 99.23%)"},
    {"shoulder press", "", "97.81%"},
    {"Arnold press", "", "98.01%"},
    {"(none: sit to stand)", "m05", "-"},
    {"(none: shoulder scaption)", "m10", "-"},
};
const char* kMovementNames[][2] = {{"m01", "deep squat"},
                                   {"m05", "sit to stand"},
                                   {"m07", "standing shoulder abduction"},
                                   {"m10", "standing shoulder scaption"}};

std::string MovementName(const std::string& id) {
  for (const auto& m : kMovementNames)
    if (id == m[0]) return m[1];
  return id;
}

std::string Pct(double x) { return std::isfinite(x) ? fmt::format("{:.1f}%", 100.0 * x) : "-"; }

json CountsJson(const eval::BinaryCounts& c) {
  return {{"true_positive", c.true_positive},   {"false_negative", c.false_negative},
          {"true_negative", c.true_negative},   {"false_positive", c.false_positive},
          {"accuracy", c.accuracy()},           {"balanced_accuracy", c.balanced_accuracy()},
          {"sensitivity", c.sensitivity()},     {"specificity", c.specificity()}};
}

struct Context {
  const PaperExperimentOptions& options;
  const PaperProgress& progress;
  double done = 0.0;  // fraction of the run finished before the current section
  double share = 0.0;  // fraction this section stands for
  mutable std::mutex say_mutex{};  // sections may report from worker threads
  void Say(double within, const std::string& message) const {
    std::lock_guard<std::mutex> lock(say_mutex);
    if (progress) progress(std::clamp(done + share * within, 0.0, 1.0), message);
  }
  fs::path uiprmd() const { return options.data_dir / "ui-prmd"; }
  // The section 2 evaluation (Kinect joints, the specs as written, personal and recognition
  // on), once per run: the ablation's raw row and every "beyond" row whose change leaves
  // the specs as they are run exactly this evaluation, so they share it (see Baseline).
  std::optional<eval::UiPrmdExperimentResult> baseline{};
};

// ---- shared pieces --------------------------------------------------------------------

struct LabelledMotion {
  Motion motion;
  bool correct = true;
};

// Reads every UI-PRMD recording of `movement`, in file-name order.
std::vector<LabelledMotion> ReadMovement(const fs::path& uiprmd, const std::string& movement,
                                         const std::set<std::string>& subjects = {}) {
  std::vector<LabelledMotion> out;
  for (const char* kind : {"Segmented_Movements", "Incorrect_Segmented_Movements"}) {
    const fs::path dir = uiprmd / kind / "Kinect" / "Positions";
    if (!fs::is_directory(dir)) continue;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().rfind(movement + "_", 0) == 0) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      Motion m = io::ReadMotion(f);
      if (!subjects.empty() && !subjects.count(m.metadata.subject)) continue;
      out.push_back({std::move(m), std::string(kind) == "Segmented_Movements"});
    }
  }
  if (out.empty())
    throw IoError(fmt::format("{}: no UI-PRMD recordings of movement {}", uiprmd.string(), movement));
  return out;
}

std::vector<std::string> MovementsFound(const fs::path& uiprmd) {
  std::set<std::string> found;
  const fs::path dir = uiprmd / "Segmented_Movements" / "Kinect" / "Positions";
  if (!fs::is_directory(dir))
    throw IoError(fmt::format("{}: not a UI-PRMD folder (expected Segmented_Movements/Kinect/Positions)",
                              uiprmd.string()));
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.size() > 3 && name[0] == 'm') found.insert(name.substr(0, 3));
  }
  return {found.begin(), found.end()};
}

eval::ActionSpec SpecFor(const fs::path& actions_dir, const std::string& movement) {
  if (fs::is_directory(actions_dir))
    for (const auto& e : fs::directory_iterator(actions_dir)) {
      if (e.path().extension() != ".json") continue;
      eval::ActionSpec spec = eval::LoadActionSpec(e.path());
      if (spec.dataset_movement == movement) return spec;
    }
  return eval::ActionSpec::Generic();
}

std::vector<std::string> AngleNames(const eval::ActionSpec& spec) {
  std::vector<std::string> names;
  for (const auto& a : spec.angles) names.push_back(a.name);
  return names;
}

eval::MotionTemplate BuildFrom(const std::vector<const LabelledMotion*>& training,
                               const eval::ActionSpec& spec) {
  std::vector<eval::TrainingRecording> recordings;
  const auto names = AngleNames(spec);
  for (const auto* r : training)
    recordings.push_back({eval::PrepareSeries(r->motion, spec, names), r->correct,
                          r->motion.metadata.subject, r->motion.metadata.repetition,
                          r->motion.metadata.source_file});
  return eval::BuildTemplate(recordings, spec);
}

fit::FitOptions PaperFitOptions() {
  fit::FitOptions o;
  o.cold_start = fit::ColdStartStrategy::kLmPso;  // the paper's LM-PSO (Fig. 1)
  return o;
}

// ---- 1. optimisers --------------------------------------------------------------------

SectionResult Optimizers(Context& ctx) {
  SectionResult s{"optimizers", "1. Optimisers (paper Fig. 4)"};
  optim::ComparisonOptions o;
  o.num_seeds = ctx.options.reduced ? 3 : ctx.options.optimizer_seeds;
  o.threads = ctx.options.threads;
  if (ctx.options.reduced) o.dimensions = {10};
  ctx.Say(0.0, fmt::format("optimisers: {} seeds x {} dimensions", o.num_seeds, o.dimensions.size()));
  const optim::ComparisonResult r = optim::RunOptimizerComparison(o);
  std::vector<std::string> plot_names;
  std::map<std::pair<std::string, int>, std::vector<PlotSeries>> curves;
  for (const auto& c : r.cells) {
    PlotSeries series;
    series.label = optim::ToString(c.method);
    // Every kth iteration (and the last), so that a plot has at most kMaxPlotPoints points:
    // the committed report stays small (docs/RESULTS.md references these files) while a
    // curve of a few thousand iterations keeps its shape.
    constexpr std::size_t kMaxPlotPoints = 200;
    const std::size_t n = c.median_curve.size();
    const std::size_t stride = std::max<std::size_t>(1, (n + kMaxPlotPoints - 1) / kMaxPlotPoints);
    for (std::size_t k = 0; k < n; k += stride) {
      series.x.push_back(static_cast<double>(k));
      series.y.push_back(c.median_curve[k]);
    }
    if (n > 0 && (n - 1) % stride != 0) {
      series.x.push_back(static_cast<double>(n - 1));
      series.y.push_back(c.median_curve[n - 1]);
    }
    curves[{c.function, c.dimension}].push_back(std::move(series));
  }
  for (auto& [key, series] : curves) {
    const std::string name = fmt::format("fig4_{}_{}d.svg", key.first, key.second);
    LinePlotOptions po;
    po.title = fmt::format("{} (d = {}): median best f over {} seeds", key.first, key.second, o.num_seeds);
    po.x_label = "iteration (see protocol)";
    po.y_label = "best f";
    po.log_y = true;
    s.plots.emplace_back(name, RenderLinePlotSvg(series, po));
    plot_names.push_back("plots/" + name);
  }
  // ComparisonMarkdown is a stand-alone report (`kinemo experiment optimizers`): drop its
  // title and "Generated by" paragraph (this run generated it) and nest its headings.
  std::string md = optim::ComparisonMarkdown(r, plot_names);
  if (const auto protocol = md.find("## Protocol"); protocol != std::string::npos) md = md.substr(protocol);
  for (std::size_t at = md.find("## "); at != std::string::npos; at = md.find("\n## ", at + 4)) {
    const std::size_t hashes = md[at] == '#' ? at : at + 1;
    md.insert(hashes, "#");
  }
  s.markdown = fmt::format("{} seeds, dimensions {}; the paper states neither its dimensions, bounds nor "
                           "how it counts iterations.\n\n{}",
                           o.num_seeds, fmt::join(o.dimensions, " and "), md);
  json j = json::array();
  for (const auto& c : r.cells)
    j.push_back({{"function", c.function}, {"dimension", c.dimension},
                 {"method", optim::ToString(c.method)}, {"runs", c.runs}, {"successes", c.successes},
                 {"success_rate", c.runs ? static_cast<double>(c.successes) / c.runs : 0.0},
                 {"median_iterations_to_success", std::isfinite(c.median_iterations_to_success)
                                                      ? json(c.median_iterations_to_success) : json()},
                 {"median_evaluations_to_success", std::isfinite(c.median_evaluations_to_success)
                                                       ? json(c.median_evaluations_to_success) : json()},
                 {"paper_iterations", optim::PaperIterations(c.function_id, c.method)},
                 {"mean_seconds", c.mean_seconds}});
  s.json = json{{"seeds", o.num_seeds}, {"cells", j}}.dump();
  return s;
}

// ---- 2. accuracy per action -----------------------------------------------------------

eval::UiPrmdExperimentResult RunEval(Context& ctx, const std::vector<std::string>& movements,
                                     std::function<Motion(const Motion&)> preprocess = {},
                                     std::function<void(eval::ActionSpec*)> adjust = {},
                                     bool force_generic = false, bool personal = true,
                                     bool recognition = true) {
  eval::UiPrmdExperimentOptions o;
  o.data_dir = ctx.uiprmd();
  o.movements = movements;
  o.actions_dir = ctx.options.actions_dir;
  o.preprocess = std::move(preprocess);
  o.adjust_spec = std::move(adjust);
  o.force_generic = force_generic;
  o.personal = personal;
  o.recognition = recognition;
  return eval::RunUiPrmdExperiment(o);
}

// The section 2 evaluation of `movements`, computed on first use and shared afterwards
// (call from one thread). Its cross-subject verdicts and recognition do not depend on the
// personal flag, so the rows that turn it off can read them from here.
const eval::UiPrmdExperimentResult& Baseline(Context& ctx, const std::vector<std::string>& movements) {
  if (!ctx.baseline) ctx.baseline = RunEval(ctx, movements, {}, {}, false, true, true);
  return *ctx.baseline;
}

// True when `adjust` leaves every spec the evaluation could pick (each spec of the actions
// folder, and the generic one) unchanged, compared through their JSON form: such a variant
// is the baseline evaluation, and is not run again.
bool AdjustIsNoOp(const fs::path& actions_dir, const std::function<void(eval::ActionSpec*)>& adjust) {
  if (!adjust) return true;
  std::vector<eval::ActionSpec> specs = {eval::ActionSpec::Generic()};
  if (fs::is_directory(actions_dir))
    for (const auto& e : fs::directory_iterator(actions_dir))
      if (e.path().extension() == ".json") specs.push_back(eval::LoadActionSpec(e.path()));
  for (const auto& spec : specs) {
    eval::ActionSpec adjusted = spec;
    adjust(&adjusted);
    if (eval::ActionSpecToJson(adjusted) != eval::ActionSpecToJson(spec)) return false;
  }
  return true;
}

std::vector<std::string> PaperMovements(Context& ctx) {
  const auto found = MovementsFound(ctx.uiprmd());
  std::vector<std::string> out;
  for (const char* m : {"m01", "m05", "m07", "m10"})
    if (std::find(found.begin(), found.end(), m) != found.end()) out.push_back(m);
  if (out.empty())
    throw IoError(fmt::format("{}: none of the movements m01, m05, m07, m10", ctx.uiprmd().string()));
  return out;
}

SectionResult Accuracy(Context& ctx) {
  SectionResult s{"accuracy", "2. Accuracy per action (paper Fig. 6a)"};
  const auto movements = PaperMovements(ctx);
  ctx.Say(0.0, "accuracy: leave-one-subject-out on UI-PRMD " + fmt::format("{}", fmt::join(movements, ",")));
  const auto& r = Baseline(ctx, movements);
  std::string md;
  md += "Protocol: UI-PRMD Kinect recordings (10 subjects x 10 repetitions, correct and incorrect), "
        "leave-one-subject-out: per fold the template is built from the nine training subjects' "
        "recordings and its score and threshold calibrated on them only; every recording of the "
        "held-out subject is judged. Verdict = correct vs incorrect execution. The joints are "
        "Kinect's own, not skeleton-fitted (the fitted pipeline is the last row of section 5). The paper's own "
        "data (50 volunteers, its four exercises) is not public; the rows map its exercises to "
        "the nearest UI-PRMD movements.\n\n";
  md += "| paper action | UI-PRMD movement | paper accuracy | ours: accuracy | balanced | sensitivity | specificity | decisions | personal-reference accuracy |\n";
  md += "|---|---|---|---|---|---|---|---|---|\n";
  json rows = json::array();
  for (const auto& a : kPaperActions) {
    if (std::string(a.movement).empty()) {
      md += fmt::format("| {} | no public recordings here | {} | not measured | | | | | |\n", a.paper_name,
                        a.paper_accuracy);
      continue;
    }
    const auto it = std::find_if(r.movements.begin(), r.movements.end(),
                                 [&](const auto& m) { return m.movement == a.movement; });
    if (it == r.movements.end()) continue;
    const auto& c = it->cross_subject;
    md += fmt::format("| {} | {} {} | {} | {} | {} | {} | {} | {} | {} |\n", a.paper_name, a.movement,
                      MovementName(a.movement), a.paper_accuracy, Pct(c.accuracy()),
                      Pct(c.balanced_accuracy()), Pct(c.sensitivity()), Pct(c.specificity()), c.total(),
                      it->personal.total() ? Pct(it->personal.accuracy()) : "-");
    rows.push_back({{"paper_action", a.paper_name}, {"movement", a.movement},
                    {"paper_accuracy", a.paper_accuracy}, {"cross_subject", CountsJson(c)},
                    {"personal", CountsJson(it->personal)}, {"spec", it->spec_id},
                    {"mean_evaluation_ms", it->mean_evaluation_ms}});
  }
  const auto& rec = r.recognition;
  md += fmt::format("\nRecognition ({}-way, nearest template of the fold library, all recordings of the "
                    "held-out subject): **{}** ({} of correct executions only). The paper does not "
                    "report recognition separately.\n\n",
                    rec.labels.size(), Pct(rec.accuracy()), Pct(rec.correct_only_accuracy()));
  if (!rec.labels.empty()) {
    md += "| true \\ recognised |";
    for (const auto& l : rec.labels) md += " " + l + " |";
    md += "\n|---|";
    for (std::size_t i = 0; i < rec.labels.size(); ++i) md += "---|";
    md += "\n";
    for (std::size_t i = 0; i < rec.labels.size(); ++i) {
      md += "| " + rec.labels[i] + " |";
      for (std::size_t k = 0; k < rec.labels.size(); ++k) md += fmt::format(" {} |", rec.confusion(i, k));
      md += "\n";
    }
  }
  md += "\nWhy ours differ from the paper's: different people, sensors and exercises; UI-PRMD's "
        "incorrect executions are deliberately subtle (reduced range, compensations), and every "
        "number here comes from subjects the template never saw.\n";
  s.markdown = md;
  json confusion = json::array();
  for (int i = 0; i < rec.confusion.rows(); ++i) {
    json row = json::array();
    for (int k = 0; k < rec.confusion.cols(); ++k) row.push_back(rec.confusion(i, k));
    confusion.push_back(row);
  }
  s.json = json{{"movements", rows},
                {"recognition", {{"labels", rec.labels}, {"confusion", confusion},
                                 {"accuracy", rec.accuracy()}}}}
               .dump();
  return s;
}

// ---- 3. test time ---------------------------------------------------------------------

SectionResult TestTime(Context& ctx) {
  SectionResult s{"time", "3. Test time (paper Fig. 6b)"};
  const auto movements = PaperMovements(ctx);
  std::string md =
      "Wall time of a full evaluation of one recording, single thread: read the file (UI-PRMD "
      "positions + angles, forward kinematics), fit the skeleton (online LM-PSO), compute the "
      "joint angles, DTW against the template, score and verdict. The template is built from "
      "every subject but the first; the first subject's recordings are timed. Paper: 1.15 s for "
      "a squat on an i7-7700 (its pipeline includes the 2D detector, which ours does not run "
      "here: UI-PRMD gives 3D joints). Wall times depend on the machine's load (see the top of this "
      "file); the CPU column is the thread's own CPU time, which depends on it much less.\n\n"
      "| movement | paper | recordings | frames (mean) | read (ms) | fit (ms) | evaluate (ms) | total (ms, median) | "
      "CPU (ms, median) |\n"
      "|---|---|---|---|---|---|---|---|---|\n";
  json rows = json::array();
  for (std::size_t mi = 0; mi < movements.size(); ++mi) {
    const std::string& m = movements[mi];
    ctx.Say(static_cast<double>(mi) / movements.size(), "test time: " + m);
    const auto all = ReadMovement(ctx.uiprmd(), m);
    std::string first_subject = all.front().motion.metadata.subject;
    for (const auto& r : all) first_subject = std::min(first_subject, r.motion.metadata.subject);
    std::vector<const LabelledMotion*> training;
    std::vector<fs::path> timed;
    for (const auto& r : all) {
      if (r.motion.metadata.subject == first_subject) timed.push_back(r.motion.metadata.source_file);
      else training.push_back(&r);
    }
    const eval::MotionTemplate t = BuildFrom(training, SpecFor(ctx.options.actions_dir, m));
    std::vector<double> read_ms, fit_ms, eval_ms, total_ms, cpu_ms, frames;
    for (const auto& path : timed) {
      const double cpu0 = ThreadCpuSeconds();
      const auto t0 = Clock::now();
      const Motion motion = io::ReadMotion(path);
      const auto t1 = Clock::now();
      const fit::FitResult fitted = fit::FitMotion(motion, PaperFitOptions());
      const auto t2 = Clock::now();
      const eval::Evaluation e = eval::Evaluate(t, fitted.fitted);
      const auto t3 = Clock::now();
      cpu_ms.push_back(1e3 * (ThreadCpuSeconds() - cpu0));
      (void)e;
      auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
      read_ms.push_back(ms(t0, t1));
      fit_ms.push_back(ms(t1, t2));
      eval_ms.push_back(ms(t2, t3));
      total_ms.push_back(ms(t0, t3));
      frames.push_back(motion.num_frames());
    }
    auto mean = [](const std::vector<double>& v) {
      return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
    };
    auto median = [](std::vector<double> v) {
      if (v.empty()) return 0.0;
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    md += fmt::format("| {} {} | {} | {} | {:.0f} | {:.2f} | {:.2f} | {:.3f} | {:.2f} | {:.2f} |\n", m,
                      MovementName(m), m == "m01" ? "1150 ms (squat)" : "-", timed.size(), mean(frames),
                      mean(read_ms), mean(fit_ms), mean(eval_ms), median(total_ms), median(cpu_ms));
    rows.push_back({{"movement", m}, {"recordings", timed.size()}, {"mean_frames", mean(frames)},
                    {"mean_read_ms", mean(read_ms)}, {"mean_fit_ms", mean(fit_ms)},
                    {"mean_evaluate_ms", mean(eval_ms)}, {"median_total_ms", median(total_ms)},
                    {"median_cpu_ms", median(cpu_ms)}});
  }
  s.markdown = md;
  s.json = json{{"movements", rows}, {"paper_squat_ms", 1150}}.dump();
  return s;
}

// ---- 4. distance and angle ------------------------------------------------------------

struct Condition {
  double distance_m;
  double angle_deg;
};

// Renders `motion` through the simulated depth camera, lifts the keypoints and returns the
// lifted motion in the motion's world frame, plus the per-frame depth observations for E_d.
struct SimulatedCapture {
  Motion lifted;
  std::vector<std::shared_ptr<depth::DepthImageObservation>> depth;
};

SimulatedCapture SimulateAndLift(const Motion& motion, const Condition& condition, std::uint64_t seed) {
  depth::SimulatorOptions so;
  so.distance_m = condition.distance_m;
  so.angle_deg = condition.angle_deg;
  so.seed = seed;
  depth::DepthCameraSimulator simulator(motion, so);
  const depth::CameraCalibration& calibration = simulator.calibration();
  // As `kinemo experiment depth` and `kinemo fit RECORDING_DIR`: the layout's tree lets the
  // lifter estimate occluded joints from their neighbours, and E_d gets per-joint targets
  // from the lift status (depth::JointDepthPriors).
  const depth::KeypointLifter lifter(depth::LiftOptions{}, motion.layout());
  const std::vector<double> offsets = depth::SurfaceToCentreOffsets(motion.layout());
  SimulatedCapture out{Motion(motion.layout_ptr(), motion.rate_hz()), {}};
  out.lifted.metadata = motion.metadata;
  for (int f = 0; f < motion.num_frames(); ++f) {
    auto image = std::make_shared<depth::DepthImage>();
    depth::Keypoints2D keypoints;
    simulator.RenderFrame(f, image.get(), &keypoints);
    const depth::WorldLiftedFrame lifted = depth::LiftFrameToWorld(lifter, calibration, *image, keypoints);
    out.lifted.AppendFrame(lifted.positions, lifted.confidences, motion.time_s(f));
    out.depth.push_back(std::make_shared<depth::DepthImageObservation>(
        calibration.depth_camera, calibration.camera_to_world, image));
    if (depth::RecordingFitOptions{}.joint_depth_targets)
      out.depth.back()->SetJoints(depth::JointDepthPriors(offsets, lifted.status, &lifted.positions));
  }
  return out;
}

double Mpjpe(const Motion& estimate, const Motion& truth) {
  double sum = 0.0;
  int n = 0;
  for (int f = 0; f < std::min(estimate.num_frames(), truth.num_frames()); ++f)
    for (int j = 0; j < truth.num_joints(); ++j) {
      if (estimate.is_missing(f, j) || truth.is_missing(f, j)) continue;
      sum += (estimate.position(f, j) - truth.position(f, j)).norm();
      ++n;
    }
  return n ? sum / n : std::nan("");
}

// Runs body(i) for i in [0, count) on `threads` threads (1 = inline). Each call writes
// only its own slot of the caller's output, so results do not depend on the scheduling.
void ParallelFor(int count, int threads, const std::function<void(int)>& body) {
  if (threads <= 1 || count <= 1) {
    for (int i = 0; i < count; ++i) body(i);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (int i = next++; i < count; i = next++) {
      try {
        body(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min(threads, count); ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

// Per subject and label, at most this many repetitions (the first by repetition id) are
// rendered through the camera: 10 subjects x (3 + 3) = 60 recordings per condition, 540
// simulated captures in all. Rendering dominates the section (the simulator's rasteriser,
// measured with perf: ~75 s CPU per 100 captures); this keeps it to about a third of the
// 15-minute budget of the default run (issue 9) on this 2-core machine.
constexpr int kDistanceRepetitionsPerLabel = 3;
// Reduced runs (tests): one held-out subject, one correct and one incorrect repetition per
// condition, so that a condition's accuracy still mixes both labels.
constexpr int kReducedDistanceTestSubjects = 1;

// The sentence that sets our distance/angle curve beside the paper's claims (accuracy
// rises then falls with distance, best at 3 m; falls with angle), stated from the numbers
// alone: ties for best are named as ties, and each claim is said to hold or not.
std::string DistanceAngleTrend(const std::map<double, double>& by_distance, const std::map<double, double>& by_angle) {
  std::string trend;
  if (!by_distance.empty()) {
    double best = -1.0;
    for (const auto& [d, a] : by_distance) best = std::max(best, a);
    std::vector<std::string> at;
    bool three_is_best = false;
    for (const auto& [d, a] : by_distance)
      if (a == best) {  // accuracies are hits / the same count: equal means a tie
        at.push_back(fmt::format("{:.1f}", d));
        three_is_best |= d == 3.0;
      }
    trend += at.size() == 1 ? fmt::format("Ours: best at {} m ({})", at.front(), Pct(best))
                            : fmt::format("Ours: best at {} m (a tie, {} each)", fmt::join(at, ", "), Pct(best));
    if (by_distance.size() >= 3) {
      const double nearest = by_distance.begin()->second, farthest = by_distance.rbegin()->second;
      if (nearest < best && farthest < best)
        trend += ", so ours also rises then falls with distance";
      else if (nearest == best)
        trend += ", so ours does not rise from the nearest distance";
      else
        trend += ", so ours does not fall towards the farthest distance";
    }
    trend += three_is_best ? "; 3 m is among our best" : "; 3 m is not among our best";
    trend += ". ";
  }
  if (by_angle.count(0.0) && by_angle.count(30.0)) {
    const double a0 = by_angle.at(0.0), a30 = by_angle.at(30.0);
    trend += fmt::format("At 30 deg ours is {} against {} at 0 deg ({}). ", Pct(a30), Pct(a0),
                         a30 < a0 ? "it falls, as in the paper" : a30 == a0 ? "no change" : "it rises, unlike the paper");
  }
  return trend;
}

// The paper's best distance accuracy (Fig. 7, 3 m; METHOD.md section 3).
constexpr double kPaperBestDistanceAccuracy = 0.9935;

SectionResult DistanceAngle(Context& ctx) {
  SectionResult s{"distance", "4. Distance and angle (paper Fig. 7)"};
  const std::string movement = "m07";  // shoulder abduction: the paper's lateral raise
  const auto all = ReadMovement(ctx.uiprmd(), movement);
  std::set<std::string> subject_set;
  for (const auto& r : all) subject_set.insert(r.motion.metadata.subject);
  std::vector<std::string> subjects(subject_set.begin(), subject_set.end());
  if (subjects.size() < 2) throw IoError("distance/angle experiment needs at least two subjects of m07");
  const int threads = ctx.options.threads;
  // The core-16 skeleton: extremities such as the head tip are rarely confident once
  // lifted from a simulated depth image, and the fitter refuses bones it cannot calibrate.
  fit::FitOptions fit_options = PaperFitOptions();
  fit_options.skeleton = fit::ModelSkeleton::kCore16;
  // Lifted joints carry detector x depth confidence, lower than Kinect's; calibrate bone
  // lengths from the same threshold the depth module's FitRecording uses.
  fit_options.model.min_confidence = depth::RecordingFitOptions{}.bone_length_min_confidence;
  // Leave-one-subject-out: every recording is fitted once on the clean Kinect joints; the
  // template of fold s is built from the other subjects' fitted recordings.
  // Captures are fitted as the depth module fits a lifted recording (FitRecording): bones a
  // capture never shows confidently (feet out of view at 1.5 m, an occluded pelvis at
  // 60 deg) are bridged rather than the capture refused (RecordingFitOptions).
  const fit::FitOptions capture_fit_options = depth::LiftedFitOptions(fit_options);
  ctx.Say(0.0, fmt::format("distance/angle: fitting {} clean recordings", all.size()));
  std::vector<LabelledMotion> fitted(all.size());
  ParallelFor(static_cast<int>(all.size()), threads, [&](int i) {
    fitted[i] = {fit::FitMotion(all[i].motion, fit_options).fitted, all[i].correct};
  });
  // Reduced runs (tests) render one held-out subject only: the captures (render, lift,
  // fit with E_d) are ~95% of this section's CPU (perf), the clean fits and templates not.
  const std::vector<std::string> test_subjects(
      subjects.begin(), ctx.options.reduced ? subjects.begin() + kReducedDistanceTestSubjects : subjects.end());
  const eval::ActionSpec spec = SpecFor(ctx.options.actions_dir, movement);
  // One template per fold, built side by side (each fold alone, so threads do not matter).
  std::vector<std::optional<eval::MotionTemplate>> templates(test_subjects.size());
  ParallelFor(static_cast<int>(test_subjects.size()), threads, [&](int si) {
    std::vector<const LabelledMotion*> training;
    for (std::size_t i = 0; i < all.size(); ++i)
      if (all[i].motion.metadata.subject != test_subjects[si]) training.push_back(&fitted[i]);
    templates[si] = BuildFrom(training, spec);
  });
  std::map<std::string, eval::MotionTemplate> fold_template;
  for (std::size_t si = 0; si < test_subjects.size(); ++si)
    fold_template.emplace(test_subjects[si], std::move(*templates[si]));
  // The recordings rendered through the camera (all subjects; see the constant).
  const int per_label = ctx.options.reduced ? 1 : kDistanceRepetitionsPerLabel;
  std::vector<int> test;  // indices into `all`
  {
    std::map<std::pair<std::string, bool>, std::vector<int>> groups;
    for (std::size_t i = 0; i < all.size(); ++i)
      groups[{all[i].motion.metadata.subject, all[i].correct}].push_back(static_cast<int>(i));
    for (auto& [key, indices] : groups) {
      if (!fold_template.count(key.first)) continue;
      std::sort(indices.begin(), indices.end(), [&](int a, int b) {
        return all[a].motion.metadata.repetition < all[b].motion.metadata.repetition;
      });
      for (int k = 0; k < std::min<int>(per_label, static_cast<int>(indices.size())); ++k) test.push_back(indices[k]);
    }
    std::sort(test.begin(), test.end());
  }

  std::vector<Condition> conditions;
  const std::vector<double> distances = ctx.options.reduced ? std::vector<double>{2.0, 3.0}
                                                            : std::vector<double>{1.5, 2.0, 2.5, 3.0, 3.5, 4.0};
  const std::vector<double> angles = ctx.options.reduced ? std::vector<double>{0.0, 60.0}
                                                         : std::vector<double>{0.0, 30.0, 60.0, 90.0};
  for (double d : distances) conditions.push_back({d, 0.0});
  for (double a : angles)
    if (a != 0.0) conditions.push_back({3.0, a});

  auto judge = [&](int index, const Motion& m) {
    const auto& r = all[index];
    return eval::Evaluate(fold_template.at(r.motion.metadata.subject), m).standard == r.correct;
  };
  int clean_hits = 0;
  for (int i : test) clean_hits += judge(i, fitted[i].motion);
  const double clean_accuracy = test.empty() ? 0.0 : static_cast<double>(clean_hits) / test.size();

  json rows = json::array();
  std::string table =
      "| distance (m) | angle (deg) | verdict accuracy | decisions | no verdict (counted wrong) | MPJPE lifted (mm) | "
      "MPJPE lifted + fitted (mm) |\n"
      "|---|---|---|---|---|---|---|\n";
  std::string failures;
  std::map<double, double> by_distance, by_angle;
  double best_condition = 0.0;
  for (std::size_t ci = 0; ci < conditions.size(); ++ci) {
    const Condition& c = conditions[ci];
    ctx.Say(static_cast<double>(ci) / conditions.size(),
            fmt::format("distance/angle: {} m, {} deg ({} recordings)", c.distance_m, c.angle_deg, test.size()));
    struct Outcome {
      bool hit = false;
      double lifted_error = std::nan(""), fitted_error = std::nan("");
      std::string failure;  // why no verdict was reached, empty when one was
    };
    std::vector<Outcome> outcomes(test.size());
    ParallelFor(static_cast<int>(test.size()), threads, [&](int k) {
      const Motion& truth = all[test[k]].motion;
      const SimulatedCapture capture = SimulateAndLift(truth, c, ctx.options.seed + 7919 * k + ci);
      std::vector<const fit::DepthObservation*> depth;
      for (const auto& d : capture.depth) depth.push_back(d.get());
      outcomes[k].lifted_error = Mpjpe(capture.lifted, truth);
      // A capture the pipeline cannot fit (e.g. a bone never seen confidently, so its
      // length cannot be calibrated) gets no verdict: it counts as a wrong decision, and
      // the reason is reported, rather than aborting the run or dropping the recording.
      try {
        const fit::FitResult fit_result = fit::FitMotion(capture.lifted, capture_fit_options, &depth);
        outcomes[k].hit = judge(test[k], fit_result.fitted);
        outcomes[k].fitted_error = Mpjpe(fit_result.fitted, truth);
      } catch (const InvalidArgument& e) {
        outcomes[k].failure = e.what();
      }
    });
    int hits = 0, no_verdict = 0;
    std::string first_failure;
    double lifted_error = 0.0, fitted_error = 0.0;
    int error_count = 0;
    for (const auto& o : outcomes) {
      hits += o.hit;
      if (!o.failure.empty()) {
        ++no_verdict;
        if (first_failure.empty()) first_failure = o.failure;
      }
      if (std::isfinite(o.lifted_error) && std::isfinite(o.fitted_error)) {
        lifted_error += o.lifted_error;
        fitted_error += o.fitted_error;
        ++error_count;
      }
    }
    const double accuracy = test.empty() ? 0.0 : static_cast<double>(hits) / test.size();
    const double el = error_count ? 1000.0 * lifted_error / error_count : std::nan("");
    const double ef = error_count ? 1000.0 * fitted_error / error_count : std::nan("");
    table += fmt::format("| {:.1f} | {:.0f} | {} | {} | {} | {:.1f} | {:.1f} |\n", c.distance_m, c.angle_deg,
                         Pct(accuracy), test.size(), no_verdict, el, ef);
    if (!first_failure.empty())
      failures += fmt::format("- {:.1f} m, {:.0f} deg: {} of {} captures could not be fitted; the first: \"{}\"\n",
                              c.distance_m, c.angle_deg, no_verdict, test.size(), first_failure);
    rows.push_back({{"distance_m", c.distance_m}, {"angle_deg", c.angle_deg}, {"accuracy", accuracy},
                    {"hits", hits}, {"decisions", test.size()}, {"no_verdict", no_verdict},
                    {"first_failure", first_failure}, {"mpjpe_lifted_mm", el}, {"mpjpe_fitted_mm", ef}});
    best_condition = std::max(best_condition, accuracy);
    if (c.angle_deg == 0.0) by_distance[c.distance_m] = accuracy;
    if (c.distance_m == 3.0) by_angle[c.angle_deg] = accuracy;
  }
  const std::string trend = DistanceAngleTrend(by_distance, by_angle);
  auto plot = [&](const std::map<double, double>& values, const std::string& x_label, const std::string& name,
                  const std::string& title) {
    PlotSeries ours;
    ours.label = "ours (simulated Kinect v1)";
    for (const auto& [x, y] : values) {
      ours.x.push_back(x);
      ours.y.push_back(100.0 * y);
    }
    PlotSeries clean;
    clean.label = "ours, no camera (fitted Kinect joints)";
    clean.x = ours.x;
    clean.y = std::vector<double>(ours.x.size(), 100.0 * clean_accuracy);
    clean.dashed = true;
    LinePlotOptions po;
    po.title = title;
    po.x_label = x_label;
    po.y_label = "verdict accuracy (%)";
    po.y_min = 0.0;
    po.y_max = 100.0;
    s.plots.emplace_back(name, RenderLinePlotSvg({ours, clean}, po));
  };
  plot(by_distance, "distance (m), angle 0 deg", "fig7_distance.svg", "Verdict accuracy vs distance");
  plot(by_angle, "viewing angle (deg), distance 3 m", "fig7_angle.svg", "Verdict accuracy vs angle");
  s.markdown = fmt::format(
      "Protocol: UI-PRMD m07 (standing shoulder abduction, the paper's lateral raise; the paper used "
      "shoulder press, which has no public recordings). Leave-one-subject-out: every recording is "
      "skeleton-fitted once on its clean Kinect joints; the template of the fold that holds out "
      "subject s is built and calibrated from the other subjects' fitted recordings. Per subject the "
      "first {} correct and {} incorrect repetitions ({} recordings in all, per condition) are "
      "rendered through the camera simulator "
      "(`kinemo simulate`: anatomical body, Kinect v1 structured-light noise after Khoshelham & "
      "Elberink 2012, quantisation, edge dropouts, self-occlusion, detector-like 2D keypoints), "
      "lifted to 3D, fitted (LM-PSO with the depth term E_d) and judged. Without the camera the same "
      "test recordings score {}. The simulator is ours, so this measures robustness to our camera "
      "model, not to a real sensor.\n\n{}\n{}![accuracy vs distance](plots/fig7_distance.svg)\n"
      "![accuracy vs angle](plots/fig7_angle.svg)\n\nPaper: accuracy rises then falls with distance, "
      "best at 3 m (99.35%), and falls with angle (96.87% at 30 deg). {}Why ours differ: {}; {}; the rest "
      "of the gap is our camera model and our lifting, not a real PrimeSense sensor and OpenPose.\n",
      per_label, per_label, test.size(), Pct(clean_accuracy), table,
      failures.empty() ? "" : "Captures without a verdict:\n\n" + failures + "\n", trend,
      best_condition <= clean_accuracy
          ? fmt::format("no camera condition beats the accuracy without any camera ({}; best condition {})",
                        Pct(clean_accuracy), Pct(best_condition))
          : fmt::format("the best condition ({}) is above the accuracy without any camera ({}), so on these "
                        "recordings the camera's noise flips some verdicts the right way by chance",
                        Pct(best_condition), Pct(clean_accuracy)),
      clean_accuracy < kPaperBestDistanceAccuracy
          ? "the accuracy without any camera is lower than the paper's best because UI-PRMD's incorrect "
            "executions are subtle and every verdict is for a subject the template never saw"
          : "the accuracy without any camera is not below the paper's best, so the camera conditions alone "
            "make the difference");
  s.json = json{{"movement", movement}, {"protocol", "leave-one-subject-out"},
                {"repetitions_per_label", per_label}, {"clean_accuracy", clean_accuracy},
                {"conditions", rows}}.dump();
  return s;
}

// ---- 5. ablation ----------------------------------------------------------------------

struct FitVariant {
  const char* name;
  const char* paper;  // Table 1 on Human3.6M
  std::optional<fit::FitOptions> fit;  // empty = the raw joints
};

// A preprocess for RunUiPrmdExperiment that returns the fit of each recording. The fits
// are computed up front on `threads` threads (each recording alone, so the result does
// not depend on the thread count) and looked up by source file; a recording that was not
// prefitted is fitted on the spot.
std::function<Motion(const Motion&)> PrefittedWith(Context& ctx, const std::vector<std::string>& movements,
                                                   const fit::FitOptions& options) {
  std::vector<Motion> recordings;
  for (const auto& m : movements)
    for (auto& r : ReadMovement(ctx.uiprmd(), m)) recordings.push_back(std::move(r.motion));
  std::vector<Motion> fitted(recordings.size());
  ParallelFor(static_cast<int>(recordings.size()), ctx.options.threads,
              [&](int i) { fitted[i] = fit::FitMotion(recordings[i], options).fitted; });
  auto by_source = std::make_shared<std::map<std::string, Motion>>();
  for (std::size_t i = 0; i < recordings.size(); ++i)
    by_source->emplace(recordings[i].metadata.source_file, std::move(fitted[i]));
  return [by_source, options](const Motion& m) {
    const auto it = by_source->find(m.metadata.source_file);
    return it != by_source->end() ? it->second : fit::FitMotion(m, options).fitted;
  };
}

SectionResult Ablation(Context& ctx) {
  SectionResult s{"ablation", "5. Ablation (paper Table 1)"};
  const auto movements = PaperMovements(ctx);
  fit::FitOptions lm_only;
  lm_only.cold_start = fit::ColdStartStrategy::kZeroPose;
  fit::FitOptions pso_only = PaperFitOptions();
  pso_only.cold_start = fit::ColdStartStrategy::kPsoRootRotation;
  const std::vector<FitVariant> variants = {
      {"DTW on raw joints", "74.25%", std::nullopt},
      {"LM-DTW (LM from the rest pose)", "89.02%", lm_only},
      {"PSO-DTW (PSO over the root rotation, then LM)", "92.15%", pso_only},
      {"LM-PSO-DTW (the paper's LM-PSO)", "98.39%", PaperFitOptions()},
  };
  // Reduced runs (tests) keep the two ends of the table.
  std::vector<FitVariant> run_variants = variants;
  if (ctx.options.reduced) run_variants = {variants.front(), variants.back()};
  std::string md =
      "The paper's ablation used Human3.6M, which is not available here; ours runs the same "
      "evaluation (section 2 protocol, leave-one-subject-out, cross-subject threshold) on UI-PRMD "
      "Kinect joints passed through each fitting variant first. A pure global stage without LM is "
      "not offered by our fitter (it never reaches millimetre accuracy), so the PSO row is PSO over "
      "the root rotation followed by LM.\n\n| variant | paper (Human3.6M) | verdict accuracy | balanced | recognition |\n|---|---|---|---|---|\n";
  json rows = json::array();
  // Fits first (each spread over the threads), then the variants' evaluations side by
  // side; every result lands in its own slot, so the table does not depend on threads.
  std::vector<std::function<Motion(const Motion&)>> preprocess(run_variants.size());
  for (std::size_t vi = 0; vi < run_variants.size(); ++vi)
    if (run_variants[vi].fit) {
      ctx.Say(0.5 * vi / run_variants.size(), std::string("ablation: fitting for ") + run_variants[vi].name);
      preprocess[vi] = PrefittedWith(ctx, movements, *run_variants[vi].fit);
    }
  // The raw row is the section 2 evaluation: shared when that has run, else computed here
  // (with personal on, so that a later section can share it in turn).
  const bool baseline_known = ctx.baseline.has_value();
  std::vector<eval::UiPrmdExperimentResult> results(run_variants.size());
  std::vector<int> to_run;
  for (std::size_t vi = 0; vi < run_variants.size(); ++vi)
    if (run_variants[vi].fit || !baseline_known) to_run.push_back(static_cast<int>(vi));
  ParallelFor(static_cast<int>(to_run.size()), ctx.options.threads, [&](int k) {
    const int vi = to_run[k];
    ctx.Say(0.5, std::string("ablation: evaluating ") + run_variants[vi].name);
    const bool raw = !run_variants[vi].fit;
    results[vi] = RunEval(ctx, movements, preprocess[vi], {}, false, raw, true);
  });
  for (std::size_t vi = 0; vi < run_variants.size(); ++vi)
    if (!run_variants[vi].fit) {
      if (baseline_known) results[vi] = *ctx.baseline;
      else ctx.baseline = results[vi];
    }
  std::vector<double> accuracies;
  for (std::size_t vi = 0; vi < run_variants.size(); ++vi) {
    const auto& v = run_variants[vi];
    const auto& r = results[vi];
    eval::BinaryCounts total;
    for (const auto& m : r.movements) {
      total.true_positive += m.cross_subject.true_positive;
      total.false_negative += m.cross_subject.false_negative;
      total.true_negative += m.cross_subject.true_negative;
      total.false_positive += m.cross_subject.false_positive;
    }
    md += fmt::format("| {} | {} | {} | {} | {} |\n", v.name, v.paper, Pct(total.accuracy()),
                      Pct(total.balanced_accuracy()), Pct(r.recognition.accuracy()));
    accuracies.push_back(total.accuracy());
    rows.push_back({{"variant", v.name}, {"paper", v.paper}, {"verdict", CountsJson(total)},
                    {"recognition_accuracy", r.recognition.accuracy()}});
  }
  // The paper's claim is the order: every stage adds accuracy (raw < LM < PSO < LM-PSO).
  bool increasing = true;
  for (std::size_t vi = 1; vi < accuracies.size(); ++vi) increasing &= accuracies[vi] > accuracies[vi - 1];
  const auto best = std::max_element(accuracies.begin(), accuracies.end()) - accuracies.begin();
  const auto [low, high] = std::minmax_element(accuracies.begin(), accuracies.end());
  // Points from the raw row to the LM-PSO row, the paper's ("74.25%" -> 74.25) and ours.
  const double paper_gain = std::stod(variants.back().paper) - std::stod(variants.front().paper);
  const double our_gain = 100.0 * (accuracies.back() - accuracies.front());
  md += fmt::format(
      "\nPaper: each stage adds accuracy ({} raw to {} LM-PSO, {:+.1f} points). Ours: {}, raw to LM-PSO "
      "{:+.1f} points; best row \"{}\" ({}), all rows within {:.1f} points. Why ours differ: we think "
      "because UI-PRMD's Kinect joints are already a clean, consistent skeleton, so fitting a model to "
      "them has little to repair (and can only approximate them), whereas the paper's raw joints came "
      "from a noisy detector; and the paper's rows are on Human3.6M, not these recordings.\n",
      variants.front().paper, variants.back().paper, paper_gain,
      increasing ? "the order holds" : "the order does not hold", our_gain, run_variants[best].name,
      Pct(accuracies[best]), 100.0 * (*high - *low));
  s.markdown = md;
  s.json = json{{"movements", movements}, {"variants", rows}}.dump();
  return s;
}

// ---- 6b. feature sets: joint angles vs positions --------------------------------------
//
// The paper turns joint coordinates into joint angles "so that body size and position drop
// out" (METHOD.md step 4). To test that claim alone, every feature set goes through one
// and the same plain scorer, the paper's own: a DBA template of the training subjects'
// correct recordings, score = path-normalised DTW distance D/K (eq. 13 with a single
// multivariate series), threshold omega at the best training balance. The eval module's
// learned score model (weights per angle component) is not used here because it is built
// for angle components; holding the scorer fixed is what makes the rows comparable.

enum class FeatureSet {
  kSpecAngles,       // the action spec's angles (hand-picked per movement)
  kAllAngles,        // every catalogue angle
  kPositions,        // core-joint positions relative to the pelvis (metres)
  kScaledPositions,  // the same divided by the recording's median pelvis-neck distance
};

const char* FeatureSetName(FeatureSet set) {
  switch (set) {
    case FeatureSet::kSpecAngles: return "joint angles, the action spec's";
    case FeatureSet::kAllAngles: return "joint angles, all catalogue angles";
    case FeatureSet::kPositions: return "joint positions relative to the pelvis";
    case FeatureSet::kScaledPositions: return "joint positions relative to the pelvis / trunk length";
  }
  return "?";
}

// Gaps up to this long are interpolated, as PrepareSeries does for angles (eval's
// kMaxFilledGapS is 0.5 s; the positions of UI-PRMD have almost no gaps).
constexpr double kFeatureMaxGapS = 0.5;

Eigen::MatrixXd PositionFeatures(const Motion& m, const eval::ActionSpec& spec, bool scale_by_trunk) {
  const int frames = m.num_frames();
  Eigen::MatrixXd x = Eigen::MatrixXd::Constant(frames, 3 * (kNumCoreJoints - 1), std::nan(""));
  std::vector<double> trunk;
  for (int f = 0; f < frames; ++f) {
    const auto pelvis = m.CorePosition(f, CoreJoint::kPelvis);
    if (!pelvis) continue;
    if (const auto neck = m.CorePosition(f, CoreJoint::kNeck)) trunk.push_back((*neck - *pelvis).norm());
    for (int j = 1; j < kNumCoreJoints; ++j)
      if (const auto p = m.CorePosition(f, static_cast<CoreJoint>(j)))
        x.block<1, 3>(f, 3 * (j - 1)) = (*p - *pelvis).transpose();
  }
  if (scale_by_trunk) {
    if (trunk.empty())
      throw InvalidArgument(fmt::format("'{}': no frame with both pelvis and neck", m.metadata.source_file));
    std::nth_element(trunk.begin(), trunk.begin() + trunk.size() / 2, trunk.end());
    x /= trunk[trunk.size() / 2];
  }
  const double rate = m.rate_hz() > 0 ? m.rate_hz() : spec.rate_hz;
  x = signal::FillGaps(x, static_cast<int>(std::lround(kFeatureMaxGapS * rate)));
  for (int c = 0; c < x.cols(); ++c) {  // hold the nearest present value at the ends
    double last = std::nan("");
    for (int f = 0; f < frames; ++f) {
      if (std::isfinite(x(f, c))) last = x(f, c);
      else if (std::isfinite(last)) x(f, c) = last;
    }
    for (int f = frames - 1; f >= 0; --f) {
      if (std::isfinite(x(f, c))) last = x(f, c);
      else x(f, c) = std::isfinite(last) ? last : 0.0;
    }
  }
  return signal::ApplyFilter(x, spec.filter, rate);
}

Eigen::MatrixXd Features(const Motion& m, const eval::ActionSpec& spec, FeatureSet set) {
  switch (set) {
    case FeatureSet::kSpecAngles: return eval::PrepareSeries(m, spec, AngleNames(spec)).degrees;
    case FeatureSet::kAllAngles: return eval::PrepareSeries(m, spec, eval::AngleCatalogueNames()).degrees;
    case FeatureSet::kPositions: return PositionFeatures(m, spec, false);
    case FeatureSet::kScaledPositions: return PositionFeatures(m, spec, true);
  }
  return {};
}

// The threshold with the best balanced accuracy on (score, correct) pairs: standard iff
// score <= omega; candidates are midpoints between consecutive sorted scores.
double BestBalancedThreshold(std::vector<std::pair<double, bool>> scored) {
  std::sort(scored.begin(), scored.end());
  int correct = 0, incorrect = 0;
  for (const auto& [score, ok] : scored) (ok ? correct : incorrect) += 1;
  double best = scored.empty() ? 0.0 : scored.front().first - 1.0, best_balance = -1.0;
  int correct_below = 0, incorrect_below = 0;
  for (std::size_t i = 0; i < scored.size(); ++i) {
    (scored[i].second ? correct_below : incorrect_below) += 1;
    if (i + 1 < scored.size() && scored[i + 1].first == scored[i].first) continue;
    const double sensitivity = incorrect ? 1.0 - static_cast<double>(incorrect_below) / incorrect : 1.0;
    const double specificity = correct ? static_cast<double>(correct_below) / correct : 1.0;
    const double balance = 0.5 * (sensitivity + specificity);
    if (balance > best_balance) {
      best_balance = balance;
      best = i + 1 < scored.size() ? 0.5 * (scored[i].first + scored[i + 1].first) : scored[i].first;
    }
  }
  return best;
}

// Leave-one-subject-out verdicts of one movement with one feature set and the plain scorer.
eval::BinaryCounts FeatureSetVerdicts(const std::vector<LabelledMotion>& recordings, const eval::ActionSpec& spec,
                                      FeatureSet set) {
  std::vector<Eigen::MatrixXd> features;
  for (const auto& r : recordings) features.push_back(Features(r.motion, spec, set));
  std::set<std::string> subjects;
  for (const auto& r : recordings) subjects.insert(r.motion.metadata.subject);
  dtw::DtwOptions score_options;  // the paper's Euclidean local distance (eq. 9)
  score_options.window = dtw::WindowKind::kSakoeChiba;
  score_options.band_fraction = spec.band_fraction;
  dtw::DbaOptions dba;
  dba.dtw.window = dtw::WindowKind::kSakoeChiba;
  dba.dtw.band_fraction = spec.band_fraction;
  // The paper starts from the first recording (METHOD.md step 6); a medoid start costs
  // O(n^2) DTWs per fold for little change in the average.
  dba.initialization = dtw::DbaInitialization::kFirst;
  dba.max_iterations = spec.template_build.iterations;
  eval::BinaryCounts counts;
  for (const auto& test_subject : subjects) {
    // Standardise every column with the training recordings' frames, so that no dimension
    // dominates the Euclidean distance by its unit alone.
    const int d = static_cast<int>(features.front().cols());
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(d), sum_sq = Eigen::VectorXd::Zero(d);
    double n = 0;
    for (std::size_t i = 0; i < recordings.size(); ++i) {
      if (recordings[i].motion.metadata.subject == test_subject) continue;
      sum += features[i].colwise().sum().transpose();
      sum_sq += features[i].array().square().matrix().colwise().sum().transpose();
      n += features[i].rows();
    }
    const Eigen::VectorXd mean = sum / n;
    // Columns with (near) zero spread (a joint that never moves) get scale 1, not 1/0.
    constexpr double kMinSpread = 1e-9;
    const Eigen::VectorXd spread =
        (sum_sq / n - mean.array().square().matrix()).cwiseMax(0.0).cwiseSqrt().unaryExpr(
            [](double s) { return s > kMinSpread ? s : 1.0; });
    auto standardise = [&](const Eigen::MatrixXd& x) -> Eigen::MatrixXd {
      return (x.rowwise() - mean.transpose()).array().rowwise() / spread.transpose().array();
    };
    std::vector<Eigen::MatrixXd> correct_training;
    for (std::size_t i = 0; i < recordings.size(); ++i)
      if (recordings[i].motion.metadata.subject != test_subject && recordings[i].correct)
        correct_training.push_back(standardise(features[i]));
    if (correct_training.size() < 2) continue;
    const Eigen::MatrixXd average = dtw::DbaAverage(correct_training, dba).average;
    auto score = [&](const Eigen::MatrixXd& x) { return dtw::Dtw(standardise(x), average, score_options).normalized_distance; };
    std::vector<std::pair<double, bool>> training_scores;
    for (std::size_t i = 0; i < recordings.size(); ++i)
      if (recordings[i].motion.metadata.subject != test_subject)
        training_scores.emplace_back(score(features[i]), recordings[i].correct);
    const double omega = BestBalancedThreshold(training_scores);
    for (std::size_t i = 0; i < recordings.size(); ++i) {
      if (recordings[i].motion.metadata.subject != test_subject) continue;
      const bool standard = score(features[i]) <= omega;
      if (recordings[i].correct) (standard ? counts.true_negative : counts.false_positive) += 1;
      else (standard ? counts.false_negative : counts.true_positive) += 1;
    }
  }
  return counts;
}

// ---- 6. beyond the paper --------------------------------------------------------------

SectionResult Beyond(Context& ctx) {
  SectionResult s{"beyond", "6. Beyond the paper"};
  const auto movements = PaperMovements(ctx);
  struct Variant {
    std::string group, name;
    std::function<void(eval::ActionSpec*)> adjust;
    bool generic = false;
  };
  auto set_template = [](eval::TemplateMethod m) {
    return [m](eval::ActionSpec* spec) { spec->template_build.method = m; };
  };
  auto set_filter = [](signal::FilterOptions f) {
    return [f](eval::ActionSpec* spec) { spec->filter = f; };
  };
  signal::FilterOptions butterworth;  // the spec default (Butterworth 3 Hz, order 2)
  butterworth.kind = signal::FilterKind::kButterworth;
  butterworth.butterworth.cutoff_hz = 3.0;
  signal::FilterOptions window;  // the paper's sliding window (METHOD.md step 5)
  window.kind = signal::FilterKind::kMovingAverage;
  window.window.window_frames = 5;
  signal::FilterOptions one_euro;
  one_euro.kind = signal::FilterKind::kOneEuro;
  const std::vector<Variant> variants = {
      {"template", "DBA (Petitjean et al. 2011)", set_template(eval::TemplateMethod::kDba)},
      {"template", "paper's 0.8/0.2 blend", set_template(eval::TemplateMethod::kBlend)},
      {"spec", "hand-written action specs", {}},
      {"spec", "generic spec (learned from training subjects)", {}, true},
      {"filter", "Butterworth 3 Hz, zero phase", set_filter(butterworth)},
      {"filter", "sliding window (moving average, 5 frames)", set_filter(window)},
      {"filter", "One Euro (causal)", set_filter(one_euro)},
  };
  std::vector<Variant> run_variants = variants;
  if (ctx.options.reduced) run_variants.resize(3);  // tests: the template comparison and one spec row
  std::string md =
      "Each row reruns the section 2 protocol (leave-one-subject-out, cross-subject threshold) on "
      "the same movements with one thing changed.\n\n";
  std::string group;
  json rows = json::array();
  // Feature sets (issue 9): the same plain scorer over each, see FeatureSetVerdicts.
  std::vector<FeatureSet> sets = {FeatureSet::kSpecAngles, FeatureSet::kAllAngles, FeatureSet::kPositions,
                                  FeatureSet::kScaledPositions};
  if (ctx.options.reduced) sets = {FeatureSet::kSpecAngles, FeatureSet::kPositions};
  std::vector<std::vector<LabelledMotion>> by_movement;
  for (const auto& m : movements) by_movement.push_back(ReadMovement(ctx.uiprmd(), m));
  const int num_movements = static_cast<int>(movements.size());
  std::vector<eval::BinaryCounts> set_counts(sets.size() * movements.size());
  // The variants' evaluations and the feature-set verdicts in one pool, so that no worker
  // idles at the end of the first batch (7 variants on 2 threads leave one idle for a
  // whole evaluation); every task writes its own slot, so threads do not change results.
  // Rows whose change leaves the specs as written (e.g. DBA when the specs already use DBA)
  // are the baseline evaluation: shared, not rerun.
  const eval::UiPrmdExperimentResult& baseline = Baseline(ctx, movements);
  std::vector<eval::UiPrmdExperimentResult> results(run_variants.size());
  std::vector<int> to_run;
  for (std::size_t vi = 0; vi < run_variants.size(); ++vi) {
    if (!run_variants[vi].generic && AdjustIsNoOp(ctx.options.actions_dir, run_variants[vi].adjust))
      results[vi] = baseline;
    else
      to_run.push_back(static_cast<int>(vi));
  }
  const int num_variants = static_cast<int>(to_run.size());
  const int num_tasks = num_variants + static_cast<int>(set_counts.size());
  ParallelFor(num_tasks, ctx.options.threads, [&](int task) {
    if (task < num_variants) {
      const int vi = to_run[task];
      ctx.Say(static_cast<double>(task) / num_tasks, "beyond: " + run_variants[vi].name);
      results[vi] = RunEval(ctx, movements, {}, run_variants[vi].adjust, run_variants[vi].generic, false, false);
      return;
    }
    const int k = task - num_variants;
    const FeatureSet set = sets[k / num_movements];
    ctx.Say(static_cast<double>(task) / num_tasks, std::string("beyond: features, ") + FeatureSetName(set));
    set_counts[k] = FeatureSetVerdicts(by_movement[k % num_movements],
                                       SpecFor(ctx.options.actions_dir, movements[k % num_movements]), set);
  });
  for (std::size_t vi = 0; vi < run_variants.size(); ++vi) {
    const auto& v = run_variants[vi];
    const auto& r = results[vi];
    if (v.group != group) {
      group = v.group;
      md += fmt::format("\n| {} | verdict accuracy | balanced |\n|---|---|---|\n", group);
    }
    eval::BinaryCounts total;
    for (const auto& m : r.movements) {
      total.true_positive += m.cross_subject.true_positive;
      total.false_negative += m.cross_subject.false_negative;
      total.true_negative += m.cross_subject.true_negative;
      total.false_positive += m.cross_subject.false_positive;
    }
    md += fmt::format("| {} | {} | {} |\n", v.name, Pct(total.accuracy()), Pct(total.balanced_accuracy()));
    rows.push_back({{"group", v.group}, {"variant", v.name}, {"verdict", CountsJson(total)}});
  }

  md += "\nFeature sets: the paper's claim that joint angles beat raw coordinates because body size "
        "and position drop out (METHOD.md step 4). The learned score model above is built for angle "
        "components, so here every feature set goes through one plain scorer instead, the paper's "
        "own: leave-one-subject-out, a DBA template of the training subjects' correct recordings "
        "(features standardised with training statistics), score = D/K of a Euclidean DTW "
        "(Sakoe-Chiba band of the spec), omega at the best balanced accuracy on the training "
        "subjects' scores (in-sample: their correct recordings helped build the template). The "
        "rows are comparable with each other, not with the rows above.\n\n"
        "| feature set | dimensions | verdict accuracy | balanced |\n|---|---|---|---|\n";
  json feature_rows = json::array();
  double best_angles = -1.0, best_positions = -1.0;
  for (std::size_t si = 0; si < sets.size(); ++si) {
    const FeatureSet set = sets[si];
    eval::BinaryCounts total;
    std::string dims;
    for (std::size_t mi = 0; mi < movements.size(); ++mi) {
      const eval::ActionSpec spec = SpecFor(ctx.options.actions_dir, movements[mi]);
      const eval::BinaryCounts& c = set_counts[si * movements.size() + mi];
      total.true_positive += c.true_positive;
      total.false_negative += c.false_negative;
      total.true_negative += c.true_negative;
      total.false_positive += c.false_positive;
      dims += fmt::format("{}{}", mi ? "/" : "", Features(by_movement[mi].front().motion, spec, set).cols());
    }
    md += fmt::format("| {} | {} | {} | {} |\n", FeatureSetName(set), dims, Pct(total.accuracy()),
                      Pct(total.balanced_accuracy()));
    const bool angles = set == FeatureSet::kSpecAngles || set == FeatureSet::kAllAngles;
    double& best = angles ? best_angles : best_positions;
    best = std::max(best, total.accuracy());
    feature_rows.push_back({{"group", "features"}, {"variant", FeatureSetName(set)}, {"verdict", CountsJson(total)}});
  }
  md += fmt::format("\nDimensions per movement ({}).", fmt::join(movements, "/"));
  if (best_angles >= 0.0 && best_positions >= 0.0)
    md += fmt::format(
        " Best angle set {}, best position set {}: {}.", Pct(best_angles), Pct(best_positions),
        best_angles > best_positions
            ? "the paper's claim holds here"
            : "the paper's claim does not hold here. Why, we think: UI-PRMD's subjects stand in one place facing "
              "one sensor, so position and body size vary little, while the standardised positions keep "
              "information (e.g. compensations of the trunk) that the angles of the spec leave out");
  md += "\n";
  s.markdown = md;
  s.json = json{{"movements", movements}, {"variants", rows}, {"feature_sets", feature_rows}}.dump();
  return s;
}

// The 1-minute load average, or -1 where /proc/loadavg does not exist: the machine the
// default run is budgeted on is shared, so a wall time means little without it.
double LoadAverage() {
  std::ifstream in("/proc/loadavg");
  double load = -1.0;
  if (!(in >> load)) return -1.0;
  return load;
}

}  // namespace

bool PaperExperimentOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (data_dir.empty()) return fail("data_dir is required (e.g. ../shared/data)");
  if (optimizer_seeds < 1) return fail("optimizer_seeds must be >= 1");
  if (threads < 1) return fail("threads must be >= 1");
  for (const auto& id : sections)
    if (std::find(kSectionIds.begin(), kSectionIds.end(), id) == kSectionIds.end())
      return fail(fmt::format("unknown section '{}' (known: {})", id, fmt::join(kSectionIds, ", ")));
  return true;
}

PaperExperimentResult RunPaperExperiments(const PaperExperimentOptions& options, const PaperProgress& progress) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("experiment paper: " + error);
  if (!fs::is_directory(options.data_dir))
    throw IoError(fmt::format("experiment paper: data folder {} does not exist", options.data_dir.string()));
  // Relative cost of each section (measured on this machine), for the progress bar.
  const std::vector<std::pair<std::string, std::function<SectionResult(Context&)>>> all = {
      {"optimizers", Optimizers}, {"accuracy", Accuracy},  {"time", TestTime},
      {"distance", DistanceAngle}, {"ablation", Ablation}, {"beyond", Beyond}};
  const std::map<std::string, double> cost = {{"optimizers", 1}, {"accuracy", 2}, {"time", 1},
                                              {"distance", 4},   {"ablation", 4}, {"beyond", 5}};
  std::vector<std::pair<std::string, std::function<SectionResult(Context&)>>> selected;
  double total_cost = 0.0;
  for (const auto& entry : all)
    if (options.sections.empty() ||
        std::find(options.sections.begin(), options.sections.end(), entry.first) != options.sections.end()) {
      selected.push_back(entry);
      total_cost += cost.at(entry.first);
    }
  PaperExperimentResult result;
  result.threads = options.threads;
  result.cores = std::thread::hardware_concurrency();
  result.load_at_start = LoadAverage();
  const auto start = Clock::now();
  const double cpu_start = CpuSeconds();
  Context ctx{options, progress};
  for (const auto& [id, run] : selected) {
    ctx.share = cost.at(id) / total_cost;
    const auto t0 = Clock::now();
    const double cpu0 = CpuSeconds();
    SectionResult section = run(ctx);
    section.seconds = SecondsSince(t0);
    section.cpu_seconds = CpuSeconds() - cpu0;
    result.sections.push_back(std::move(section));
    ctx.done += ctx.share;
  }
  if (progress) progress(1.0, "done");
  result.total_seconds = SecondsSince(start);
  result.total_cpu_seconds = CpuSeconds() - cpu_start;
  result.load_at_end = LoadAverage();
  return result;
}

std::string PaperResultsMarkdown(const PaperExperimentResult& result) {
  std::string md =
      "# kinemo: the paper's experiments, reproduced\n\n"
      "Generated by `" + result.command + "` (every number below comes out of that run; "
      "rerun it to check). Paper: Zhang & Qiu 2024 (`../shared/paper/METHOD.md`, section 3). "
      "Data: `../shared/data` (UI-PRMD Kinect, see its README).\n\n";
  md += fmt::format("Total wall time: {:.0f} s ({:.1f} min) with {} worker thread(s) on {} cores; CPU time {:.0f} s "
                    "({:.1f} min)", result.total_seconds, result.total_seconds / 60.0, result.threads, result.cores,
                    result.total_cpu_seconds, result.total_cpu_seconds / 60.0);
  if (result.load_at_start >= 0 && result.load_at_end >= 0)
    md += fmt::format("; 1-minute load average {:.1f} at the start and {:.1f} at the end (the machine is shared: "
                      "above {} the run competed with other work, so its times are upper bounds for an idle "
                      "machine)",
                      result.load_at_start, result.load_at_end, result.cores);
  md += ".\n\n";
  for (const auto& s : result.sections)
    md += fmt::format("## {}\n\n{}\n_Section time: {:.1f} s wall, {:.1f} s CPU._\n\n", s.title, s.markdown, s.seconds,
                      s.cpu_seconds);
  // The repository's per-study reports (other commands, more detail); the links hold in
  // docs/, where the committed copy of this file lives.
  md += "## Per-study reports\n\n"
        "Generated by their own commands, each named at its top, with more detail than above: "
        "[optimisers](results/optimizers.md), [evaluation](results/eval.md), "
        "[skeleton fitting](results/fit.md), [depth lifting](results/depth.md) "
        "(links relative to the repository's `docs/`).\n";
  return md;
}

std::string PaperResultsJson(const PaperExperimentResult& result) {
  json j;
  j["command"] = result.command;
  j["total_seconds"] = result.total_seconds;
  j["total_cpu_seconds"] = result.total_cpu_seconds;
  j["threads"] = result.threads;
  j["cores"] = result.cores;
  j["load_at_start"] = result.load_at_start;
  j["load_at_end"] = result.load_at_end;
  j["sections"] = json::object();
  for (const auto& s : result.sections) {
    json section = json::parse(s.json);
    section["title"] = s.title;
    section["seconds"] = s.seconds;
    section["cpu_seconds"] = s.cpu_seconds;
    j["sections"][s.id] = section;
  }
  return j.dump(2);
}

std::string PaperReportHtml(const PaperExperimentResult& result) {
  // Markdown tables and paragraphs rendered to minimal HTML; plot links replaced by the
  // inline SVG, so the file stands alone.
  std::map<std::string, std::string> svg_by_name;
  for (const auto& s : result.sections)
    for (const auto& [name, svg] : s.plots) svg_by_name["plots/" + name] = svg;
  const std::string md = PaperResultsMarkdown(result);
  std::string html =
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>kinemo: the paper's experiments</title>"
      "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
      "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
      "th{background:#eee}svg{max-width:100%;height:auto}</style></head><body>\n";
  bool in_table = false;
  for (auto line : io::SplitLines(md)) {
    std::string l(line);
    const bool table_row = !l.empty() && l.front() == '|';
    if (in_table && !table_row) {
      html += "</table>\n";
      in_table = false;
    }
    if (table_row) {
      if (l.find("|---") == 0) continue;
      // SplitFields returns views into its argument: keep the row alive while they are used.
      const std::string row = l.substr(1, l.size() - 2);
      auto cells = io::SplitFields(row, "|", false);
      const char* tag = in_table ? "td" : "th";
      if (!in_table) html += "<table>";
      in_table = true;
      html += "<tr>";
      for (auto c : cells) html += fmt::format("<{0}>{1}</{0}>", tag, EscapeXml(std::string(io::Trim(c))));
      html += "</tr>\n";
    } else if (l.rfind("# ", 0) == 0) {
      html += "<h1>" + EscapeXml(l.substr(2)) + "</h1>\n";
    } else if (l.rfind("## ", 0) == 0) {
      html += "<h2>" + EscapeXml(l.substr(3)) + "</h2>\n";
    } else if (l.rfind("### ", 0) == 0) {
      html += "<h3>" + EscapeXml(l.substr(4)) + "</h3>\n";
    } else if (l.rfind("![", 0) == 0) {
      const auto open = l.find('('), close = l.rfind(')');
      const std::string target = open != std::string::npos ? l.substr(open + 1, close - open - 1) : "";
      if (auto it = svg_by_name.find(target); it != svg_by_name.end()) {
        const auto at = it->second.find("<svg");
        html += "<div>" + (at == std::string::npos ? it->second : it->second.substr(at)) + "</div>\n";
      }
    } else if (!l.empty()) {
      html += "<p>" + EscapeXml(l) + "</p>\n";
    }
  }
  if (in_table) html += "</table>\n";
  // Plots not referenced in the text (e.g. the optimiser curves) go at the end of the page.
  html += "<h2>Plots</h2>\n";
  for (const auto& s : result.sections)
    for (const auto& [name, svg] : s.plots) {
      if (md.find("plots/" + name + ")") != std::string::npos) continue;
      const auto at = svg.find("<svg");
      html += "<div>" + (at == std::string::npos ? svg : svg.substr(at)) + "</div>\n";
    }
  html += "</body></html>\n";
  return html;
}

void WritePaperReport(const PaperExperimentResult& result, const fs::path& out_dir) {
  std::error_code ec;
  fs::create_directories(out_dir / "plots", ec);
  if (ec) throw IoError(fmt::format("cannot create {}: {}", (out_dir / "plots").string(), ec.message()));
  for (const auto& s : result.sections)
    for (const auto& [name, svg] : s.plots) io::WriteFileBytes(out_dir / "plots" / name, svg);
  io::WriteFileBytes(out_dir / "RESULTS.md", PaperResultsMarkdown(result));
  io::WriteFileBytes(out_dir / "report.html", PaperReportHtml(result));
  io::WriteFileBytes(out_dir / "results.json", PaperResultsJson(result));
}

}  // namespace kinemo::experiment
