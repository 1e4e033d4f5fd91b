// Writes what the browser test (web/tests/browser_test.mjs) needs into DIR:
//   DIR/templates/shoulder.json  the m07 template of the server tests (training subjects)
//   DIR/replay/NN_*.json         held-out UI-PRMD executions in kinemo native JSON
//   DIR/expected.json            {"action", "files", "verdicts"}: the offline verdict of
//                                each replay file, which the live replay must reproduce
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "../stream/live_test_data.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/evaluation_json.h"
#include "kinemo/io/native_json.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_browser_fixture DIR\n");
    return 2;
  }
  namespace fs = std::filesystem;
  using namespace kinemo;
  const fs::path dir = argv[1];
  try {
    fs::create_directories(dir / "templates");
    fs::create_directories(dir / "replay");
    const eval::MotionTemplate shoulder =
        testing::BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json");
    eval::SaveTemplate(shoulder, dir / "templates" / "shoulder.json");
    nlohmann::json expected = {{"action", shoulder.spec.id},
                               {"files", nlohmann::json::array()},
                               {"verdicts", nlohmann::json::array()}};
    struct Part {
      int subject, repetition;
      bool correct;
    };
    const Part parts[] = {{8, 1, true}, {9, 1, false}, {9, 2, true}};
    int n = 0;
    for (const Part& p : parts) {
      const Motion motion = testing::ReadUiPrmd("m07", p.subject, p.repetition, p.correct);
      const fs::path file = dir / "replay" /
                            fmt::format("{:02d}_m07_s{:02d}_e{:02d}{}.json", ++n, p.subject,
                                        p.repetition, p.correct ? "" : "_inc");
      std::ofstream(file) << io::FormatNativeJson(motion);
      const eval::Evaluation e = eval::Evaluate(shoulder, motion);
      expected["files"].push_back(file.string());
      // The verdict as `kinemo eval --json` spells it (the one spelling, docs/API.md).
      expected["verdicts"].push_back(
          nlohmann::json::parse(eval::EvaluationToJson(shoulder, e, {}))["verdict"]);
    }
    std::ofstream(dir / "expected.json") << expected.dump(2);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_browser_fixture: %s\n", e.what());
    return 3;
  }
  return 0;
}
