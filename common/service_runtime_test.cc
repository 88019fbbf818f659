// The runtime in-process: readiness gated by warm-up, the Diagnostics service, drain on SIGTERM.
#include "common/service_runtime.h"

#include <signal.h>

#include <future>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "sitenav/v1/diagnostics.grpc.pb.h"
#include "sitenav/v1/bim.grpc.pb.h"
#include "sitenav/v1/sim.grpc.pb.h"

namespace sitenav {
namespace {

using grpc::health::v1::HealthCheckResponse;

HealthCheckResponse::ServingStatus Check(grpc::health::v1::Health::Stub& stub, const std::string& service) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  HealthCheckResponse response;
  grpc::Status status = stub.Check(&context, request, &response);
  return status.ok() ? response.status() : HealthCheckResponse::UNKNOWN;
}

TEST(ServiceRuntimeTest, NotServingUntilWarmUpThenDrainsOnSigterm) {
  std::vector<std::string> args = {"sitenav-bim", "--grpc_port=0", "--metrics_port=0", "--shutdown_grace_s=5"};
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  ServiceRuntime runtime("bim", static_cast<int>(argv.size()), argv.data());
  v1::BimService::Service bim;  // every RPC UNIMPLEMENTED
  runtime.AddService(&bim);

  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::future<int> exit_code = std::async(std::launch::async, [&] {
    return runtime.Run([released] {
      released.wait();
      return absl::OkStatus();
    });
  });
  while (runtime.bound_grpc_port() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_GT(runtime.bound_metrics_port(), 0);

  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(runtime.bound_grpc_port()),
                                     grpc::InsecureChannelCredentials());
  auto health = grpc::health::v1::Health::NewStub(channel);
  // Listening, but warming up: not serving, for the server and for its service.
  EXPECT_EQ(Check(*health, ""), HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(Check(*health, "sitenav.v1.BimService"), HealthCheckResponse::NOT_SERVING);

  release.set_value();
  for (int i = 0; i < 200 && Check(*health, "") != HealthCheckResponse::SERVING; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(Check(*health, ""), HealthCheckResponse::SERVING);
  EXPECT_EQ(Check(*health, "sitenav.v1.Diagnostics"), HealthCheckResponse::SERVING);

  auto diagnostics = v1::Diagnostics::NewStub(channel);
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
    v1::GetServerInfoResponse info;
    ASSERT_TRUE(diagnostics->GetServerInfo(&context, v1::GetServerInfoRequest(), &info).ok());
    EXPECT_EQ(info.service(), "bim");
    EXPECT_TRUE(info.ready());
    ASSERT_EQ(info.config().count("shutdown_grace_s"), 1u);
    EXPECT_EQ(info.config().at("shutdown_grace_s"), "5");
    EXPECT_EQ(info.grpc_services(0), "sitenav.v1.BimService");
  }
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
    v1::PingRequest request;
    request.set_delay_s(31);
    v1::PingResponse response;
    grpc::Status status = diagnostics->Ping(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("delay_s"), std::string::npos);
  }

  // A call in flight when SIGTERM arrives still completes; then Run() returns 0.
  std::future<grpc::Status> slow = std::async(std::launch::async, [&] {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::PingRequest request;
    request.set_delay_s(1.0);
    request.set_payload("in flight");
    v1::PingResponse response;
    grpc::Status status = diagnostics->Ping(&context, request, &response);
    EXPECT_EQ(response.payload(), "in flight");
    return status;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(::getpid(), SIGTERM);
  EXPECT_TRUE(slow.get().ok());
  ASSERT_EQ(exit_code.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_EQ(exit_code.get(), 0);
}

// A call still running when the grace period ends is cancelled; the process still exits 0, promptly.
TEST(ServiceRuntimeTest, CallsOutlastingTheGracePeriodAreCancelled) {
  std::vector<std::string> args = {"sitenav-sim", "--grpc_port=0", "--metrics_port=0", "--shutdown_grace_s=0.5"};
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  ServiceRuntime runtime("sim", static_cast<int>(argv.size()), argv.data());
  v1::SimService::Service sim;
  runtime.AddService(&sim);
  std::future<int> exit_code = std::async(std::launch::async, [&] { return runtime.Run(); });
  while (runtime.bound_grpc_port() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));

  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(runtime.bound_grpc_port()),
                                     grpc::InsecureChannelCredentials());
  auto diagnostics = v1::Diagnostics::NewStub(channel);
  std::future<grpc::Status> slow = std::async(std::launch::async, [&] {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    context.set_wait_for_ready(true);
    v1::PingRequest request;
    request.set_delay_s(10);
    v1::PingResponse response;
    return diagnostics->Ping(&context, request, &response);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto signalled = std::chrono::steady_clock::now();
  ::kill(::getpid(), SIGTERM);
  grpc::Status status = slow.get();
  EXPECT_FALSE(status.ok());
  EXPECT_EQ(exit_code.get(), 0);
  EXPECT_LT(std::chrono::steady_clock::now() - signalled, std::chrono::seconds(3));
}

}  // namespace
}  // namespace sitenav
