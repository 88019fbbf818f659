#include "common/client.h"

#include <atomic>
#include <thread>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "sitenav/test/echo.grpc.pb.h"
#include "sitenav/v1/diagnostics.pb.h"

namespace sitenav {
namespace {

// Answers UNAVAILABLE to the first `failures` calls of each method, then echoes.
class FlakyEcho final : public test::Echo::Service {
 public:
  explicit FlakyEcho(int failures) : failures_(failures) {}

  grpc::Status Read(grpc::ServerContext*, const test::EchoRequest* request, test::EchoResponse* response) override {
    return Answer(read_calls_, request, response);
  }
  grpc::Status Write(grpc::ServerContext*, const test::EchoRequest* request, test::EchoResponse* response) override {
    return Answer(write_calls_, request, response);
  }

  std::atomic<int> read_calls_{0};
  std::atomic<int> write_calls_{0};

 private:
  grpc::Status Answer(std::atomic<int>& calls, const test::EchoRequest* request, test::EchoResponse* response) {
    int seen = ++calls;
    if (request->text() == "sleep") std::this_thread::sleep_for(std::chrono::milliseconds(500));
    if (seen <= failures_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "warming up");
    response->set_text(request->text());
    response->set_calls_seen(seen);
    return grpc::Status::OK;
  }
  const int failures_;
};

struct TestServer {
  explicit TestServer(int failures, int port = 0) : service(failures) {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:" + std::to_string(port), grpc::InsecureServerCredentials(), &this->port);
    builder.RegisterService(&service);
    server = builder.BuildAndStart();
  }
  ~TestServer() { server->Shutdown(std::chrono::system_clock::now()); }
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }

  FlakyEcho service;
  int port = 0;
  std::unique_ptr<grpc::Server> server;
};

ChannelOptions EchoOptions() {
  ChannelOptions options;
  options.services = {"sitenav.test.Echo"};
  options.initial_backoff = absl::Milliseconds(10);
  options.max_backoff = absl::Milliseconds(50);
  return options;
}

grpc::Status Call(test::Echo::Stub& stub, bool read, const std::string& text, test::EchoResponse* response,
                  absl::Duration timeout = absl::Seconds(5)) {
  grpc::ClientContext context;
  SetDeadline(context, timeout);
  test::EchoRequest request;
  request.set_text(text);
  return read ? stub.Read(&context, request, response) : stub.Write(&context, request, response);
}

TEST(ServiceConfigTest, RetriesOnlyMethodsMarkedSafe) {
  nlohmann::json config = nlohmann::json::parse(ServiceConfigJson(EchoOptions()));
  bool read_retried = false;
  bool write_retried = false;
  for (const auto& method_config : config["methodConfig"]) {
    EXPECT_TRUE(method_config["waitForReady"].get<bool>());
    if (!method_config.contains("retryPolicy")) continue;
    EXPECT_EQ(method_config["retryPolicy"]["retryableStatusCodes"], nlohmann::json({"UNAVAILABLE"}));
    for (const auto& name : method_config["name"]) {
      if (name.value("method", "") == "Read") read_retried = true;
      if (name.value("method", "") == "Write") write_retried = true;
    }
  }
  EXPECT_TRUE(read_retried);
  EXPECT_FALSE(write_retried);
}

TEST(ServiceConfigTest, DefaultCoversEverySitenavServiceAndDiagnostics) {
  // Methods are read from the contracts linked into the binary; use Diagnostics so it is linked.
  v1::PingRequest linked;
  std::string json = ServiceConfigJson(ChannelOptions());
  for (const char* service : {"sitenav.v1.BimService", "sitenav.v1.SimService", "sitenav.v1.Diagnostics"}) {
    EXPECT_NE(json.find(service), std::string::npos) << service;
  }
  // Diagnostics.Ping is marked NO_SIDE_EFFECTS in the contract, so it is retried.
  EXPECT_NE(json.find("\"method\":\"Ping\""), std::string::npos);
}

TEST(ClientTest, IdempotentCallIsRetriedThroughUnavailable) {
  TestServer server(/*failures=*/2);
  auto channel = NewChannel(server.address(), EchoOptions());
  ASSERT_TRUE(channel.ok()) << channel.status();
  auto stub = test::Echo::NewStub(*channel);
  test::EchoResponse response;
  grpc::Status status = Call(*stub, /*read=*/true, "hello", &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.text(), "hello");
  EXPECT_EQ(response.calls_seen(), 3);
  EXPECT_EQ(server.service.read_calls_.load(), 3);
}

TEST(ClientTest, NonIdempotentCallIsNotRetried) {
  TestServer server(/*failures=*/2);
  auto stub = test::Echo::NewStub(*NewChannel(server.address(), EchoOptions()));
  test::EchoResponse response;
  grpc::Status status = Call(*stub, /*read=*/false, "hello", &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(server.service.write_calls_.load(), 1);
}

TEST(ClientTest, RetriesStopAfterMaxAttempts) {
  TestServer server(/*failures=*/100);
  auto stub = test::Echo::NewStub(*NewChannel(server.address(), EchoOptions()));
  test::EchoResponse response;
  EXPECT_EQ(Call(*stub, true, "x", &response).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(server.service.read_calls_.load(), EchoOptions().max_attempts);
}

TEST(ClientTest, CallWaitsForAServerThatStartsLateAndReconnectsQuickly) {
  // Find a free port, then start the server on it only after the call has begun.
  int port = 0;
  { TestServer probe(0); port = probe.port; }
  std::unique_ptr<TestServer> late;
  std::thread starter([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    late = std::make_unique<TestServer>(0, port);
  });
  auto stub = test::Echo::NewStub(*NewChannel("127.0.0.1:" + std::to_string(port), EchoOptions()));
  test::EchoResponse response;
  const auto start = std::chrono::steady_clock::now();
  grpc::Status status = Call(*stub, /*read=*/false, "late", &response, absl::Seconds(10));
  const auto elapsed = std::chrono::steady_clock::now() - start;
  starter.join();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.text(), "late");
  // Reconnection attempts back off from 100 ms to at most 2 s (+-20% jitter), so the call goes through
  // within one capped backoff of the server's start at 1.5 s: 1.5 + 2.4 s, plus scheduling slack.
  // (gRPC's defaults grow to 120 s; a late peer would wait far longer once the attempts spread out.)
  EXPECT_LT(elapsed, std::chrono::milliseconds(4500));
}

TEST(ClientTest, DeadlineIsEnforced) {
  TestServer server(0);
  auto stub = test::Echo::NewStub(*NewChannel(server.address(), EchoOptions()));
  test::EchoResponse response;
  auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(Call(*stub, false, "sleep", &response, absl::Milliseconds(100)).error_code(),
            grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(450));
}

TEST(ClientTest, EmptyAddressIsInvalid) {
  EXPECT_EQ(NewChannel("").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sitenav
