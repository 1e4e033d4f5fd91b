#include "kinemo/server/load_test.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"

// Last: httplib's <resolv.h> defines `_res`, which breaks Eigen headers included after it.
#include <httplib.h>

namespace kinemo::server {

namespace {

using Clock = std::chrono::steady_clock;
// Time between launching the client threads and the first due frame, so every thread is
// running before its schedule starts.
constexpr auto kStartDelay = std::chrono::milliseconds(200);
// Upper bound on sessions per step: each is a client thread and a server worker here.
constexpr int kMaxSessions = 1024;
using nlohmann::json;

bool IsLoopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

// One frame as the request body of POST .../frames.
std::string FrameBody(const Motion& motion, int frame, double time_s) {
  json joints = json::array();
  for (int j = 0; j < motion.num_joints(); ++j) {
    if (motion.is_missing(frame, j)) {
      joints.push_back(nullptr);
      continue;
    }
    const auto p = motion.position(frame, j);
    joints.push_back({p.x(), p.y(), p.z(), motion.confidence(frame, j)});
  }
  return json{{"frames", {{{"t", time_s}, {"joints", std::move(joints)}}}}}.dump();
}

double Percentile(std::vector<double>* values, double q) {
  if (values->empty()) return 0.0;
  const std::size_t k = std::min(values->size() - 1,
                                 static_cast<std::size_t>(std::ceil(q * values->size())) - 1);
  std::nth_element(values->begin(), values->begin() + k, values->end());
  return (*values)[k];
}

struct ClientResult {
  std::vector<double> latencies_ms;
  long sent = 0, dropped = 0, late = 0;
  std::string error;
};

// A client with its connection open and its session created, ready to stream.
struct ReadyClient {
  std::unique_ptr<httplib::Client> client;
  std::string id;
};

// Connects and creates one session; `result->error` says why when it fails.
ReadyClient Connect(const LoadTestOptions& options, ClientResult* result) {
  ReadyClient ready;
  ready.client = std::make_unique<httplib::Client>(options.host, options.port);
  httplib::Client& client = *ready.client;
  const auto timeout = std::chrono::duration<double>(options.request_timeout_s);
  client.set_read_timeout(std::chrono::duration_cast<std::chrono::microseconds>(timeout));
  client.set_write_timeout(std::chrono::duration_cast<std::chrono::microseconds>(timeout));
  client.set_keep_alive(true);
  // httplib writes a request's headers and body separately; with Nagle on, the body waits
  // for the server's delayed ACK (~40 ms on Linux) and every frame would measure that.
  client.set_tcp_nodelay(true);
  const auto created = client.Post(
      "/api/v1/sessions", json{{"action", options.action}, {"layout", options.layout}}.dump(),
      "application/json");
  if (!created || created->status != 201) {
    result->error = created ? fmt::format("session not created: HTTP {}: {}", created->status,
                                          created->body.substr(0, 200))
                            : "session not created: " + httplib::to_string(created.error());
    return ready;
  }
  ready.id = json::parse(created->body).value("id", "");
  return ready;
}

void RunClient(const LoadTestOptions& options, const std::vector<std::string>& bodies,
               Clock::time_point start, ReadyClient* ready, ClientResult* result) {
  httplib::Client& client = *ready->client;
  const std::string& id = ready->id;
  const std::string path = "/api/v1/sessions/" + id + "/frames";
  const auto period = std::chrono::duration<double>(1.0 / options.frame_rate_hz);
  const long total = std::lround(options.step_duration_s * options.frame_rate_hz);
  result->latencies_ms.reserve(total);
  for (long k = 0; k < total; ++k) {
    const auto due = start + std::chrono::duration_cast<Clock::duration>(k * period);
    const auto now = Clock::now();
    if (now < due) std::this_thread::sleep_until(due);
    else if (now - due > period) ++result->late;
    const auto reply = client.Post(path, bodies[k % bodies.size()], "application/json");
    ++result->sent;
    if (!reply || reply->status != 200) {
      ++result->dropped;
      continue;
    }
    result->latencies_ms.push_back(
        std::chrono::duration<double, std::milli>(Clock::now() - due).count());
  }
  client.Delete(("/api/v1/sessions/" + id).c_str());
}

double LoadAverage() {
  double load[1] = {0.0};
  return ::getloadavg(load, 1) == 1 ? load[0] : 0.0;
}

// One run of `sessions` clients streaming the schedule.
LoadTestTrial RunTrial(const LoadTestOptions& options, const std::vector<std::string>& bodies,
                       int sessions) {
  LoadTestTrial trial;
  trial.load_average = LoadAverage();
  std::vector<ClientResult> results(sessions);
  // Connections and sessions are set up one after the other before the timed part: the
  // sweep measures streaming, not connection set-up (a burst of connects is what the
  // server's listen backlog is for; see Server::Start).
  std::vector<ReadyClient> clients;
  for (int i = 0; i < sessions; ++i) {
    clients.push_back(Connect(options, &results[i]));
    if (!results[i].error.empty()) {
      for (int k = 0; k < i; ++k) clients[k].client->Delete(("/api/v1/sessions/" + clients[k].id).c_str());
      throw IoError(fmt::format("load test with {} sessions: {}", sessions, results[i].error));
    }
  }
  std::vector<std::thread> threads;
  // Clients start staggered over one frame period, as independent cameras would.
  const auto start = Clock::now() + kStartDelay;
  const auto period = std::chrono::duration<double>(1.0 / options.frame_rate_hz);
  for (int i = 0; i < sessions; ++i) {
    const auto offset = std::chrono::duration_cast<Clock::duration>(period * i / sessions);
    threads.emplace_back(RunClient, std::cref(options), std::cref(bodies), start + offset,
                         &clients[i], &results[i]);
  }
  for (auto& t : threads) t.join();
  std::vector<double> latencies;
  for (const auto& r : results) {
    trial.frames_sent += r.sent;
    trial.frames_dropped += r.dropped;
    trial.frames_late += r.late;
    latencies.insert(latencies.end(), r.latencies_ms.begin(), r.latencies_ms.end());
  }
  trial.p50_ms = Percentile(&latencies, 0.50);
  trial.p90_ms = Percentile(&latencies, 0.90);
  trial.p99_ms = Percentile(&latencies, 0.99);
  trial.max_ms = latencies.empty() ? 0.0 : *std::max_element(latencies.begin(), latencies.end());
  trial.achieved_rate_hz =
      static_cast<double>(trial.frames_sent) / sessions / options.step_duration_s;
  return trial;
}

LoadTestStep RunStep(const LoadTestOptions& options, const std::vector<std::string>& bodies,
                     int sessions) {
  LoadTestStep step;
  step.sessions = sessions;
  std::vector<double> p99s;
  for (int t = 0; t < options.trials; ++t) {
    step.trials.push_back(RunTrial(options, bodies, sessions));
    step.frames_dropped += step.trials.back().frames_dropped;
    p99s.push_back(step.trials.back().p99_ms);
  }
  std::sort(p99s.begin(), p99s.end());
  // The median (for an even count, the upper of the middle two: the stricter one).
  step.median_p99_ms = p99s[p99s.size() / 2];
  step.worst_p99_ms = p99s.back();
  step.passed = step.frames_dropped == 0 && step.median_p99_ms < options.max_p99_latency_ms;
  return step;
}

}  // namespace

bool LoadTestOptions::IsValid(std::string* error) const {
  const auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!IsLoopback(host)) return fail(fmt::format("host {} is not a loopback address", host));
  if (port < 1 || port > 65535) return fail("port must be in 1..65535");
  if (action.empty() || layout.empty()) return fail("action and layout are required");
  for (const int n : session_counts)
    if (n < 1 || n > kMaxSessions) return fail(fmt::format("session counts must be in 1..{}", kMaxSessions));
  if (max_sessions < 1 || max_sessions > kMaxSessions)
    return fail(fmt::format("max_sessions must be in 1..{}", kMaxSessions));
  if (!(resolution_fraction > 0 && resolution_fraction <= 1))
    return fail("resolution_fraction must be in (0, 1]");
  if (trials < 1 || trials > 15) return fail("trials must be in 1..15");
  if (!(frame_rate_hz > 0 && frame_rate_hz <= 240)) return fail("frame_rate_hz must be in (0, 240]");
  if (!(step_duration_s > 0 && step_duration_s <= 120)) return fail("step_duration_s must be in (0, 120]");
  if (!(max_p99_latency_ms > 0)) return fail("max_p99_latency_ms must be > 0");
  if (!(request_timeout_s > 0 && request_timeout_s <= 60)) return fail("request_timeout_s must be in (0, 60]");
  return true;
}

LoadTestSummary RunLoadTest(const LoadTestOptions& options, const Motion& motion,
                            const std::function<void(const LoadTestStep&)>& progress) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("load test: " + error);
  if (motion.empty()) throw InvalidArgument("load test: the motion has no frames");
  // Every frame of the schedule, pre-encoded so the clients measure the server, not JSON
  // encoding. The motion loops; times keep increasing at the schedule's rate.
  const long total = std::lround(options.step_duration_s * options.frame_rate_hz);
  std::vector<std::string> bodies;
  bodies.reserve(total);
  for (long k = 0; k < total; ++k)
    bodies.push_back(FrameBody(motion, static_cast<int>(k % motion.num_frames()),
                               static_cast<double>(k) / options.frame_rate_hz));

  LoadTestSummary summary;
  summary.load_average_start = LoadAverage();
  const auto run = [&](int sessions) {
    summary.steps.push_back(RunStep(options, bodies, sessions));
    const LoadTestStep& step = summary.steps.back();
    if (step.passed)
      summary.largest_passing_sessions = std::max(summary.largest_passing_sessions, sessions);
    else if (summary.smallest_failing_sessions == 0 || sessions < summary.smallest_failing_sessions)
      summary.smallest_failing_sessions = sessions;
    if (progress) progress(step);
    return step.passed;
  };
  if (!options.session_counts.empty()) {
    for (const int sessions : options.session_counts)
      if (!run(sessions)) break;
  } else {
    // Doubling, then bisection between the largest pass and the smallest failure.
    int sessions = 1;
    while (run(sessions) && sessions < options.max_sessions)
      sessions = std::min(2 * sessions, options.max_sessions);
    int lo = summary.largest_passing_sessions, hi = summary.smallest_failing_sessions;
    while (lo > 0 && hi > 0 &&
           hi - lo > std::max(1, static_cast<int>(options.resolution_fraction * lo))) {
      const int mid = lo + (hi - lo) / 2;
      if (run(mid)) lo = mid;
      else hi = mid;
    }
  }
  summary.load_average_end = LoadAverage();
  summary.message =
      summary.largest_passing_sessions > 0
          ? fmt::format("largest passing: {} sessions at {} frames/s (median p99 of {} trial(s) "
                        "< {} ms, none dropped){}; load average {:.1f} -> {:.1f}",
                        summary.largest_passing_sessions, options.frame_rate_hz, options.trials,
                        options.max_p99_latency_ms,
                        summary.smallest_failing_sessions > 0
                            ? fmt::format(", smallest failing {}", summary.smallest_failing_sessions)
                            : std::string(" (no step failed)"),
                        summary.load_average_start, summary.load_average_end)
          : fmt::format("even the smallest step failed; load average {:.1f} -> {:.1f}",
                        summary.load_average_start, summary.load_average_end);
  return summary;
}

}  // namespace kinemo::server
