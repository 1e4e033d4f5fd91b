#include "kinemo/server/server.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "action_library.h"
#include "json_codec.h"
#include "kinemo/config.h"
#include "kinemo/core/error.h"
#include "kinemo/io/native_csv.h"
#include "kinemo/io/native_json.h"
#include "session_registry.h"
#include "static_files.h"

// After every header that includes Eigen: httplib pulls in <resolv.h>, whose `_res` macro
// would rewrite a parameter name inside Eigen's templates.
#include <httplib.h>

namespace kinemo::server {

using internal::HttpError;
using nlohmann::json;

bool ServerOptions::IsValid(std::string* error) const {
  const auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (host.empty()) return fail("host must not be empty");
  if (port < 0 || port > 65535) return fail(fmt::format("port {} outside 0..65535", port));
  if (max_body_bytes < 1024) return fail("max_body_bytes must be at least 1024");
  if (max_frames_per_request < 1) return fail("max_frames_per_request must be >= 1");
  if (max_sessions < 1) return fail("max_sessions must be >= 1");
  if (!(session_idle_timeout_s > 0.0)) return fail("session_idle_timeout_s must be > 0");
  if (worker_threads < 2) return fail("worker_threads must be >= 2");
  if (max_subscribers_per_session < 0) return fail("max_subscribers_per_session must be >= 0");
  if (subscriber_queue_frames < 1) return fail("subscriber_queue_frames must be >= 1");
  if (!(sse_heartbeat_s > 0.0)) return fail("sse_heartbeat_s must be > 0");
  if (socket_timeout_s < 1 || keep_alive_timeout_s < 1)
    return fail("socket and keep-alive timeouts must be >= 1 s");
  if (keep_alive_max_requests < 1) return fail("keep_alive_max_requests must be >= 1");
  return true;
}

namespace {

// How often an SSE stream checks for server shutdown while no result arrives, and how
// often idle sessions are swept.
constexpr auto kSsePollInterval = std::chrono::milliseconds(200);
constexpr auto kMaxSweepInterval = std::chrono::milliseconds(1000);
// How often Start() checks that the listener thread has begun accepting.
constexpr auto kStartPollInterval = std::chrono::milliseconds(1);

void SendJson(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void SendError(httplib::Response& res, int status, std::string_view code,
               std::string_view message) {
  SendJson(res, status, internal::ErrorBody(status, code, message));
}

const char* StatusCode(int status) {
  switch (status) {
    case 400: return "bad_request";
    case 404: return "not_found";
    case 405: return "method_not_allowed";
    case 413: return "payload_too_large";
    case 414: return "uri_too_long";
    case 429: return "too_many_requests";
    case 431: return "headers_too_large";
    case 503: return "unavailable";
    default: return status >= 500 ? "internal_error" : "error";
  }
}

}  // namespace

struct Server::Impl {
  explicit Impl(const ServerOptions& server_options)
      : options(server_options), registry(server_options.max_sessions) {}

  ServerOptions options;
  internal::ActionLibrary actions;
  std::unique_ptr<internal::StaticFiles> static_files;
  internal::SessionRegistry registry;
  httplib::Server http;
  std::thread listener;
  std::thread sweeper;
  std::mutex state_mutex;
  std::condition_variable state_changed;
  std::atomic<bool> stopping{false};
  std::atomic<bool> listener_returned{false};
  bool started = false;
  bool stopped = false;  // Stop() has begun
  bool joined = false;   // Stop() has finished
  int bound_port = -1;
  // The socket httplib creates to listen on (set by the socket-options hook, which runs
  // before its bind and listen), so Start can raise the listen backlog.
  std::atomic<int> listen_socket{-1};

  void SetUpRoutes();
  // Runs `body`, turning every exception into a JSON error response.
  template <typename Body>
  void Guarded(httplib::Response& res, Body&& body);
  std::shared_ptr<internal::SessionEntry> SessionOr404(const std::string& id);

  void Health(httplib::Response& res);
  void ListActions(httplib::Response& res);
  void GetAction(const httplib::Request& req, httplib::Response& res);
  void ListLayouts(httplib::Response& res);
  void Evaluate(const httplib::Request& req, httplib::Response& res);
  void CreateSession(const httplib::Request& req, httplib::Response& res);
  void PushFrames(const httplib::Request& req, httplib::Response& res);
  void GetSession(const httplib::Request& req, httplib::Response& res);
  void FinishSession(const httplib::Request& req, httplib::Response& res);
  void DeleteSession(const httplib::Request& req, httplib::Response& res);
  void SessionEvents(const httplib::Request& req, httplib::Response& res);
  void StaticFile(const httplib::Request& req, httplib::Response& res);
  void Sweep();
};

template <typename Body>
void Server::Impl::Guarded(httplib::Response& res, Body&& body) {
  try {
    body();
  } catch (const HttpError& e) {
    SendError(res, e.status(), e.code(), e.what());
  } catch (const ParseError& e) {
    SendError(res, 400, "parse_error", e.what());
  } catch (const InvalidArgument& e) {
    SendError(res, 400, "invalid_argument", e.what());
  } catch (const Error& e) {
    SendError(res, 422, "unprocessable", e.what());
  } catch (const std::bad_alloc&) {
    SendError(res, 503, "out_of_memory", "the server ran out of memory for this request");
  } catch (const std::exception& e) {
    SendError(res, 500, "internal_error", e.what());
  }
}

std::shared_ptr<internal::SessionEntry> Server::Impl::SessionOr404(const std::string& id) {
  auto entry = registry.Find(id);
  if (!entry)
    throw HttpError(404, "unknown_session",
                    fmt::format("no session \"{}\" (never created, deleted, or expired after "
                                "{} s idle)",
                                id.substr(0, 64), options.session_idle_timeout_s));
  entry->Touch();
  return entry;
}

void Server::Impl::Health(httplib::Response& res) {
  SendJson(res, 200,
           {{"status", "ok"},
            {"version", KINEMO_VERSION},
            {"actions", actions.size()},
            {"sessions", registry.size()},
            {"max_sessions", options.max_sessions}});
}

void Server::Impl::ListActions(httplib::Response& res) {
  json list = json::array();
  for (const auto& id : actions.ids()) list.push_back(actions.Describe(id, false));
  SendJson(res, 200, {{"actions", std::move(list)}});
}

void Server::Impl::GetAction(const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  if (!actions.Find(id))
    throw HttpError(404, "unknown_action", fmt::format("no action \"{}\"", id.substr(0, 64)));
  SendJson(res, 200, actions.Describe(id, true));
}

void Server::Impl::ListLayouts(httplib::Response& res) {
  json list = json::array();
  for (const auto& id : RegisteredLayoutIds()) {
    const LayoutPtr layout = GetLayout(id);
    list.push_back({{"id", id}, {"joints", layout->joint_names()}, {"parents", layout->parents()}});
  }
  SendJson(res, 200, {{"layouts", std::move(list)}});
}

void Server::Impl::Evaluate(const httplib::Request& req, httplib::Response& res) {
  if (!req.has_param("action"))
    throw HttpError(400, "missing_parameter", "expected ?action=ID (see GET /api/v1/actions)");
  const std::string id = req.get_param_value("action");
  if (!actions.Find(id))
    throw HttpError(404, "unknown_action", fmt::format("no action \"{}\"", id.substr(0, 64)));
  if (req.body.empty()) throw HttpError(400, "empty", "request body: expected a recording");
  // The body is native JSON or native CSV (docs/FORMATS.md): the Content-Type decides,
  // else the first non-blank character ('{' = JSON).
  std::string content_type = req.get_header_value("Content-Type");
  bool is_json = content_type.find("json") != std::string::npos;
  if (content_type.find("csv") == std::string::npos && !is_json) {
    const auto first = req.body.find_first_not_of(" \t\r\n");
    is_json = first != std::string::npos && req.body[first] == '{';
  }
  if (is_json) internal::CheckJsonDepth(req.body);
  const Motion motion = is_json ? io::ParseNativeJson(req.body, "request body")
                                : io::ParseNativeCsv(req.body, "request body");
  if (motion.empty()) throw HttpError(400, "empty", "request body: the recording has no frames");
  res.status = 200;
  res.set_content(actions.Evaluate(id, motion, "request body"), "application/json");
}

void Server::Impl::CreateSession(const httplib::Request& req, httplib::Response& res) {
  const json body = internal::ParseJsonObject(req.body);
  const std::string action = internal::RequiredString(body, "action");
  const std::string layout_id = internal::RequiredString(body, "layout");
  auto exercise = actions.Find(action);
  if (!exercise)
    throw HttpError(404, "unknown_action",
                    fmt::format("no action \"{}\" (see GET /api/v1/actions)", action.substr(0, 64)));
  LayoutPtr layout = FindLayout(layout_id);
  if (!layout) {
    std::string known;
    for (const auto& id : RegisteredLayoutIds()) known += (known.empty() ? "" : ", ") + id;
    throw HttpError(422, "unknown_layout",
                    fmt::format("unknown layout \"{}\"; known: {}", layout_id.substr(0, 64), known));
  }
  stream::SessionOptions session_options;
  if (const auto it = body.find("fit_skeleton"); it != body.end()) {
    if (!it->is_boolean())
      throw HttpError(400, "wrong_type", "request body: \"fit_skeleton\" must be true or false");
    session_options.fit_skeleton = it->get<bool>();
  }
  stream::Session session(exercise, layout, session_options);  // throws on a bad layout
  const std::vector<std::string> angle_names = session.angle_names();
  auto entry = registry.Add(action, std::move(session), options.max_subscribers_per_session,
                            options.subscriber_queue_frames);
  if (!entry)
    throw HttpError(429, "too_many_sessions",
                    fmt::format("the server holds its maximum of {} live sessions; delete one "
                                "or wait for idle ones to expire",
                                options.max_sessions));
  const std::string base = "/api/v1/sessions/" + entry->id;
  SendJson(res, 201,
           {{"id", entry->id},
            {"action", action},
            {"layout", layout->id()},
            {"joints", layout->joint_names()},
            {"parents", layout->parents()},
            {"angles", angle_names},
            {"idle_timeout_s", options.session_idle_timeout_s},
            {"max_frames_per_request", options.max_frames_per_request},
            {"links", {{"frames", base + "/frames"}, {"events", base + "/events"},
                       {"summary", base}, {"finish", base + "/finish"}}}});
}

void Server::Impl::PushFrames(const httplib::Request& req, httplib::Response& res) {
  auto entry = SessionOr404(req.matches[1]);
  const json body = internal::ParseJsonObject(req.body);
  json results = json::array();
  {
    std::lock_guard lock(entry->mutex);
    if (entry->removed) throw HttpError(404, "unknown_session", "the session was just deleted");
    const auto frames =
        internal::ParseFrames(body, entry->session.layout(), options.max_frames_per_request);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      stream::FrameResult result;
      try {
        result = entry->session.Push(frames[i]);
      } catch (const InvalidArgument& e) {
        // Frames before this one were processed; say how many so the client can resync.
        throw HttpError(400, "bad_frame", fmt::format("frames[{}]: {} ({} earlier frames of "
                                                      "this request were accepted)",
                                                      i, e.what(), i));
      }
      json encoded = internal::ToJson(result);
      entry->channel.Publish("event: frame\ndata: " + encoded.dump() + "\n\n");
      results.push_back(std::move(encoded));
    }
  }
  entry->Touch();
  SendJson(res, 200, {{"results", std::move(results)}});
}

void Server::Impl::GetSession(const httplib::Request& req, httplib::Response& res) {
  auto entry = SessionOr404(req.matches[1]);
  std::lock_guard lock(entry->mutex);
  json summary = internal::ToJson(entry->session.Summary());
  summary["id"] = entry->id;
  SendJson(res, 200, summary);
}

void Server::Impl::FinishSession(const httplib::Request& req, httplib::Response& res) {
  auto entry = SessionOr404(req.matches[1]);
  std::lock_guard lock(entry->mutex);
  json events = json::array();
  for (const auto& event : entry->session.Finish()) events.push_back(internal::ToJson(event));
  if (!events.empty())
    entry->channel.Publish("event: finish\ndata: " + json{{"events", events}}.dump() + "\n\n");
  json summary = internal::ToJson(entry->session.Summary());
  summary["id"] = entry->id;
  SendJson(res, 200, {{"events", std::move(events)}, {"summary", std::move(summary)}});
}

void Server::Impl::DeleteSession(const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  auto entry = SessionOr404(id);
  json summary;
  {
    std::lock_guard lock(entry->mutex);
    summary = internal::ToJson(entry->session.Summary());
  }
  summary["id"] = id;
  if (!registry.Remove(id)) throw HttpError(404, "unknown_session", "the session was just deleted");
  SendJson(res, 200, {{"deleted", id}, {"summary", std::move(summary)}});
}

void Server::Impl::SessionEvents(const httplib::Request& req, httplib::Response& res) {
  auto entry = SessionOr404(req.matches[1]);
  auto subscriber = entry->channel.Subscribe();
  if (!subscriber)
    throw HttpError(429, "too_many_subscribers",
                    fmt::format("at most {} event streams per session",
                                options.max_subscribers_per_session));
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");
  const auto heartbeat = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::duration<double>(options.sse_heartbeat_s));
  auto last_write = std::make_shared<std::chrono::steady_clock::time_point>();
  auto opened = std::make_shared<bool>(false);
  res.set_chunked_content_provider(
      "text/event-stream",
      [this, entry, subscriber, heartbeat, last_write, opened](std::size_t,
                                                               httplib::DataSink& sink) {
        const auto write = [&](const std::string& text) {
          *last_write = std::chrono::steady_clock::now();
          return sink.write(text.data(), text.size());
        };
        if (!*opened) {
          *opened = true;
          return write(fmt::format("retry: 2000\nevent: open\ndata: {}\n\n",
                                   json{{"id", entry->id}, {"action", entry->action}}.dump()));
        }
        if (stopping) {
          write("event: end\ndata: {\"reason\":\"server_stopping\"}\n\n");
          sink.done();
          return true;
        }
        std::vector<std::string> messages;
        switch (subscriber->Pull(kSsePollInterval, &messages)) {
          case internal::PullStatus::kMessages:
            for (const auto& message : messages)
              if (!write(message)) return false;
            return true;
          case internal::PullStatus::kTimeout:
            if (std::chrono::steady_clock::now() - *last_write >= heartbeat)
              return write(": heartbeat\n\n");
            return sink.is_writable();
          case internal::PullStatus::kClosed:
            write("event: end\ndata: {\"reason\":\"session_closed\"}\n\n");
            sink.done();
            return true;
          case internal::PullStatus::kOverflow:
            write("event: end\ndata: {\"reason\":\"overflow\"}\n\n");
            sink.done();
            return true;
        }
        return false;
      },
      [entry, subscriber](bool) { entry->channel.Unsubscribe(subscriber); });
}

void Server::Impl::StaticFile(const httplib::Request& req, httplib::Response& res) {
  if (req.path.rfind("/api/", 0) == 0 || req.path == "/api")
    throw HttpError(404, "unknown_endpoint",
                    fmt::format("no endpoint {} {} (see docs/API.md)", req.method,
                                req.path.substr(0, 128)));
  if (!static_files) throw HttpError(404, "not_found", "this server serves no web files (--web)");
  auto file = static_files->Find(req.path);
  if (!file) throw HttpError(404, "not_found", "no such file");
  res.status = 200;
  res.set_content(std::move(file->content), file->mime_type.c_str());
}

void Server::Impl::SetUpRoutes() {
  const auto route = [this](auto method) {
    return [this, method](const httplib::Request& req, httplib::Response& res) {
      Guarded(res, [&] { (this->*method)(req, res); });
    };
  };
  http.Get("/api/v1/health", [this](const httplib::Request&, httplib::Response& res) {
    Guarded(res, [&] { Health(res); });
  });
  http.Get("/api/v1/actions", [this](const httplib::Request&, httplib::Response& res) {
    Guarded(res, [&] { ListActions(res); });
  });
  http.Get(R"(/api/v1/actions/([^/]+))", route(&Impl::GetAction));
  http.Get("/api/v1/layouts", [this](const httplib::Request&, httplib::Response& res) {
    Guarded(res, [&] { ListLayouts(res); });
  });
  http.Post("/api/v1/evaluate", route(&Impl::Evaluate));
  http.Post("/api/v1/sessions", route(&Impl::CreateSession));
  http.Post(R"(/api/v1/sessions/([^/]+)/frames)", route(&Impl::PushFrames));
  http.Post(R"(/api/v1/sessions/([^/]+)/finish)", route(&Impl::FinishSession));
  http.Get(R"(/api/v1/sessions/([^/]+)/events)", route(&Impl::SessionEvents));
  http.Get(R"(/api/v1/sessions/([^/]+))", route(&Impl::GetSession));
  http.Delete(R"(/api/v1/sessions/([^/]+))", route(&Impl::DeleteSession));
  http.Get(R"(/.*)", route(&Impl::StaticFile));
  // Everything httplib rejects itself (unknown route or method, 413 body too large,
  // malformed request line) gets the same JSON error shape as the handlers' errors.
  http.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    std::string message = fmt::format("{} {}: {}", req.method, req.path.substr(0, 128),
                                      StatusCode(res.status));
    if (res.status == 404) message += " (see docs/API.md)";
    SendError(res, res.status, StatusCode(res.status), message);
  });
  http.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
        SendError(res, 500, "internal_error", "unexpected error while handling the request");
      });
  http.set_payload_max_length(options.max_body_bytes);
  http.set_read_timeout(options.socket_timeout_s, 0);
  http.set_write_timeout(options.socket_timeout_s, 0);
  http.set_keep_alive_timeout(options.keep_alive_timeout_s);
  http.set_keep_alive_max_count(static_cast<std::size_t>(options.keep_alive_max_requests));
  http.set_tcp_nodelay(true);  // small per-frame responses must not wait for Nagle
  // httplib's default sets SO_REUSEPORT on Linux, which lets a second server bind the same
  // port and silently take half of its connections (two `kinemo serve` on 8080 would
  // both "start"). SO_REUSEADDR alone still allows a restart while old connections sit
  // in TIME_WAIT, but a port another process listens on is an error (Start throws).
  http.set_socket_options([this](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    listen_socket = sock;
  });
  const int threads = options.worker_threads;
  http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
}

void Server::Impl::Sweep() {
  const auto timeout = std::chrono::duration_cast<internal::Clock::duration>(
      std::chrono::duration<double>(options.session_idle_timeout_s));
  const auto interval = std::min<internal::Clock::duration>(kMaxSweepInterval, timeout / 4);
  std::unique_lock lock(state_mutex);
  while (!stopping) {
    state_changed.wait_for(lock, interval, [this] { return stopping.load(); });
    if (stopping) break;
    lock.unlock();
    registry.RemoveIdle(timeout);
    lock.lock();
  }
}

Server::Server(const ServerOptions& options) : impl_(std::make_unique<Impl>(options)) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("server options: " + error);
  if (!options.templates_dir.empty())
    impl_->actions = internal::ActionLibrary::Load(options.templates_dir);
  if (!options.web_dir.empty())
    impl_->static_files = std::make_unique<internal::StaticFiles>(options.web_dir);
  impl_->SetUpRoutes();
}

Server::~Server() { Stop(); }

int Server::Start() {
  std::lock_guard lock(impl_->state_mutex);
  if (impl_->started) throw InvalidArgument("server already started");
  const auto& options = impl_->options;
  int port = options.port;
  if (port == 0) {
    port = impl_->http.bind_to_any_port(options.host);
  } else if (!impl_->http.bind_to_port(options.host, port)) {
    port = -1;
  }
  if (port <= 0)
    throw IoError(fmt::format("cannot listen on {}:{} (address in use or not local?)",
                              options.host, options.port));
  impl_->bound_port = port;
  // Debian's cpp-httplib is a compiled library with CPPHTTPLIB_LISTEN_BACKLOG = 5 built in:
  // a sixth client connecting while the listener is busy has its SYN dropped and retries
  // after a second (the kernel's initial retransmission timeout), e.g. a class of cameras
  // starting together. listen() again on a listening socket only changes its backlog
  // (Linux), so it is raised to the system's limit (net.core.somaxconn).
  const int sock = impl_->listen_socket;
  int accepting = 0;
  socklen_t length = sizeof(accepting);
  if (sock >= 0 && ::getsockopt(sock, SOL_SOCKET, SO_ACCEPTCONN, &accepting, &length) == 0 &&
      accepting)
    ::listen(sock, SOMAXCONN);
  impl_->started = true;
  impl_->listener = std::thread([this] {
    impl_->http.listen_after_bind();
    impl_->listener_returned = true;
  });
  // httplib's stop() only closes the listening socket once listen_after_bind() has marked
  // the server running; a Stop() before that point would leave the listener blocked in
  // accept() and Stop() joining it forever. So Start() returns only once it runs (or
  // the listener has already given up).
  while (!impl_->http.is_running() && !impl_->listener_returned)
    std::this_thread::sleep_for(kStartPollInterval);
  impl_->sweeper = std::thread([this] { impl_->Sweep(); });
  return port;
}

void Server::Stop() {
  {
    std::lock_guard lock(impl_->state_mutex);
    if (!impl_->started || impl_->stopped) return;
    impl_->stopped = true;
    impl_->stopping = true;
  }
  impl_->state_changed.notify_all();
  impl_->registry.RemoveAll();  // ends SSE streams
  impl_->http.stop();           // closes the listening socket; workers finish and join
  if (impl_->listener.joinable()) impl_->listener.join();
  if (impl_->sweeper.joinable()) impl_->sweeper.join();
  {
    std::lock_guard lock(impl_->state_mutex);
    impl_->joined = true;
  }
  impl_->state_changed.notify_all();
}

void Server::Wait() {
  std::unique_lock lock(impl_->state_mutex);
  impl_->state_changed.wait(lock, [this] { return !impl_->started || impl_->joined; });
}

int Server::port() const { return impl_->bound_port; }
bool Server::running() const { return impl_->started && !impl_->stopped; }
int Server::num_actions() const { return impl_->actions.size(); }
int Server::num_sessions() const { return impl_->registry.size(); }

}  // namespace kinemo::server
