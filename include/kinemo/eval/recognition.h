// Recognition: which action of a template library a recording is (nearest template),
// with a rejection option ("none of these").
#pragma once

#include <array>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kinemo/core/motion.h"
#include "kinemo/dtw/search.h"
#include "kinemo/eval/template.h"

namespace kinemo::eval {

// Distance of a prepared recording (the template's angles) to a template: the
// path-normalised DTW distance D/K (paper eq. 13 style) of the dependent warping over all
// the template's angles, each in units of its typical tolerance band and divided by
// sqrt(number of angles), so templates with different angle sets are comparable (an RMS
// z-score per angle).
double RecognitionDistance(const MotionTemplate& t, const PreparedSeries& series);

struct RecognitionOptions {
  // Reject ("none of these") when the nearest template's distance exceeds its
  // recognition_threshold times this factor. <= 0 disables rejection.
  double rejection_factor = 1.0;
  bool IsValid(std::string* error) const;
};

struct RecognitionCandidate {
  int template_index = -1;
  std::string action;  // the template's spec id
  double distance = 0;
  double threshold = 0;
  bool abandoned = false;  // early-abandoned: provably farther than the best
};

struct RecognitionResult {
  int best = -1;        // index into the library, -1 = rejected (none of these)
  std::string action;   // "" when rejected
  double distance = 0;  // of the nearest template
  std::vector<RecognitionCandidate> candidates;  // nearest first
  int dtw_abandoned = 0;  // templates pruned by early abandoning
};

// Nearest template by RecognitionDistance. Templates are tried shortest length gap first
// and DTW is abandoned as soon as it provably exceeds the best so far (dtw::DtwOptions::
// abandon_above with the bound D/K >= D/(n+m-1)); the answer equals brute force.
// Throws InvalidArgument for an empty library.
RecognitionResult Recognize(const std::vector<MotionTemplate>& library, const Motion& motion,
                            const RecognitionOptions& options = {});

// ---------------------------------------------------------------------------------------
// Exemplar recognition: the nearest *recording* over every labelled training recording
// (1-nearest-neighbour), with the dtw module's exact lower-bound search
// (dtw::TemplateLibrary: LB_Kim, LB_Keogh, early abandoning).
//
// Why, beside Recognize(): one template per action compares each action on its own angle
// list, with its own offset removal and tolerance bands, so distances of different
// templates are not on one scale, and an averaged template lies between performers. On
// UI-PRMD (../shared/data/BASELINES.md) 1-NN over all training recordings recognised
// 0.93-0.97 against 0.81-0.84 for one template per movement. Here every exemplar and query
// is described by the same angles, resampled to a common length (so the DTW sums D of
// different exemplars are comparable and the search can rank by D), each angle divided by
// its pooled standard deviation over the exemplars (training statistics only). No offset
// is removed: absolute posture (e.g. the plane an arm is raised in) is what tells
// similar movements apart.
struct ExemplarOptions {
  // Shared angle list; empty = every catalogue angle (AngleCatalogueNames()).
  std::vector<std::string> angles;
  // Every series is resampled (linear) to this many frames. 64 keeps a 1-5 s repetition's
  // shape at 30 Hz (UI-PRMD repetitions are 28-179 frames) and makes search ~4x cheaper.
  int resampled_frames = 64;
  // Sakoe-Chiba band as a fraction of the length (the action specs' default, 0.25).
  double band_fraction = 0.25;
  // Angle scale floor (deg): an angle that barely moves in any exemplar is not blown up
  // into noise. 1 deg is below Kinect's joint-angle noise.
  double min_scale_deg = 1.0;
  // Rejection ("none of these"): when true, the constructor calibrates per label a
  // distance threshold from the exemplars themselves: for each exemplar, the distance to
  // its nearest exemplar of the same label and another group (leave-one-group-out), then
  // median + 3 robust sd (1.4826 MAD) of those, the rule of
  // MotionTemplate::recognition_threshold. Costs one DTW per pair of same-label
  // exemplars, so it is off by default (the LOSO experiment has no use for it).
  bool calibrate_rejection = false;
  // With calibration: reject when the nearest distance exceeds its label's threshold
  // times this. <= 0 disables rejection.
  double rejection_factor = 1.0;
  bool IsValid(std::string* error) const;
};

struct LabelledRecording {
  std::string label;  // e.g. the action id
  const Motion* motion = nullptr;
  // Recordings of one group (e.g. one person) are not compared with each other when the
  // rejection threshold is calibrated: a new person is farther from the exemplars than a
  // person's own second repetition. Empty = a group of its own.
  std::string group;
  // A one-sided movement (its spec's ActionSpec::mirror_to_active_side): the exemplar is
  // kept with its active side on the right (PrepareSeries' mirroring), and a query is
  // turned the same way before it is compared with such exemplars, so a left-arm execution
  // is matched with right-arm ones of the same movement rather than with left-arm ones of
  // another (UI-PRMD: 36 of s10's left-arm m07 recordings were recognised as m10).
  bool mirror_to_active_side = false;
};

struct ExemplarMatch {
  int best = -1;            // exemplar index of the nearest, also when rejected
  std::string label;        // its label; "" when rejected
  std::string nearest_label;  // the nearest exemplar's label, also when rejected
  double distance = 0;      // DTW distance D over the scaled, resampled angles
  // The nearest label's calibrated threshold (+inf without calibration or when the label
  // has too few exemplars of different groups to calibrate) and the verdict.
  double threshold = std::numeric_limits<double>::infinity();
  bool rejected = false;
  dtw::SearchSummary search;  // how much the lower bounds pruned
};

class ExemplarRecognizer {
 public:
  // Prepares every exemplar (angles, default filter, resampling) and the angle scales.
  // Throws InvalidArgument with no exemplars, invalid options or a null motion.
  ExemplarRecognizer(const std::vector<LabelledRecording>& exemplars, const ExemplarOptions& options = {});

  ExemplarMatch Recognize(const Motion& motion) const;
  int size() const { return static_cast<int>(labels_.size()); }
  // The calibrated rejection threshold of `label` (+inf when not calibrated).
  double Threshold(const std::string& label) const;
  const std::vector<std::string>& angles() const { return angles_; }

  // The scaled, resampled series of `motion` as the search compares it with two-sided
  // exemplars, or (`to_active_side`) with one-sided ones (for tests).
  Eigen::MatrixXd Describe(const Motion& motion, bool to_active_side = false) const;

 private:
  Eigen::MatrixXd Unscaled(const Motion& motion, bool to_active_side) const;
  dtw::DtwOptions DtwSettings() const;
  void CalibrateRejection(const std::vector<LabelledRecording>& exemplars, const std::vector<Eigen::MatrixXd>& series);

  ExemplarOptions options_;
  std::vector<std::string> angles_;
  std::vector<std::string> labels_;
  std::map<std::string, double> thresholds_;  // calibrate_rejection
  Eigen::RowVectorXd inverse_scale_;
  // Two-sided exemplars as recorded ([0]) and one-sided ones turned to their active side
  // ([1]); null when there are none. `members_[k]` maps library k's index to the exemplar's.
  std::array<std::unique_ptr<const dtw::TemplateLibrary>, 2> libraries_;  // hold a mutex: not movable
  std::array<std::vector<int>, 2> members_;
};

}  // namespace kinemo::eval
