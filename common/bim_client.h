// Calls to the BIM service that more than one client makes (the simulator, `sitenav bim`, tests).
//
//   auto stub = v1::BimService::NewStub(channel);
//   SITENAV_ASSIGN_OR_RETURN(WorldMeshDownload mesh, DownloadWorldMesh(*stub, building_id, absl::Seconds(60)));
#ifndef SITENAV_COMMON_BIM_CLIENT_H_
#define SITENAV_COMMON_BIM_CLIENT_H_

#include <string>
#include <string_view>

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

// Uploads an IFC file's bytes with BimService.UploadIfc in chunks of `chunk_bytes` (at most 4 MiB),
// declaring its size so the service checks it, within `timeout`; the ingestion result or the service's
// status.
absl::StatusOr<v1::IngestResult> UploadIfc(v1::BimService::StubInterface& stub, std::string_view bytes,
                                           const std::string& file_name, const v1::IngestOptions& options,
                                           size_t chunk_bytes, absl::Duration timeout);

}  // namespace sitenav

#endif  // SITENAV_COMMON_BIM_CLIENT_H_
