// `kinemo experiment depth`: lifting and fitting accuracy on simulated recordings of real
// motion (protocol in the report this writes, docs/results/depth.md).
#include "kinemo/depth/experiment.h"

#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <memory>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "kinemo/core/error.h"
#include "kinemo/depth/depth_observation.h"
#include "kinemo/depth/lifting.h"
#include "kinemo/depth/recording_fit.h"
#include "kinemo/depth/simulator.h"
#include "kinemo/fit/fitter.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::depth {
namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// How a core joint was lifted in one frame, for the error split by lifting status.
int StatusClass(const std::vector<LiftStatus>* status, const SkeletonLayout& layout, int core) {
  const auto& source = layout.core(static_cast<CoreJoint>(core));
  if (!status || !source.available() || source.is_midpoint()) return kStatusClassOther;
  const LiftStatus s = (*status)[source.joint_a];
  if (LiftedFromOwnDepth(s)) return kStatusClassOwnDepth;
  if (s == LiftStatus::kOccluded || s == LiftStatus::kOccludedEstimated) return kStatusClassOccluded;
  return kStatusClassOther;
}

struct Accumulator {
  std::vector<double> sum = std::vector<double>(kNumCoreJoints, 0.0);
  std::vector<long> count = std::vector<long>(kNumCoreJoints, 0);
  long truth = 0;
  // By lifting status class: error sum, estimates, ground-truth joints, and the signed
  // error along the camera's viewing ray (+ = too far from the camera).
  std::array<double, kStatusClasses> class_sum{}, class_along_ray{};
  std::array<long, kStatusClasses> class_count{}, class_truth{};
  // The same per core joint.
  std::vector<std::array<double, kStatusClasses>> joint_class_sum =
      std::vector<std::array<double, kStatusClasses>>(kNumCoreJoints);
  std::vector<std::array<long, kStatusClasses>> joint_class_count =
      std::vector<std::array<long, kStatusClasses>>(kNumCoreJoints);
  std::vector<std::array<double, kStatusClasses>> joint_class_along_ray =
      std::vector<std::array<double, kStatusClasses>>(kNumCoreJoints);
  std::vector<std::array<long, kStatusClasses>> joint_class_truth =
      std::vector<std::array<long, kStatusClasses>>(kNumCoreJoints);

  // `status`: the lifter's per-frame status (RecordingLiftSummary::status) or null;
  // `camera_world`: the depth camera's centre in the world frame.
  void Add(const Motion& truth_motion, const Motion* estimate,
           const std::vector<std::vector<LiftStatus>>* status = nullptr,
           const Eigen::Vector3d& camera_world = Eigen::Vector3d::Zero()) {
    for (int f = 0; f < truth_motion.num_frames(); ++f)
      for (int c = 0; c < kNumCoreJoints; ++c) {
        const auto t = truth_motion.CorePosition(f, static_cast<CoreJoint>(c));
        if (!t) continue;
        const int k = StatusClass(status && f < static_cast<int>(status->size()) ? &(*status)[f] : nullptr,
                                  truth_motion.layout(), c);
        ++truth;
        ++class_truth[k];
        ++joint_class_truth[c][k];
        if (!estimate || f >= estimate->num_frames()) continue;
        const auto e = estimate->CorePosition(f, static_cast<CoreJoint>(c));
        if (!e) continue;
        const double error = (*t - *e).norm();
        sum[c] += error;
        ++count[c];
        class_sum[k] += error;
        const double along_ray = (*e - *t).dot((*t - camera_world).normalized());
        class_along_ray[k] += along_ray;
        ++class_count[k];
        joint_class_sum[c][k] += error;
        joint_class_along_ray[c][k] += along_ray;
        ++joint_class_count[c][k];
      }
  }
  void Add(const Accumulator& o) {
    for (int c = 0; c < kNumCoreJoints; ++c) sum[c] += o.sum[c], count[c] += o.count[c];
    truth += o.truth;
    for (int k = 0; k < kStatusClasses; ++k) {
      class_sum[k] += o.class_sum[k], class_along_ray[k] += o.class_along_ray[k];
      class_count[k] += o.class_count[k], class_truth[k] += o.class_truth[k];
      for (int c = 0; c < kNumCoreJoints; ++c) {
        joint_class_sum[c][k] += o.joint_class_sum[c][k];
        joint_class_count[c][k] += o.joint_class_count[c][k];
        joint_class_along_ray[c][k] += o.joint_class_along_ray[c][k];
        joint_class_truth[c][k] += o.joint_class_truth[c][k];
      }
    }
  }
  MethodError Result() const {
    MethodError r;
    double total = 0.0;
    long n = 0;
    r.per_joint_m.assign(kNumCoreJoints, kNaN);
    for (int c = 0; c < kNumCoreJoints; ++c) {
      total += sum[c];
      n += count[c];
      if (count[c] > 0) r.per_joint_m[c] = sum[c] / count[c];
    }
    r.samples = n;
    r.mpjpe_m = n > 0 ? total / n : kNaN;
    r.coverage = truth > 0 ? static_cast<double>(n) / truth : 0.0;
    for (int k = 0; k < kStatusClasses; ++k) {
      r.by_status[k].share = truth > 0 ? static_cast<double>(class_truth[k]) / truth : 0.0;
      r.by_status[k].coverage = class_truth[k] > 0 ? static_cast<double>(class_count[k]) / class_truth[k] : 0.0;
      r.by_status[k].mpjpe_m = class_count[k] > 0 ? class_sum[k] / class_count[k] : kNaN;
      r.by_status[k].along_ray_m = class_count[k] > 0 ? class_along_ray[k] / class_count[k] : kNaN;
    }
    r.per_joint_by_status.resize(kNumCoreJoints);
    for (int c = 0; c < kNumCoreJoints; ++c) {
      long joint_truth = 0;
      for (int k = 0; k < kStatusClasses; ++k) joint_truth += joint_class_truth[c][k];
      for (int k = 0; k < kStatusClasses; ++k) {
        auto& e = r.per_joint_by_status[c][k];
        e.share = joint_truth > 0 ? static_cast<double>(joint_class_truth[c][k]) / joint_truth : 0.0;
        e.mpjpe_m = joint_class_count[c][k] > 0 ? joint_class_sum[c][k] / joint_class_count[c][k] : kNaN;
        e.along_ray_m =
            joint_class_count[c][k] > 0 ? joint_class_along_ray[c][k] / joint_class_count[c][k] : kNaN;
      }
    }
    return r;
  }
};

struct SetupAccumulators {
  Accumulator naive, lifted, fitted, fitted_depth;
  int recordings = 0, frames = 0;
  double lift_s = 0.0, fit_s = 0.0, fit_depth_s = 0.0;
  void Add(const SetupAccumulators& o) {
    naive.Add(o.naive), lifted.Add(o.lifted), fitted.Add(o.fitted), fitted_depth.Add(o.fitted_depth);
    recordings += o.recordings, frames += o.frames;
    lift_s += o.lift_s, fit_s += o.fit_s, fit_depth_s += o.fit_depth_s;
  }
  SetupResult Result(double distance, double angle) const {
    SetupResult r;
    r.distance_m = distance;
    r.angle_deg = angle;
    r.recordings = recordings;
    r.frames = frames;
    r.naive = naive.Result();
    r.lifted = lifted.Result();
    r.fitted = fitted.Result();
    r.fitted_depth = fitted_depth.Result();
    if (frames > 0) {
      r.lift_us_per_frame = 1e6 * lift_s / frames;
      r.fit_ms_per_frame = 1e3 * fit_s / frames;
      r.fit_depth_ms_per_frame = 1e3 * fit_depth_s / frames;
    }
    return r;
  }
};

// The simplest lifter, as the issue measured it: the median depth at the keypoint pixel
// (a 1 px disc: 5 samples), back-projected; no clustering, no range test, no hole filling,
// no surface offset.
LiftOptions NaiveLiftOptions() {
  LiftOptions o;
  o.min_sample_radius_px = 1.0;
  o.max_sample_radius_px = 1.0;
  o.grid_samples_per_axis = 3;
  o.cluster_gap_base_m = 1e3;
  o.max_in_front_of_body_m = 1e3;
  o.max_behind_body_m = 1e3;
  o.min_cluster_fraction = 1e-6;
  o.min_cluster_samples = 1;
  o.min_valid_samples = 1;
  o.max_fill_radius_scale = 1.0;
  o.compensate_surface_offset = false;
  o.occluded_below_confidence = 0.0;
  return o;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

DepthExperimentResult RunDepthExperiment(const DepthExperimentOptions& options,
                                         const std::function<void(const std::string&)>& progress) {
  const auto start = std::chrono::steady_clock::now();
  const fs::path positions = options.data_dir / "ui-prmd" / "Segmented_Movements" / "Kinect" / "Positions";
  if (!fs::is_directory(positions))
    throw IoError(fmt::format("{}: no UI-PRMD Kinect positions (expected --data to hold ui-prmd/, see "
                              "../shared/data/README.md)", positions.string()));
  DepthExperimentResult result;
  std::vector<Motion> motions;
  std::vector<std::string> subjects;  // per recording
  for (const auto& movement : options.movements)
    for (int s = 1; s <= options.subjects; ++s) {
      const fs::path file = positions / fmt::format("{}_s{:02d}_e01_positions.txt.gz", movement, s);
      if (!fs::exists(file)) throw IoError(fmt::format("{}: missing UI-PRMD recording", file.string()));
      Motion m = io::ReadMotion(file);
      if (options.max_frames > 0 && m.num_frames() > options.max_frames) m = m.Slice(0, options.max_frames);
      motions.push_back(std::move(m));
      subjects.push_back(fmt::format("s{:02d}", s));
      result.recordings.push_back(file.filename().string());
    }

  // Set-ups: the two sweeps and the band, without duplicates.
  std::vector<std::pair<double, double>> setups;
  auto add_setup = [&](double d, double a) {
    for (const auto& s : setups)
      if (s.first == d && s.second == a) return;
    setups.emplace_back(d, a);
  };
  for (double d : options.sweep_distances_m) add_setup(d, 0.0);
  for (double a : options.sweep_angles_deg) add_setup(options.sweep_angle_distance_m, a);
  for (double d : options.band_distances_m)
    for (double a : options.band_angles_deg) add_setup(d, a);

  const fs::path work = options.work_dir.empty() ? fs::temp_directory_path() / "kinemo_depth_experiment"
                                                 : options.work_dir;
  fs::create_directories(work);
  const LiftOptions naive_options = NaiveLiftOptions();
  SetupAccumulators band;
  for (std::size_t si = 0; si < setups.size(); ++si) {
    const auto [distance, angle] = setups[si];
    SetupAccumulators acc;
    for (std::size_t ri = 0; ri < motions.size(); ++ri) {
      const Motion& truth = motions[ri];
      SimulatorOptions sim;
      sim.distance_m = distance;
      sim.angle_deg = angle;
      sim.body = options.body;
      // Capsules: one body build per recording (the same person at every set-up), as measured
      // before. Anatomical: one per subject (the same person in every movement and set-up),
      // from the source's spread.
      if (options.body == BodyModel::kCapsules)
        sim.build_scale = 0.85 + 0.35 * static_cast<double>((ri * 7919 + options.seed * 104729) % 1000) / 999.0;
      else
        sim.build_scale = DrawAnatomicalBodyScale(options.seed ^ SubjectSeed(subjects[ri]));
      sim.seed = options.seed * 1000003ULL + ri * 1009ULL + si * 17ULL;
      const fs::path dir = work / fmt::format("rec_{}_{}", si, ri);
      RecordingWriterOptions writer;
      writer.overwrite = true;
      SimulateRecording(truth, sim, dir, writer);
      const Recording recording = Recording::Open(dir);

      auto t0 = std::chrono::steady_clock::now();
      RecordingLiftSummary lift_summary;
      const Motion lifted = LiftRecording(recording, {}, &lift_summary);
      acc.lift_s += Seconds(t0);
      const auto* status = &lift_summary.status;
      const Eigen::Vector3d camera_world = recording.info().calibration.camera_to_world.translation_m;
      RecordingLiftOptions naive;
      naive.lift = naive_options;
      const Motion naive_motion = LiftRecording(recording, naive);
      acc.naive.Add(truth, &naive_motion, status, camera_world);
      acc.lifted.Add(truth, &lifted, status, camera_world);
      if (options.fit) {
        // The fit options `kinemo fit RECORDING_DIR` uses (FitRecording), without and with E_d.
        const RecordingFitOptions recording_fit;
        fit::FitOptions fit_options;
        fit_options.mode = options.batch_fit ? fit::FitMode::kBatch : fit::FitMode::kOnline;
        fit_options = LiftedFitOptions(fit_options, recording_fit);
        t0 = std::chrono::steady_clock::now();
        try {
          fit::FitResult fitted = fit::FitMotion(lifted, fit_options);
          DropUnobservedJoints(lifted, &fitted.fitted);
          acc.fitted.Add(truth, &fitted.fitted, status, camera_world);
        } catch (const Error& e) {
          acc.fitted.Add(truth, nullptr, status, camera_world);
          if (progress) progress(fmt::format("fit failed on {}: {}", result.recordings[ri], e.what()));
        }
        acc.fit_s += Seconds(t0);
        const RecordingDepthObservations observations = LoadDepthObservations(
            recording, recording_fit.observation, recording_fit.joint_depth_targets ? status : nullptr, &lifted);
        t0 = std::chrono::steady_clock::now();
        try {
          fit::FitResult fitted = fit::FitMotion(lifted, fit_options, &observations.pointers);
          DropUnobservedJoints(lifted, &fitted.fitted);
          acc.fitted_depth.Add(truth, &fitted.fitted, status, camera_world);
        } catch (const Error& e) {
          acc.fitted_depth.Add(truth, nullptr, status, camera_world);
          if (progress) progress(fmt::format("fit with E_d failed on {}: {}", result.recordings[ri], e.what()));
        }
        acc.fit_depth_s += Seconds(t0);
      }
      acc.recordings += 1;
      acc.frames += truth.num_frames();
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
    const SetupResult r = acc.Result(distance, angle);
    result.setups.push_back(r);
    bool in_band = false;
    for (double d : options.band_distances_m)
      for (double a : options.band_angles_deg) in_band = in_band || (d == distance && a == angle);
    if (in_band) band.Add(acc);
    if (progress)
      progress(fmt::format("{:.1f} m {:>2.0f} deg: naive {:.1f} mm, lifted {:.1f} mm ({:.1f}% of joints), fit {:.1f} mm, "
                           "fit+E_d {:.1f} mm",
                           distance, angle, 1e3 * r.naive.mpjpe_m, 1e3 * r.lifted.mpjpe_m, 100 * r.lifted.coverage,
                           1e3 * r.fitted.mpjpe_m, 1e3 * r.fitted_depth.mpjpe_m));
  }
  result.band = band.Result(kNaN, kNaN);
  result.seconds = Seconds(start);
  return result;
}

namespace {

std::string Mm(double m) { return std::isfinite(m) ? fmt::format("{:.1f}", 1e3 * m) : "-"; }
std::string Cell(const MethodError& e) {
  return std::isfinite(e.mpjpe_m) ? fmt::format("{} ({:.0f}%)", Mm(e.mpjpe_m), 100.0 * e.coverage) : "-";
}

// A two-panel line plot: MPJPE vs distance (angle 0) and vs angle (at the sweep distance).
std::string Svg(const DepthExperimentResult& result, const DepthExperimentOptions& options) {
  struct Series {
    const char* name;
    const char* colour;
    MethodError SetupResult::*member;
  };
  const Series series[] = {{"naive lifter", "#999999", &SetupResult::naive},
                           {"lifter", "#1f77b4", &SetupResult::lifted},
                           {"lifter + fit", "#ff7f0e", &SetupResult::fitted},
                           {"lifter + fit + E_d", "#2ca02c", &SetupResult::fitted_depth}};
  double y_max = 0.0;
  for (const auto& s : result.setups)
    for (const auto& se : series)
      if (std::isfinite((s.*se.member).mpjpe_m)) y_max = std::max(y_max, 1e3 * (s.*se.member).mpjpe_m);
  y_max = std::ceil(y_max / 20.0) * 20.0 + 20.0;
  const int panel_w = 360, panel_h = 260, left = 60, top = 40, gap = 90;
  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" "
      "font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      left + 2 * panel_w + gap + 20, top + panel_h + 110);
  auto panel = [&](int x0, const std::string& title, const std::string& x_label, double x_min, double x_max,
                   auto select, auto x_of) {
    auto px = [&](double x) { return x0 + (x - x_min) / (x_max - x_min) * panel_w; };
    auto py = [&](double y) { return top + panel_h - y / y_max * panel_h; };
    svg += fmt::format("<text x=\"{}\" y=\"{}\" font-weight=\"bold\">{}</text>\n", x0, top - 15, title);
    svg += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#333\"/>\n", x0, top,
                       panel_w, panel_h);
    for (double y = 0; y <= y_max + 1e-9; y += 20) {
      svg += fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" stroke=\"#eee\"/>\n", x0, py(y),
                         x0 + panel_w, py(y));
      svg += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\">{:.0f}</text>\n", x0 - 5, py(y) + 4, y);
    }
    for (const auto& s : result.setups)
      if (select(s))
        svg += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\">{:g}</text>\n", px(x_of(s)),
                           top + panel_h + 16, x_of(s));
    svg += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n", x0 + panel_w / 2,
                       top + panel_h + 34, x_label);
    // Target lines: 50 mm (lifting) and 35 mm (lifting + fitting).
    for (double target : {50.0, 35.0})
      if (target < y_max)
        svg += fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" stroke=\"#c00\" stroke-dasharray=\"4 3\"/>"
                           "<text x=\"{}\" y=\"{:.1f}\" fill=\"#c00\">{:.0f} mm target</text>\n",
                           x0, py(target), x0 + panel_w, py(target), x0 + panel_w - 80, py(target) - 3, target);
    for (const auto& se : series) {
      std::string points;
      for (const auto& s : result.setups)
        if (select(s) && std::isfinite((s.*se.member).mpjpe_m))
          points += fmt::format("{:.1f},{:.1f} ", px(x_of(s)), py(1e3 * (s.*se.member).mpjpe_m));
      svg += fmt::format("<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"/>\n", points, se.colour);
      for (const auto& s : result.setups)
        if (select(s) && std::isfinite((s.*se.member).mpjpe_m))
          svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3\" fill=\"{}\"/>\n", px(x_of(s)),
                             py(1e3 * (s.*se.member).mpjpe_m), se.colour);
    }
  };
  double d_min = 1e9, d_max = -1e9, a_min = 1e9, a_max = -1e9;
  for (double d : options.sweep_distances_m) d_min = std::min(d_min, d), d_max = std::max(d_max, d);
  for (double a : options.sweep_angles_deg) a_min = std::min(a_min, a), a_max = std::max(a_max, a);
  const double sweep_d = options.sweep_angle_distance_m;
  panel(left, "MPJPE (mm) vs distance, angle 0 deg", "distance (m)", d_min - 0.25, d_max + 0.25,
        [](const SetupResult& s) { return s.angle_deg == 0.0; }, [](const SetupResult& s) { return s.distance_m; });
  panel(left + panel_w + gap, fmt::format("MPJPE (mm) vs angle, {:g} m", sweep_d), "viewing angle (deg)",
        a_min - 7.5, a_max + 7.5, [sweep_d](const SetupResult& s) { return s.distance_m == sweep_d; },
        [](const SetupResult& s) { return s.angle_deg; });
  int lx = left;
  for (const auto& se : series) {
    svg += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"14\" height=\"4\" fill=\"{}\"/><text x=\"{}\" y=\"{}\">{}</text>\n",
                       lx, top + panel_h + 62, se.colour, lx + 18, top + panel_h + 67, se.name);
    lx += 190;
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace

void WriteDepthExperimentReport(const DepthExperimentResult& result, const DepthExperimentOptions& options,
                                const fs::path& markdown_path, const std::string& command_line) {
  const fs::path svg_path = fs::path(markdown_path).replace_extension(".svg");
  std::string md;
  md += "# Depth pipeline accuracy: lifting and fitting on simulated recordings of real motion\n\n";
  md += fmt::format("Produced by `{}` ({:.0f} s on this machine). Rerun it to reproduce every number.\n\n",
                    command_line, result.seconds);
  md += "## Protocol\n\n";
  md += fmt::format(
      "- Ground truth: {} UI-PRMD Kinect recordings (real motion captured by other people; movements {}, "
      "subjects s01-s{:02d}, correct repetition e01, first {} frames each), joint positions from the io "
      "reader's forward kinematics.\n",
      result.recordings.size(), fmt::join(options.movements, ", "), options.subjects,
      options.max_frames > 0 ? std::to_string(options.max_frames) : std::string("all"));
  md += options.body == BodyModel::kCapsules
            ? "- Rendering: **our own simulator** (`kinemo simulate`, docs/DEPTH.md), body `capsules`: one capsule "
              "radius per bone (radii from ANSUR II circumferences x a per-recording build factor in [0.85, 1.2]); "
            : "- Rendering: **our own simulator** (`kinemo simulate`, docs/DEPTH.md), body `anatomical`: limbs "
              "tapering between per-joint radii, trunk as two elliptic cylinders (ANSUR II circumferences, breadths "
              "and depths, docs/DEPTH.md \"Simulator body\") x a per-subject factor N(1, 0.09) truncated to +-2 "
              "sd; ";
  md += "wall 1 m behind the "
        "subject, floor; Kinect v1 geometry (640x480, f = 580 px, baseline 7.5 cm, camera 1 m above the floor "
        "looking at the hip centre); disparity noise sigma_z = 1.425e-3 z^2 (Khoshelham & Elberink 2012), 60% of "
        "its variance spatially correlated over 8 px cells; 1/8 px disparity quantisation; projector shadows, "
        "edge dropouts, random dropouts; 2D keypoints = projected joints + 2 cm-equivalent Gaussian noise, "
        "joints hidden by a body part they are not attached to (or by the wall or floor) get 0.35x confidence and "
        "2.5x noise, 2% missed. These recordings were **not rendered "
        "by other tools**, as the issue's target protocol asks; the lifter was designed knowing this simulator, "
        "so the numbers are an optimistic reading of how it would do on a real sensor.\n";
  md += fmt::format("- Fit mode: {}.\n", options.batch_fit ? "batch (the whole-recording solve, `--mode batch`)"
                                                             : "online (frame by frame)");
  md += "- Each recording is written as a recording folder, read back and lifted exactly as `kinemo lift` does; "
        "the fit is `fit::FitMotion` with default options except the mode and bone lengths from joints with "
        "lifted confidence >= 0.3, bones never confidently seen bridged instead of refusing the recording "
        "(`LiftedFitOptions`, as `kinemo fit RECORDING_DIR`; joints never lifted in a recording are dropped from "
        "its fit), once without and once with E_d (`DepthImageObservation` on the recording's depth images with "
        "per-joint targets, `RecordingFitOptions::joint_depth_targets`: each joint's own surface-to-centre offset, "
        "two-sided for joints lifted from their own depth, behind-only for the others). Occluded keypoints (detector confidence < 0.4) are lifted at their "
        "skeleton neighbours' depth (docs/DEPTH.md, Lifting step 7).\n";
  md += "- Metric: mean per-joint position error (MPJPE) over the 16 core joints vs the motion's joint centres, "
        "in the motion's world frame, over the joints the method produced; the percentage in brackets is the "
        "share of ground-truth joints produced (lifting leaves joints without valid depth missing; the fit "
        "bridges them). The naive lifter is the issue's \"simplest lifter\": the median depth at the keypoint "
        "pixel, back-projected.\n\n";
  auto table = [&](const std::string& title, auto select) {
    md += "## " + title + "\n\n";
    md += "| distance (m) | angle (deg) | frames | naive lifter | lifter | lifter + fit | lifter + fit + E_d |\n";
    md += "|---|---|---|---|---|---|---|\n";
    for (const auto& s : result.setups)
      if (select(s))
        md += fmt::format("| {:g} | {:g} | {} | {} | {} | {} | {} |\n", s.distance_m, s.angle_deg, s.frames,
                          Cell(s.naive), Cell(s.lifted), Cell(s.fitted), Cell(s.fitted_depth));
    md += "\nMPJPE in mm (share of ground-truth joints produced).\n\n";
  };
  table("Distance sweep (angle 0 deg)", [](const SetupResult& s) { return s.angle_deg == 0.0; });
  table(fmt::format("Angle sweep ({:g} m)", options.sweep_angle_distance_m),
        [&](const SetupResult& s) { return s.distance_m == options.sweep_angle_distance_m; });
  table("All set-ups", [](const SetupResult&) { return true; });
  md += fmt::format("![MPJPE vs distance and angle]({})\n\n", svg_path.filename().string());
  const auto& b = result.band;
  md += "## Target band: 2-3 m, 0-60 deg (pooled)\n\n";
  md += "| method | MPJPE (mm) | joints produced | target | met |\n|---|---|---|---|---|\n";
  auto row = [&](const char* name, const MethodError& e, double target) {
    md += fmt::format("| {} | {} | {:.1f}% | {} | {} |\n", name, Mm(e.mpjpe_m), 100.0 * e.coverage,
                      target > 0 ? fmt::format("<= {:.0f} mm", 1e3 * target) : std::string("-"),
                      target > 0 ? (e.mpjpe_m <= target ? "yes" : "**no**") : std::string("-"));
  };
  row("naive lifter (median at the keypoint)", b.naive, 0.0);
  row("lifter", b.lifted, 0.050);
  row("lifter + fit (no E_d)", b.fitted, 0.035);
  row("lifter + fit + E_d", b.fitted_depth, 0.035);
  md += "\n## Per joint in the target band (mm)\n\n| joint | naive | lifter | lifter + fit | lifter + fit + E_d |\n"
        "|---|---|---|---|---|\n";
  for (int c = 0; c < kNumCoreJoints; ++c)
    md += fmt::format("| {} | {} | {} | {} | {} |\n", ToString(static_cast<CoreJoint>(c)), Mm(b.naive.per_joint_m[c]),
                      Mm(b.lifted.per_joint_m[c]), Mm(b.fitted.per_joint_m[c]), Mm(b.fitted_depth.per_joint_m[c]));
  md += "\n## Error by lifting status in the target band\n\n"
        "Ground-truth joints split by what the lifter did with them: lifted from the depth at their own pixel "
        "(`lifted`, `lifted_filled`), occluded (`occluded_estimated` from neighbours, or `occluded` and left "
        "missing), and the rest (not detected, outside the image, no depth, background only). MPJPE in mm "
        "(share of the class's joints produced); \"along ray\": mean signed error along the camera's viewing "
        "ray in mm, + = too far from the camera.\n\n"
        "| joints | share | lifter | along ray | lifter + fit | along ray | lifter + fit + E_d | along ray |\n"
        "|---|---|---|---|---|---|---|---|\n";
  const char* class_names[kStatusClasses] = {"lifted from own depth", "occluded", "other (missing in lifting)"};
  for (int k = 0; k < kStatusClasses; ++k) {
    auto cell = [&](const MethodError& e) {
      const auto& c = e.by_status[k];
      return std::isfinite(c.mpjpe_m) ? fmt::format("{} ({:.0f}%) | {:+.1f}", Mm(c.mpjpe_m), 100.0 * c.coverage,
                                                    1e3 * c.along_ray_m)
                                      : std::string("- | -");
    };
    md += fmt::format("| {} | {:.1f}% | {} | {} | {} |\n", class_names[k], 100.0 * b.lifted.by_status[k].share,
                      cell(b.lifted), cell(b.fitted), cell(b.fitted_depth));
  }
  md += "\nPer joint: share of the joint's frames in each class, and MPJPE (mm) of lifter + fit without / "
        "with E_d in that class.\n\n"
        "| joint | own depth | fit | fit + E_d | occluded | fit | fit + E_d | other | fit | fit + E_d |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n";
  for (int c = 0; c < kNumCoreJoints; ++c) {
    md += fmt::format("| {} ", ToString(static_cast<CoreJoint>(c)));
    for (int k = 0; k < kStatusClasses; ++k)
      md += fmt::format("| {:.0f}% | {} | {} ", 100.0 * b.lifted.per_joint_by_status[c][k].share,
                        Mm(b.fitted.per_joint_by_status[c][k].mpjpe_m),
                        Mm(b.fitted_depth.per_joint_by_status[c][k].mpjpe_m));
    md += "|\n";
  }
  md += "\nAlong-ray error (mm, + = too far from the camera) of the joints lifted from their own depth, per "
        "joint: what is left of the surface-to-centre offset after lifting (docs/DEPTH.md, Lifting step 5).\n\n"
        "| joint | lifter | lifter + fit | lifter + fit + E_d |\n|---|---|---|---|\n";
  for (int c = 0; c < kNumCoreJoints; ++c) {
    auto along = [&](const MethodError& e) {
      const double a = e.per_joint_by_status[c][kStatusClassOwnDepth].along_ray_m;
      return std::isfinite(a) ? fmt::format("{:+.1f}", 1e3 * a) : std::string("-");
    };
    md += fmt::format("| {} | {} | {} | {} |\n", ToString(static_cast<CoreJoint>(c)), along(b.lifted),
                      along(b.fitted), along(b.fitted_depth));
  }
  md += fmt::format("\nTiming in the band (this machine, shared with other jobs): lifting incl. reading the PNG "
                    "and keypoint JSON {:.0f} us/frame; fit {:.2f} ms/frame, with E_d {:.2f} ms/frame. The lifting "
                    "kernel alone is measured by `bench/depth_benchmark`.\n\n",
                    b.lift_us_per_frame, b.fit_ms_per_frame, b.fit_depth_ms_per_frame);
  md += "## Caveats\n\n"
        "- Simulator, not a sensor: real structured-light data has multipath, IR interference, hair and dark "
        "clothing dropouts, and detector errors that are not Gaussian (left/right swaps, limbs hallucinated on "
        "the background). None of that is modelled here.\n"
        "- The ground truth is Kinect v2 skeleton data (itself noisy), used as joint centres; the simulated body "
        "is built around those centres, so the surface-to-centre offset is well defined here in a way it is not "
        "on a real body.\n"
        "- The 2D keypoint noise (2 cm at the joint) is an assumption, not a measurement of a detector.\n";
  std::ofstream out(markdown_path);
  out << md;
  if (!out) throw IoError(fmt::format("{}: cannot write the report", markdown_path.string()));
  std::ofstream svg(svg_path);
  svg << Svg(result, options);
  if (!svg) throw IoError(fmt::format("{}: cannot write the plot", svg_path.string()));
}

}  // namespace kinemo::depth
