#include "kinemo/eval/action_spec.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"
#include "kinemo/eval/features.h"

namespace kinemo::eval {
namespace {

using nlohmann::json;

// Butterworth 3 Hz: UI-PRMD repetitions last 1-6 s, so their content is below ~1.5 Hz;
// Kinect jitter is broadband. 3 Hz keeps the movement and removes most of the jitter.
constexpr double kDefaultCutoffHz = 3.0;

signal::FilterOptions DefaultFilter() {
  signal::FilterOptions f;
  f.kind = signal::FilterKind::kButterworth;
  f.butterworth.cutoff_hz = kDefaultCutoffHz;
  f.butterworth.order = 2;
  return f;
}

template <typename T>
T Get(const json& j, const char* key, T fallback, const std::string& where) {
  if (!j.contains(key)) return fallback;
  try {
    return j.at(key).get<T>();
  } catch (const json::exception& e) {
    throw ParseError(where, {}, fmt::format("field '{}': {}", key, e.what()));
  }
}

}  // namespace

std::string_view ToString(ThresholdMethod method) {
  return method == ThresholdMethod::kSeparation ? "separation" : "correct_distribution";
}
ThresholdMethod ThresholdMethodFromString(std::string_view name) {
  if (name == "separation") return ThresholdMethod::kSeparation;
  if (name == "correct_distribution") return ThresholdMethod::kCorrectDistribution;
  throw InvalidArgument(fmt::format("unknown threshold method '{}' (expected separation or correct_distribution)", name));
}
std::string_view ToString(TemplateMethod method) { return method == TemplateMethod::kDba ? "dba" : "blend"; }
TemplateMethod TemplateMethodFromString(std::string_view name) {
  if (name == "dba") return TemplateMethod::kDba;
  if (name == "blend") return TemplateMethod::kBlend;
  throw InvalidArgument(fmt::format("unknown template method '{}' (expected dba or blend)", name));
}
std::string_view ToString(OffsetMode mode) { return mode == OffsetMode::kNone ? "none" : "initial_pose"; }
OffsetMode OffsetModeFromString(std::string_view name) {
  if (name == "none") return OffsetMode::kNone;
  if (name == "initial_pose") return OffsetMode::kInitialPose;
  throw InvalidArgument(fmt::format("unknown offset mode '{}' (expected none or initial_pose)", name));
}

bool ActionSpec::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (id.empty()) return fail("action spec has no id");
  if (angles.empty()) return fail(fmt::format("action spec '{}' lists no angles", id));
  for (const auto& a : angles) {
    if (!IsKnownAngle(a.name)) return fail(fmt::format("action spec '{}': unknown angle '{}'", id, a.name));
    if (!(a.weight >= 0) || !std::isfinite(a.weight))
      return fail(fmt::format("action spec '{}': angle '{}' has weight {} (must be >= 0)", id, a.name, a.weight));
  }
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) return fail(fmt::format("rate_hz must be > 0, got {}", rate_hz));
  if (!(band_fraction > 0 && band_fraction <= 1)) return fail(fmt::format("band_fraction must be in (0, 1], got {}", band_fraction));
  if (template_build.iterations < 1) return fail("template iterations must be >= 1");
  if (!(template_build.blend_template_weight > 0 && template_build.blend_template_weight < 1))
    return fail("blend_template_weight must be in (0, 1)");
  if (!(template_build.outlier_mad_factor > 0)) return fail("outlier_mad_factor must be > 0");
  if (!(template_build.min_band_deg > 0)) return fail("min_band_deg must be > 0");
  if (classifier.max_features < 1) return fail("classifier max_features must be >= 1");
  if (!(classifier.l2 > 0)) return fail("classifier l2 must be > 0");
  if (classifier.select_by_inner_cv && (classifier.max_features_grid.empty() || classifier.l2_grid.empty()))
    return fail("classifier grids must not be empty when select_by_inner_cv");
  for (int k : classifier.max_features_grid)
    if (k < 1) return fail("classifier max_features_grid values must be >= 1");
  for (double l : classifier.l2_grid)
    if (!(l > 0)) return fail("classifier l2_grid values must be > 0");
  if (!(threshold.correct_sigma >= 0)) return fail("threshold correct_sigma must be >= 0");
  std::string filter_error;
  signal::FilterOptions f = filter;
  f.butterworth.rate_hz = rate_hz;
  if (!f.IsValid(&filter_error)) return fail("filter: " + filter_error);
  if (filter.kind == signal::FilterKind::kButterworth && !(filter.butterworth.cutoff_hz < 0.5 * rate_hz))
    return fail(fmt::format("filter cutoff {} Hz is not below half the rate ({} Hz)", filter.butterworth.cutoff_hz, rate_hz));
  return true;
}

ActionSpec ActionSpec::Generic() {
  ActionSpec spec;
  spec.id = "generic";
  spec.name = "generic movement";
  spec.description =
      "Any movement: every catalogue angle is a candidate; the template build keeps the "
      "angles that separate correct from incorrect training recordings (or, with correct "
      "recordings only, the ones that move consistently across performers).";
  for (const auto& n : AngleCatalogueNames()) spec.angles.push_back({n, 1.0});
  spec.filter = DefaultFilter();
  spec.generic = true;
  return spec;
}

ActionSpec ParseActionSpecJson(const std::string& json_text, const std::string& source_name) {
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw ParseError(source_name, {0, static_cast<std::int64_t>(e.byte)}, fmt::format("invalid JSON: {}", e.what()));
  }
  if (!j.is_object()) throw ParseError(source_name, {}, "expected a JSON object (an action spec)");
  if (j.contains("format") && j["format"] != "kinemo.action_spec")
    throw ParseError(source_name, {}, fmt::format("format is '{}', expected 'kinemo.action_spec'", j["format"].dump()));
  const int version = Get<int>(j, "version", 1, source_name);
  if (version != 1) throw ParseError(source_name, {}, fmt::format("unsupported action spec version {} (this build reads 1)", version));
  ActionSpec spec;
  spec.filter = DefaultFilter();
  spec.id = Get<std::string>(j, "id", "", source_name);
  spec.name = Get<std::string>(j, "name", spec.id, source_name);
  spec.description = Get<std::string>(j, "description", "", source_name);
  spec.dataset_movement = Get<std::string>(j, "dataset_movement", "", source_name);
  spec.generic = Get<bool>(j, "generic", false, source_name);
  spec.mirror_to_active_side = Get<bool>(j, "mirror_to_active_side", false, source_name);
  if (spec.generic && !j.contains("angles")) spec.angles = ActionSpec::Generic().angles;
  if (j.contains("angles")) {
    if (!j["angles"].is_array()) throw ParseError(source_name, {}, "'angles' must be an array");
    for (const auto& a : j["angles"]) {
      WeightedAngle w;
      if (a.is_string()) {
        w.name = a.get<std::string>();
      } else if (a.is_object()) {
        w.name = Get<std::string>(a, "name", "", source_name);
        w.weight = Get<double>(a, "weight", 1.0, source_name);
      } else {
        throw ParseError(source_name, {}, "each angle must be a name or {\"name\": ..., \"weight\": ...}");
      }
      spec.angles.push_back(w);
    }
  }
  spec.rate_hz = Get<double>(j, "rate_hz", spec.rate_hz, source_name);
  try {
    if (j.contains("filter")) {
      const auto& f = j["filter"];
      spec.filter.kind = signal::FilterKindFromString(Get<std::string>(f, "kind", "butterworth", source_name));
      spec.filter.butterworth.cutoff_hz = Get<double>(f, "cutoff_hz", spec.filter.butterworth.cutoff_hz, source_name);
      spec.filter.butterworth.order = Get<int>(f, "order", spec.filter.butterworth.order, source_name);
      spec.filter.window.window_frames = Get<int>(f, "window_frames", spec.filter.window.window_frames, source_name);
      if (f.contains("alignment"))
        spec.filter.window.alignment = signal::WindowAlignmentFromString(Get<std::string>(f, "alignment", "", source_name));
      spec.filter.one_euro.min_cutoff_hz = Get<double>(f, "min_cutoff_hz", spec.filter.one_euro.min_cutoff_hz, source_name);
      spec.filter.one_euro.beta = Get<double>(f, "beta", spec.filter.one_euro.beta, source_name);
    }
    if (j.contains("dtw")) spec.band_fraction = Get<double>(j["dtw"], "band_fraction", spec.band_fraction, source_name);
    if (j.contains("offset")) spec.offset = OffsetModeFromString(Get<std::string>(j, "offset", "", source_name));
    if (j.contains("template")) {
      const auto& t = j["template"];
      auto& b = spec.template_build;
      if (t.contains("method")) b.method = TemplateMethodFromString(Get<std::string>(t, "method", "", source_name));
      b.iterations = Get<int>(t, "iterations", b.iterations, source_name);
      b.blend_template_weight = Get<double>(t, "blend_template_weight", b.blend_template_weight, source_name);
      b.outlier_mad_factor = Get<double>(t, "outlier_mad_factor", b.outlier_mad_factor, source_name);
      b.min_band_deg = Get<double>(t, "min_band_deg", b.min_band_deg, source_name);
    }
    if (j.contains("threshold")) {
      const auto& t = j["threshold"];
      if (t.contains("method")) spec.threshold.method = ThresholdMethodFromString(Get<std::string>(t, "method", "", source_name));
      spec.threshold.correct_sigma = Get<double>(t, "correct_sigma", spec.threshold.correct_sigma, source_name);
    }
    if (j.contains("classifier")) {
      const auto& c = j["classifier"];
      spec.classifier.max_features = Get<int>(c, "max_features", spec.classifier.max_features, source_name);
      spec.classifier.l2 = Get<double>(c, "l2", spec.classifier.l2, source_name);
      spec.classifier.select_by_inner_cv = Get<bool>(c, "select_by_inner_cv", spec.classifier.select_by_inner_cv, source_name);
      spec.classifier.max_features_grid = Get<std::vector<int>>(c, "max_features_grid", spec.classifier.max_features_grid, source_name);
      spec.classifier.l2_grid = Get<std::vector<double>>(c, "l2_grid", spec.classifier.l2_grid, source_name);
    }
  } catch (const ParseError&) {
    throw;
  } catch (const Error& e) {
    throw ParseError(source_name, {}, e.what());
  }
  std::string error;
  if (!spec.IsValid(&error)) throw ParseError(source_name, {}, error);
  return spec;
}

ActionSpec LoadActionSpec(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw IoError(fmt::format("cannot open action spec '{}'", path.string()));
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseActionSpecJson(ss.str(), path.string());
}

std::string ActionSpecToJson(const ActionSpec& spec) {
  json j;
  j["format"] = "kinemo.action_spec";
  j["version"] = 1;
  j["id"] = spec.id;
  j["name"] = spec.name;
  j["description"] = spec.description;
  if (!spec.dataset_movement.empty()) j["dataset_movement"] = spec.dataset_movement;
  j["generic"] = spec.generic;
  j["mirror_to_active_side"] = spec.mirror_to_active_side;
  j["angles"] = json::array();
  for (const auto& a : spec.angles) j["angles"].push_back({{"name", a.name}, {"weight", a.weight}});
  json f;
  f["kind"] = std::string(signal::ToString(spec.filter.kind));
  f["cutoff_hz"] = spec.filter.butterworth.cutoff_hz;
  f["order"] = spec.filter.butterworth.order;
  f["window_frames"] = spec.filter.window.window_frames;
  f["alignment"] = std::string(signal::ToString(spec.filter.window.alignment));
  f["min_cutoff_hz"] = spec.filter.one_euro.min_cutoff_hz;
  f["beta"] = spec.filter.one_euro.beta;
  j["filter"] = f;
  j["rate_hz"] = spec.rate_hz;
  j["dtw"] = {{"band_fraction", spec.band_fraction}};
  j["offset"] = std::string(ToString(spec.offset));
  j["template"] = {{"method", std::string(ToString(spec.template_build.method))},
                   {"iterations", spec.template_build.iterations},
                   {"blend_template_weight", spec.template_build.blend_template_weight},
                   {"outlier_mad_factor", spec.template_build.outlier_mad_factor},
                   {"min_band_deg", spec.template_build.min_band_deg}};
  j["threshold"] = {{"method", std::string(ToString(spec.threshold.method))},
                    {"correct_sigma", spec.threshold.correct_sigma}};
  j["classifier"] = {{"max_features", spec.classifier.max_features},
                     {"l2", spec.classifier.l2},
                     {"select_by_inner_cv", spec.classifier.select_by_inner_cv},
                     {"max_features_grid", spec.classifier.max_features_grid},
                     {"l2_grid", spec.classifier.l2_grid}};
  return j.dump(2);
}

}  // namespace kinemo::eval
