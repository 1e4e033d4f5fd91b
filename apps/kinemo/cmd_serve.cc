// kinemo serve [--host 127.0.0.1] [--port 8080] [--templates DIR] [--web DIR]: the HTTP
// server of the live coach (docs/API.md). Stops gracefully on SIGINT / SIGTERM.
#include "kinemo/config.h"

#if KINEMO_HAVE_SERVER

#include <csignal>
#include <filesystem>

#include <fmt/format.h>
#include <pthread.h>

#include "command.h"
#include "kinemo/server/server.h"

namespace kinemo::cli {
namespace {

struct ServeArgs {
  server::ServerOptions options;
  std::string templates_dir;
  std::string web_dir;
};

// The repository's defaults when run from a source checkout: templates/ and web/dist.
std::string DefaultIfExists(const std::filesystem::path& path) {
  std::error_code error;
  return std::filesystem::is_directory(path, error) ? path.string() : std::string();
}

int RunServe(ServeArgs& args) {
  server::ServerOptions options = args.options;
  const std::filesystem::path source = std::filesystem::path(KINEMO_SOURCE_DATA_DIR).parent_path();
  options.templates_dir = !args.templates_dir.empty() ? args.templates_dir
                                                      : DefaultIfExists(source / "templates");
  options.web_dir = !args.web_dir.empty() ? args.web_dir : DefaultIfExists(source / "web" / "dist");

  // SIGINT/SIGTERM are blocked in every thread (the server's threads inherit the mask) and
  // taken synchronously here, so shutdown runs as ordinary code, not in a signal handler.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  server::Server server(options);
  const int port = server.Start();
  fmt::print("kinemo serve: listening on http://{}:{}/ ({} exercises from {}, web files from {})\n",
             options.host, port, server.num_actions(),
             options.templates_dir.empty() ? "nowhere" : options.templates_dir.string(),
             options.web_dir.empty() ? "nowhere" : options.web_dir.string());
  std::fflush(stdout);
  int signal_number = 0;
  sigwait(&signals, &signal_number);
  fmt::print("kinemo serve: {} received, stopping\n", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
  std::fflush(stdout);
  server.Stop();
  fmt::print("kinemo serve: stopped\n");
  return kExitOk;
}

const CommandRegistration kServeRegistration(80, [](CLI::App& app) -> CommandRunner {
  auto args = std::make_shared<ServeArgs>();
  auto* cmd = app.add_subcommand("serve", "HTTP server: REST API, live sessions, web coach");
  cmd->add_option("--host", args->options.host, "address to bind (loopback by default)")
      ->capture_default_str();
  cmd->add_option("--port", args->options.port, "TCP port; 0 = any free port")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  cmd->add_option("--templates", args->templates_dir,
                  "directory of template JSON files (default: the checkout's templates/)");
  cmd->add_option("--web", args->web_dir, "directory of the built web coach (default: web/dist)");
  cmd->add_option("--max-sessions", args->options.max_sessions, "concurrent live sessions")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--idle-timeout", args->options.session_idle_timeout_s,
                  "seconds after which an idle session is removed")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--threads", args->options.worker_threads,
                  "HTTP worker threads (bounds concurrent connections)")
      ->check(CLI::Range(2, 4096))
      ->capture_default_str();
  return [args] { return RunServe(*args); };
});

}  // namespace
}  // namespace kinemo::cli

#endif  // KINEMO_HAVE_SERVER
