// The live sessions of a server: creation with a limit, lookup by unguessable id, idle
// expiry, removal. Internal to the server module.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "kinemo/stream/session.h"
#include "push_channel.h"

namespace kinemo::server::internal {

using Clock = std::chrono::steady_clock;

// One live session. `mutex` serialises frame processing of this session only; other
// sessions proceed in parallel. The entry is shared, so a request that holds it keeps it
// alive even if the session is deleted meanwhile (it then sees `removed`).
struct SessionEntry {
  SessionEntry(std::string session_id, std::string action_id, stream::Session live_session,
               int max_subscribers, int queue_capacity)
      : id(std::move(session_id)),
        action(std::move(action_id)),
        session(std::move(live_session)),
        channel(max_subscribers, queue_capacity) {}

  const std::string id;
  const std::string action;
  std::mutex mutex;         // guards `session`
  stream::Session session;
  PushChannel channel;      // own lock
  std::atomic<std::int64_t> last_used_ns{0};
  std::atomic<bool> removed{false};

  void Touch() { last_used_ns = Clock::now().time_since_epoch().count(); }
};

class SessionRegistry {
 public:
  explicit SessionRegistry(int max_sessions) : max_sessions_(max_sessions) {}

  // Adds a session under a fresh random id; nullptr when the registry is full.
  std::shared_ptr<SessionEntry> Add(const std::string& action, stream::Session session,
                                    int max_subscribers, int queue_capacity);
  std::shared_ptr<SessionEntry> Find(const std::string& id) const;  // nullptr if unknown
  bool Remove(const std::string& id);
  // Removes sessions idle for longer than `idle_timeout`; returns how many.
  int RemoveIdle(Clock::duration idle_timeout);
  void RemoveAll();
  int size() const;

 private:
  static std::string NewId();

  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<SessionEntry>> sessions_;
  const int max_sessions_;
};

}  // namespace kinemo::server::internal
