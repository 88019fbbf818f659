// sitenav bim: ingest IFC files, locally with the BIM library (no service needed) or through a running
// sitenav-bim, and list or delete the service's buildings.
//
//   sitenav bim ingest FILE.ifc --out=DIR                 # local
//   sitenav bim ingest FILE.ifc --out=DIR --server=bim    # through the service (name or host:port)
//   sitenav bim list [--server=bim]
//   sitenav bim delete BUILDING_ID [--server=bim]
//
// Both ways of ingesting write the same files: DIR/building.json, DIR/scene_graph.json,
// DIR/floor_<storey>.png and DIR/world.glb.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "common/bim_client.h"
#include "common/client.h"
#include "common/file.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/bim_ingest/building_proto.h"
#include "services/bim_ingest/ingest.h"
#include "sitenav/v1/bim.grpc.pb.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, out, "",
          "Output folder: bim ingest writes building.json, scene_graph.json, floor_<storey>.png, world.glb; "
          "sim render writes rgb.png, depth.png, semantic.png");
ABSL_FLAG(std::string, server, "",
          "bim, vlm: the service to use (a service name or host:port); bim ingest: empty = ingest locally");
ABSL_FLAG(double, bim_timeout_s, 300, "bim --server: deadline of each call, in seconds (uploads of large files take long)");
ABSL_FLAG(int, chunk_kb, 1024, "bim ingest --server: size of the upload chunks, in KiB (at most 4096)");

namespace sitenav::cli {
namespace {

namespace fs = std::filesystem;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sitenav bim: %s\n", status.ToString().c_str());
  return 1;
}

absl::Status WriteProducts(const fs::path& dir, const bim::IngestedBuilding& b) {
  std::error_code error;
  fs::create_directories(dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", error.message()));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir / "building.json", bim::ProtoJson(b.building)));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir / "scene_graph.json", bim::ProtoJson(b.scene_graph)));
  for (const v1::TopDownImage& plan : b.floor_plans) {
    const std::string name = absl::StrCat("floor_", plan.storey_index(), ".png");
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir / name, plan.image().data()));
    std::printf("floor plan   %s: %ux%u px, %.3f m/px, origin (%.2f, %.2f) m\n", name.c_str(), plan.image().width_px(),
                plan.image().height_px(), plan.geometry().resolution_m(), plan.geometry().top_left().x_m(),
                plan.geometry().top_left().y_m());
  }
  if (!b.world_glb.empty()) {
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir / "world.glb", b.world_glb));
    std::printf("world mesh   world.glb: %llu triangles, %zu bytes\n",
                static_cast<unsigned long long>(b.world_mesh.triangle_count()), b.world_glb.size());
  }
  return absl::OkStatus();
}

void PrintSummary(const std::string& path, const bim::IngestedBuilding& b, bool already_existed) {
  const v1::Building& building = b.building;
  const v1::BuildingStats& s = building.stats();
  std::printf("%s: %s, %s, length unit %g m, building %s%s\n", path.c_str(), v1::IfcSchema_Name(building.schema()).substr(sizeof("IFC_SCHEMA_") - 1).c_str(),
              building.authoring_app().empty() ? "unknown application" : building.authoring_app().c_str(),
              building.file_length_unit_m(), building.building_id().c_str(), already_existed ? " (already ingested)" : "");
  if (!already_existed) std::printf("ingested in  %.0f ms (parse %.0f ms)\n", b.ingest_time_s * 1000, b.parse_time_s * 1000);
  std::printf("storeys      %u\n", s.storey_count());
  std::printf("spaces       %u (rooms %u, hallways %u, staircases %u), %.1f m2\n",
              s.room_count() + s.hallway_count() + s.staircase_count(), s.room_count(), s.hallway_count(),
              s.staircase_count(), s.space_area_m2());
  int passages = 0;
  for (const v1::Door& door : building.doors()) passages += door.is_open_passage() ? 1 : 0;
  std::printf("doors        %u (%d open passages), %u exits\n", s.door_count(), passages, s.exit_count());
  std::printf("connections  %u between spaces through doors and passages\n", s.connection_count());
  std::printf("windows      %u\ncolumns      %u\nstairs       %u\nwalls        %u\n", s.window_count(), s.column_count(),
              s.stair_count(), s.wall_count());
  std::printf("warnings     %d\n", building.warnings_size());
}

int IngestLocally(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return Fail(bytes.status());
  v1::IngestOptions options;
  options.set_skip_floor_plans(absl::GetFlag(FLAGS_out).empty());
  options.set_skip_world_mesh(absl::GetFlag(FLAGS_out).empty());
  absl::StatusOr<bim::IngestedBuilding> b = bim::IngestIfc(*std::move(bytes), fs::path(path).filename().string(), options);
  if (!b.ok()) return Fail(Annotate(b.status(), path));
  if (!absl::GetFlag(FLAGS_out).empty()) {
    absl::Status written = WriteProducts(absl::GetFlag(FLAGS_out), *b);
    if (!written.ok()) return Fail(written);
  }
  PrintSummary(path, *b, false);
  return 0;
}

absl::StatusOr<std::unique_ptr<v1::BimService::Stub>> Connect() {
  SITENAV_ASSIGN_OR_RETURN(auto channel, ServerChannel("bim"));
  return v1::BimService::NewStub(channel);
}

void Deadline(grpc::ClientContext& context) { SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_bim_timeout_s))); }

// Uploads the file, then fetches every product the local ingestion would have written.
absl::StatusOr<bool> IngestThroughServer(const std::string& path, bim::IngestedBuilding* out) {
  SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  SITENAV_ASSIGN_OR_RETURN(auto stub, Connect());
  const int chunk_kb = absl::GetFlag(FLAGS_chunk_kb);
  if (chunk_kb < 1 || chunk_kb > 4096) return absl::InvalidArgumentError("--chunk_kb: outside [1, 4096]");
  const size_t chunk = static_cast<size_t>(chunk_kb) << 10;
  SITENAV_ASSIGN_OR_RETURN(const v1::IngestResult result,
                           UploadIfc(*stub, bytes, fs::path(path).filename().string(), v1::IngestOptions(), chunk,
                                     absl::Seconds(absl::GetFlag(FLAGS_bim_timeout_s))));
  const std::string id = result.building().building_id();
  out->parse_time_s = result.parse_time_s();
  out->ingest_time_s = result.ingest_time_s();
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetBuildingRequest request;
    request.set_building_id(id);
    request.set_view(v1::RESOURCE_VIEW_FULL);
    v1::GetBuildingResponse response;
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->GetBuilding(&context, request, &response)));
    out->building = std::move(*response.mutable_building());
  }
  if (absl::GetFlag(FLAGS_out).empty()) return result.already_existed();
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetSceneGraphRequest request;
    request.set_building_id(id);
    v1::GetSceneGraphResponse response;
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->GetSceneGraph(&context, request, &response)));
    out->scene_graph = std::move(*response.mutable_scene_graph());
  }
  for (int storey = 0; storey < out->building.storeys_size(); ++storey) {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetFloorPlanRequest request;
    request.set_building_id(id);
    request.set_storey_index(storey);
    v1::GetFloorPlanResponse response;
    grpc::Status status = stub->GetFloorPlan(&context, request, &response);
    if (status.error_code() == grpc::StatusCode::INVALID_ARGUMENT) {
      std::printf("floor plan   storey %d skipped: %s\n", storey, status.error_message().c_str());
      continue;
    }
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(status));
    out->floor_plans.push_back(std::move(*response.mutable_floor_plan()));
  }
  SITENAV_ASSIGN_OR_RETURN(WorldMeshDownload mesh,
                           DownloadWorldMesh(*stub, id, absl::Seconds(absl::GetFlag(FLAGS_bim_timeout_s))));
  out->world_glb = std::move(mesh.glb);
  out->world_mesh = std::move(mesh.info);
  return result.already_existed();
}

int Ingest(const std::string& path) {
  if (absl::GetFlag(FLAGS_server).empty()) return IngestLocally(path);
  bim::IngestedBuilding b;
  absl::StatusOr<bool> existed = IngestThroughServer(path, &b);
  if (!existed.ok()) return Fail(existed.status());
  if (!absl::GetFlag(FLAGS_out).empty()) {
    absl::Status written = WriteProducts(absl::GetFlag(FLAGS_out), b);
    if (!written.ok()) return Fail(written);
  }
  PrintSummary(path, b, *existed);
  return 0;
}

int List() {
  auto stub = Connect();
  if (!stub.ok()) return Fail(stub.status());
  v1::ListBuildingsRequest request;
  request.set_page_size(1000);
  do {
    grpc::ClientContext context;
    Deadline(context);
    v1::ListBuildingsResponse response;
    absl::Status status = FromGrpcStatus((*stub)->ListBuildings(&context, request, &response));
    if (!status.ok()) return Fail(status);
    for (const v1::Building& b : response.buildings()) {
      std::printf("%s  %-28s %u storeys, %u spaces, %u doors  (%s, %llu bytes)\n", b.building_id().c_str(),
                  b.display_name().c_str(), b.stats().storey_count(),
                  b.stats().room_count() + b.stats().hallway_count() + b.stats().staircase_count(),
                  b.stats().door_count(), b.source_file().file_name().c_str(),
                  static_cast<unsigned long long>(b.source_file().size_bytes()));
    }
    request.set_page_token(response.next_page_token());
  } while (!request.page_token().empty());
  return 0;
}

int Delete(const std::string& id) {
  auto stub = Connect();
  if (!stub.ok()) return Fail(stub.status());
  grpc::ClientContext context;
  Deadline(context);
  v1::DeleteBuildingRequest request;
  request.set_building_id(id);
  v1::DeleteBuildingResponse response;
  absl::Status status = FromGrpcStatus((*stub)->DeleteBuilding(&context, request, &response));
  if (!status.ok()) return Fail(status);
  std::printf("deleted %s\n", id.c_str());
  return 0;
}

}  // namespace

int RunBim(const std::vector<std::string>& args) {
  if (args.size() == 2 && args[0] == "ingest") return Ingest(args[1]);
  if (args.size() == 1 && args[0] == "list") {
    if (absl::GetFlag(FLAGS_server).empty()) absl::SetFlag(&FLAGS_server, "bim");
    return List();
  }
  if (args.size() == 2 && args[0] == "delete") {
    if (absl::GetFlag(FLAGS_server).empty()) absl::SetFlag(&FLAGS_server, "bim");
    return Delete(args[1]);
  }
  std::fprintf(stderr,
               "usage: sitenav bim ingest FILE.ifc [--out=DIR] [--server=bim|HOST:PORT]\n"
               "       sitenav bim list [--server=...]\n"
               "       sitenav bim delete BUILDING_ID [--server=...]\n");
  return 2;
}

}  // namespace sitenav::cli
