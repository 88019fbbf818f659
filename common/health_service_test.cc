#include "common/health_service.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"

namespace sitenav {
namespace {

using grpc::health::v1::Health;
using grpc::health::v1::HealthCheckRequest;
using grpc::health::v1::HealthCheckResponse;

constexpr char kEcho[] = "sitenav.test.Echo";

std::chrono::system_clock::time_point In(std::chrono::milliseconds timeout) {
  return std::chrono::system_clock::now() + timeout;
}

// One open Watch stream read synchronously; every read is bounded by the call's deadline.
class WatchStream {
 public:
  WatchStream(Health::Stub& stub, const std::string& service,
              std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
    context_.set_deadline(In(timeout));
    HealthCheckRequest request;
    request.set_service(service);
    reader_ = stub.Watch(&context_, request);
  }
  // The next status, or UNKNOWN when the stream ended.
  HealthCheckResponse::ServingStatus Next() {
    HealthCheckResponse response;
    return reader_->Read(&response) ? response.status() : HealthCheckResponse::UNKNOWN;
  }
  grpc::Status Finish() { return reader_->Finish(); }
  void Cancel() { context_.TryCancel(); }

 private:
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReader<HealthCheckResponse>> reader_;
};

class HealthServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(&health_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ASSERT_GT(port, 0);
    stub_ = Health::NewStub(
        grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
  }

  void TearDown() override {
    if (server_ == nullptr) return;
    health_.EndWatches();
    server_->Shutdown(In(std::chrono::seconds(5)));
  }

  // Check(service): the call status and, when OK, the serving status.
  std::pair<grpc::Status, HealthCheckResponse::ServingStatus> Check(const std::string& service) {
    grpc::ClientContext context;
    context.set_deadline(In(std::chrono::seconds(5)));
    HealthCheckRequest request;
    request.set_service(service);
    HealthCheckResponse response;
    grpc::Status status = stub_->Check(&context, request, &response);
    return {status, response.status()};
  }

  void ExpectCheck(const std::string& service, HealthCheckResponse::ServingStatus expected) {
    auto [status, serving] = Check(service);
    ASSERT_TRUE(status.ok()) << service << ": " << status.error_message();
    EXPECT_EQ(serving, expected) << "service '" << service << "'";
  }

  HealthService health_{{kEcho}};
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<Health::Stub> stub_;
};

// Nothing reports SERVING before the service says it is ready.
TEST_F(HealthServiceTest, StartsNotServing) {
  ExpectCheck("", HealthCheckResponse::NOT_SERVING);
  ExpectCheck(kEcho, HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(health_.Status(""), HealthCheckResponse::NOT_SERVING);
}

// A name that was not registered is NOT_FOUND on Check (and SERVICE_UNKNOWN from Status).
TEST_F(HealthServiceTest, UnknownServiceIsNotFound) {
  auto [status, serving] = Check("sitenav.test.Nope");
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(status.error_message().find("sitenav.test.Nope"), std::string::npos) << status.error_message();
  EXPECT_EQ(health_.Status("sitenav.test.Nope"), HealthCheckResponse::SERVICE_UNKNOWN);
  health_.SetServing(true);  // does not make unknown names known
  EXPECT_EQ(Check("sitenav.test.Nope").first.error_code(), grpc::StatusCode::NOT_FOUND);
}

// SetServing flips the server ("") and every registered service together, both ways.
TEST_F(HealthServiceTest, SetServingChangesEveryName) {
  health_.SetServing(true);
  ExpectCheck("", HealthCheckResponse::SERVING);
  ExpectCheck(kEcho, HealthCheckResponse::SERVING);
  health_.SetServing(false);
  ExpectCheck("", HealthCheckResponse::NOT_SERVING);
  ExpectCheck(kEcho, HealthCheckResponse::NOT_SERVING);
}

// A watcher gets the current status at once, then each change, and Drain() as NOT_SERVING.
TEST_F(HealthServiceTest, WatchFollowsServingAndDrain) {
  WatchStream server_watch(*stub_, "");
  WatchStream echo_watch(*stub_, kEcho);
  EXPECT_EQ(server_watch.Next(), HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(echo_watch.Next(), HealthCheckResponse::NOT_SERVING);
  health_.SetServing(true);
  EXPECT_EQ(server_watch.Next(), HealthCheckResponse::SERVING);
  EXPECT_EQ(echo_watch.Next(), HealthCheckResponse::SERVING);
  health_.Drain();
  EXPECT_EQ(server_watch.Next(), HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(echo_watch.Next(), HealthCheckResponse::NOT_SERVING);
}

// Once draining, SetServing(true) is ignored: Check, Status and open watchers stay NOT_SERVING.
TEST_F(HealthServiceTest, SetServingAfterDrainStaysNotServing) {
  health_.SetServing(true);
  WatchStream watch(*stub_, kEcho);
  EXPECT_EQ(watch.Next(), HealthCheckResponse::SERVING);
  health_.Drain();
  EXPECT_EQ(watch.Next(), HealthCheckResponse::NOT_SERVING);
  health_.SetServing(true);
  ExpectCheck("", HealthCheckResponse::NOT_SERVING);
  ExpectCheck(kEcho, HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(health_.Status(kEcho), HealthCheckResponse::NOT_SERVING);
  // A later real change would reach the watcher; ending the stream shows nothing else was sent.
  health_.EndWatches();
  EXPECT_EQ(watch.Next(), HealthCheckResponse::UNKNOWN);
  EXPECT_EQ(watch.Finish().error_code(), grpc::StatusCode::UNAVAILABLE);
}

// Watching an unknown name reports SERVICE_UNKNOWN and keeps the stream open (health protocol).
TEST_F(HealthServiceTest, WatchOfUnknownNameIsServiceUnknown) {
  WatchStream watch(*stub_, "sitenav.test.Nope");
  EXPECT_EQ(watch.Next(), HealthCheckResponse::SERVICE_UNKNOWN);
  health_.SetServing(true);  // changes nothing for this name: no second message
  health_.EndWatches();
  EXPECT_EQ(watch.Next(), HealthCheckResponse::UNKNOWN);
  EXPECT_EQ(watch.Finish().error_code(), grpc::StatusCode::UNAVAILABLE);
}

// EndWatches() closes every open stream with UNAVAILABLE, long before the client's deadline.
TEST_F(HealthServiceTest, EndWatchesEndsStreamsWithUnavailable) {
  WatchStream first(*stub_, "");
  WatchStream second(*stub_, kEcho);
  ASSERT_EQ(first.Next(), HealthCheckResponse::NOT_SERVING);
  ASSERT_EQ(second.Next(), HealthCheckResponse::NOT_SERVING);
  const auto start = std::chrono::steady_clock::now();
  health_.EndWatches();
  EXPECT_EQ(first.Next(), HealthCheckResponse::UNKNOWN);
  EXPECT_EQ(second.Next(), HealthCheckResponse::UNKNOWN);
  const grpc::Status first_status = first.Finish();
  EXPECT_EQ(first_status.error_code(), grpc::StatusCode::UNAVAILABLE) << first_status.error_message();
  EXPECT_EQ(second.Finish().error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));  // not the 10 s deadline
  // New watches still work afterwards.
  WatchStream later(*stub_, "");
  EXPECT_EQ(later.Next(), HealthCheckResponse::NOT_SERVING);
}

// A client cancelling its watch unregisters it: later changes and EndWatches() still work.
TEST_F(HealthServiceTest, CancelledWatchIsForgotten) {
  {
    WatchStream watch(*stub_, "");
    ASSERT_EQ(watch.Next(), HealthCheckResponse::NOT_SERVING);
    watch.Cancel();
    EXPECT_EQ(watch.Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  for (int i = 0; i < 20; ++i) health_.SetServing(i % 2 == 0);
  WatchStream fresh(*stub_, "");
  EXPECT_EQ(fresh.Next(), HealthCheckResponse::NOT_SERVING);  // last toggle was SetServing(false)
}

// Many watchers, some cancelling midway, while another thread toggles fast: no deadlock or crash, and each
// remaining watcher ends on the last status set.
TEST_F(HealthServiceTest, ConcurrentWatchersSeeTheLastStatus) {
  constexpr int kWatchers = 8;
  constexpr int kToggles = 2000;
  struct Seen {
    std::mutex mutex;
    HealthCheckResponse::ServingStatus last = HealthCheckResponse::UNKNOWN;
    std::chrono::steady_clock::time_point when;
    int count = 0;
    grpc::Status end;
  };
  std::vector<Seen> seen(kWatchers);
  std::vector<std::thread> readers;
  std::atomic<int> opened{0};
  for (int w = 0; w < kWatchers; ++w) {
    readers.emplace_back([this, w, &seen, &opened] {
      WatchStream watch(*stub_, w % 2 == 0 ? "" : kEcho, std::chrono::seconds(60));
      const bool cancels = w >= kWatchers - 2;  // the last two give up after their second message
      bool counted = false;
      for (;;) {
        HealthCheckResponse::ServingStatus status = watch.Next();
        if (!counted) {
          counted = true;
          ++opened;
        }
        if (status == HealthCheckResponse::UNKNOWN) break;
        std::lock_guard<std::mutex> lock(seen[w].mutex);
        seen[w].last = status;
        seen[w].when = std::chrono::steady_clock::now();
        if (cancels && ++seen[w].count == 2) watch.Cancel();
      }
      seen[w].end = watch.Finish();
    });
  }
  // Toggle on another thread so that a deadlock shows up as a timeout here, not a hung test.
  std::future<void> toggling = std::async(std::launch::async, [this, &opened] {
    while (opened.load() < kWatchers) std::this_thread::yield();
    for (int i = 0; i < kToggles; ++i) health_.SetServing(i % 3 != 1);
    health_.SetServing(true);  // the last status
  });
  if (toggling.wait_for(std::chrono::seconds(30)) != std::future_status::ready) {
    std::fprintf(stderr, "SetServing did not return within 30 s: deadlock in HealthService\n");
    std::abort();
  }
  // Wait until every non-cancelling watcher has shown SERVING with no message for 300 ms.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (int w = 0; w < kWatchers - 2; ++w) {
    bool settled = false;
    while (!settled && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(seen[w].mutex);
      settled = seen[w].last == HealthCheckResponse::SERVING &&
                std::chrono::steady_clock::now() - seen[w].when > std::chrono::milliseconds(300);
    }
    EXPECT_TRUE(settled) << "watcher " << w << " never settled on SERVING";
  }
  health_.EndWatches();
  for (std::thread& reader : readers) reader.join();
  for (int w = 0; w < kWatchers; ++w) {
    if (w >= kWatchers - 2) {
      EXPECT_EQ(seen[w].end.error_code(), grpc::StatusCode::CANCELLED) << "watcher " << w;
    } else {
      EXPECT_EQ(seen[w].last, HealthCheckResponse::SERVING) << "watcher " << w;
      EXPECT_EQ(seen[w].end.error_code(), grpc::StatusCode::UNAVAILABLE) << "watcher " << w;
    }
  }
  ExpectCheck("", HealthCheckResponse::SERVING);
  ExpectCheck(kEcho, HealthCheckResponse::SERVING);
}

}  // namespace
}  // namespace sitenav
