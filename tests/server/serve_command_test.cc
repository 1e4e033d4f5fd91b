// `kinemo serve` as a user runs it: a real process on an ephemeral port, answering, then
// stopping cleanly (exit 0) on SIGTERM and on SIGINT; and its POST /api/v1/evaluate giving
// the very document `kinemo eval --json` prints for the same recording.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../stream/live_test_data.h"
#include "kinemo/eval/template.h"
#include "kinemo/io/native_json.h"

// Last: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen headers included after.
#include <httplib.h>

namespace {

struct Child {
  pid_t pid = -1;
  int stdout_fd = -1;
  int port = 0;
  std::string output;
};

std::string KinemoBinary() { return std::string(KINEMO_BINARY_DIR) + "/bin/kinemo"; }

// Starts `kinemo serve --port 0 --templates DIR` (an empty directory by default) and reads
// its first line for the port.
Child StartServe(std::string templates = "") {
  Child child;
  if (templates.empty()) {
    char scratch[] = "/tmp/kinemo_serve_test_XXXXXX";
    EXPECT_NE(::mkdtemp(scratch), nullptr);
    templates = scratch;
  }
  int pipe_fds[2];
  EXPECT_EQ(::pipe(pipe_fds), 0);
  child.pid = ::fork();
  if (child.pid == 0) {
    ::dup2(pipe_fds[1], STDOUT_FILENO);
    ::close(pipe_fds[0]);
    const std::string binary = KinemoBinary();
    ::execl(binary.c_str(), binary.c_str(), "serve", "--port", "0", "--templates",
            templates.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(pipe_fds[1]);
  child.stdout_fd = pipe_fds[0];
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  const std::regex listening(R"(listening on http://127\.0\.0\.1:(\d+)/)");
  std::smatch match;
  while (std::chrono::steady_clock::now() < deadline) {
    pollfd p{child.stdout_fd, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    char buffer[512];
    const ssize_t n = ::read(child.stdout_fd, buffer, sizeof(buffer));
    if (n <= 0) break;
    child.output.append(buffer, n);
    if (std::regex_search(child.output, match, listening)) {
      child.port = std::stoi(match[1]);
      break;
    }
  }
  return child;
}

// Waits for the process to exit; -1 when it is still running after `seconds`.
int WaitExit(const Child& child, double seconds) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    int status = 0;
    if (::waitpid(child.pid, &status, WNOHANG) == child.pid)
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    ::usleep(20000);
  }
  ::kill(child.pid, SIGKILL);
  ::waitpid(child.pid, nullptr, 0);
  return -1;
}

class ServeCommandTest : public ::testing::TestWithParam<int> {};

TEST_P(ServeCommandTest, AnswersAndStopsGracefullyOnSignal) {
  Child child = StartServe();
  ASSERT_GT(child.port, 0) << "kinemo serve did not report its port; output:\n" << child.output;
  httplib::Client client("127.0.0.1", child.port);
  const auto health = client.Get("/api/v1/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_THAT(health->body, ::testing::HasSubstr("\"status\":\"ok\""));
  ASSERT_EQ(::kill(child.pid, GetParam()), 0);
  EXPECT_EQ(WaitExit(child, 15.0), 0);
  ::close(child.stdout_fd);
}

INSTANTIATE_TEST_SUITE_P(Signals, ServeCommandTest, ::testing::Values(SIGTERM, SIGINT));

TEST(ServeCommand, UnusableTemplatesDirectoryIsAnError) {
  const std::string command =
      KinemoBinary() + " serve --port 0 --templates /nonexistent/kinemo-templates 2>&1";
  FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[256];
  while (std::fgets(buffer, sizeof(buffer), pipe)) output += buffer;
  const int status = ::pclose(pipe);
  EXPECT_EQ(WEXITSTATUS(status), 3) << output;
  EXPECT_THAT(output, ::testing::HasSubstr("/nonexistent/kinemo-templates"));
}

// The standard output of a shell command and its exit status.
std::string Capture(const std::string& command, int* status) {
  FILE* pipe = ::popen(command.c_str(), "r");
  EXPECT_NE(pipe, nullptr);
  if (!pipe) return "";
  std::string output;
  char buffer[4096];
  for (std::size_t n; (n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0;) output.append(buffer, n);
  *status = ::pclose(pipe);
  return output;
}

TEST(ServeCommand, EvaluateEndpointGivesTheEvalCommandsJson) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("kinemo_serve_eval_" + std::to_string(::getpid()));
  fs::create_directories(dir / "templates");
  const std::string template_file = (dir / "templates" / "shoulder.json").string();
  kinemo::eval::SaveTemplate(kinemo::testing::BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json"),
                             template_file);
  Child child = StartServe((dir / "templates").string());
  ASSERT_GT(child.port, 0) << "kinemo serve did not report its port; output:\n" << child.output;
  httplib::Client client("127.0.0.1", child.port);
  client.set_read_timeout(60, 0);
  // A held-out incorrect and a held-out correct execution, as the native JSON file a
  // client would upload (the CLI reads the same bytes from disk).
  for (const bool correct : {false, true}) {
    const std::string recording = (dir / (correct ? "correct.json" : "incorrect.json")).string();
    const std::string body =
        kinemo::io::FormatNativeJson(kinemo::testing::ReadUiPrmd("m07", 9, 1, correct));
    std::ofstream(recording) << body;
    const auto reply = client.Post("/api/v1/evaluate?action=uiprmd_m07_shoulder_abduction", body,
                                   "application/json");
    ASSERT_TRUE(reply);
    ASSERT_EQ(reply->status, 200) << reply->body;
    int status = 0;
    const std::string printed =
        Capture(KinemoBinary() + " eval " + recording + " --template " + template_file + " --json",
                &status);
    ASSERT_EQ(WEXITSTATUS(status), 0) << printed;
    nlohmann::json from_server = nlohmann::json::parse(reply->body);
    nlohmann::json from_cli = nlohmann::json::parse(printed);
    // Only the source differs: a path on the command line, the request body on the server.
    EXPECT_EQ(from_cli["file"], recording);
    EXPECT_EQ(from_server["file"], "request body");
    from_server.erase("file");
    from_cli.erase("file");
    EXPECT_EQ(from_server, from_cli);
    EXPECT_EQ(from_cli["frames"], kinemo::testing::ReadUiPrmd("m07", 9, 1, correct).num_frames());
    EXPECT_GT(from_cli["angles"].size(), 0u);
  }
  ASSERT_EQ(::kill(child.pid, SIGTERM), 0);
  EXPECT_EQ(WaitExit(child, 15.0), 0);
  ::close(child.stdout_fd);
  fs::remove_all(dir);
}

}  // namespace
