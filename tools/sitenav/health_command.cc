// sitenav health: grpc.health.v1 Check of one or all services.
#include <chrono>
#include <cstdio>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "common/client.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/client_context.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(double, timeout_s, 2.0, "Deadline of each call, in seconds");
ABSL_FLAG(double, wait_s, 0.0, "health: keep checking up to this many seconds until every target is SERVING");
ABSL_FLAG(std::string, health_service, "", "health: the service name to check; empty = the server as a whole");

namespace sitenav::cli {
namespace {

struct Result {
  std::string status;  // SERVING, NOT_SERVING, ... or the gRPC error
  bool serving = false;
};

// One check. A single check fails fast when the service is down. While polling (--wait_s), calls wait
// for the connection instead: a fail-fast call on a channel whose first connect was refused does not
// make gRPC reconnect, so a poll begun before the services came up would see them down for good.
Result CheckOnce(grpc::health::v1::Health::Stub& stub, absl::Duration timeout, bool wait_for_ready) {
  grpc::ClientContext context;
  SetDeadline(context, timeout);
  context.set_wait_for_ready(wait_for_ready);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(absl::GetFlag(FLAGS_health_service));
  grpc::health::v1::HealthCheckResponse response;
  grpc::Status status = stub.Check(&context, request, &response);
  if (!status.ok()) {
    return {absl::StrFormat("error %d: %s", static_cast<int>(status.error_code()), status.error_message()), false};
  }
  return {grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status()),
          response.status() == grpc::health::v1::HealthCheckResponse::SERVING};
}

}  // namespace

int RunHealth(const std::vector<std::string>& args) {
  std::vector<Target> targets;
  if (!ResolveTargets(args, &targets)) return 2;
  const absl::Duration timeout = absl::Seconds(absl::GetFlag(FLAGS_timeout_s));
  const absl::Time give_up = absl::Now() + absl::Seconds(absl::GetFlag(FLAGS_wait_s));
  const bool polling = absl::GetFlag(FLAGS_wait_s) > 0;

  ChannelOptions options;
  options.services = {"grpc.health.v1.Health"};
  std::vector<std::unique_ptr<grpc::health::v1::Health::Stub>> stubs;
  for (const Target& target : targets) {
    auto channel = NewChannel(target.address, options);
    if (!channel.ok()) {
      std::fprintf(stderr, "sitenav health: %s: %s\n", target.label.c_str(), channel.status().ToString().c_str());
      return 2;
    }
    stubs.push_back(grpc::health::v1::Health::NewStub(*channel));
  }

  std::vector<Result> results(targets.size());
  while (true) {
    bool all = true;
    for (size_t i = 0; i < targets.size(); ++i) {
      if (results[i].serving) continue;
      absl::Duration left = std::max(give_up - absl::Now(), absl::Milliseconds(1));
      // While polling, one check waits at most a second, so a down service does not hold up the rest.
      const absl::Duration limit = polling ? std::min(timeout, absl::Seconds(1)) : timeout;
      results[i] = CheckOnce(*stubs[i], std::min(limit, std::max(left, absl::Milliseconds(200))), polling);
      all = all && results[i].serving;
    }
    if (all || absl::Now() >= give_up) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }

  bool all = true;
  for (size_t i = 0; i < targets.size(); ++i) {
    std::printf("%-14s %-22s %s\n", targets[i].label.c_str(), targets[i].address.c_str(), results[i].status.c_str());
    all = all && results[i].serving;
  }
  return all ? 0 : 1;
}

}  // namespace sitenav::cli
