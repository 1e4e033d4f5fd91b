// The kinemo HTTP server: REST API under /api/v1 (docs/API.md), a Server-Sent Events push
// channel per live session, and the static files of the web coach (web/dist).
//
// Built on cpp-httplib (Debian libcpp-httplib-dev): a thread pool serves connections;
// every live session has its own lock, so sessions are processed in parallel and never
// see each other's state. All input is untrusted: bodies and frame batches are size
// limited, JSON is validated field by field, errors are 4xx responses with a JSON body
// {"error": {"code": ..., "message": ...}}.
#pragma once

#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

namespace kinemo::server {

struct ServerOptions {
  // Loopback by default: a coaching server holds body data and must be exposed on
  // purpose (`--host 0.0.0.0`).
  std::string host = "127.0.0.1";
  // 0 = an ephemeral port chosen by the OS (tests); see Server::port().
  int port = 8080;
  // Directory of template JSON files (eval module format); every *.json is loaded at
  // start, its `action` field is the action id. Empty = no templates.
  std::filesystem::path templates_dir;
  // Directory of the built web coach (web/dist); empty = no static files.
  std::filesystem::path web_dir;
  // Largest accepted request body. 8 MiB holds a 5-minute 25-joint recording in native
  // CSV (~9000 frames x 25 x 4 numbers); larger uploads get 413.
  std::size_t max_body_bytes = std::size_t{8} << 20;
  // Most frames in one POST .../frames (a client batching 10 s at 30 Hz sends 300).
  int max_frames_per_request = 600;
  // Concurrent live sessions; one more gets 429. Each holds a fitter and a DTW matcher
  // (~100 KiB), so 256 is far from a memory limit but bounds abuse.
  int max_sessions = 256;
  // A session without any request (frames, summary, events) for this long is removed.
  double session_idle_timeout_s = 300.0;
  // Worker threads of the HTTP server. Each open keep-alive connection or SSE stream
  // holds one while it is active, so this bounds concurrent live clients.
  int worker_threads = 64;
  // Open SSE streams per session (a dashboard and a phone, say).
  int max_subscribers_per_session = 4;
  // Pushed results buffered per SSE subscriber; a subscriber that falls this far behind
  // is disconnected (with a final "overflow" event) rather than growing without bound.
  int subscriber_queue_frames = 1024;
  // Seconds between SSE comment lines that keep idle connections open through proxies.
  double sse_heartbeat_s = 10.0;
  // Socket read/write timeouts, and how long an idle keep-alive connection is held.
  int socket_timeout_s = 10;
  int keep_alive_timeout_s = 5;
  // Requests per keep-alive connection (httplib's default of 5 would make a 30 Hz client
  // reconnect every 1/6 s).
  int keep_alive_max_requests = 100000;

  bool IsValid(std::string* error) const;
};

class Server {
 public:
  // Loads the templates and prepares the routes; throws kinemo::Error when the options
  // are invalid or a template file is unreadable.
  explicit Server(const ServerOptions& options);
  ~Server();  // stops the server if running
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds the socket (throws IoError when the address cannot be bound) and serves on a
  // background thread. Returns the bound port.
  int Start();
  // Graceful stop: refuses new connections, ends SSE streams, lets running requests
  // finish, joins the threads. Idempotent; safe to call from any thread but a handler.
  void Stop();
  // Blocks until the server has stopped.
  void Wait();

  int port() const;
  bool running() const;
  // Number of templates loaded and of live sessions (for tests and /health).
  int num_actions() const;
  int num_sessions() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kinemo::server
