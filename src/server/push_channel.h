// Fan-out of one live session's per-frame results to its Server-Sent-Events subscribers.
// Internal to the server module.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace kinemo::server::internal {

// What a subscriber reads next.
enum class PullStatus {
  kMessages,  // `out` holds one or more messages
  kTimeout,   // nothing within the wait (send a heartbeat)
  kClosed,    // the channel was closed (session deleted/expired, server stopping)
  kOverflow,  // this subscriber fell more than its queue behind and is dropped
};

class PushChannel {
 public:
  class Subscriber {
   public:
    // Waits up to `wait` for messages; moves all queued messages into `out`.
    PullStatus Pull(std::chrono::milliseconds wait, std::vector<std::string>* out);

   private:
    friend class PushChannel;
    explicit Subscriber(PushChannel* channel) : channel_(channel) {}
    PushChannel* channel_;  // outlives the subscriber: both are owned by one session entry
    std::deque<std::string> queue_;
    bool overflowed_ = false;
  };

  PushChannel(int max_subscribers, int queue_capacity)
      : max_subscribers_(max_subscribers), queue_capacity_(queue_capacity) {}

  // nullptr when the channel is closed or already has max_subscribers.
  std::shared_ptr<Subscriber> Subscribe();
  void Unsubscribe(const std::shared_ptr<Subscriber>& subscriber);
  // `message` is a complete SSE event ("event: ...\ndata: ...\n\n").
  void Publish(const std::string& message);
  void Close();
  int num_subscribers() const;

 private:
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::vector<std::shared_ptr<Subscriber>> subscribers_;
  bool closed_ = false;
  const int max_subscribers_;
  const int queue_capacity_;
};

}  // namespace kinemo::server::internal
