// sitenav.v1.BimService: the gRPC layer of the BIM ingestion. It validates requests, bounds streams,
// converts protos and calls the library (ingest.h) and the store (building_store.h); no algorithm lives
// here.
//
//   BimServiceImpl service(BimServiceOptions::FromFlags(), &runtime.metrics());
//   runtime.AddService(&service);
//   runtime.Run([&] { return service.Open(); });   // health says SERVING once the store is indexed
//
// Until Open() succeeds every RPC answers UNAVAILABLE. Thread-safe.
#ifndef SITENAV_SERVICES_BIM_INGEST_BIM_SERVICE_H_
#define SITENAV_SERVICES_BIM_INGEST_BIM_SERVICE_H_

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "sitenav/v1/bim.grpc.pb.h"

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav::bim {

class BuildingStore;
struct BimMetrics;

struct BimServiceOptions {
  // Folder of the service's state (buildings/) and of files IngestIfc may read.
  std::filesystem::path data_dir;
  // Largest IFC file accepted, in bytes.
  uint64_t max_file_bytes = uint64_t{512} << 20;
  // Largest data chunk of an upload message, in bytes (bim.proto: 4 MiB).
  uint64_t max_chunk_bytes = uint64_t{4} << 20;
  // Ingestions running at once; more wait (each holds its file and model in memory).
  int max_concurrent_ingests = 2;

  // --data_dir (DataDir("bim")) and --max_upload_mb.
  static BimServiceOptions FromFlags();
};

class BimServiceImpl final : public v1::BimService::Service {
 public:
  // `metrics` (may be null) receives the sitenav_bim_* series.
  BimServiceImpl(BimServiceOptions options, prometheus::Registry* metrics);
  ~BimServiceImpl() override;

  // Opens the store under options.data_dir (the warm-up).
  absl::Status Open();

  grpc::Status UploadIfc(grpc::ServerContext* context, grpc::ServerReader<v1::IfcChunk>* reader,
                         v1::UploadIfcResponse* response) override;
  grpc::Status IngestIfc(grpc::ServerContext* context, const v1::IngestIfcRequest* request,
                         v1::IngestIfcResponse* response) override;
  grpc::Status GetBuilding(grpc::ServerContext* context, const v1::GetBuildingRequest* request,
                           v1::GetBuildingResponse* response) override;
  grpc::Status ListBuildings(grpc::ServerContext* context, const v1::ListBuildingsRequest* request,
                             v1::ListBuildingsResponse* response) override;
  grpc::Status DeleteBuilding(grpc::ServerContext* context, const v1::DeleteBuildingRequest* request,
                              v1::DeleteBuildingResponse* response) override;
  grpc::Status GetSceneGraph(grpc::ServerContext* context, const v1::GetSceneGraphRequest* request,
                             v1::GetSceneGraphResponse* response) override;
  grpc::Status GetFloorPlan(grpc::ServerContext* context, const v1::GetFloorPlanRequest* request,
                            v1::GetFloorPlanResponse* response) override;
  grpc::Status GetWorldMesh(grpc::ServerContext* context, const v1::GetWorldMeshRequest* request,
                            grpc::ServerWriter<v1::GetWorldMeshResponse>* writer) override;

 private:
  // Ingests `bytes` unless the building is stored already.
  absl::Status Ingest(std::string bytes, const std::string& file_name, const v1::IngestOptions& options,
                      v1::IngestResult* result);
  // The store once Open() succeeded, else UNAVAILABLE.
  absl::StatusOr<BuildingStore*> Store() const;

  const BimServiceOptions options_;
  std::unique_ptr<BimMetrics> metrics_;
  std::unique_ptr<BuildingStore> store_;
  std::atomic<bool> open_{false};
  struct IngestSlots;
  std::unique_ptr<IngestSlots> slots_;
};

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_BIM_SERVICE_H_
