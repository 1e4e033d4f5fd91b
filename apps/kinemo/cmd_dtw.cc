// kinemo dtw A B [--band F] [--window ABS] [--itakura S] [--distance euclidean|sqeuclidean]
//                [--missing interpolate|reject|drop] [--path] [--json]
// DTW between two motion files (joint coordinates flattened: x, y, z of joint 0, joint 1,
// ...) or plain numeric CSV files (one frame per row, one column per dimension).
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"
#include "kinemo/dtw/sequence_input.h"

namespace kinemo::cli {
namespace {

struct DtwArgs {
  std::string file_a, file_b;
  double band_fraction = -1.0;
  int window_frames = -1;
  double itakura_slope = 0.0;
  std::string distance = "euclidean";
  std::string missing = "interpolate";
  bool path = false;
  bool json = false;
  InputOptions input;
};

struct LoadedSequence {
  Eigen::MatrixXd values;
  std::string kind;  // "motion (<format>, <layout>)" or "numeric csv"
  dtw::MissingValueSummary missing;
};

// A motion file first (any format io::ReadMotion knows); a file it cannot read is tried as
// a plain numeric CSV. When both fail, both reasons are reported.
LoadedSequence Load(const std::string& path, const DtwArgs& args) {
  const dtw::MissingValuePolicy policy = dtw::MissingValuePolicyFromString(args.missing);
  LoadedSequence loaded;
  std::string motion_error;
  try {
    const Motion motion = io::ReadMotion(path, ToReadOptions(args.input));
    loaded.values = dtw::MotionToSequence(motion, policy, &loaded.missing);
    loaded.kind = fmt::format("motion ({}, layout {}, {} joints)", motion.metadata.source_format,
                              motion.layout().id(), motion.num_joints());
    return loaded;
  } catch (const InvalidArgument&) {
    throw;  // read fine, but the missing-value policy refused it
  } catch (const Error& e) {
    motion_error = e.what();
  }
  try {
    loaded.values = dtw::ReadNumericCsv(path);
  } catch (const Error& e) {
    throw IoError(fmt::format("{}: not a readable motion file ({}) nor a numeric CSV ({})", path,
                              motion_error, e.what()));
  }
  loaded.missing = dtw::ApplyMissingValuePolicy(&loaded.values, policy, path);
  loaded.kind = "numeric csv";
  return loaded;
}

int RunDtw(const DtwArgs& args) {
  dtw::DtwOptions options;
  options.distance = dtw::LocalDistanceFromString(args.distance);
  const int constraints = (args.band_fraction >= 0) + (args.window_frames >= 0) + (args.itakura_slope > 0);
  if (constraints > 1)
    throw InvalidArgument("--band, --window and --itakura are alternatives; give at most one");
  if (args.band_fraction >= 0) {
    options.window = dtw::WindowKind::kSakoeChiba;
    options.band_fraction = args.band_fraction;
  } else if (args.window_frames >= 0) {
    options.window = dtw::WindowKind::kSakoeChiba;
    options.band_radius_frames = args.window_frames;
  } else if (args.itakura_slope > 0) {
    options.window = dtw::WindowKind::kItakura;
    options.itakura_max_slope = args.itakura_slope;
  }
  options.compute_path = args.path;
  const LoadedSequence a = Load(args.file_a, args), b = Load(args.file_b, args);
  if (a.values.cols() != b.values.cols())
    throw InvalidArgument(fmt::format("{} has {} dimensions per frame but {} has {}", args.file_a,
                                      a.values.cols(), args.file_b, b.values.cols()));
  const dtw::DtwResult r = dtw::Dtw(a.values, b.values, options);
  if (args.json) {
    nlohmann::json j;
    j["distance"] = r.distance;
    j["path_length"] = r.path_length;
    j["normalized_distance"] = r.normalized_distance;
    j["local_distance"] = std::string(dtw::ToString(options.distance));
    j["window"] = std::string(dtw::ToString(options.window));
    j["cells"] = r.num_cells;
    j["dimensions"] = a.values.cols();
    for (const auto& [key, seq, file] : {std::tuple{"a", &a, &args.file_a}, std::tuple{"b", &b, &args.file_b}})
      j[key] = {{"file", *file},
                {"kind", seq->kind},
                {"frames", seq->values.rows()},
                {"missing_values", seq->missing.missing_values},
                {"filled_values", seq->missing.filled_values},
                {"dropped_frames", seq->missing.dropped_frames}};
    if (args.path) {
      j["path"] = nlohmann::json::array();
      for (const dtw::PathStep& s : r.path) j["path"].push_back({s.i, s.j});
    }
    fmt::print("{}\n", j.dump(2));
    return kExitOk;
  }
  for (const auto& [name, seq, file] : {std::tuple{"A", &a, &args.file_a}, std::tuple{"B", &b, &args.file_b}}) {
    fmt::print("{}: {} - {}, {} frames x {} dimensions", name, *file, seq->kind, seq->values.rows(),
               seq->values.cols());
    if (seq->missing.missing_values > 0)
      fmt::print(" ({} missing values: {} filled, {} frames dropped)", seq->missing.missing_values,
                 seq->missing.filled_values, seq->missing.dropped_frames);
    fmt::print("\n");
  }
  fmt::print("local distance:       {}\n", dtw::ToString(options.distance));
  fmt::print("window:               {} ({} cells)\n", dtw::ToString(options.window), r.num_cells);
  fmt::print("distance D:           {:.6g}\n", r.distance);
  fmt::print("path length K:        {}\n", r.path_length);
  fmt::print("normalized D/K:       {:.6g}\n", r.normalized_distance);
  if (args.path) {
    fmt::print("path (A frame, B frame):\n");
    for (const dtw::PathStep& s : r.path) fmt::print("{} {}\n", s.i, s.j);
  }
  return kExitOk;
}

const CommandRegistration kDtwRegistration(40, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<DtwArgs>();
  auto* cmd = app.add_subcommand(
      "dtw",
      "DTW distance between two motions or numeric CSV files (paper eqs. 7-10): D, K, D/K, path.\n"
      "Motions are compared on joint coordinates (x, y, z per joint, flattened); CSV files one\n"
      "frame per row, one column per dimension, optional header. Missing values (missing\n"
      "joints, empty or nan cells) are interpolated in time by default (--missing).");
  cmd->add_option("A", args->file_a, "first motion or numeric CSV file")->required();
  cmd->add_option("B", args->file_b, "second motion or numeric CSV file")->required();
  cmd->add_option("--band", args->band_fraction,
                  "Sakoe-Chiba band radius as a fraction of the longer sequence (e.g. 0.1)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--window", args->window_frames,
                  "Sakoe-Chiba band radius in frames of the longer sequence")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--itakura", args->itakura_slope, "Itakura parallelogram with this max slope (> 1)");
  cmd->add_option("--distance", args->distance, "local distance: euclidean (paper) or sqeuclidean")
      ->check(CLI::IsMember({"euclidean", "sqeuclidean"}));
  cmd->add_option("--missing", args->missing,
                  "missing values: interpolate (linear in time, hold at the ends), reject, drop")
      ->check(CLI::IsMember({"interpolate", "reject", "drop"}));
  cmd->add_flag("--path", args->path, "also print the warping path");
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunDtw(*args); };
});

}  // namespace
}  // namespace kinemo::cli
