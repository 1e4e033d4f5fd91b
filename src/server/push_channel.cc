#include "push_channel.h"

#include <algorithm>

namespace kinemo::server::internal {

PullStatus PushChannel::Subscriber::Pull(std::chrono::milliseconds wait,
                                         std::vector<std::string>* out) {
  std::unique_lock lock(channel_->mutex_);
  const auto ready = [&] { return !queue_.empty() || overflowed_ || channel_->closed_; };
  channel_->changed_.wait_for(lock, wait, ready);
  // Deliver what was queued before reporting the end, so the last frames are not lost.
  if (!queue_.empty()) {
    for (auto& message : queue_) out->push_back(std::move(message));
    queue_.clear();
    return PullStatus::kMessages;
  }
  if (overflowed_) return PullStatus::kOverflow;
  if (channel_->closed_) return PullStatus::kClosed;
  return PullStatus::kTimeout;
}

std::shared_ptr<PushChannel::Subscriber> PushChannel::Subscribe() {
  std::lock_guard lock(mutex_);
  if (closed_ || static_cast<int>(subscribers_.size()) >= max_subscribers_) return nullptr;
  std::shared_ptr<Subscriber> subscriber(new Subscriber(this));
  subscribers_.push_back(subscriber);
  return subscriber;
}

void PushChannel::Unsubscribe(const std::shared_ptr<Subscriber>& subscriber) {
  std::lock_guard lock(mutex_);
  subscribers_.erase(std::remove(subscribers_.begin(), subscribers_.end(), subscriber),
                     subscribers_.end());
}

void PushChannel::Publish(const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    if (closed_ || subscribers_.empty()) return;
    for (auto& subscriber : subscribers_) {
      if (subscriber->overflowed_) continue;
      if (static_cast<int>(subscriber->queue_.size()) >= queue_capacity_) {
        // A slow reader is dropped, not allowed to grow memory or stall the session.
        subscriber->overflowed_ = true;
        subscriber->queue_.clear();
        continue;
      }
      subscriber->queue_.push_back(message);
    }
  }
  changed_.notify_all();
}

void PushChannel::Close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
  }
  changed_.notify_all();
}

int PushChannel::num_subscribers() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(subscribers_.size());
}

}  // namespace kinemo::server::internal
