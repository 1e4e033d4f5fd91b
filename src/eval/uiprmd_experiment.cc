#include "kinemo/eval/uiprmd_experiment.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <regex>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/recognition.h"
#include "kinemo/eval/repetitions.h"
#include "kinemo/eval/template.h"
#include "kinemo/io/motion_io.h"
#include "internal.h"

namespace kinemo::eval {
namespace {

namespace fs = std::filesystem;

struct Recording {
  std::string movement, subject, repetition;
  bool correct = true;
  fs::path path;
  Motion motion;
};

double Ratio(int a, int b) { return b > 0 ? static_cast<double>(a) / b : 0.0; }

std::vector<Recording> ListRecordings(const fs::path& root, const std::set<std::string>& wanted) {
  static const std::regex kName(R"((m\d+)_(s\d+)_(e\d+)_positions(_inc)?\.txt(\.gz)?)");
  std::vector<Recording> out;
  for (const auto& [dir, correct] : {std::pair{"Segmented_Movements", true}, std::pair{"Incorrect_Segmented_Movements", false}}) {
    const fs::path p = root / dir / "Kinect" / "Positions";
    if (!fs::is_directory(p)) continue;
    for (const auto& entry : fs::directory_iterator(p)) {
      std::smatch m;
      const std::string name = entry.path().filename().string();
      if (!std::regex_match(name, m, kName)) continue;
      if (m[4].matched == correct) continue;  // an _inc file in the correct folder or vice versa
      if (!wanted.empty() && !wanted.count(m[1])) continue;
      Recording r;
      r.movement = m[1];
      r.subject = m[2];
      r.repetition = m[3];
      r.correct = correct;
      r.path = entry.path();
      out.push_back(std::move(r));
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return std::tie(a.movement, a.subject, a.correct, a.repetition) < std::tie(b.movement, b.subject, b.correct, b.repetition);
  });
  return out;
}

std::map<std::string, ActionSpec> LoadSpecsByMovement(const fs::path& dir) {
  std::map<std::string, ActionSpec> specs;
  if (dir.empty() || !fs::is_directory(dir)) return specs;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    ActionSpec s = LoadActionSpec(entry.path());
    if (!s.dataset_movement.empty()) specs[s.dataset_movement] = s;
  }
  return specs;
}

void Count(BinaryCounts* c, bool truly_correct, bool judged_standard) {
  if (truly_correct)
    (judged_standard ? c->true_negative : c->false_positive)++;
  else
    (judged_standard ? c->false_negative : c->true_positive)++;
}

}  // namespace

bool UiPrmdExperimentOptions::IsValid(std::string* error) const {
  if (data_dir.empty()) {
    if (error) *error = "no data directory given";
    return false;
  }
  return true;
}

double BinaryCounts::accuracy() const { return Ratio(true_positive + true_negative, total()); }
double BinaryCounts::sensitivity() const { return Ratio(true_positive, true_positive + false_negative); }
double BinaryCounts::specificity() const { return Ratio(true_negative, true_negative + false_positive); }
double RecognitionExperimentResult::accuracy() const {
  return confusion.size() ? Ratio(confusion.trace(), confusion.sum()) : 0.0;
}
double RecognitionExperimentResult::correct_only_accuracy() const { return Ratio(correct_only_hits, correct_only_total); }

UiPrmdExperimentResult RunUiPrmdExperiment(const UiPrmdExperimentOptions& options, const ProgressCallback& progress) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("experiment uiprmd: " + error);
  auto say = [&](const std::string& m) {
    if (progress) progress(m);
  };
  std::set<std::string> wanted(options.movements.begin(), options.movements.end());
  std::vector<Recording> recordings = ListRecordings(options.data_dir, wanted);
  if (recordings.empty())
    throw IoError(fmt::format("'{}' has no UI-PRMD Kinect recordings (expected Segmented_Movements/Kinect/Positions/"
                              "mXX_sYY_eZZ_positions.txt.gz)",
                              options.data_dir.string()));
  std::set<std::string> found;
  for (const auto& r : recordings) found.insert(r.movement);
  for (const auto& m : wanted)
    if (!found.count(m)) throw IoError(fmt::format("movement '{}' not found in '{}'", m, options.data_dir.string()));
  say(fmt::format("reading {} recordings", recordings.size()));
  for (auto& r : recordings) {
    r.motion = io::ReadMotion(r.path);
    if (options.preprocess) r.motion = options.preprocess(r.motion);
  }
  const auto specs = LoadSpecsByMovement(options.actions_dir);

  UiPrmdExperimentResult result;
  // fold templates per movement and test subject, for recognition
  std::map<std::string, std::map<std::string, MotionTemplate>> fold_templates;
  // per movement, whether its spec mirrors recordings to the active side (for exemplars)
  std::map<std::string, bool> one_sided;
  std::vector<std::string> movements(found.begin(), found.end());
  for (const auto& movement : movements) {
    MovementResult mr;
    mr.movement = movement;
    auto it = specs.find(movement);
    const bool generic = options.force_generic || it == specs.end();
    ActionSpec spec = generic ? ActionSpec::Generic() : it->second;
    if (options.adjust_spec) options.adjust_spec(&spec);
    mr.spec_id = spec.id;
    mr.generic = generic;
    one_sided[movement] = spec.mirror_to_active_side;
    std::vector<std::string> angles;
    for (const auto& a : spec.angles) angles.push_back(a.name);
    std::vector<const Recording*> mine;
    for (const auto& r : recordings)
      if (r.movement == movement) mine.push_back(&r);
    std::vector<TrainingRecording> prepared;
    std::set<std::string> subjects;
    for (const auto* r : mine) {
      prepared.push_back({PrepareSeries(r->motion, spec, angles), r->correct, r->subject, r->repetition, r->path.string()});
      subjects.insert(r->subject);
      (r->correct ? mr.correct_recordings : mr.incorrect_recordings)++;
    }
    mr.subjects = static_cast<int>(subjects.size());
    say(fmt::format("{}: spec {}{}, {} subjects, {} correct + {} incorrect", movement, spec.id, generic ? " (generic)" : "",
                    mr.subjects, mr.correct_recordings, mr.incorrect_recordings));
    double eval_ms = 0, build_s = 0;
    int evaluations = 0;
    for (const auto& test : subjects) {
      std::vector<TrainingRecording> train;
      for (const auto& p : prepared)
        if (p.subject != test) train.push_back(p);
      const auto b0 = std::chrono::steady_clock::now();
      const MotionTemplate t = BuildTemplate(train, spec);
      build_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - b0).count();
      if (mr.selected_features_first_fold.empty()) mr.selected_features_first_fold = t.model.feature_names;
      // Cross-subject: every recording of the test subject, from its parsed motion.
      for (size_t k = 0; k < mine.size(); ++k) {
        if (mine[k]->subject != test) continue;
        const auto e0 = std::chrono::steady_clock::now();
        const Evaluation e = Evaluate(t, mine[k]->motion);
        eval_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - e0).count();
        ++evaluations;
        Count(&mr.cross_subject, mine[k]->correct, e.standard);
        mr.cross_subject_decisions.push_back({mine[k]->subject, mine[k]->repetition, mine[k]->correct, e.score - e.threshold});
      }
      // Personal reference: first half of the subject's correct repetitions as reference.
      if (options.personal && !t.personal_model.empty()) {
        std::vector<const TrainingRecording*> correct, rest;
        for (const auto& p : prepared)
          if (p.subject == test) (p.correct ? correct : rest).push_back(&p);
        std::sort(correct.begin(), correct.end(), [](auto* a, auto* b) { return a->repetition < b->repetition; });
        const size_t half = correct.size() / 2;
        std::vector<PreparedSeries> reference;
        for (size_t k = 0; k < correct.size(); ++k) {
          if (k < half)
            reference.push_back(correct[k]->series);
          else
            rest.push_back(correct[k]);
        }
        if (!reference.empty()) {
          const MotionTemplate personal = Personalize(t, reference, test);
          for (const auto* p : rest) {
            const Evaluation e = EvaluatePrepared(personal, p->series);
            Count(&mr.personal, p->correct, e.standard);
          }
        }
      }
      if (options.repetitions) {
        // The test subject's correct recordings back to back, in repetition order.
        std::vector<const Recording*> reps;
        for (const auto* r : mine)
          if (r->subject == test && r->correct) reps.push_back(r);
        std::sort(reps.begin(), reps.end(), [](auto* a, auto* b) { return a->repetition < b->repetition; });
        if (!reps.empty()) {
          Motion all(reps.front()->motion.layout_ptr(), reps.front()->motion.rate_hz());
          for (const auto* r : reps)
            for (int f = 0; f < r->motion.num_frames(); ++f)
              all.AppendFrame(r->motion.frame(f), r->motion.frame_confidences(f));
          const int truth = static_cast<int>(reps.size());
          for (auto [method, stats] : {std::pair{RepetitionMethod::kCycles, &mr.reps_cycles},
                                       std::pair{RepetitionMethod::kSubsequenceDtw, &mr.reps_subsequence}}) {
            RepetitionOptions ro;
            ro.method = method;
            const int counted = SegmentRepetitions(t, all, ro).count();
            ++stats->trials;
            stats->exact += counted == truth;
            stats->truth_total += truth;
            stats->counted_total += counted;
            stats->abs_error_sum += std::abs(counted - truth);
          }
        }
      }
      fold_templates[movement][test] = t;
    }
    mr.mean_evaluation_ms = evaluations ? eval_ms / evaluations : 0.0;
    mr.build_s = build_s;
    say(fmt::format("{}: cross-subject accuracy {:.3f} (balanced {:.3f}), personal {:.3f}", movement,
                    mr.cross_subject.accuracy(), mr.cross_subject.balanced_accuracy(), mr.personal.accuracy()));
    result.movements.push_back(std::move(mr));
  }

  if (options.recognition && movements.size() >= 2) {
    std::set<std::string> subjects;
    for (const auto& r : recordings) subjects.insert(r.subject);
    const auto start = [&](RecognitionExperimentResult* rec, const std::string& method) {
      rec->method = method;
      rec->labels = movements;
      const int nm = static_cast<int>(movements.size());
      rec->confusion = Eigen::MatrixXi::Zero(nm, nm);
    };
    const auto count = [&](RecognitionExperimentResult* rec, const Recording& r, int predicted) {
      const auto truth = std::find(movements.begin(), movements.end(), r.movement) - movements.begin();
      rec->confusion(truth, predicted)++;
      if (r.correct) {
        ++rec->correct_only_total;
        rec->correct_only_hits += predicted == truth;
      }
    };
    auto& rec = result.recognition;
    start(&rec, "nearest fold template (one per movement), no rejection");
    auto& ex = result.exemplar_recognition;
    start(&ex, "1-nearest-neighbour over every training subject's correct recordings (exemplar recognition; exemplars and queries of one-sided movements turned to their active side), no rejection");
    const int nm = static_cast<int>(movements.size());
    for (const auto& s : subjects) {
      std::vector<MotionTemplate> library;
      std::vector<int> label_of;
      for (int k = 0; k < nm; ++k) {
        auto f = fold_templates[movements[k]].find(s);
        if (f == fold_templates[movements[k]].end()) continue;
        library.push_back(f->second);
        label_of.push_back(k);
      }
      if (library.size() < 2) continue;
      // Exemplars: the training subjects' correct recordings, labelled by movement.
      std::vector<LabelledRecording> exemplars;
      for (const auto& r : recordings)
        if (r.subject != s && r.correct) exemplars.push_back({r.movement, &r.motion, r.subject, one_sided[r.movement]});
      const ExemplarRecognizer exemplar(exemplars);
      RecognitionOptions ro;
      ro.rejection_factor = 0;  // forced choice, as the paper's recognition rate
      for (const auto& r : recordings) {
        if (r.subject != s) continue;
        const RecognitionResult rr = Recognize(library, r.motion, ro);
        count(&rec, r, label_of[rr.best]);
        const ExemplarMatch em = exemplar.Recognize(r.motion);
        count(&ex, r, static_cast<int>(std::find(movements.begin(), movements.end(), em.label) - movements.begin()));
      }
    }
    say(fmt::format("recognition, nearest template: {:.3f} (correct recordings only {:.3f})", rec.accuracy(),
                    rec.correct_only_accuracy()));
    say(fmt::format("recognition, exemplars (1-NN): {:.3f} (correct recordings only {:.3f})", ex.accuracy(),
                    ex.correct_only_accuracy()));
  }
  return result;
}

namespace {

// Best accuracy of "not standard iff margin > c" over every c (the cut between two sorted
// margins, or below / above all).
double BestThresholdAccuracy(std::vector<const ScoredDecision*> d) {
  if (d.empty()) return 0;
  std::sort(d.begin(), d.end(), [](auto* a, auto* b) { return a->margin < b->margin; });
  // Cut below everything: all judged "not standard" -> the incorrect ones are right.
  int right = 0;
  for (auto* x : d) right += !x->correct;
  int best = right;
  for (size_t k = 0; k < d.size(); ++k) {
    // Moving the cut above d[k]: it becomes "standard".
    right += d[k]->correct ? 1 : -1;
    if (k + 1 < d.size() && d[k + 1]->margin == d[k]->margin) continue;  // ties move together
    best = std::max(best, right);
  }
  return static_cast<double>(best) / d.size();
}

}  // namespace

OracleBounds ComputeOracleBounds(const std::vector<ScoredDecision>& decisions) {
  OracleBounds b;
  std::vector<const ScoredDecision*> all;
  std::map<std::string, std::vector<const ScoredDecision*>> by_subject;
  for (const auto& d : decisions) {
    all.push_back(&d);
    by_subject[d.subject].push_back(&d);
  }
  b.pooled_threshold_accuracy = BestThresholdAccuracy(all);
  double right = 0;
  for (const auto& [subject, d] : by_subject) right += BestThresholdAccuracy(d) * d.size();
  b.per_subject_threshold_accuracy = decisions.empty() ? 0 : right / decisions.size();
  std::vector<double> scores;
  std::vector<bool> positive;
  for (const auto& d : decisions) {
    scores.push_back(d.margin);
    positive.push_back(!d.correct);
  }
  b.auc = decisions.empty() ? 0 : internal::Auc(scores, positive);
  return b;
}

std::string UiPrmdResultsMarkdown(const UiPrmdExperimentResult& r) {
  std::string md;
  md += "# Evaluation results: UI-PRMD verdicts and recognition\n\n";
  md += "Generated by `" + r.command + "` (do not edit by hand).\n\n";
  md += "Protocol: leave-one-subject-out. Per fold the template is built from the training subjects' correct "
        "recordings; the score model (which components enter eq. 13, their weights W and the threshold omega) is "
        "calibrated on the training subjects only. Positive class = incorrect execution: sensitivity = incorrect "
        "executions caught, specificity = correct executions accepted. Classes are balanced in the cross-subject "
        "protocol (10 + 10 per subject), so accuracy and balanced accuracy coincide there.\n\n";
  md += "## Cross-subject verdicts\n\n";
  md += "| movement | spec | decisions | accuracy | balanced | sensitivity | specificity | eval ms |\n|---|---|---|---|---|---|---|---|\n";
  double sum = 0;
  for (const auto& m : r.movements) {
    md += fmt::format("| {} | {}{} | {} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {:.2f} |\n", m.movement, m.spec_id,
                      m.generic ? " (generic, unseen)" : "", m.cross_subject.total(), m.cross_subject.accuracy(),
                      m.cross_subject.balanced_accuracy(), m.cross_subject.sensitivity(), m.cross_subject.specificity(),
                      m.mean_evaluation_ms);
    sum += m.cross_subject.accuracy();
  }
  if (!r.movements.empty()) md += fmt::format("| **mean** | | | **{:.3f}** | | | | |\n", sum / r.movements.size());
  md += "\n## What the data supports: oracle bounds (chosen on the test folds; evidence, not results)\n\n";
  md += "The cross-subject decisions above as margins (score - the fold's threshold). *Pooled oracle*: the best "
        "accuracy of one offset to every fold's threshold, chosen on the test folds themselves; *per-subject "
        "oracle*: one offset per test subject, chosen on that subject's own labels (the most any per-person "
        "threshold could do with these scores); AUC of the pooled margins. A target above the per-subject oracle "
        "cannot be reached by thresholding these scores at all.\n\n";
  md += "| movement | LOSO accuracy | pooled oracle | per-subject oracle | AUC | worst misjudged (margin) |\n|---|---|---|---|---|---|\n";
  for (const auto& m : r.movements) {
    const OracleBounds b = ComputeOracleBounds(m.cross_subject_decisions);
    std::vector<ScoredDecision> wrong;
    for (const auto& d : m.cross_subject_decisions)
      if ((d.margin > 0) == d.correct) wrong.push_back(d);
    std::sort(wrong.begin(), wrong.end(), [](const auto& a, const auto& b) { return std::abs(a.margin) > std::abs(b.margin); });
    std::string worst;
    for (size_t k = 0; k < std::min<size_t>(3, wrong.size()); ++k)
      worst += fmt::format("{}{} {}{} ({:+.2f})", k ? ", " : "", wrong[k].subject, wrong[k].repetition,
                           wrong[k].correct ? "" : " inc", wrong[k].margin);
    md += fmt::format("| {} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {} |\n", m.movement, m.cross_subject.accuracy(),
                      b.pooled_threshold_accuracy, b.per_subject_threshold_accuracy, b.auc, worst);
  }
  md += "\n## Personal reference protocol (a different protocol)\n\n";
  md += "Each test subject's first half of correct repetitions (by repetition id) is the supervised personal "
        "reference; the population template of the fold is personalised with it, and the subject's remaining "
        "correct and all incorrect repetitions are judged (so classes are 5 : 10 per subject; see balanced).\n\n";
  md += "| movement | decisions | accuracy | balanced | sensitivity | specificity |\n|---|---|---|---|---|---|\n";
  for (const auto& m : r.movements)
    md += fmt::format("| {} | {} | {:.3f} | {:.3f} | {:.3f} | {:.3f} |\n", m.movement, m.personal.total(),
                      m.personal.accuracy(), m.personal.balanced_accuracy(), m.personal.sensitivity(),
                      m.personal.specificity());
  bool any_reps = false;
  for (const auto& m : r.movements) any_reps = any_reps || m.reps_cycles.trials > 0;
  if (any_reps) {
    md += "\n## Repetition counting (concatenated real recordings)\n\n";
    md += "Per fold, the test subject's correct recordings of the movement are concatenated in repetition order "
          "(ground truth = how many were concatenated) and counted against the fold template: `cycles` = the "
          "main angle's hysteresis cycles, `subsequence_dtw` = k best non-overlapping subsequence-DTW matches of "
          "the template below its threshold (`kinemo reps --method`).\n\n";
    md += "| movement | method | trials | exact count | mean abs error | counted / true |\n|---|---|---|---|---|---|\n";
    for (const auto& m : r.movements)
      for (const auto& [name, st] : {std::pair{"cycles", &m.reps_cycles}, std::pair{"subsequence_dtw", &m.reps_subsequence}})
        md += fmt::format("| {} | {} | {} | {:.2f} | {:.2f} | {} / {} |\n", m.movement, name, st->trials,
                          st->exact_rate(), st->mean_abs_error(), st->counted_total, st->truth_total);
  }
  for (const auto* rec : {&r.recognition, &r.exemplar_recognition}) {
    if (rec->labels.empty()) continue;
    md += fmt::format("\n## Recognition ({}-way): {}\n\n", rec->labels.size(), rec->method);
    md += fmt::format("All recordings (correct and incorrect executions): **{:.3f}**; correct recordings only: "
                      "**{:.3f}** ({} recordings).\n\n",
                      rec->accuracy(), rec->correct_only_accuracy(), rec->correct_only_total);
    md += "| true \\ recognised |";
    for (const auto& l : rec->labels) md += " " + l + " |";
    md += "\n|---|";
    for (size_t k = 0; k < rec->labels.size(); ++k) md += "---|";
    md += "\n";
    for (size_t i = 0; i < rec->labels.size(); ++i) {
      md += "| " + rec->labels[i] + " |";
      for (size_t j = 0; j < rec->labels.size(); ++j) md += fmt::format(" {} |", rec->confusion(i, j));
      md += "\n";
    }
  }
  md += "\n## Score components selected in the first fold\n\n";
  for (const auto& m : r.movements) {
    md += "- " + m.movement + ":";
    for (const auto& f : m.selected_features_first_fold) md += " `" + f + "`";
    md += "\n";
  }
  md += "\n## For comparison\n\n";
  md += "- The paper (METHOD.md section 3, its own data, protocol not stated): lateral raise 96.58% (abstract: "
        "99.23%), shoulder press 97.81%, Arnold press 98.01%, squat 99.35%.\n";
  md += "- Plain DTW baselines on this data (`../shared/data/BASELINES.md`, LOSO): 0.641-0.734 mean cross-subject; "
        "personal reference 0.945; recognition 0.81-0.84 (nearest template), 0.93-0.97 (1-NN).\n";
  return md;
}

std::string UiPrmdResultsJson(const UiPrmdExperimentResult& r) {
  using nlohmann::json;
  auto counts = [](const BinaryCounts& c) {
    return json{{"tp", c.true_positive}, {"fn", c.false_negative}, {"tn", c.true_negative}, {"fp", c.false_positive},
                {"accuracy", c.accuracy()}, {"balanced_accuracy", c.balanced_accuracy()},
                {"sensitivity", c.sensitivity()}, {"specificity", c.specificity()}};
  };
  auto reps = [](const RepetitionCountStats& s) {
    return json{{"trials", s.trials}, {"exact", s.exact}, {"truth_total", s.truth_total},
                {"counted_total", s.counted_total}, {"mean_abs_error", s.mean_abs_error()}};
  };
  json j;
  j["command"] = r.command;
  j["movements"] = json::array();
  for (const auto& m : r.movements)
    j["movements"].push_back({{"movement", m.movement}, {"spec", m.spec_id}, {"generic", m.generic},
                              {"subjects", m.subjects}, {"correct", m.correct_recordings},
                              {"incorrect", m.incorrect_recordings}, {"cross_subject", counts(m.cross_subject)},
                              {"oracle_bounds", [&] {
                                 const OracleBounds b = ComputeOracleBounds(m.cross_subject_decisions);
                                 return nlohmann::json{{"pooled_threshold_accuracy", b.pooled_threshold_accuracy},
                                                       {"per_subject_threshold_accuracy", b.per_subject_threshold_accuracy},
                                                       {"auc", b.auc}};
                               }()},
                              {"personal", counts(m.personal)}, {"mean_evaluation_ms", m.mean_evaluation_ms},
                              {"build_s", m.build_s}, {"selected_features_first_fold", m.selected_features_first_fold},
                              {"repetitions", {{"cycles", reps(m.reps_cycles)}, {"subsequence_dtw", reps(m.reps_subsequence)}}}});
  const auto recognition_json = [](const RecognitionExperimentResult& rec) {
    json conf = json::array();
    for (int i = 0; i < rec.confusion.rows(); ++i) {
      json row = json::array();
      for (int k = 0; k < rec.confusion.cols(); ++k) row.push_back(rec.confusion(i, k));
      conf.push_back(row);
    }
    return json{{"method", rec.method}, {"labels", rec.labels}, {"confusion", conf}, {"accuracy", rec.accuracy()},
                {"correct_only_accuracy", rec.correct_only_accuracy()}};
  };
  if (!r.recognition.labels.empty()) j["recognition"] = recognition_json(r.recognition);
  if (!r.exemplar_recognition.labels.empty()) j["exemplar_recognition"] = recognition_json(r.exemplar_recognition);
  return j.dump(2);
}

}  // namespace kinemo::eval
