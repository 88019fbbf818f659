// sitenav.v1.Diagnostics, served by every SiteNav binary through ServiceRuntime.
#ifndef SITENAV_COMMON_DIAGNOSTICS_SERVICE_H_
#define SITENAV_COMMON_DIAGNOSTICS_SERVICE_H_

#include <atomic>
#include <chrono>
#include <string>
#include <vector>

#include "sitenav/v1/diagnostics.grpc.pb.h"

namespace sitenav {

class DiagnosticsService final : public v1::Diagnostics::Service {
 public:
  // Longest Ping delay accepted, in seconds.
  static constexpr double kMaxPingDelayS = 30.0;
  // Largest Ping payload accepted, in bytes.
  static constexpr size_t kMaxPingPayloadBytes = 1 << 20;

  DiagnosticsService(std::string service, std::vector<std::string> grpc_services);

  void SetReady(bool ready) { ready_ = ready; }

  grpc::Status GetServerInfo(grpc::ServerContext* context, const v1::GetServerInfoRequest* request,
                             v1::GetServerInfoResponse* response) override;
  grpc::Status Ping(grpc::ServerContext* context, const v1::PingRequest* request,
                    v1::PingResponse* response) override;

 private:
  const std::string service_;
  const std::vector<std::string> grpc_services_;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::atomic<bool> ready_{false};
};

}  // namespace sitenav

#endif  // SITENAV_COMMON_DIAGNOSTICS_SERVICE_H_
