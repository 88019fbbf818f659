#include "common/diagnostics_service.h"

#include <cmath>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/config.h"
#include "common/metrics.h"

namespace sitenav {

DiagnosticsService::DiagnosticsService(std::string service, std::vector<std::string> grpc_services)
    : service_(std::move(service)), grpc_services_(std::move(grpc_services)) {}

grpc::Status DiagnosticsService::GetServerInfo(grpc::ServerContext*, const v1::GetServerInfoRequest*,
                                               v1::GetServerInfoResponse* response) {
  response->set_service(service_);
  for (const std::string& name : grpc_services_) response->add_grpc_services(name);
  response->set_version(std::string(SitenavVersion()));
  response->set_git_revision(std::string(SitenavGitRevision()));
  response->set_uptime_s(std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  response->set_ready(ready_.load());
  for (const auto& [name, value] : EffectiveConfig()) (*response->mutable_config())[name] = value;
  return grpc::Status::OK;
}

grpc::Status DiagnosticsService::Ping(grpc::ServerContext* context, const v1::PingRequest* request,
                                      v1::PingResponse* response) {
  const double delay_s = request->delay_s();
  if (!std::isfinite(delay_s) || delay_s < 0 || delay_s > kMaxPingDelayS) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("delay_s: ", delay_s, " is outside [0, ", kMaxPingDelayS, "]"));
  }
  if (request->payload().size() > kMaxPingPayloadBytes) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("payload: ", request->payload().size(), " bytes, more than ",
                                     kMaxPingPayloadBytes));
  }
  const auto start = std::chrono::steady_clock::now();
  const auto until = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(delay_s));
  // Sleep in short steps so that a cancelled call (client gone, shutdown deadline passed) ends early.
  while (std::chrono::steady_clock::now() < until && !context->IsCancelled()) {
    std::chrono::steady_clock::duration left = until - std::chrono::steady_clock::now();
    std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(std::chrono::milliseconds(10), left));
  }
  response->set_waited_s(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "ping cancelled");
  response->set_payload(request->payload());
  return grpc::Status::OK;
}

}  // namespace sitenav
