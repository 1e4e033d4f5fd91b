// Runs the real `kinemo` binary and checks what users see: exit codes, error messages that
// name the file and what was expected, and the documented JSON keys.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "kinemo/io/motion_io.h"

namespace {

namespace fs = std::filesystem;

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

RunResult RunKinemo(const std::string& args) {
  const std::string command = std::string(KINEMO_CLI_PATH) + " " + args + " 2>&1";
  RunResult result;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return result;
  std::array<char, 4096> buffer;
  std::size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

const std::string kSample = std::string(KINEMO_TEST_DATA_DIR) +
                            "/ui-prmd/Segmented_Movements/Kinect/Positions/m07_s01_e01_positions.txt.gz";

fs::path TempDir() {
  const fs::path dir = fs::temp_directory_path() / ("kinemo_cli_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir;
}

TEST(CliInfo, JsonHasTheDocumentedKeys) {
  const RunResult r = RunKinemo("info --json " + kSample);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  for (const char* key : {"format", "layout", "joints", "frames", "rate_hz", "duration_s", "missing", "bones"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["format"], "uiprmd");
  EXPECT_EQ(j["layout"], "uiprmd22");
  EXPECT_EQ(j["joints"], 22);
  EXPECT_DOUBLE_EQ(j["rate_hz"].get<double>(), 30.0);
  EXPECT_EQ(j["bones"].size(), 21u);
  const auto& bone = j["bones"][0];
  for (const char* key : {"parent", "child", "mean_m", "cv"}) EXPECT_TRUE(bone.contains(key)) << key;
}

TEST(CliInfo, MissingFileExitsWithCode3AndNamesTheFile) {
  const RunResult r = RunKinemo("info /nonexistent/file.csv");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.output.find("/nonexistent/file.csv"), std::string::npos) << r.output;
}

TEST(CliInfo, MalformedFileNamesTheLine) {
  const fs::path bad = TempDir() / "bad.csv";
  std::ofstream(bad) << "frame,time_s,a_x,a_y,a_z\n0,0,1,2,3\n1,0.1,1,oops,3\n";
  const RunResult r = RunKinemo("info --layout-file /nonexistent.json " + bad.string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  const RunResult r2 = RunKinemo("info " + bad.string());
  EXPECT_EQ(r2.exit_code, 3) << r2.output;
  EXPECT_NE(r2.output.find("bad.csv:1:"), std::string::npos) << r2.output;  // unknown joint names
}

TEST(CliUsage, UnknownOptionAndUnknownLayoutExitWithCode2) {
  EXPECT_EQ(RunKinemo("info --no-such-option " + kSample).exit_code, 2);
  EXPECT_EQ(RunKinemo("no-such-command").exit_code, 2);
  const RunResult r = RunKinemo("info --layout no_such_layout " + kSample);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown skeleton layout 'no_such_layout'"), std::string::npos) << r.output;
}

TEST(CliConvert, CsvOutputReadsBackWithTheSamePositions) {
  const fs::path out = TempDir() / "converted.csv";
  const RunResult r = RunKinemo("convert " + kSample + " " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const kinemo::Motion original = kinemo::io::ReadMotion(kSample);
  const kinemo::Motion converted = kinemo::io::ReadMotion(out);
  ASSERT_EQ(converted.num_frames(), original.num_frames());
  ASSERT_EQ(converted.layout().id(), "uiprmd22");
  for (int f = 0; f < original.num_frames(); ++f)
    for (int j = 0; j < original.num_joints(); ++j)
      EXPECT_LT((converted.position(f, j) - original.position(f, j)).norm(), 1e-5);
}

TEST(CliConvert, UnwritableFormatIsAClearError) {
  const RunResult r = RunKinemo("convert " + kSample + " " + (TempDir() / "out.unknown_ext").string());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.output.find("cannot write this format"), std::string::npos) << r.output;
}

// `kinemo reps` on a one-sided movement done with the other arm (UI-PRMD s10 raises the
// left arm; the template's subjects the right): the repetition is found by following both
// sides, says so, and is judged as its mirror image.
TEST(CliReps, LeftArmRepetitionOfAOneSidedMovementIsFoundAndMarkedMirrored) {
  const std::string data = KINEMO_TEST_DATA_DIR;
  const std::string pos = data + "/ui-prmd/Segmented_Movements/Kinect/Positions/";
  const std::string inc = data + "/ui-prmd/Incorrect_Segmented_Movements/Kinect/Positions/";
  std::string train;
  for (const char* s : {"s01", "s02", "s03", "s04"})
    train += " " + pos + "m07_" + s + "_e01_positions.txt.gz " + inc + "m07_" + s + "_e01_positions_inc.txt.gz";
  const fs::path t = TempDir() / "m07_template.json";
  const RunResult built = RunKinemo("template build --action " + data +
                                    "/../actions/uiprmd_m07_shoulder_abduction.json --out " + t.string() + train);
  ASSERT_EQ(built.exit_code, 0) << built.output;
  const std::string left_arm = pos + "m07_s10_e01_positions.txt.gz";
  const RunResult text = RunKinemo("reps " + left_arm + " --template " + t.string());
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_NE(text.output.find("1 repetitions"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("either side"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("(left side, mirrored)"), std::string::npos) << text.output;
  const RunResult js = RunKinemo("reps " + left_arm + " --template " + t.string() + " --json");
  ASSERT_EQ(js.exit_code, 0) << js.output;
  const nlohmann::json j = nlohmann::json::parse(js.output);
  EXPECT_EQ(j["count"], 1);
  EXPECT_NE(j["main_angle"], j["main_angle_partner"]);
  EXPECT_FALSE(j["main_angle_partner"].get<std::string>().empty());
  ASSERT_EQ(j["repetitions"].size(), 1u);
  EXPECT_EQ(j["repetitions"][0]["mirrored"], true);
}

}  // namespace
