#include "services/bim_ingest/bim_service.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/config.h"
#include "common/file.h"
#include "common/log.h"
#include "common/sha256.h"
#include "common/status.h"
#include "common/upload.h"
#include "grpcpp/server_context.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "services/bim_ingest/building_proto.h"
#include "services/bim_ingest/building_store.h"
#include "services/bim_ingest/ingest.h"

ABSL_FLAG(int, max_upload_mb, 512, "Largest IFC file UploadIfc and IngestIfc accept, in MiB");

namespace sitenav::bim {

namespace fs = std::filesystem;

struct BimMetrics {
  explicit BimMetrics(prometheus::Registry& registry)
      : buildings(prometheus::BuildGauge()
                      .Name("sitenav_bim_buildings")
                      .Help("Buildings stored by the BIM service")
                      .Register(registry)
                      .Add({})),
        ingests(prometheus::BuildCounter()
                    .Name("sitenav_bim_ingests_total")
                    .Help("IFC ingestions by result: ingested, existing (already stored) or rejected")
                    .Register(registry)),
        ingested(ingests.Add({{"result", "ingested"}})),
        existing(ingests.Add({{"result", "existing"}})),
        rejected(ingests.Add({{"result", "rejected"}})),
        ingest_bytes(prometheus::BuildCounter()
                         .Name("sitenav_bim_ingested_bytes_total")
                         .Help("Bytes of IFC files ingested")
                         .Register(registry)
                         .Add({})),
        ingest_seconds(prometheus::BuildHistogram()
                           .Name("sitenav_bim_ingest_seconds")
                           .Help("Time to ingest one IFC file (parse, model, topology, products)")
                           .Register(registry)
                           .Add({}, prometheus::Histogram::BucketBoundaries{0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30})) {}
  prometheus::Gauge& buildings;
  prometheus::Family<prometheus::Counter>& ingests;
  prometheus::Counter& ingested;
  prometheus::Counter& existing;
  prometheus::Counter& rejected;
  prometheus::Counter& ingest_bytes;
  prometheus::Histogram& ingest_seconds;
};

// A counting semaphore: at most N ingestions hold files and models in memory at once.
struct BimServiceImpl::IngestSlots {
  std::mutex mutex;
  std::condition_variable freed;
  int free = 0;
};

namespace {

absl::Status CheckBuildingId(const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("building_id: required");
  if (!IsSha256Hex(id)) {
    return absl::InvalidArgumentError(
        absl::StrCat("building_id: '", id.substr(0, 80), "' is not a building id (64 lower-case hex digits)"));
  }
  return absl::OkStatus();
}

}  // namespace

BimServiceOptions BimServiceOptions::FromFlags() {
  BimServiceOptions options;
  options.data_dir = DataDir("bim");
  options.max_file_bytes = static_cast<uint64_t>(std::max(1, absl::GetFlag(FLAGS_max_upload_mb))) << 20;
  return options;
}

BimServiceImpl::BimServiceImpl(BimServiceOptions options, prometheus::Registry* metrics)
    : options_(std::move(options)), slots_(std::make_unique<IngestSlots>()) {
  slots_->free = std::max(1, options_.max_concurrent_ingests);
  if (metrics != nullptr) metrics_ = std::make_unique<BimMetrics>(*metrics);
}

BimServiceImpl::~BimServiceImpl() = default;

absl::Status BimServiceImpl::Open() {
  if (options_.data_dir.empty()) return absl::InvalidArgumentError("--data_dir: required");
  SITENAV_ASSIGN_OR_RETURN(store_, BuildingStore::Open(options_.data_dir));
  for (const std::string& warning : store_->warnings()) log::Warning("building store", {{"skipped", warning}});
  if (metrics_) metrics_->buildings.Set(static_cast<double>(store_->size()));
  log::Info("building store open", {{"buildings", store_->size()}, {"data_dir", options_.data_dir.string()}});
  open_ = true;
  return absl::OkStatus();
}

absl::StatusOr<BuildingStore*> BimServiceImpl::Store() const {
  if (!open_) return absl::UnavailableError("the building store is not open yet");
  return store_.get();
}

absl::Status BimServiceImpl::Ingest(std::string bytes, const std::string& file_name, const v1::IngestOptions& options,
                                    v1::IngestResult* result) {
  SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
  const std::string id = Sha256Hex(bytes);
  auto answer_existing = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(*result->mutable_building(), store->Get(id, v1::RESOURCE_VIEW_BASIC));
    result->set_already_existed(true);
    if (metrics_) metrics_->existing.Increment();
    return absl::OkStatus();
  };
  if (store->Contains(id)) return answer_existing();

  {
    std::unique_lock<std::mutex> lock(slots_->mutex);
    slots_->freed.wait(lock, [this] { return slots_->free > 0; });
    --slots_->free;
  }
  struct Release {
    IngestSlots* slots;
    ~Release() {
      std::lock_guard<std::mutex> lock(slots->mutex);
      ++slots->free;
      slots->freed.notify_one();
    }
  } release{slots_.get()};

  const size_t size = bytes.size();
  std::string source = bytes;  // kept for the store; IngestIfc consumes its copy
  absl::StatusOr<IngestedBuilding> ingested = bim::IngestIfc(std::move(bytes), file_name, options);
  if (!ingested.ok()) {
    if (metrics_) metrics_->rejected.Increment();
    return ingested.status();
  }
  absl::Status stored = store->Put(*ingested, source);
  if (absl::IsAlreadyExists(stored)) return answer_existing();  // a concurrent call stored it first
  SITENAV_RETURN_IF_ERROR(stored);
  *result->mutable_building() = BasicView(ingested->building);
  result->set_already_existed(false);
  result->set_parse_time_s(ingested->parse_time_s);
  result->set_ingest_time_s(ingested->ingest_time_s);
  if (metrics_) {
    metrics_->ingested.Increment();
    metrics_->ingest_bytes.Increment(static_cast<double>(size));
    metrics_->ingest_seconds.Observe(ingested->ingest_time_s);
    metrics_->buildings.Set(static_cast<double>(store->size()));
  }
  log::Info("ingested", {{"file", file_name}, {"building_id", id}, {"bytes", size}, {"seconds", ingested->ingest_time_s}});
  return absl::OkStatus();
}

grpc::Status BimServiceImpl::UploadIfc(grpc::ServerContext* context, grpc::ServerReader<v1::IfcChunk>* reader,
                                       v1::UploadIfcResponse* response) {
  auto run = [&]() -> absl::Status {
    v1::UploadIfcHeader header;
    std::string bytes;
    SITENAV_RETURN_IF_ERROR(ReadUpload(reader, context, {options_.max_file_bytes, options_.max_chunk_bytes}, &header, &bytes));
    const std::string file_name = fs::path(header.file().file_name()).filename().string();
    return Annotate(Ingest(std::move(bytes), file_name, header.options(), response->mutable_result()), file_name);
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::IngestIfc(grpc::ServerContext*, const v1::IngestIfcRequest* request,
                                       v1::IngestIfcResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(fs::path path, PathInsideFolder(options_.data_dir, request->path(), "path"));
    absl::StatusOr<std::string> bytes = ReadFile(path, options_.max_file_bytes);
    if (absl::IsNotFound(bytes.status())) {
      return absl::NotFoundError(absl::StrCat("path: no file '", request->path(), "' in the data folder"));
    }
    if (!bytes.ok()) return absl::InvalidArgumentError(absl::StrCat("path: ", std::string(bytes.status().message())));
    return Annotate(Ingest(*std::move(bytes), path.filename().string(), request->options(), response->mutable_result()),
                    request->path());
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::GetBuilding(grpc::ServerContext*, const v1::GetBuildingRequest* request,
                                         v1::GetBuildingResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id()));
    SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
    const v1::ResourceView view = request->view() == v1::RESOURCE_VIEW_BASIC ? v1::RESOURCE_VIEW_BASIC
                                                                             : v1::RESOURCE_VIEW_FULL;
    SITENAV_ASSIGN_OR_RETURN(*response->mutable_building(), store->Get(request->building_id(), view));
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::ListBuildings(grpc::ServerContext*, const v1::ListBuildingsRequest* request,
                                           v1::ListBuildingsResponse* response) {
  auto run = [&]() -> absl::Status {
    if (request->page_size() < 0 || request->page_size() > 1000) {
      return absl::InvalidArgumentError(absl::StrCat("page_size: ", request->page_size(), " is outside [0, 1000]"));
    }
    const size_t page_size = request->page_size() == 0 ? 50 : static_cast<size_t>(request->page_size());
    size_t offset = 0;
    if (!request->page_token().empty() && !absl::SimpleAtoi(request->page_token(), &offset)) {
      return absl::InvalidArgumentError("page_token: not a token of a previous ListBuildings answer");
    }
    SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
    std::vector<v1::Building> all = store->List();
    for (size_t i = offset; i < all.size() && i < offset + page_size; ++i) *response->add_buildings() = std::move(all[i]);
    if (offset + page_size < all.size()) response->set_next_page_token(std::to_string(offset + page_size));
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::DeleteBuilding(grpc::ServerContext*, const v1::DeleteBuildingRequest* request,
                                            v1::DeleteBuildingResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id()));
    SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
    SITENAV_ASSIGN_OR_RETURN(bool deleted, store->Delete(request->building_id()));
    if (!deleted && !request->allow_missing()) {
      return absl::NotFoundError(absl::StrCat("building_id: no building ", request->building_id()));
    }
    response->set_deleted(deleted);
    if (metrics_) metrics_->buildings.Set(static_cast<double>(store->size()));
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::GetSceneGraph(grpc::ServerContext*, const v1::GetSceneGraphRequest* request,
                                           v1::GetSceneGraphResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id()));
    SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
    SITENAV_ASSIGN_OR_RETURN(v1::SceneGraph graph, store->GetSceneGraph(request->building_id()));
    if (request->spatial_only()) {
      v1::SceneGraph spatial;
      spatial.set_building_id(graph.building_id());
      for (v1::SceneNode& node : *graph.mutable_nodes()) {
        if (node.kind() == v1::SCENE_NODE_KIND_SPATIAL) *spatial.add_nodes() = std::move(node);
      }
      for (v1::SceneEdge& edge : *graph.mutable_edges()) {
        if (edge.kind() == v1::SCENE_EDGE_KIND_ACCESSIBILITY) *spatial.add_edges() = std::move(edge);
      }
      graph = std::move(spatial);
    }
    *response->mutable_scene_graph() = std::move(graph);
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::GetFloorPlan(grpc::ServerContext*, const v1::GetFloorPlanRequest* request,
                                          v1::GetFloorPlanResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id()));
    if (request->has_resolution_m() &&
        (!std::isfinite(request->resolution_m()) || request->resolution_m() < 0.001 || request->resolution_m() > 1.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("resolution_m: ", request->resolution_m(), " is outside [0.001, 1] m per pixel"));
    }
    SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
    SITENAV_ASSIGN_OR_RETURN(v1::Building building, store->Get(request->building_id(), v1::RESOURCE_VIEW_BASIC));
    const int storey = request->storey_index();
    if (storey < 0 || storey >= building.storeys_size()) {
      return absl::InvalidArgumentError(absl::StrCat("storey_index: ", storey, " is outside [0, ",
                                                     building.storeys_size() - 1, "]"));
    }
    absl::StatusOr<v1::TopDownImage> stored = store->GetFloorPlan(request->building_id(), storey);
    const bool same_resolution =
        !request->has_resolution_m() ||
        (stored.ok() && std::abs(stored->geometry().resolution_m() - request->resolution_m()) < 1e-9);
    if (stored.ok() && same_resolution && !request->hide_codes()) {
      *response->mutable_floor_plan() = *std::move(stored);
      return absl::OkStatus();
    }
    if (!stored.ok() && !absl::IsNotFound(stored.status())) return stored.status();
    // Another scale, no codes, or skipped at ingestion: drawn now from the stored source.
    SITENAV_ASSIGN_OR_RETURN(std::string source, store->GetSource(request->building_id()));
    SITENAV_ASSIGN_OR_RETURN(ReadIfcResult ifc, ReadIfc(std::move(source)));
    const double resolution = request->has_resolution_m() ? request->resolution_m()
                              : stored.ok()                ? stored->geometry().resolution_m()
                                                           : kDefaultFloorPlanResolutionM;
    SITENAV_ASSIGN_OR_RETURN(*response->mutable_floor_plan(),
                             FloorPlanImage(ifc, storey, resolution, !request->hide_codes()));
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status BimServiceImpl::GetWorldMesh(grpc::ServerContext* context, const v1::GetWorldMeshRequest* request,
                                          grpc::ServerWriter<v1::GetWorldMeshResponse>* writer) {
  auto run = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id()));
    if (request->max_chunk_bytes() > (4u << 20)) {
      return absl::InvalidArgumentError(
          absl::StrCat("max_chunk_bytes: ", request->max_chunk_bytes(), " is more than 4 MiB"));
    }
    const size_t chunk = request->max_chunk_bytes() == 0 ? size_t{1} << 20 : request->max_chunk_bytes();
    SITENAV_ASSIGN_OR_RETURN(BuildingStore * store, Store());
    auto mesh = store->GetWorldMesh(request->building_id());
    if (absl::IsNotFound(mesh.status()) && store->Contains(request->building_id())) {
      // Skipped at ingestion: built now and kept.
      SITENAV_ASSIGN_OR_RETURN(std::string source, store->GetSource(request->building_id()));
      SITENAV_ASSIGN_OR_RETURN(ReadIfcResult ifc, ReadIfc(std::move(source)));
      mesh = WorldMeshGlb(ifc, request->building_id());
      if (mesh.ok()) SITENAV_RETURN_IF_ERROR(store->PutWorldMesh(request->building_id(), mesh->first, mesh->second));
    }
    SITENAV_RETURN_IF_ERROR(mesh.status());
    const std::string& glb = mesh->first;
    v1::GetWorldMeshResponse message;
    *message.mutable_info() = mesh->second;
    if (!writer->Write(message)) return absl::CancelledError("the client went away");
    for (size_t at = 0; at < glb.size(); at += chunk) {
      if (context->IsCancelled()) return absl::CancelledError("the download was cancelled");
      message.Clear();
      message.set_data(glb.substr(at, chunk));
      if (!writer->Write(message)) return absl::CancelledError("the client went away");
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

}  // namespace sitenav::bim
