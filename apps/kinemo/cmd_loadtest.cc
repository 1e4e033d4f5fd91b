// kinemo loadtest FILE --action ID [--templates DIR | --port P] [--sessions 1,2,4,...]
//   [--max-sessions N] [--trials T] [--duration S] [--session-rate HZ] [--json]: N
// concurrent live sessions, each streaming FILE's frames at HZ on loopback, T runs of S
// seconds per N; reports per-run latency percentiles, drops and the machine's load, and
// the largest N whose median p99 < 33 ms with nothing dropped (load_test.h). Bounded: it
// stops by itself.
#include "kinemo/config.h"

#if KINEMO_HAVE_SERVER

#include <algorithm>
#include <cstdio>
#include <functional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.h"
#include "kinemo/core/error.h"
#include "kinemo/server/load_test.h"
#include "kinemo/server/server.h"

namespace kinemo::cli {
namespace {

struct LoadTestArgs {
  std::string file;
  std::string templates_dir;
  int port = 0;  // 0: start a server in this process
  server::LoadTestOptions options;
  bool json = false;
  InputOptions input;
};

int RunLoadTestCommand(LoadTestArgs& args) {
  const Motion motion = io::ReadMotion(args.file, ToReadOptions(args.input));
  server::LoadTestOptions options = args.options;
  options.layout = motion.layout().id();
  std::unique_ptr<server::Server> local;
  if (args.port == 0) {
    if (args.templates_dir.empty())
      throw InvalidArgument("give --templates DIR (a server is started here) or --port P");
    server::ServerOptions server_options;
    server_options.port = 0;
    server_options.templates_dir = args.templates_dir;
    const int most = options.session_counts.empty()
                         ? options.max_sessions
                         : *std::max_element(options.session_counts.begin(),
                                             options.session_counts.end());
    // One worker per streaming connection, plus room for the rest.
    server_options.worker_threads = most + 8;
    server_options.max_sessions = std::max(server_options.max_sessions, most + 8);
    local = std::make_unique<server::Server>(server_options);
    options.port = local->Start();
  } else {
    options.port = args.port;
  }
  if (!args.json)
    fmt::print("load test: {} frames of {} ({}), {} frames/s per session, {} trial(s) of {} s "
               "per step, server {}:{}{}\n",
               motion.num_frames(), args.file, options.layout, options.frame_rate_hz,
               options.trials, options.step_duration_s, options.host, options.port,
               local ? " (in this process)" : "");
  const auto print_step = [&](const server::LoadTestStep& s) {
    for (std::size_t t = 0; t < s.trials.size(); ++t) {
      const auto& r = s.trials[t];
      fmt::print("{:>8} {:>5} {:>7} {:>7} {:>5} {:>8.2f} {:>8.2f} {:>8.2f} {:>8.2f} {:>7.2f} {:>5.1f}",
                 s.sessions, t + 1, r.frames_sent, r.frames_dropped, r.frames_late, r.p50_ms,
                 r.p90_ms, r.p99_ms, r.max_ms, r.achieved_rate_hz, r.load_average);
      if (t + 1 == s.trials.size())
        fmt::print("  median p99 {:.2f} ms: {}", s.median_p99_ms, s.passed ? "pass" : "FAIL");
      fmt::print("\n");
    }
    std::fflush(stdout);
  };
  if (!args.json)
    fmt::print("{:>8} {:>5} {:>7} {:>7} {:>5} {:>8} {:>8} {:>8} {:>8} {:>7} {:>5}\n", "sessions",
               "trial", "sent", "dropped", "late", "p50 ms", "p90 ms", "p99 ms", "max ms",
               "rate Hz", "load");
  const server::LoadTestSummary summary =
      server::RunLoadTest(options, motion, args.json ? std::function<void(const server::LoadTestStep&)>() : print_step);
  if (args.json) {
    nlohmann::json j;
    j["steps"] = nlohmann::json::array();
    for (const auto& s : summary.steps) {
      nlohmann::json trials = nlohmann::json::array();
      for (const auto& r : s.trials)
        trials.push_back({{"frames_sent", r.frames_sent}, {"frames_dropped", r.frames_dropped},
                          {"frames_late", r.frames_late}, {"p50_ms", r.p50_ms},
                          {"p90_ms", r.p90_ms}, {"p99_ms", r.p99_ms}, {"max_ms", r.max_ms},
                          {"achieved_rate_hz", r.achieved_rate_hz},
                          {"load_average", r.load_average}});
      j["steps"].push_back({{"sessions", s.sessions}, {"trials", std::move(trials)},
                            {"median_p99_ms", s.median_p99_ms}, {"worst_p99_ms", s.worst_p99_ms},
                            {"frames_dropped", s.frames_dropped}, {"passed", s.passed}});
    }
    j["largest_passing_sessions"] = summary.largest_passing_sessions;
    j["smallest_failing_sessions"] = summary.smallest_failing_sessions;
    j["load_average_start"] = summary.load_average_start;
    j["load_average_end"] = summary.load_average_end;
    j["message"] = summary.message;
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}\n", summary.message);
  }
  if (local) local->Stop();
  return kExitOk;
}

const CommandRegistration kLoadtestRegistration(81, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<LoadTestArgs>();
  auto* cmd = app.add_subcommand(
      "loadtest", "bounded load test of the live API on loopback (N sessions x 30 frames/s)");
  cmd->add_option("FILE", args->file, "motion streamed by every session (looped)")->required();
  cmd->add_option("--action", args->options.action, "action id of the sessions")->required();
  cmd->add_option("--templates", args->templates_dir, "templates of a server started here");
  cmd->add_option("--port", args->port, "port of a running server on 127.0.0.1 instead")
      ->check(CLI::Range(1, 65535));
  cmd->add_option("--sessions", args->options.session_counts,
                  "session counts to try, in order (default: search by doubling, then bisection)")
      ->delimiter(',');
  cmd->add_option("--max-sessions", args->options.max_sessions, "largest count the search tries")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd->add_option("--trials", args->options.trials, "runs per session count (median p99 decides)")
      ->check(CLI::Range(1, 15))
      ->capture_default_str();
  cmd->add_option("--duration", args->options.step_duration_s, "seconds per step")
      ->check(CLI::Range(0.5, 120.0))
      ->capture_default_str();
  cmd->add_option("--session-rate", args->options.frame_rate_hz, "frames per second per session")
      ->check(CLI::Range(1.0, 240.0))
      ->capture_default_str();
  cmd->add_option("--max-p99-ms", args->options.max_p99_latency_ms, "pass criterion")
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "machine-readable output");
  AddInputOptions(cmd, &args->input);
  return [args] { return RunLoadTestCommand(*args); };
});

}  // namespace
}  // namespace kinemo::cli

#endif  // KINEMO_HAVE_SERVER
