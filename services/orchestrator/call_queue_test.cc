#include "services/orchestrator/call_queue.h"

#include <atomic>
#include <chrono>
#include <future>
#include <mutex>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace sitenav::orchestrator {
namespace {

using namespace std::chrono_literals;

// A gate a queued call waits at until the test opens it.
class Gate {
 public:
  void Open() {
    std::lock_guard<std::mutex> lock(mutex_);
    open_ = true;
    opened_.notify_all();
  }
  void Wait() {
    std::unique_lock<std::mutex> lock(mutex_);
    opened_.wait(lock, [&] { return open_; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable opened_;
  bool open_ = false;
};

TEST(CallQueueTest, RunsCallsInOrderOffTheCallersThread) {
  CallQueue queue(2);
  std::mutex mutex;
  std::vector<int> order;
  std::vector<std::thread::id> threads;
  for (int i = 0; i < 20; ++i) {
    ASSERT_FALSE(queue.Push([&, i] {
      std::lock_guard<std::mutex> lock(mutex);
      order.push_back(i);
      threads.push_back(std::this_thread::get_id());
      return CallOutcome{"Call", grpc::Status::OK};
    }));
  }
  EXPECT_FALSE(queue.Drain());
  ASSERT_EQ(order.size(), 20u);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(order[i], i);
  for (const std::thread::id& t : threads) EXPECT_NE(t, std::this_thread::get_id());
}

TEST(CallQueueTest, PushWaitsWhileMaxWaitingCallsWait) {
  CallQueue queue(2);
  Gate gate;
  std::atomic<int> started{0}, ran{0};
  auto blocked = [&] {
    ++started;
    gate.Wait();
    ++ran;
    return CallOutcome{"Blocked", grpc::Status::OK};
  };
  ASSERT_FALSE(queue.Push(blocked));
  while (started == 0) std::this_thread::sleep_for(1ms);  // the worker runs it (and blocks)
  ASSERT_FALSE(queue.Push(blocked));
  ASSERT_FALSE(queue.Push(blocked));
  // One running, two waiting: a fourth Push must wait for the gate.
  std::future<bool> fourth = std::async(std::launch::async, [&] { return !queue.Push(blocked).has_value(); });
  EXPECT_EQ(fourth.wait_for(200ms), std::future_status::timeout) << "Push did not wait for room";
  gate.Open();
  ASSERT_EQ(fourth.wait_for(10s), std::future_status::ready);
  EXPECT_TRUE(fourth.get());
  EXPECT_FALSE(queue.Drain());
  EXPECT_EQ(ran.load(), 4);
}

TEST(CallQueueTest, TheFirstFailureDropsTheRestAndIsReturnedFromThenOn) {
  CallQueue queue(8);
  Gate gate;
  std::atomic<int> ran{0};
  ASSERT_FALSE(queue.Push([&] {
    gate.Wait();
    ++ran;
    return CallOutcome{"IntegrateDepth", grpc::Status(grpc::StatusCode::UNAVAILABLE, "connection refused")};
  }));
  ASSERT_FALSE(queue.Push([&] {
    ++ran;
    return CallOutcome{"UpdateValueMap", grpc::Status::OK};
  }));
  gate.Open();
  const std::optional<CallOutcome> failed = queue.Drain();
  ASSERT_TRUE(failed);
  EXPECT_STREQ(failed->what, "IntegrateDepth");
  EXPECT_EQ(failed->status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(failed->status.error_message(), "connection refused");
  EXPECT_EQ(ran.load(), 1) << "the call queued behind the failure ran";
  const std::optional<CallOutcome> again = queue.Push([&] {
    ++ran;
    return CallOutcome{"Later", grpc::Status::OK};
  });
  ASSERT_TRUE(again);
  EXPECT_STREQ(again->what, "IntegrateDepth");
  EXPECT_FALSE(queue.Drain() == std::nullopt);
  EXPECT_EQ(ran.load(), 1);
}

TEST(CallQueueTest, AbandonDropsWaitingCallsWaitsForTheRunningOneAndForgetsItsFailure) {
  CallQueue queue(8);
  Gate gate;
  std::atomic<int> ran{0};
  std::atomic<bool> started{false};
  ASSERT_FALSE(queue.Push([&] {
    started = true;
    gate.Wait();
    ++ran;
    return CallOutcome{"Running", grpc::Status(grpc::StatusCode::CANCELLED, "gone")};
  }));
  for (int i = 0; i < 3; ++i) {
    ASSERT_FALSE(queue.Push([&] {
      ++ran;
      return CallOutcome{"Waiting", grpc::Status::OK};
    }));
  }
  while (!started) std::this_thread::sleep_for(1ms);
  std::future<void> abandon = std::async(std::launch::async, [&] { queue.Abandon(); });
  EXPECT_EQ(abandon.wait_for(200ms), std::future_status::timeout) << "Abandon did not wait for the running call";
  gate.Open();
  ASSERT_EQ(abandon.wait_for(10s), std::future_status::ready);
  EXPECT_EQ(ran.load(), 1);
  // The running call's failure came after Abandon: it does not count, and the queue works again.
  EXPECT_FALSE(queue.Drain());
  ASSERT_FALSE(queue.Push([&] {
    ++ran;
    return CallOutcome{"After", grpc::Status::OK};
  }));
  EXPECT_FALSE(queue.Drain());
  EXPECT_EQ(ran.load(), 2);
}

TEST(CallQueueTest, DestroyingAQueueWithWaitingCallsDoesNotRunThemOrHang) {
  std::atomic<int> ran{0};
  Gate gate;
  std::future<void> destroyed;
  {
    auto queue = std::make_unique<CallQueue>(4);
    ASSERT_FALSE(queue->Push([&] {
      gate.Wait();
      ++ran;
      return CallOutcome{"Running", grpc::Status::OK};
    }));
    for (int i = 0; i < 3; ++i) {
      ASSERT_FALSE(queue->Push([&] {
        ++ran;
        return CallOutcome{"Waiting", grpc::Status::OK};
      }));
    }
    destroyed = std::async(std::launch::async, [q = std::move(queue)]() mutable { q.reset(); });
  }
  std::this_thread::sleep_for(50ms);
  gate.Open();
  ASSERT_EQ(destroyed.wait_for(10s), std::future_status::ready);
  EXPECT_LE(ran.load(), 1);
}

TEST(CallQueueTest, DrainOfAnUnusedQueueReturnsAtOnce) {
  CallQueue queue(1);
  EXPECT_FALSE(queue.Drain());
}

}  // namespace
}  // namespace sitenav::orchestrator
