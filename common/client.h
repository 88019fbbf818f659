// The one way SiteNav code calls another service: a channel factory and per-call deadlines.
//
//   SITENAV_ASSIGN_OR_RETURN(auto channel, NewChannel(PeerAddress("bim")));
//   auto stub = sitenav::v1::BimService::NewStub(channel);
//   grpc::ClientContext context;
//   SetDeadline(context, absl::Seconds(5));
//   grpc::Status status = stub->GetBuilding(&context, request, &response);
//
// Channels wait for the peer to become ready (until the call's deadline) instead of failing at once,
// and retry UNAVAILABLE with exponential backoff for the methods the contracts mark safe to retry
// (`option idempotency_level = NO_SIDE_EFFECTS` or `IDEMPOTENT` in proto/sitenav/v1). TLS, message limits
// and keepalive come from common/transport.h.
#ifndef SITENAV_COMMON_CLIENT_H_
#define SITENAV_COMMON_CLIENT_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/channel.h"

namespace grpc {
class ClientContext;
}  // namespace grpc

namespace sitenav {

struct ChannelOptions {
  // gRPC services (full names) whose method configuration the channel carries; empty = every SiteNav
  // service and Diagnostics.
  std::vector<std::string> services;
  // Attempts of an idempotent call, the first included (gRPC caps this at 5).
  int max_attempts = 4;
  // Backoff before the first retry; grows by backoff_multiplier up to max_backoff.
  absl::Duration initial_backoff = absl::Milliseconds(100);
  absl::Duration max_backoff = absl::Seconds(2);
  double backoff_multiplier = 2.0;
  // Calls wait for a connection (up to their deadline) instead of failing fast while the peer starts.
  bool wait_for_ready = true;
  // Backoff between reconnection attempts to a peer that is down. gRPC's defaults (1 s growing to
  // 120 s) would leave a restarted peer unused for minutes; a service mesh on one site wants seconds.
  absl::Duration reconnect_backoff_initial = absl::Milliseconds(100);
  absl::Duration reconnect_backoff_max = absl::Seconds(2);
};

// The gRPC service config (JSON) for `options`: retry policy on idempotent methods, wait-for-ready on
// all. Exposed for tests.
std::string ServiceConfigJson(const ChannelOptions& options);

// A channel to `address` (host:port) with TLS from the --tls_* flags. INVALID_ARGUMENT for an empty
// address or unreadable TLS files.
absl::StatusOr<std::shared_ptr<grpc::Channel>> NewChannel(const std::string& address,
                                                          const ChannelOptions& options = {});

// Sets the call's deadline to now + timeout. Every outgoing call gets one.
void SetDeadline(grpc::ClientContext& context, absl::Duration timeout);

}  // namespace sitenav

#endif  // SITENAV_COMMON_CLIENT_H_
