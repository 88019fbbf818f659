#include "common/client.h"

#include "absl/strings/str_cat.h"
#include "common/services.h"
#include "common/transport.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor.pb.h"
#include "grpcpp/client_context.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/support/channel_arguments.h"
#include "nlohmann/json.hpp"

namespace sitenav {
namespace {

std::string DurationJson(absl::Duration d) { return absl::StrCat(absl::ToDoubleSeconds(d), "s"); }

}  // namespace

std::string ServiceConfigJson(const ChannelOptions& options) {
  std::vector<std::string> services = options.services;
  if (services.empty()) {
    for (const ServiceSpec& spec : kServices) services.emplace_back(spec.grpc_service);
    services.emplace_back(kDiagnosticsService);
  }
  nlohmann::json service_names = nlohmann::json::array();
  nlohmann::json retryable_names = nlohmann::json::array();
  for (const std::string& name : services) {
    service_names.push_back({{"service", name}});
    const google::protobuf::ServiceDescriptor* service =
        google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(name);
    if (service == nullptr) continue;
    for (int i = 0; i < service->method_count(); ++i) {
      const google::protobuf::MethodDescriptor* method = service->method(i);
      // Streaming calls are retried only before any response arrives; we restrict retries to unary and
      // server-streaming reads, where re-sending the request is all a retry needs.
      if (method->options().idempotency_level() == google::protobuf::MethodOptions::IDEMPOTENCY_UNKNOWN ||
          method->client_streaming()) {
        continue;
      }
      retryable_names.push_back({{"service", name}, {"method", method->name()}});
    }
  }
  nlohmann::json configs = nlohmann::json::array();
  configs.push_back({{"name", service_names}, {"waitForReady", options.wait_for_ready}});
  if (!retryable_names.empty()) {
    configs.push_back({{"name", retryable_names},
                       {"waitForReady", options.wait_for_ready},
                       {"retryPolicy",
                        {{"maxAttempts", options.max_attempts},
                         {"initialBackoff", DurationJson(options.initial_backoff)},
                         {"maxBackoff", DurationJson(options.max_backoff)},
                         {"backoffMultiplier", options.backoff_multiplier},
                         {"retryableStatusCodes", {"UNAVAILABLE"}}}}});
  }
  return nlohmann::json({{"methodConfig", configs}}).dump();
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> NewChannel(const std::string& address,
                                                          const ChannelOptions& options) {
  if (address.empty()) return absl::InvalidArgumentError("peer address is empty (expected host:port)");
  TlsFiles tls = TlsFilesFromFlags();
  auto credentials = MakeChannelCredentials(tls);
  if (!credentials.ok()) return credentials.status();
  grpc::ChannelArguments args;
  ApplyClientTransport(tls, args);
  args.SetServiceConfigJSON(ServiceConfigJson(options));
  args.SetInt(GRPC_ARG_ENABLE_RETRIES, 1);
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS,
              static_cast<int>(absl::ToInt64Milliseconds(options.reconnect_backoff_initial)));
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS,
              static_cast<int>(absl::ToInt64Milliseconds(options.reconnect_backoff_max)));
  return grpc::CreateCustomChannel(address, *credentials, args);
}

void SetDeadline(grpc::ClientContext& context, absl::Duration timeout) {
  context.set_deadline(absl::ToChronoTime(absl::Now() + timeout));
}

}  // namespace sitenav
