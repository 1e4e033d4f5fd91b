#include "session_registry.h"

#include <random>

#include <fmt/format.h>

namespace kinemo::server::internal {
namespace {

void MarkRemoved(SessionEntry& entry) {
  entry.removed = true;
  entry.channel.Close();  // ends the session's SSE streams
}

}  // namespace

std::string SessionRegistry::NewId() {
  // 128 bits from the OS entropy source (getrandom on Linux): ids are capabilities
  // (knowing one is what lets a client use the session), so they must not be guessable
  // from other ids, which a seeded PRNG's outputs would be.
  std::random_device device;
  std::uint64_t high = (static_cast<std::uint64_t>(device()) << 32) | device();
  std::uint64_t low = (static_cast<std::uint64_t>(device()) << 32) | device();
  return fmt::format("{:016x}{:016x}", high, low);
}

std::shared_ptr<SessionEntry> SessionRegistry::Add(const std::string& action,
                                                   stream::Session session,
                                                   int max_subscribers, int queue_capacity) {
  std::lock_guard lock(mutex_);
  if (static_cast<int>(sessions_.size()) >= max_sessions_) return nullptr;
  std::string id;
  do {
    id = NewId();
  } while (sessions_.count(id) > 0);
  auto entry = std::make_shared<SessionEntry>(id, action, std::move(session), max_subscribers,
                                              queue_capacity);
  entry->Touch();
  sessions_.emplace(id, entry);
  return entry;
}

std::shared_ptr<SessionEntry> SessionRegistry::Find(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

bool SessionRegistry::Remove(const std::string& id) {
  std::shared_ptr<SessionEntry> entry;
  {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return false;
    entry = std::move(it->second);
    sessions_.erase(it);
  }
  MarkRemoved(*entry);
  return true;
}

int SessionRegistry::RemoveIdle(Clock::duration idle_timeout) {
  const std::int64_t now = Clock::now().time_since_epoch().count();
  const std::int64_t limit = std::chrono::duration_cast<Clock::duration>(idle_timeout).count();
  std::vector<std::shared_ptr<SessionEntry>> expired;
  {
    std::lock_guard lock(mutex_);
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      // A session with an open SSE stream is in use even when no frames arrive.
      const bool watched = it->second->channel.num_subscribers() > 0;
      if (!watched && now - it->second->last_used_ns.load() > limit) {
        expired.push_back(std::move(it->second));
        it = sessions_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (auto& entry : expired) MarkRemoved(*entry);
  return static_cast<int>(expired.size());
}

void SessionRegistry::RemoveAll() {
  std::map<std::string, std::shared_ptr<SessionEntry>> all;
  {
    std::lock_guard lock(mutex_);
    all.swap(sessions_);
  }
  for (auto& [id, entry] : all) MarkRemoved(*entry);
}

int SessionRegistry::size() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(sessions_.size());
}

}  // namespace kinemo::server::internal
