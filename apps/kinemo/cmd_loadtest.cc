// kinemo loadtest FILE --action ID [--templates DIR | --port P] [--sessions 1,2,4,...]
//   [--duration S] [--rate HZ] [--json]: N concurrent live sessions, each streaming FILE's
// frames at HZ on loopback, for S seconds per step; reports per-step latency percentiles
// and the largest N with p99 < 33 ms and nothing dropped. Bounded: it stops by itself.
#include "kinemo/config.h"

#if KINEMO_HAVE_SERVER

#include <algorithm>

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
    const int most = *std::max_element(options.session_counts.begin(), options.session_counts.end());
    // One worker per streaming connection, plus room for the rest.
    server_options.worker_threads = most + 8;
    server_options.max_sessions = std::max(server_options.max_sessions, most + 8);
    local = std::make_unique<server::Server>(server_options);
    options.port = local->Start();
  } else {
    options.port = args.port;
  }
  if (!args.json)
    fmt::print("load test: {} frames of {} ({}), {} frames/s per session, {} s per step, server "
               "{}:{}{}\n",
               motion.num_frames(), args.file, options.layout, options.frame_rate_hz,
               options.step_duration_s, options.host, options.port,
               local ? " (in this process)" : "");
  const server::LoadTestSummary summary = server::RunLoadTest(options, motion);
  if (args.json) {
    nlohmann::json j;
    j["steps"] = nlohmann::json::array();
    for (const auto& s : summary.steps)
      j["steps"].push_back({{"sessions", s.sessions}, {"frames_sent", s.frames_sent},
                            {"frames_dropped", s.frames_dropped}, {"frames_late", s.frames_late},
                            {"p50_ms", s.p50_ms}, {"p90_ms", s.p90_ms}, {"p99_ms", s.p99_ms},
                            {"max_ms", s.max_ms}, {"achieved_rate_hz", s.achieved_rate_hz},
                            {"passed", s.passed}});
    j["largest_passing_sessions"] = summary.largest_passing_sessions;
    j["message"] = summary.message;
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{:>8} {:>8} {:>8} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8}  {}\n", "sessions", "sent",
               "dropped", "late", "p50 ms", "p90 ms", "p99 ms", "max ms", "rate Hz", "result");
    for (const auto& s : summary.steps)
      fmt::print("{:>8} {:>8} {:>8} {:>6} {:>8.2f} {:>8.2f} {:>8.2f} {:>8.2f} {:>8.2f}  {}\n",
                 s.sessions, s.frames_sent, s.frames_dropped, s.frames_late, s.p50_ms, s.p90_ms,
                 s.p99_ms, s.max_ms, s.achieved_rate_hz, s.passed ? "pass" : "FAIL");
    fmt::print("{}\n", summary.message);
  }
  if (local) local->Stop();
  return kExitOk;
}

const CommandRegistration kRegistration(81, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<LoadTestArgs>();
  auto* cmd = app.add_subcommand(
      "loadtest", "bounded load test of the live API on loopback (N sessions x 30 frames/s)");
  cmd->add_option("FILE", args->file, "motion streamed by every session (looped)")->required();
  cmd->add_option("--action", args->options.action, "action id of the sessions")->required();
  cmd->add_option("--templates", args->templates_dir, "templates of a server started here");
  cmd->add_option("--port", args->port, "port of a running server on 127.0.0.1 instead")
      ->check(CLI::Range(1, 65535));
  cmd->add_option("--sessions", args->options.session_counts, "session counts to try, in order")
      ->delimiter(',')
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
