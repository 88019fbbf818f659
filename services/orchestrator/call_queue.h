// Calls that run one after another, in the order queued, on a background thread: a policy's map writes
// (value updates and depth integration of each frame), which the control loop need not wait for until it
// reads the map.
//
//   CallQueue writes(/*max_waiting=*/2);
//   if (auto failed = writes.Push([=] { return CallOutcome{"IntegrateDepth", stub->IntegrateDepth(...)}; })) {
//     return episode.CallFailed("mapping", failed->what, failed->status);
//   }
//   ...
//   if (auto failed = writes.Drain()) ...;   // before reading what the writes changed
//
// The first failure stops the queue: the calls still waiting are dropped, and every later Push and Drain
// returns that failure. Push waits while `max_waiting` calls wait to run, which bounds how far the
// caller runs ahead of the writes (and the memory they hold).
#ifndef SITENAV_SERVICES_ORCHESTRATOR_CALL_QUEUE_H_
#define SITENAV_SERVICES_ORCHESTRATOR_CALL_QUEUE_H_

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

#include "grpcpp/support/status.h"

namespace sitenav::orchestrator {

// What a queued call did: the RPC it made last (its method name, for the failure record) and its status.
struct CallOutcome {
  const char* what = "";
  grpc::Status status;
};

class CallQueue {
 public:
  using Call = std::function<CallOutcome()>;

  explicit CallQueue(size_t max_waiting);
  // Drops the waiting calls and waits for the running one (Abandon).
  ~CallQueue();
  CallQueue(const CallQueue&) = delete;
  CallQueue& operator=(const CallQueue&) = delete;

  // Queues `call` behind the others, first waiting while max_waiting calls wait. Returns the first failure
  // of an earlier call instead (and drops `call`).
  std::optional<CallOutcome> Push(Call call);
  // Waits until every queued call has run; returns the first failure, if any.
  std::optional<CallOutcome> Drain();
  // Drops the calls that have not started and waits for the running one, whose outcome no longer counts.
  // The queue takes calls again afterwards.
  void Abandon();

 private:
  void Work();

  const size_t max_waiting_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Call> waiting_;
  bool running_ = false;
  bool stopping_ = false;
  uint64_t generation_ = 0;  // bumped by Abandon: a call started before it does not record a failure
  std::optional<CallOutcome> failure_;
  std::thread worker_;  // started by the first Push
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_CALL_QUEUE_H_
