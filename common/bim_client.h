// Calls to the BIM service that more than one client makes (the simulator, `sitenav bim`).
//
//   auto stub = v1::BimService::NewStub(channel);
//   SITENAV_ASSIGN_OR_RETURN(WorldMeshDownload mesh, DownloadWorldMesh(*stub, building_id, absl::Seconds(60)));
#ifndef SITENAV_COMMON_BIM_CLIENT_H_
#define SITENAV_COMMON_BIM_CLIENT_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "sitenav/v1/bim.grpc.pb.h"

namespace sitenav {

struct WorldMeshDownload {
  std::string glb;
  v1::WorldMeshInfo info;
};

// Streams BimService.GetWorldMesh (4 MiB chunks) within `timeout`. DATA_LOSS when the bytes do not match
// the announced size or SHA-256, RESOURCE_EXHAUSTED past 1 GiB, else the service's status.
absl::StatusOr<WorldMeshDownload> DownloadWorldMesh(v1::BimService::StubInterface& stub, const std::string& building_id,
                                                    absl::Duration timeout);

}  // namespace sitenav

#endif  // SITENAV_COMMON_BIM_CLIENT_H_
