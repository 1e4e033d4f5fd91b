// The reduced `kinemo experiment paper` run end to end on the bundled UI-PRMD sample: the
// outputs exist, have the documented structure, and every accuracy is the one the counts
// (the predictions) give - not a copied number.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"
#include "kinemo/experiment/paper.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Accuracy recomputed from the confusion counts.
void ExpectCountsConsistent(const json& counts) {
  const int tp = counts["true_positive"], fn = counts["false_negative"];
  const int tn = counts["true_negative"], fp = counts["false_positive"];
  const int total = tp + fn + tn + fp;
  ASSERT_GT(total, 0);
  EXPECT_DOUBLE_EQ(counts["accuracy"].get<double>(), static_cast<double>(tp + tn) / total);
  if (tp + fn > 0) {
    EXPECT_DOUBLE_EQ(counts["sensitivity"].get<double>(), static_cast<double>(tp) / (tp + fn));
  }
  if (tn + fp > 0) {
    EXPECT_DOUBLE_EQ(counts["specificity"].get<double>(), static_cast<double>(tn) / (tn + fp));
  }
}

void CheckOutputsAndPlots(const fs::path& out_) {
  for (const char* name : {"RESULTS.md", "report.html", "results.json"}) EXPECT_TRUE(fs::exists(out_ / name)) << name;
  EXPECT_TRUE(fs::exists(out_ / "plots" / "fig7_distance.svg"));
  const std::string html = ReadAll(out_ / "report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos) << "plots must be inline";
  EXPECT_EQ(html.find("src=\"http"), std::string::npos) << "report must be self-contained";
  const std::string md = ReadAll(out_ / "RESULTS.md");
  for (const char* heading : {"2. Accuracy per action", "3. Test time", "4. Distance and angle", "5. Ablation",
                              "6. Beyond the paper"})
    EXPECT_NE(md.find(heading), std::string::npos) << heading;
  EXPECT_NE(md.find("shoulder press | no public recordings here"), std::string::npos);
  EXPECT_NE(md.find("| joint positions relative to the pelvis |"), std::string::npos);
}

void CheckAccuraciesComeFromThePredictions(const fs::path& out_) {
  const json j = json::parse(ReadAll(out_ / "results.json"));
  const json& acc = j["sections"]["accuracy"];
  ASSERT_GE(acc["movements"].size(), 2u);  // bundled sample: m01 and m07
  for (const auto& m : acc["movements"]) {
    ExpectCountsConsistent(m["cross_subject"]);
    // 10 subjects x 2 repetitions x correct/incorrect, every one judged once.
    const auto& c = m["cross_subject"];
    EXPECT_EQ(c["true_positive"].get<int>() + c["false_negative"].get<int>() + c["true_negative"].get<int>() +
                  c["false_positive"].get<int>(),
              40);
  }
  const json& rec = acc["recognition"];
  int trace = 0, total = 0;
  for (std::size_t i = 0; i < rec["confusion"].size(); ++i)
    for (std::size_t k = 0; k < rec["confusion"][i].size(); ++k) {
      total += rec["confusion"][i][k].get<int>();
      if (i == k) trace += rec["confusion"][i][k].get<int>();
    }
  ASSERT_GT(total, 0);
  EXPECT_DOUBLE_EQ(rec["accuracy"].get<double>(), static_cast<double>(trace) / total);
  for (const auto& v : j["sections"]["ablation"]["variants"]) ExpectCountsConsistent(v["verdict"]);
  for (const auto& v : j["sections"]["beyond"]["variants"]) ExpectCountsConsistent(v["verdict"]);
  // Feature sets (angles vs positions): reduced = the spec's angles and pelvis-relative
  // positions, each judging every recording of both movements once (2 x 40).
  const json& features = j["sections"]["beyond"]["feature_sets"];
  ASSERT_EQ(features.size(), 2u);
  for (const auto& v : features) {
    ExpectCountsConsistent(v["verdict"]);
    const auto& c = v["verdict"];
    EXPECT_EQ(c["true_positive"].get<int>() + c["false_negative"].get<int>() + c["true_negative"].get<int>() +
                  c["false_positive"].get<int>(),
              80);
  }
  // Distance/angle: leave-one-subject-out; reduced = 1 held-out subject x 1 correct +
  // 1 incorrect repetition per condition.
  const json& distance = j["sections"]["distance"];
  EXPECT_EQ(distance["protocol"], "leave-one-subject-out");
  ASSERT_EQ(distance["conditions"].size(), 3u);  // 2 m, 3 m at 0 deg; 60 deg at 3 m
  for (const auto& c : distance["conditions"]) {
    EXPECT_EQ(c["decisions"].get<int>(), 2);
    EXPECT_DOUBLE_EQ(c["accuracy"].get<double>(), c["hits"].get<double>() / c["decisions"].get<double>());
  }
}

void CheckTimesAreMeasured(const fs::path& out_) {
  const json j = json::parse(ReadAll(out_ / "results.json"));
  for (const auto& m : j["sections"]["time"]["movements"]) {
    EXPECT_GT(m["median_total_ms"].get<double>(), 0.0);
    EXPECT_GT(m["recordings"].get<int>(), 0);
  }
}

// One reduced run (about 15 s of CPU in release) checked by every part below, in one
// test so that ctest, which runs each test in its own process, pays for it once.
TEST(ReducedPaperRun, WritesConsistentOutputsComputedFromThePredictions) {
  const fs::path out = fs::temp_directory_path() / ("kinemo_paper_test_" + std::to_string(getpid()));
  kinemo::experiment::PaperExperimentOptions o;
  o.data_dir = KINEMO_TEST_DATA_DIR;
  o.actions_dir = KINEMO_ACTIONS_DIR;
  o.reduced = true;
  o.sections = {"accuracy", "time", "distance", "ablation", "beyond"};
  kinemo::experiment::PaperExperimentResult result = kinemo::experiment::RunPaperExperiments(o);
  result.command = "kinemo experiment paper --reduced (test)";
  kinemo::experiment::WritePaperReport(result, out);
  {
    SCOPED_TRACE("outputs and plots");
    CheckOutputsAndPlots(out);
  }
  {
    SCOPED_TRACE("accuracies");
    CheckAccuraciesComeFromThePredictions(out);
  }
  {
    SCOPED_TRACE("times");
    CheckTimesAreMeasured(out);
  }
  std::error_code ec;
  fs::remove_all(out, ec);
}

TEST(PaperExperimentOptions, RejectsUnknownSectionsAndMissingData) {
  kinemo::experiment::PaperExperimentOptions o;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("data_dir"), std::string::npos);
  o.data_dir = "/nonexistent";
  o.sections = {"fig99"};
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("unknown section 'fig99'"), std::string::npos);
  o.sections = {};
  EXPECT_THROW(kinemo::experiment::RunPaperExperiments(o), kinemo::IoError);
}

}  // namespace
