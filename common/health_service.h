// grpc.health.v1.Health for SiteNav servers: Check and Watch, per registered service and for the server
// as a whole (""), starting NOT_SERVING so nothing reports SERVING before the service says it is ready.
//
// Thread-safe. ServiceRuntime owns one; services do not use it directly.
#ifndef SITENAV_COMMON_HEALTH_SERVICE_H_
#define SITENAV_COMMON_HEALTH_SERVICE_H_

#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"

namespace sitenav {

class HealthService final : public grpc::health::v1::Health::CallbackService {
 public:
  using ServingStatus = grpc::health::v1::HealthCheckResponse::ServingStatus;

  // `services`: the names Check answers for, besides "" (each starts NOT_SERVING).
  explicit HealthService(const std::vector<std::string>& services);
  ~HealthService() override;

  // Sets every known name (and "") to SERVING or NOT_SERVING; watchers are told. Ignored after Drain().
  void SetServing(bool serving);
  // NOT_SERVING for good (the server is draining).
  void Drain();
  // Ends every open Watch stream (UNAVAILABLE) so that server shutdown need not wait for them.
  void EndWatches();

  // Current status of `service`; SERVICE_UNKNOWN when it is not known.
  ServingStatus Status(const std::string& service) const;

  grpc::ServerUnaryReactor* Check(grpc::CallbackServerContext* context,
                                  const grpc::health::v1::HealthCheckRequest* request,
                                  grpc::health::v1::HealthCheckResponse* response) override;
  grpc::ServerWriteReactor<grpc::health::v1::HealthCheckResponse>* Watch(
      grpc::CallbackServerContext* context, const grpc::health::v1::HealthCheckRequest* request) override;

  class Watcher;

 private:
  void Unregister(Watcher* watcher);
  ServingStatus StatusLocked(const std::string& service) const;
  void NotifyAllLocked();

  // Recursive: gRPC may finish a watch stream inline, and its OnDone unregisters under this lock.
  mutable std::recursive_mutex mutex_;
  std::map<std::string, ServingStatus> status_;  // guarded by mutex_
  std::set<Watcher*> watchers_;                  // guarded by mutex_
  bool draining_ = false;                        // guarded by mutex_
};

}  // namespace sitenav

#endif  // SITENAV_COMMON_HEALTH_SERVICE_H_
