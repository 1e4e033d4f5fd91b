// Action specs: what to measure for one exercise, as a data file (actions/*.json).
//
//   {
//     "format": "kinemo.action_spec", "version": 1,
//     "id": "uiprmd_m07_shoulder_abduction", "name": "standing shoulder abduction",
//     "description": "...", "dataset_movement": "m07",
//     "angles": [ {"name": "left_shoulder_abduction", "weight": 1.0}, ... ],
//     "filter": {"kind": "butterworth", "cutoff_hz": 3.0, "order": 2},
//     "rate_hz": 30,
//     "dtw": {"band_fraction": 0.25},
//     "template": {"method": "dba", "iterations": 5, "outlier_mad_factor": 3.0},
//     "threshold": {"method": "separation"},
//     "classifier": {"max_features": 16, "l2": 1.0}
//   }
//
// Every field but "id" and "angles" has a default (below). `ActionSpec::Generic()` is the
// spec used when no spec exists: every catalogue angle is a candidate and the template
// build selects the ones that separate (or are consistent on) the training recordings.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "kinemo/signal/filters.h"

namespace kinemo::eval {

struct WeightedAngle {
  std::string name;     // a catalogue angle (features.h) or "angle:a,b,c"
  double weight = 1.0;  // W_j of paper eq. 13, >= 0
};

// How the eq. 13 threshold omega is set when a template is built.
enum class ThresholdMethod {
  // From the scores of correct training recordings only: omega = mean + k * std of their
  // leave-one-out scores (k = ThresholdOptions::correct_sigma). Use when no incorrect
  // recordings exist (the paper's setting).
  kCorrectDistribution,
  // Learned from labelled correct AND incorrect training recordings: features selected by
  // how well they separate on the training subjects, weights W by L2 logistic regression,
  // omega at the class boundary. Falls back to kCorrectDistribution without incorrect data.
  kSeparation,
};
std::string_view ToString(ThresholdMethod method);
ThresholdMethod ThresholdMethodFromString(std::string_view name);  // throws InvalidArgument

enum class TemplateMethod {
  kBlend,  // the paper's: first (medoid) as initial, 0.8/0.2 along the warping path
  kDba,    // DTW Barycenter Averaging (Petitjean et al. 2011)
};
std::string_view ToString(TemplateMethod method);
TemplateMethod TemplateMethodFromString(std::string_view name);

// How to remove a performer's static posture offset before comparing with the template.
enum class OffsetMode {
  kNone,         // compare raw angles
  kInitialPose,  // subtract the recording's starting pose, add the template's (both
                 // start at rest in a repetition), so a constant per-subject bias drops out
};
std::string_view ToString(OffsetMode mode);
OffsetMode OffsetModeFromString(std::string_view name);

struct TemplateBuildSettings {
  TemplateMethod method = TemplateMethod::kDba;
  // DBA iterations / blend passes over the recordings. Petitjean et al. report DBA
  // converging within ~10 iterations; 5 is where the change per iteration here drops
  // below 0.1 deg.
  int iterations = 5;
  // The paper's blend weights (METHOD.md step 6): new template = 0.8 old + 0.2 new.
  double blend_template_weight = 0.8;
  // Outlier rejection (METHOD.md step 6 "above a preset threshold it is discarded"): a
  // recording whose normalised DTW distance to the initial template exceeds
  // median + factor * MAD of all those distances is discarded. 3 MAD ~ 2 sigma for
  // Gaussian data (MAD * 1.4826 = sigma).
  double outlier_mad_factor = 3.0;
  // Lower bound of the per-frame tolerance band (degrees): Kinect joint angles jitter by
  // a few degrees even on a still person, so a narrower band would flag noise.
  double min_band_deg = 3.0;
};

struct ThresholdOptions {
  ThresholdMethod method = ThresholdMethod::kSeparation;
  // kCorrectDistribution: omega = mean + correct_sigma * std of correct training scores.
  // 2 sigma accepts ~97.7% of correct executions under a Gaussian score model.
  double correct_sigma = 2.0;
};

struct ClassifierOptions {
  // At most this many features (of the per-angle components) enter the weighted score,
  // chosen by their separation (AUC) on training subjects.
  int max_features = 16;
  // L2 penalty of the logistic regression on standardised features.
  double l2 = 1.0;
  // Choose max_features and l2 by an inner leave-one-subject-out over the training
  // subjects (from the grids below) instead of using the fixed values above. Needs >= 3
  // training subjects; uses only training data.
  bool select_by_inner_cv = false;
  std::vector<int> max_features_grid = {4, 8, 16, 32};
  std::vector<double> l2_grid = {0.1, 1.0, 10.0};
};

struct ActionSpec {
  std::string id;
  std::string name;
  std::string description;
  std::string dataset_movement;  // e.g. "m07" when the spec is for a UI-PRMD movement
  std::vector<WeightedAngle> angles;
  signal::FilterOptions filter;  // default: Butterworth 3 Hz, order 2 (set in Defaults())
  double rate_hz = 30.0;         // angle series are resampled to this rate
  // Sakoe-Chiba band as a fraction of the longer sequence (dtw::DtwOptions::band_fraction).
  double band_fraction = 0.25;
  OffsetMode offset = OffsetMode::kNone;
  TemplateBuildSettings template_build;
  ThresholdOptions threshold;
  ClassifierOptions classifier;
  bool generic = false;  // true for the generic spec (angles are candidates)
  // One-sided movements (one arm raised, one leg leading): performers use either side,
  // and a template of left- and right-sided executions averages two different movements
  // (UI-PRMD m07: s10 raises the left arm in its correct recordings, the others the
  // right). When true, PrepareSeries mirrors every recording whose left-side angles move
  // more than their right-side partners (MirrorAngleName), so every series is "right
  // side active". Off by default: for two-sided movements (squat) the side that moves
  // more is chance, and mirroring would only shuffle left and right. On for UI-PRMD m07
  // and m10.
  bool mirror_to_active_side = false;

  bool IsValid(std::string* error) const;
  // The generic spec: every catalogue angle as a candidate, weight 1.
  static ActionSpec Generic();
};

ActionSpec ParseActionSpecJson(const std::string& json_text, const std::string& source_name);
ActionSpec LoadActionSpec(const std::filesystem::path& path);
std::string ActionSpecToJson(const ActionSpec& spec);

}  // namespace kinemo::eval
