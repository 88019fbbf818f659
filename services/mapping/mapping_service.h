// sitenav.v1.MappingService: the gRPC layer of the mapping. It validates requests, converts protos
// (mapping_proto.h) and calls the library (map_session.h); no algorithm lives here.
//
//   MappingServiceImpl service(MappingServiceOptions::FromFlags(), &runtime.metrics());
//   runtime.AddService(&service);
//
// Sessions live in memory, at most --max_map_sessions at once (RESOURCE_EXHAUSTED beyond); calls on one
// session run one at a time, calls on different sessions in parallel. Thread-safe.
#ifndef SITENAV_SERVICES_MAPPING_MAPPING_SERVICE_H_
#define SITENAV_SERVICES_MAPPING_MAPPING_SERVICE_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "sitenav/v1/mapping.grpc.pb.h"

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav::mapping {

struct MappingMetrics;

struct MappingServiceOptions {
  // Sessions open at once; more are refused with RESOURCE_EXHAUSTED.
  int max_sessions = 16;
  // Octree nodes a session may hold (MapConfig.max_voxels is capped at it).
  uint64_t max_voxels = 20'000'000;

  // --max_map_sessions, --max_map_voxels.
  static MappingServiceOptions FromFlags();
};

class MappingServiceImpl final : public v1::MappingService::Service {
 public:
  // `metrics` (may be null) receives the sitenav_mapping_* series.
  explicit MappingServiceImpl(MappingServiceOptions options = {}, prometheus::Registry* metrics = nullptr);
  ~MappingServiceImpl() override;

  grpc::Status CreateMapSession(grpc::ServerContext*, const v1::CreateMapSessionRequest*,
                                v1::CreateMapSessionResponse*) override;
  grpc::Status DeleteMapSession(grpc::ServerContext*, const v1::DeleteMapSessionRequest*,
                                v1::DeleteMapSessionResponse*) override;
  grpc::Status GetMapSession(grpc::ServerContext*, const v1::GetMapSessionRequest*, v1::GetMapSessionResponse*) override;
  grpc::Status ListMapSessions(grpc::ServerContext*, const v1::ListMapSessionsRequest*,
                               v1::ListMapSessionsResponse*) override;
  grpc::Status IntegrateDepth(grpc::ServerContext*, const v1::IntegrateDepthRequest*,
                              v1::IntegrateDepthResponse*) override;
  grpc::Status GetOccupancyGrid(grpc::ServerContext*, const v1::GetOccupancyGridRequest*,
                                v1::GetOccupancyGridResponse*) override;
  grpc::Status GetExploredArea(grpc::ServerContext*, const v1::GetExploredAreaRequest*,
                               v1::GetExploredAreaResponse*) override;
  grpc::Status GetFrontiers(grpc::ServerContext*, const v1::GetFrontiersRequest*, v1::GetFrontiersResponse*) override;
  grpc::Status UpdateValueMap(grpc::ServerContext*, const v1::UpdateValueMapRequest*,
                              v1::UpdateValueMapResponse*) override;
  grpc::Status GetValueMap(grpc::ServerContext*, const v1::GetValueMapRequest*, v1::GetValueMapResponse*) override;
  grpc::Status ApplyTraversability(grpc::ServerContext*, const v1::ApplyTraversabilityRequest*,
                                   v1::ApplyTraversabilityResponse*) override;
  grpc::Status RevokeTraversability(grpc::ServerContext*, const v1::RevokeTraversabilityRequest*,
                                    v1::RevokeTraversabilityResponse*) override;
  grpc::Status ExportOctree(grpc::ServerContext*, const v1::ExportOctreeRequest*,
                            grpc::ServerWriter<v1::ExportOctreeResponse>*) override;

 private:
  struct Entry;
  absl::StatusOr<std::shared_ptr<Entry>> Find(const std::string& session_id) const;

  const MappingServiceOptions options_;
  std::unique_ptr<MappingMetrics> metrics_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Entry>> sessions_;
};

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_MAPPING_SERVICE_H_
