// The server started for real on an ephemeral loopback port: every endpoint, every error
// path, the push channel, shutdown, and a replay of real UI-PRMD repetitions.
#include "kinemo/server/server.h"
#include "kinemo/server/load_test.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../stream/live_test_data.h"
#include "kinemo/core/error.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/evaluation_json.h"
#include "kinemo/io/native_csv.h"
#include "kinemo/io/native_json.h"

// Last: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen headers included after.
#include <httplib.h>

namespace kinemo::server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using nlohmann::json;
using kinemo::testing::Concatenate;
using kinemo::testing::ReadUiPrmd;

constexpr const char* kAction = "uiprmd_m07_shoulder_abduction";

// A scratch directory with the test template and a small web root.
class Fixture {
 public:
  Fixture() {
    root = fs::temp_directory_path() / fmt::format("kinemo_server_test_{}", ::getpid());
    fs::create_directories(root / "templates");
    fs::create_directories(root / "web" / "assets");
    fs::create_directories(root / "web" / ".hidden");
    shoulder = std::make_shared<const eval::MotionTemplate>(
        kinemo::testing::BuildTestTemplate("m07", "uiprmd_m07_shoulder_abduction.json"));
    eval::SaveTemplate(*shoulder, root / "templates" / "shoulder.json");
    Write(root / "web" / "index.html", "<!doctype html><title>coach</title>");
    Write(root / "web" / "assets" / "app.js", "console.log('hi');");
    Write(root / "web" / ".hidden" / "secret.txt", "hidden");
    Write(root / "secret.txt", "outside the web root");
    fs::create_symlink(root / "secret.txt", root / "web" / "link.txt");
  }
  ~Fixture() { fs::remove_all(root); }
  static void Write(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

  fs::path root;
  std::shared_ptr<const eval::MotionTemplate> shoulder;
};

Fixture* fixture = nullptr;

class ServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { fixture = new Fixture(); }
  static void TearDownTestSuite() {
    delete fixture;
    fixture = nullptr;
  }

  static ServerOptions Options() {
    ServerOptions options;
    options.port = 0;
    options.templates_dir = fixture->root / "templates";
    options.web_dir = fixture->root / "web";
    return options;
  }

  void StartServer(const ServerOptions& options) {
    server_ = std::make_unique<Server>(options);
    port_ = server_->Start();
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_read_timeout(20, 0);
  }
  void SetUp() override { StartServer(Options()); }

  struct Reply {
    int status = 0;
    json body;
    std::string text;
    std::string content_type;
  };
  static Reply ToReply(const httplib::Result& result) {
    Reply reply;
    if (!result) {
      ADD_FAILURE() << "no HTTP response: " << httplib::to_string(result.error());
      return reply;
    }
    reply.status = result->status;
    reply.text = result->body;
    reply.content_type = result->get_header_value("Content-Type");
    if (reply.content_type.find("json") != std::string::npos)
      reply.body = json::parse(result->body, nullptr, false);
    return reply;
  }
  Reply Get(const std::string& path) { return ToReply(client_->Get(path)); }
  Reply Delete(const std::string& path) { return ToReply(client_->Delete(path)); }
  Reply Post(const std::string& path, const std::string& body,
             const std::string& type = "application/json") {
    return ToReply(client_->Post(path, body, type));
  }
  Reply Post(const std::string& path, const json& body) { return Post(path, body.dump()); }

  // Expects a JSON error of `status` and `code`; returns its message.
  static std::string ExpectError(const Reply& reply, int status, const std::string& code) {
    EXPECT_EQ(reply.status, status) << reply.text;
    EXPECT_THAT(reply.content_type, HasSubstr("application/json"));
    EXPECT_TRUE(reply.body.contains("error")) << reply.text;
    if (!reply.body.contains("error")) return "";
    EXPECT_EQ(reply.body["error"]["code"], code) << reply.text;
    EXPECT_EQ(reply.body["error"]["status"], status);
    return reply.body["error"]["message"].get<std::string>();
  }

  std::string CreateSession(const std::string& layout = "uiprmd22") {
    const Reply reply = Post("/api/v1/sessions", json{{"action", kAction}, {"layout", layout}});
    EXPECT_EQ(reply.status, 201) << reply.text;
    return reply.body.value("id", "");
  }

  static json FramesBody(const Motion& motion, int begin, int end) {
    json frames = json::array();
    // Frames past the recording's end loop it (times keep increasing), so a body of any
    // size can be built from a short recording.
    const int n = motion.num_frames();
    const double period_s = motion.duration_s();
    for (int k = begin; k < end; ++k) {
      const int f = k % n;
      json joints = json::array();
      for (int j = 0; j < motion.num_joints(); ++j) {
        if (motion.is_missing(f, j)) {
          joints.push_back(nullptr);
          continue;
        }
        const auto p = motion.position(f, j);
        joints.push_back({p.x(), p.y(), p.z(), motion.confidence(f, j)});
      }
      frames.push_back({{"t", motion.time_s(f) + (k / n) * period_s}, {"joints", joints}});
    }
    return {{"frames", frames}};
  }

  // Raw request over a socket (to send paths an HTTP client library would normalise).
  std::string RawRequest(const std::string& request) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<uint16_t>(port_));
    ::inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
    EXPECT_EQ(::send(fd, request.data(), request.size(), 0), static_cast<ssize_t>(request.size()));
    std::string response;
    char buffer[4096];
    timeval timeout{5, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
    for (ssize_t n; (n = ::recv(fd, buffer, sizeof(buffer), 0)) > 0;) response.append(buffer, n);
    ::close(fd);
    return response;
  }

  std::unique_ptr<Server> server_;
  std::unique_ptr<httplib::Client> client_;
  int port_ = 0;
};

TEST_F(ServerTest, HealthAndActionsAndLayouts) {
  Reply reply = Get("/api/v1/health");
  ASSERT_EQ(reply.status, 200);
  EXPECT_EQ(reply.body["status"], "ok");
  EXPECT_EQ(reply.body["actions"], 1);
  EXPECT_EQ(reply.body["sessions"], 0);

  reply = Get("/api/v1/actions");
  ASSERT_EQ(reply.status, 200);
  ASSERT_EQ(reply.body["actions"].size(), 1u);
  EXPECT_EQ(reply.body["actions"][0]["id"], kAction);
  EXPECT_EQ(reply.body["actions"][0]["angles"].size(), fixture->shoulder->angles.size());
  EXPECT_FALSE(reply.body["actions"][0].contains("curves"));

  reply = Get(std::string("/api/v1/actions/") + kAction);
  ASSERT_EQ(reply.status, 200);
  ASSERT_EQ(reply.body["curves"].size(), fixture->shoulder->angles.size());
  EXPECT_EQ(reply.body["curves"][0]["mean_deg"].size(),
            static_cast<std::size_t>(fixture->shoulder->num_frames()));
  EXPECT_DOUBLE_EQ(reply.body["curves"][0]["mean_deg"][0].get<double>(),
                   fixture->shoulder->mean_deg(0, 0));
  ExpectError(Get("/api/v1/actions/nope"), 404, "unknown_action");

  reply = Get("/api/v1/layouts");
  ASSERT_EQ(reply.status, 200);
  bool found = false;
  for (const auto& l : reply.body["layouts"])
    if (l["id"] == "kinect_v2") found = l["joints"].size() == 25;
  EXPECT_TRUE(found);
}

TEST_F(ServerTest, SessionLifecycle) {
  const Reply created = Post("/api/v1/sessions", json{{"action", kAction}, {"layout", "uiprmd22"}});
  ASSERT_EQ(created.status, 201) << created.text;
  const std::string id = created.body["id"];
  EXPECT_EQ(id.size(), 32u);
  EXPECT_EQ(created.body["joints"].size(), 22u);
  EXPECT_EQ(created.body["angles"].size(), fixture->shoulder->angles.size());
  EXPECT_EQ(Get("/api/v1/health").body["sessions"], 1);

  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  Reply pushed = Post("/api/v1/sessions/" + id + "/frames", FramesBody(motion, 0, 10));
  ASSERT_EQ(pushed.status, 200) << pushed.text;
  ASSERT_EQ(pushed.body["results"].size(), 10u);
  const json& r = pushed.body["results"][9];
  EXPECT_EQ(r["frame"], 9);
  EXPECT_TRUE(r["tracked"].get<bool>());
  EXPECT_EQ(r["joints"].size(), 22u);
  EXPECT_EQ(r["angles"].size(), fixture->shoulder->angles.size());
  EXPECT_EQ(r["repetitions"], 0);

  Reply summary = Get("/api/v1/sessions/" + id);
  ASSERT_EQ(summary.status, 200);
  EXPECT_EQ(summary.body["frames"], 10);
  EXPECT_EQ(summary.body["repetitions"], 0);

  const Reply deleted = Delete("/api/v1/sessions/" + id);
  ASSERT_EQ(deleted.status, 200);
  EXPECT_EQ(deleted.body["summary"]["frames"], 10);
  ExpectError(Get("/api/v1/sessions/" + id), 404, "unknown_session");
  ExpectError(Delete("/api/v1/sessions/" + id), 404, "unknown_session");
  ExpectError(Post("/api/v1/sessions/" + id + "/frames", FramesBody(motion, 10, 11)), 404,
              "unknown_session");
}

// The same verdicts as `kinemo eval` of each recording, in the same spelling.
TEST_F(ServerTest, ReplayOfRealRepetitionsCountsAndJudgesThem) {
  // Held-out subjects' executions back to back, streamed in batches of 15 frames.
  std::vector<Motion> parts = {ReadUiPrmd("m07", 8, 2, true), ReadUiPrmd("m07", 9, 2, false),
                               ReadUiPrmd("m07", 9, 1, true), ReadUiPrmd("m07", 8, 1, false)};
  const Motion stream = Concatenate(parts);
  const std::string id = CreateSession();
  int ended = 0;
  for (int f = 0; f < stream.num_frames(); f += 15) {
    const Reply reply = Post("/api/v1/sessions/" + id + "/frames",
                             FramesBody(stream, f, std::min(f + 15, stream.num_frames())));
    ASSERT_EQ(reply.status, 200) << reply.text;
    for (const auto& result : reply.body["results"])
      for (const auto& event : result["events"]) ended += event["type"] == "repetition_ended";
  }
  const Reply finished = Post("/api/v1/sessions/" + id + "/finish", std::string("{}"));
  ASSERT_EQ(finished.status, 200) << finished.text;
  for (const auto& event : finished.body["events"]) ended += event["type"] == "repetition_ended";
  EXPECT_EQ(ended, static_cast<int>(parts.size()));

  const Reply summary = Get("/api/v1/sessions/" + id);
  ASSERT_EQ(summary.status, 200);
  ASSERT_EQ(summary.body["repetitions"], static_cast<int>(parts.size())) << summary.text;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const json& rep = summary.body["repetition_results"][i];
    const eval::Evaluation offline = eval::Evaluate(*fixture->shoulder, parts[i]);
    // The spelling of `kinemo eval --json` (eval::EvaluationToJson), the one in docs/API.md.
    const json offline_json = json::parse(eval::EvaluationToJson(*fixture->shoulder, offline, {}));
    EXPECT_EQ(rep["verdict"], offline_json["verdict"])
        << "repetition " << i + 1 << ": " << rep.dump() << " offline score " << offline.score;
    ASSERT_TRUE(rep.contains("mirrored")) << rep.dump();
    EXPECT_EQ(rep["mirrored"], offline_json["mirrored"]) << "repetition " << i + 1;
    EXPECT_TRUE(rep["feedback"].is_array());
  }
}

TEST_F(ServerTest, CreateSessionErrors) {
  std::string message = ExpectError(Post("/api/v1/sessions", std::string("{\"action\": ")), 400,
                                     "malformed_json");
  EXPECT_THAT(message, HasSubstr("at byte"));
  ExpectError(Post("/api/v1/sessions", std::string("[1, 2]")), 400, "expected_object");
  ExpectError(Post("/api/v1/sessions", json{{"layout", "uiprmd22"}}), 400, "missing_field");
  ExpectError(Post("/api/v1/sessions", json{{"action", 7}, {"layout", "uiprmd22"}}), 400,
              "wrong_type");
  ExpectError(Post("/api/v1/sessions", json{{"action", "nope"}, {"layout", "uiprmd22"}}), 404,
              "unknown_action");
  message = ExpectError(Post("/api/v1/sessions", json{{"action", kAction}, {"layout", "nope"}}),
                        422, "unknown_layout");
  EXPECT_THAT(message, HasSubstr("kinect_v2"));
  ExpectError(Post("/api/v1/sessions",
                   json{{"action", kAction}, {"layout", "uiprmd22"}, {"fit_skeleton", "yes"}}),
              400, "wrong_type");
  ExpectError(Post("/api/v1/sessions", std::string(100, '[') + std::string(100, ']')), 400,
              "too_deep");
  ExpectError(Post("/api/v1/sessions", std::string("")), 400, "malformed_json");
}

TEST_F(ServerTest, FrameErrors) {
  const std::string id = CreateSession();
  const std::string path = "/api/v1/sessions/" + id + "/frames";
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  ExpectError(Post(path, json::object()), 400, "missing_field");
  ExpectError(Post(path, json{{"frames", json::array()}}), 400, "empty");
  ExpectError(Post(path, json{{"frames", {{{"joints", json::array()}}}}}), 400, "missing_field");

  json body = FramesBody(motion, 0, 1);
  body["frames"][0]["joints"].erase(0);
  std::string message = ExpectError(Post(path, body), 422, "wrong_layout");
  EXPECT_THAT(message, HasSubstr("21 joints, layout uiprmd22 has 22"));

  body = FramesBody(motion, 0, 1);
  body["frames"][0]["joints"][3] = {0.1, 0.2};
  message = ExpectError(Post(path, body), 400, "wrong_type");
  EXPECT_THAT(message, HasSubstr("frames[0].joints[3]"));
  body = FramesBody(motion, 0, 1);
  body["frames"][0]["joints"][3][3] = 2.0;
  ExpectError(Post(path, body), 400, "out_of_range");
  body = FramesBody(motion, 0, 1);
  body["frames"][0]["joints"][4][0] = "x";
  ExpectError(Post(path, body), 400, "wrong_type");
  body = FramesBody(motion, 0, 1);
  body["frames"][0]["t"] = "now";
  ExpectError(Post(path, body), 400, "wrong_type");
  // JSON has no NaN; a client sending one sends malformed JSON.
  ExpectError(Post(path, std::string(R"({"frames": [{"t": NaN, "joints": []}]})")), 400,
              "malformed_json");
  ExpectError(Post(path, FramesBody(motion, 0, 601)), 413, "too_many_frames");

  // Time must increase: the second request repeats frame 0. The first was accepted.
  ASSERT_EQ(Post(path, FramesBody(motion, 0, 2)).status, 200);
  message = ExpectError(Post(path, FramesBody(motion, 1, 3)), 400, "bad_frame");
  EXPECT_THAT(message, HasSubstr("not after the previous"));
  // A missing joint: null or confidence 0 (then its position may be anything).
  body = FramesBody(motion, 2, 3);
  body["frames"][0]["joints"][5] = nullptr;
  body["frames"][0]["joints"][6] = {nullptr, nullptr, nullptr, 0};
  EXPECT_EQ(Post(path, body).status, 200);
  EXPECT_EQ(Get("/api/v1/sessions/" + id).body["frames"], 3);
}

TEST_F(ServerTest, UnknownEndpointsAndMethods) {
  ExpectError(Get("/api/v1/nothing"), 404, "unknown_endpoint");
  ExpectError(Get("/api/v2/health"), 404, "unknown_endpoint");
  ExpectError(Get("/api/v1/sessions/0123456789abcdef0123456789abcdef"), 404, "unknown_session");
  const Reply put = ToReply(client_->Put("/api/v1/sessions", "{}", "application/json"));
  EXPECT_GE(put.status, 400);
  EXPECT_LT(put.status, 500);
  EXPECT_TRUE(put.body.contains("error")) << put.text;
  const Reply del = Delete("/api/v1/health");
  EXPECT_EQ(del.status, 404);
  EXPECT_TRUE(del.body.contains("error")) << del.text;
}

TEST_F(ServerTest, StaticFilesStayInsideTheWebRoot) {
  Reply reply = Get("/");
  ASSERT_EQ(reply.status, 200);
  EXPECT_THAT(reply.text, HasSubstr("<title>coach</title>"));
  EXPECT_THAT(reply.content_type, HasSubstr("text/html"));
  reply = Get("/assets/app.js");
  ASSERT_EQ(reply.status, 200);
  EXPECT_THAT(reply.content_type, HasSubstr("javascript"));
  ExpectError(Get("/missing.js"), 404, "not_found");
  ExpectError(Get("/link.txt"), 404, "not_found");          // symlink out of the root
  ExpectError(Get("/.hidden/secret.txt"), 404, "not_found");  // hidden segment
  for (const std::string target :
       {"/../secret.txt", "/assets/../../secret.txt", "/%2e%2e/secret.txt",
        "/assets/%2E%2E/%2E%2E/secret.txt", "/..%2fsecret.txt", "/%2e%2e%5csecret.txt",
        "/....//secret.txt", "/../../../../../../etc/passwd"}) {
    const std::string response = RawRequest("GET " + target + " HTTP/1.1\r\nHost: x\r\n"
                                            "Connection: close\r\n\r\n");
    EXPECT_THAT(response, ::testing::Not(HasSubstr("outside the web root"))) << target;
    EXPECT_THAT(response, ::testing::Not(HasSubstr("root:x:0:0"))) << target;
    EXPECT_THAT(response, ::testing::StartsWith("HTTP/1.1 4")) << target;
  }
}

TEST_F(ServerTest, EvaluateWholeRecordings) {
  const Motion motion = ReadUiPrmd("m07", 9, 1, false);
  const eval::Evaluation offline = eval::Evaluate(*fixture->shoulder, motion);
  for (const bool as_json : {false, true}) {
    const std::string body = as_json ? io::FormatNativeJson(motion) : io::FormatNativeCsv(motion);
    const Reply reply = Post(std::string("/api/v1/evaluate?action=") + kAction, body,
                             as_json ? "application/json" : "text/csv");
    ASSERT_EQ(reply.status, 200) << reply.text;
    EXPECT_EQ(reply.body["standard"], offline.standard);
    // The body is a text rendering of the same motion (6 significant digits).
    EXPECT_NEAR(reply.body["score"].get<double>(), offline.score,
                1e-3 * std::max(1.0, std::abs(offline.score)));
    EXPECT_EQ(reply.body["frames"], motion.num_frames());
    EXPECT_EQ(reply.body["feedback"].size(), offline.feedback.size());
  }
  ExpectError(Post("/api/v1/evaluate", io::FormatNativeCsv(motion), "text/csv"), 400,
              "missing_parameter");
  ExpectError(Post("/api/v1/evaluate?action=nope", io::FormatNativeCsv(motion), "text/csv"), 404,
              "unknown_action");
  std::string message = ExpectError(
      Post(std::string("/api/v1/evaluate?action=") + kAction, std::string("frame,time_s\n1,x\n"),
           "text/csv"),
      400, "parse_error");
  EXPECT_THAT(message, HasSubstr("request body"));
  ExpectError(Post(std::string("/api/v1/evaluate?action=") + kAction, std::string("{\"frames\": 3"),
                   "application/json"),
              400, "parse_error");
  ExpectError(Post(std::string("/api/v1/evaluate?action=") + kAction, std::string(""), "text/csv"),
              400, "empty");
}

TEST_F(ServerTest, BodySizeLimit) {
  ServerOptions options = Options();
  options.max_body_bytes = 4096;
  StartServer(options);
  const std::string id = CreateSession();
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  const Reply reply = Post("/api/v1/sessions/" + id + "/frames", FramesBody(motion, 0, 100));
  ExpectError(reply, 413, "payload_too_large");
}

TEST_F(ServerTest, SessionLimitAndIdleExpiry) {
  ServerOptions options = Options();
  options.max_sessions = 2;
  options.session_idle_timeout_s = 0.5;
  StartServer(options);
  const std::string a = CreateSession(), b = CreateSession();
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_NE(a, b);
  ExpectError(Post("/api/v1/sessions", json{{"action", kAction}, {"layout", "uiprmd22"}}), 429,
              "too_many_sessions");
  // Keep `a` alive, let `b` expire.
  for (int i = 0; i < 8; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    ASSERT_EQ(Get("/api/v1/sessions/" + a).status, 200);
  }
  ExpectError(Get("/api/v1/sessions/" + b), 404, "unknown_session");
  EXPECT_FALSE(CreateSession().empty());  // room again
}

TEST_F(ServerTest, ConcurrentSessionsAreIsolated) {
  // Four clients stream different recordings at once; each gets what it would alone.
  const std::vector<Motion> motions = {ReadUiPrmd("m07", 8, 1, true), ReadUiPrmd("m07", 9, 1, false),
                                       ReadUiPrmd("m07", 10, 1, true), ReadUiPrmd("m07", 8, 2, false)};
  std::vector<json> alone(motions.size()), together(motions.size());
  for (std::size_t i = 0; i < motions.size(); ++i) {
    const std::string id = CreateSession();
    alone[i] = Post("/api/v1/sessions/" + id + "/frames",
                    FramesBody(motions[i], 0, motions[i].num_frames())).body;
  }
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < motions.size(); ++i)
    threads.emplace_back([&, i] {
      httplib::Client client("127.0.0.1", port_);
      auto created = client.Post("/api/v1/sessions",
                                 json{{"action", kAction}, {"layout", "uiprmd22"}}.dump(),
                                 "application/json");
      const std::string id = json::parse(created->body)["id"];
      json results = json::array();
      for (int f = 0; f < motions[i].num_frames(); f += 7) {
        auto reply = client.Post("/api/v1/sessions/" + id + "/frames",
                                 FramesBody(motions[i], f, std::min(f + 7, motions[i].num_frames())).dump(),
                                 "application/json");
        if (!reply || reply->status != 200) {
          ADD_FAILURE() << "session " << i << " frame " << f << ": "
                        << (reply ? reply->body : httplib::to_string(reply.error()));
          return;
        }
        // Parsed into a variable: a range-for over json::parse(...)["results"] would iterate
        // a member of a temporary destroyed before the loop body (undefined behaviour).
        const json parsed = json::parse(reply->body);
        for (const auto& r : parsed["results"]) results.push_back(r);
      }
      together[i] = json{{"results", results}};
    });
  for (auto& t : threads) t.join();
  for (std::size_t i = 0; i < motions.size(); ++i) EXPECT_EQ(alone[i], together[i]) << i;
}

TEST_F(ServerTest, PushChannelCarriesTheFrameResults) {
  const std::string id = CreateSession();
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  std::string stream;
  std::mutex mutex;
  std::atomic<bool> opened{false};
  std::thread reader([&] {
    httplib::Client client("127.0.0.1", port_);
    client.set_read_timeout(20, 0);
    client.Get("/api/v1/sessions/" + id + "/events", [&](const char* data, size_t size) {
      std::lock_guard lock(mutex);
      stream.append(data, size);
      if (stream.find("event: open") != std::string::npos) opened = true;
      return true;
    });
  });
  for (int i = 0; i < 200 && !opened; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(opened.load());
  const Reply pushed = Post("/api/v1/sessions/" + id + "/frames", FramesBody(motion, 0, 20));
  ASSERT_EQ(pushed.status, 200);
  ASSERT_EQ(Delete("/api/v1/sessions/" + id).status, 200);  // ends the stream
  reader.join();
  std::lock_guard lock(mutex);
  std::size_t frames = 0;
  for (std::size_t at = 0; (at = stream.find("event: frame\ndata: ", at)) != std::string::npos; ++at)
    ++frames;
  EXPECT_EQ(frames, 20u);
  // The pushed data equal the POST response's results.
  const std::size_t first = stream.find("event: frame\ndata: ") + 19;
  const json pushed_first = json::parse(stream.substr(first, stream.find('\n', first) - first));
  EXPECT_EQ(pushed_first, pushed.body["results"][0]);
  EXPECT_THAT(stream, HasSubstr("event: end\ndata: {\"reason\":\"session_closed\"}"));
  ExpectError(Get("/api/v1/sessions/" + id + "/events"), 404, "unknown_session");
}

TEST_F(ServerTest, StopEndsOpenStreamsPromptly) {
  const std::string id = CreateSession();
  std::atomic<bool> opened{false}, ended{false};
  std::thread reader([&] {
    httplib::Client client("127.0.0.1", port_);
    client.set_read_timeout(30, 0);
    client.Get("/api/v1/sessions/" + id + "/events", [&](const char* data, size_t size) {
      const std::string chunk(data, size);
      if (chunk.find("event: open") != std::string::npos) opened = true;
      if (chunk.find("event: end") != std::string::npos) ended = true;
      return true;
    });
  });
  for (int i = 0; i < 200 && !opened; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(opened.load());
  const auto start = std::chrono::steady_clock::now();
  server_->Stop();
  reader.join();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_TRUE(ended.load());
  EXPECT_LT(seconds, 10.0);  // bounded by the keep-alive timeout, not by the stream
  EXPECT_FALSE(server_->running());
  EXPECT_FALSE(httplib::Client("127.0.0.1", port_).Get("/api/v1/health"));
}

// The kernel's count of connections dropped because a listen queue was full (TcpExt
// ListenOverflows in /proc/net/netstat, this network namespace); -1 when unreadable.
long ListenOverflows() {
  std::ifstream in("/proc/net/netstat");
  std::string names, values;
  while (std::getline(in, names) && std::getline(in, values)) {
    if (names.rfind("TcpExt:", 0) != 0) continue;
    std::istringstream n(names), v(values);
    std::string name, value;
    while (n >> name && v >> value)
      if (name == "ListenOverflows") return std::stol(value);
  }
  return -1;
}

// Many clients connecting at once (a class of cameras starting together) are all accepted:
// with httplib's built-in listen backlog of 5 the kernel drops the SYNs beyond the queue
// (each then waits a second for its retransmission); Server::Start raises the backlog.
TEST_F(ServerTest, ABurstOfConnectionsOverflowsNoListenQueue) {
  constexpr int kClients = 200;
  const long overflows_before = ListenOverflows();
  if (overflows_before < 0) GTEST_SKIP() << "/proc/net/netstat has no ListenOverflows";
  std::vector<int> sockets;
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port_));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  for (int i = 0; i < kClients; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    ASSERT_GE(fd, 0);
    sockets.push_back(fd);
    const int rc = ::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address));
    ASSERT_TRUE(rc == 0 || errno == EINPROGRESS) << std::strerror(errno);
  }
  // Every client asks for the health document and reads its reply.
  const std::string request =
      "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  int replies = 0;
  std::vector<bool> sent(kClients, false), done(kClients, false);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (replies < kClients && std::chrono::steady_clock::now() < deadline) {
    std::vector<pollfd> fds;
    std::vector<int> which;
    for (int i = 0; i < kClients; ++i)
      if (!done[i]) {
        fds.push_back({sockets[i], static_cast<short>(sent[i] ? POLLIN : POLLOUT), 0});
        which.push_back(i);
      }
    ASSERT_GE(::poll(fds.data(), fds.size(), 1000), 0);
    for (std::size_t k = 0; k < fds.size(); ++k) {
      const int i = which[k];
      if (!sent[i] && (fds[k].revents & POLLOUT)) {
        sent[i] = ::send(sockets[i], request.data(), request.size(), MSG_NOSIGNAL) ==
                  static_cast<ssize_t>(request.size());
      } else if (sent[i] && (fds[k].revents & (POLLIN | POLLHUP))) {
        char buffer[64] = {};
        const ssize_t n = ::recv(sockets[i], buffer, sizeof(buffer) - 1, 0);
        done[i] = true;
        replies += n > 0 && std::string(buffer).rfind("HTTP/1.1 200", 0) == 0;
      }
    }
  }
  for (const int fd : sockets) ::close(fd);
  EXPECT_EQ(replies, kClients);
  EXPECT_EQ(ListenOverflows(), overflows_before) << "connections were dropped for a full listen queue";
}

// The load generator against the test server: each step is run `trials` times and every
// trial streams its full schedule (sessions x rate x duration frames); a light load drops
// nothing. Whether a step passes depends on the machine's timing, so it is not asserted.
TEST_F(ServerTest, LoadTestRunsEveryTrialOfEveryStep) {
  const Motion motion = ReadUiPrmd("m07", 8, 1, true);
  LoadTestOptions options;
  options.port = port_;
  options.action = kAction;
  options.layout = motion.layout().id();
  options.session_counts = {1, 2};
  options.trials = 2;
  options.step_duration_s = 1.0;
  options.max_p99_latency_ms = 1e6;  // every step passes: this checks the bookkeeping
  std::vector<int> reported;
  const LoadTestSummary summary =
      RunLoadTest(options, motion, [&](const LoadTestStep& step) { reported.push_back(step.sessions); });
  ASSERT_EQ(summary.steps.size(), 2u) << summary.message;
  EXPECT_THAT(reported, ::testing::ElementsAre(1, 2));
  for (const auto& step : summary.steps) {
    ASSERT_EQ(step.trials.size(), 2u);
    for (const auto& trial : step.trials) {
      EXPECT_EQ(trial.frames_sent, step.sessions * 30L);
      EXPECT_EQ(trial.frames_dropped, 0);
      EXPECT_LE(trial.p50_ms, trial.p99_ms);
      EXPECT_LE(trial.p99_ms, trial.max_ms);
    }
    EXPECT_TRUE(step.passed);
  }
  EXPECT_EQ(summary.largest_passing_sessions, 2);
  EXPECT_EQ(summary.smallest_failing_sessions, 0);
  EXPECT_THAT(summary.message, HasSubstr("largest passing: 2 sessions"));
  // The sessions were deleted after each trial.
  EXPECT_EQ(Get("/api/v1/health").body["sessions"], 0);

  // The search: doubling until a step fails, then bisection. Nothing passes a 0.001 ms p99.
  options.session_counts.clear();
  options.max_p99_latency_ms = 1e-3;
  options.trials = 1;
  options.step_duration_s = 0.5;
  const LoadTestSummary failing = RunLoadTest(options, motion);
  ASSERT_EQ(failing.steps.size(), 1u);
  EXPECT_EQ(failing.largest_passing_sessions, 0);
  EXPECT_EQ(failing.smallest_failing_sessions, 1);
  EXPECT_THAT(failing.message, HasSubstr("even the smallest step failed"));

  // Every step passing: doubling up to max_sessions, the last step clamped to it.
  options.max_p99_latency_ms = 1e6;
  options.max_sessions = 3;
  const LoadTestSummary passing = RunLoadTest(options, motion);
  std::vector<int> counts;
  for (const auto& step : passing.steps) counts.push_back(step.sessions);
  EXPECT_THAT(counts, ::testing::ElementsAre(1, 2, 3));
  EXPECT_EQ(passing.largest_passing_sessions, 3);

  options.host = "192.168.1.10";
  EXPECT_THAT([&] { RunLoadTest(options, motion); },
              ::testing::ThrowsMessage<InvalidArgument>(HasSubstr("not a loopback address")));
}

TEST(ServerOptionsTest, InvalidOptionsAndUnreadableTemplates) {
  ServerOptions options;
  std::string error;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.port = 70000;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("port"));
  EXPECT_THROW(Server{options}, kinemo::InvalidArgument);
  options = ServerOptions{};
  options.templates_dir = "/nonexistent/templates";
  EXPECT_THAT([&] { Server server(options); },
              ::testing::ThrowsMessage<kinemo::IoError>(HasSubstr("/nonexistent/templates")));
}

TEST(ServerPortTest, BusyPortIsAClearError) {
  ServerOptions options;
  options.port = 0;
  Server first(options);
  options.port = first.Start();
  Server second(options);
  EXPECT_THAT([&] { second.Start(); }, ::testing::ThrowsMessage<kinemo::IoError>(HasSubstr("cannot listen")));
}

}  // namespace
}  // namespace kinemo::server
