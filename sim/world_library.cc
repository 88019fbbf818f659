#include "sim/world_library.h"

#include <system_error>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/bim_client.h"
#include "common/client.h"
#include "common/file.h"
#include "common/geometry_proto.h"
#include "common/sha256.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "sitenav/v1/bim.grpc.pb.h"

namespace sitenav::sim {
namespace {

namespace fs = std::filesystem;

// Largest world file accepted from the data folder or the BIM service.
constexpr uint64_t kMaxWorldBytes = uint64_t{1} << 30;

absl::Status CheckId(const std::string& id, const char* field) {
  if (!IsSha256Hex(id)) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": '", id.substr(0, 80), "' is not an id (64 lower-case hex digits)"));
  }
  return absl::OkStatus();
}

}  // namespace

BimWorldFetcher::BimWorldFetcher(std::shared_ptr<grpc::Channel> channel, absl::Duration timeout)
    : channel_(std::move(channel)), timeout_(timeout) {}

absl::StatusOr<std::string> BimWorldFetcher::FetchBuildingMesh(const std::string& building_id) {
  auto stub = v1::BimService::NewStub(channel_);
  SITENAV_ASSIGN_OR_RETURN(WorldMeshDownload mesh, DownloadWorldMesh(*stub, building_id, timeout_));
  return std::move(mesh.glb);
}

std::vector<SpaceArea> SpacesFromBuilding(const v1::Building& building) {
  std::vector<SpaceArea> spaces;
  for (const v1::Space& s : building.spaces()) {
    SpaceArea space;
    space.code = s.place().code();
    space.kind = space.code.empty() ? 'R' : space.code[0];
    space.name = s.place().name();
    space.long_name = s.place().long_name();
    space.storey = s.place().storey_index();
    space.outline = FromProto(s.footprint());
    for (const v1::Polygon2& hole : s.holes()) space.holes.push_back(FromProto(hole));
    space.floor_z_m = s.floor_z_m();
    space.ceiling_z_m = s.ceiling_z_m();
    spaces.push_back(std::move(space));
  }
  return spaces;
}

absl::StatusOr<std::vector<SpaceArea>> BimWorldFetcher::FetchBuildingSpaces(const std::string& building_id) {
  auto stub = v1::BimService::NewStub(channel_);
  grpc::ClientContext context;
  SetDeadline(context, timeout_);
  v1::GetBuildingRequest request;
  request.set_building_id(building_id);
  request.set_view(v1::RESOURCE_VIEW_FULL);
  v1::GetBuildingResponse response;
  SITENAV_RETURN_IF_ERROR(
      Annotate(FromGrpcStatus(stub->GetBuilding(&context, request, &response)), absl::StrCat("bim GetBuilding ", building_id)));
  return SpacesFromBuilding(response.building());
}

WorldLibrary::WorldLibrary(fs::path data_dir, std::unique_ptr<WorldFetcher> fetcher)
    : data_dir_(std::move(data_dir)), fetcher_(std::move(fetcher)) {}

absl::StatusOr<std::shared_ptr<const LoadedWorld>> WorldLibrary::Decode(const std::string& glb, v1::UpAxis up_axis,
                                                                       double length_unit_m, const std::string& world_id,
                                                                       const std::string& building_id) {
  SITENAV_ASSIGN_OR_RETURN(WorldMesh mesh, DecodeGlb(glb, up_axis == v1::UP_AXIS_Z ? GlbUpAxis::kZ : GlbUpAxis::kY));
  if (length_unit_m != 1.0) {
    for (Eigen::Vector3f& v : mesh.vertices) v *= static_cast<float>(length_unit_m);
  }
  auto world = std::make_shared<LoadedWorld>();
  world->world_id = world_id;
  world->building_id = building_id;
  world->mesh = std::move(mesh);
  return std::shared_ptr<const LoadedWorld>(std::move(world));
}

absl::StatusOr<std::shared_ptr<const LoadedWorld>> WorldLibrary::Put(const std::string& glb, v1::UpAxis up_axis,
                                                                    double length_unit_m, bool* already_existed) {
  if (!(length_unit_m > 0) || length_unit_m > 1000) {
    return absl::InvalidArgumentError(absl::StrCat("length_unit_m: ", length_unit_m, " is outside (0, 1000]"));
  }
  const std::string id = Sha256Hex(glb);
  const std::string key = absl::StrCat("world:", id);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = worlds_.find(key);
    if (it != worlds_.end()) {
      *already_existed = true;
      return it->second;
    }
  }
  // Decoded first: a file that is not a usable GLB is refused before anything is kept.
  SITENAV_ASSIGN_OR_RETURN(auto world, Decode(glb, up_axis, length_unit_m, id, ""));
  std::error_code error;
  fs::create_directories(data_dir_ / "worlds", error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", (data_dir_ / "worlds").string(), ": ", error.message()));
  *already_existed = fs::exists(data_dir_ / "worlds" / (id + ".glb"), error);
  // The frame is fixed at upload: the file kept is the decoded world written back as a Y-up GLB (its id
  // stays the hash of the uploaded bytes).
  SITENAV_ASSIGN_OR_RETURN(std::string canonical, EncodeGlb(world->mesh));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(data_dir_ / "worlds" / (id + ".glb"), canonical));
  std::lock_guard<std::mutex> lock(mutex_);
  worlds_.emplace(key, world);
  return world;
}

absl::StatusOr<std::shared_ptr<const LoadedWorld>> WorldLibrary::Get(const v1::WorldSource& source) {
  std::string key;
  switch (source.source_case()) {
    case v1::WorldSource::kBuildingId:
      SITENAV_RETURN_IF_ERROR(CheckId(source.building_id(), "world.building_id"));
      key = absl::StrCat("building:", source.building_id());
      break;
    case v1::WorldSource::kWorldId:
      SITENAV_RETURN_IF_ERROR(CheckId(source.world_id(), "world.world_id"));
      key = absl::StrCat("world:", source.world_id());
      break;
    case v1::WorldSource::kGlbPath:
      SITENAV_RETURN_IF_ERROR(PathInsideFolder(data_dir_, source.glb_path(), "world.glb_path").status());
      key = absl::StrCat("path:", source.glb_path(), ":", source.up_axis());
      break;
    case v1::WorldSource::SOURCE_NOT_SET:
      return absl::InvalidArgumentError("world: one of building_id, world_id, glb_path is required");
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = worlds_.find(key);
    if (it != worlds_.end()) return it->second;
  }
  std::shared_ptr<const LoadedWorld> world;
  switch (source.source_case()) {
    case v1::WorldSource::kBuildingId: {
      if (fetcher_ == nullptr) return absl::FailedPreconditionError("no BIM service configured for building worlds");
      SITENAV_ASSIGN_OR_RETURN(std::string glb, fetcher_->FetchBuildingMesh(source.building_id()));
      SITENAV_ASSIGN_OR_RETURN(std::vector<SpaceArea> spaces, fetcher_->FetchBuildingSpaces(source.building_id()));
      SITENAV_ASSIGN_OR_RETURN(auto decoded, Decode(glb, v1::UP_AXIS_Y, 1.0, Sha256Hex(glb), source.building_id()));
      auto with_spaces = std::make_shared<LoadedWorld>(*decoded);
      with_spaces->spaces = std::move(spaces);
      world = std::move(with_spaces);
      break;
    }
    case v1::WorldSource::kWorldId: {
      absl::StatusOr<std::string> glb = ReadFile(data_dir_ / "worlds" / (source.world_id() + ".glb"), kMaxWorldBytes);
      if (absl::IsNotFound(glb.status())) {
        return absl::NotFoundError(absl::StrCat("world.world_id: no uploaded world ", source.world_id()));
      }
      SITENAV_RETURN_IF_ERROR(glb.status());
      SITENAV_ASSIGN_OR_RETURN(world, Decode(*glb, v1::UP_AXIS_Y, 1.0, source.world_id(), ""));
      break;
    }
    default: {
      SITENAV_ASSIGN_OR_RETURN(fs::path path, PathInsideFolder(data_dir_, source.glb_path(), "world.glb_path"));
      absl::StatusOr<std::string> glb = ReadFile(path, kMaxWorldBytes);
      if (absl::IsNotFound(glb.status())) {
        return absl::NotFoundError(absl::StrCat("world.glb_path: no file '", source.glb_path(), "' in the data folder"));
      }
      SITENAV_RETURN_IF_ERROR(Annotate(glb.status(), "world.glb_path"));
      SITENAV_ASSIGN_OR_RETURN(world, Decode(*glb, source.up_axis(), 1.0, Sha256Hex(*glb), ""));
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  // Another call may have loaded the same world meanwhile: keep the first, so sessions share it.
  return worlds_.emplace(key, world).first->second;
}

}  // namespace sitenav::sim
