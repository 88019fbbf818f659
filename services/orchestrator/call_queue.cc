#include "services/orchestrator/call_queue.h"

#include <utility>

namespace sitenav::orchestrator {

CallQueue::CallQueue(size_t max_waiting) : max_waiting_(max_waiting < 1 ? 1 : max_waiting) {}

CallQueue::~CallQueue() {
  Abandon();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (worker_.joinable()) worker_.join();
}

std::optional<CallOutcome> CallQueue::Push(Call call) {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return failure_ || waiting_.size() < max_waiting_; });
  if (failure_) return failure_;
  waiting_.push_back(std::move(call));
  if (!worker_.joinable()) worker_ = std::thread([this] { Work(); });
  lock.unlock();
  changed_.notify_all();
  return std::nullopt;
}

std::optional<CallOutcome> CallQueue::Drain() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return failure_ || (waiting_.empty() && !running_); });
  return failure_;
}

void CallQueue::Abandon() {
  std::unique_lock<std::mutex> lock(mutex_);
  waiting_.clear();
  ++generation_;
  changed_.wait(lock, [&] { return !running_; });
  failure_.reset();
  changed_.notify_all();
}

void CallQueue::Work() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    changed_.wait(lock, [&] { return stopping_ || !waiting_.empty(); });
    if (stopping_) return;
    Call call = std::move(waiting_.front());
    waiting_.pop_front();
    running_ = true;
    const uint64_t generation = generation_;
    lock.unlock();
    changed_.notify_all();  // room for a Push
    CallOutcome outcome = call();
    call = nullptr;  // what it captured goes before the caller hears it is done
    lock.lock();
    running_ = false;
    if (!outcome.status.ok() && generation == generation_ && !failure_) {
      failure_ = std::move(outcome);
      waiting_.clear();
    }
    changed_.notify_all();
  }
}

}  // namespace sitenav::orchestrator
