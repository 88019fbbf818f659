#include "services/bim_ingest/building_store.h"

#include <algorithm>
#include <random>
#include <system_error>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/file.h"
#include "common/sha256.h"
#include "common/status.h"
#include "services/bim_ingest/building_proto.h"

namespace sitenav::bim {
namespace {

namespace fs = std::filesystem;

constexpr char kSource[] = "source.ifc";
constexpr char kBuilding[] = "building.binpb";
constexpr char kSceneGraph[] = "scene_graph.binpb";
constexpr char kWorldMesh[] = "world.glb";
constexpr char kWorldMeshInfo[] = "world_mesh.binpb";
// Folders being written or deleted carry these infixes; Open removes them.
constexpr char kWriting[] = ".writing-";
constexpr char kDeleting[] = ".deleting-";

std::string FloorPlanPng(int storey) { return absl::StrCat("floor_", storey, ".png"); }
std::string FloorPlanInfo(int storey) { return absl::StrCat("floor_", storey, ".binpb"); }

absl::Status WriteProto(const fs::path& path, const google::protobuf::Message& message) {
  std::string bytes;
  if (!message.SerializeToString(&bytes)) return absl::InternalError(absl::StrCat("cannot serialise ", path.string()));
  return WriteFileAtomically(path, bytes);
}

template <typename Message>
absl::StatusOr<Message> ReadProto(const fs::path& path) {
  SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  Message message;
  if (!message.ParseFromString(bytes)) return absl::DataLossError(absl::StrCat("'", path.string(), "' is corrupt"));
  return message;
}

std::string RandomSuffix() {
  std::random_device random;
  return absl::StrCat(random(), random());
}

absl::Status StatusOf(const std::error_code& error, const std::string& what) {
  return error ? absl::InternalError(absl::StrCat(what, ": ", error.message())) : absl::OkStatus();
}

}  // namespace

BuildingStore::BuildingStore(fs::path root) : root_(std::move(root)) {}

absl::StatusOr<std::unique_ptr<BuildingStore>> BuildingStore::Open(const fs::path& root) {
  std::unique_ptr<BuildingStore> store(new BuildingStore(root / "buildings"));
  std::error_code error;
  fs::create_directories(store->root_, error);
  SITENAV_RETURN_IF_ERROR(StatusOf(error, absl::StrCat("cannot create the data folder '", store->root_.string(), "'")));
  for (const fs::directory_entry& entry : fs::directory_iterator(store->root_, error)) {
    const std::string name = entry.path().filename().string();
    if (absl::StrContains(name, kWriting) || absl::StrContains(name, kDeleting)) {
      fs::remove_all(entry.path(), error);  // an interrupted write or delete
      continue;
    }
    if (!IsSha256Hex(name) || !entry.is_directory()) continue;
    absl::StatusOr<v1::Building> building = ReadProto<v1::Building>(entry.path() / kBuilding);
    if (!building.ok()) {
      store->warnings_.push_back(absl::StrCat(name, ": skipped: ", std::string(building.status().message())));
      continue;
    }
    store->basic_[name] = BasicView(*building);
  }
  SITENAV_RETURN_IF_ERROR(StatusOf(error, absl::StrCat("cannot list '", store->root_.string(), "'")));
  return store;
}

fs::path BuildingStore::FolderOf(const std::string& building_id) const { return root_ / building_id; }

absl::StatusOr<fs::path> BuildingStore::StoredFolder(const std::string& building_id) const {
  if (!Contains(building_id)) return absl::NotFoundError(absl::StrCat("building_id: no building ", building_id));
  return FolderOf(building_id);
}

bool BuildingStore::Contains(const std::string& building_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return basic_.count(building_id) > 0;
}

size_t BuildingStore::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return basic_.size();
}

absl::Status BuildingStore::Put(const IngestedBuilding& building, std::string_view source_bytes) {
  const std::string& id = building.building.building_id();
  if (!IsSha256Hex(id)) return absl::InvalidArgumentError(absl::StrCat("building_id '", id, "' is not a SHA-256"));
  if (Contains(id)) return absl::AlreadyExistsError(absl::StrCat("building ", id, " is already stored"));
  const fs::path folder = root_ / absl::StrCat(id, kWriting, RandomSuffix());
  std::error_code error;
  fs::create_directories(folder, error);
  SITENAV_RETURN_IF_ERROR(StatusOf(error, absl::StrCat("cannot create '", folder.string(), "'")));
  auto write_all = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / kSource, source_bytes));
    SITENAV_RETURN_IF_ERROR(WriteProto(folder / kBuilding, building.building));
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / "building.json", ProtoJson(building.building)));
    SITENAV_RETURN_IF_ERROR(WriteProto(folder / kSceneGraph, building.scene_graph));
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / "scene_graph.json", ProtoJson(building.scene_graph)));
    for (const v1::TopDownImage& plan : building.floor_plans) {
      SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / FloorPlanPng(plan.storey_index()), plan.image().data()));
      v1::TopDownImage info = plan;
      info.mutable_image()->clear_data();
      SITENAV_RETURN_IF_ERROR(WriteProto(folder / FloorPlanInfo(plan.storey_index()), info));
    }
    if (!building.world_glb.empty()) {
      SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / kWorldMesh, building.world_glb));
      SITENAV_RETURN_IF_ERROR(WriteProto(folder / kWorldMeshInfo, building.world_mesh));
    }
    return absl::OkStatus();
  };
  absl::Status written = write_all();
  if (!written.ok()) {
    fs::remove_all(folder, error);
    return written;
  }
  // The rename publishes the whole building at once; it fails when another call got there first.
  std::lock_guard<std::mutex> lock(mutex_);
  fs::rename(folder, FolderOf(id), error);
  if (error) {
    std::error_code ignored;
    fs::remove_all(folder, ignored);
    if (basic_.count(id) || fs::exists(FolderOf(id), ignored)) {
      return absl::AlreadyExistsError(absl::StrCat("building ", id, " is already stored"));
    }
    return absl::InternalError(absl::StrCat("cannot move '", folder.string(), "' into place: ", error.message()));
  }
  basic_[id] = BasicView(building.building);
  return absl::OkStatus();
}

absl::StatusOr<v1::Building> BuildingStore::Get(const std::string& building_id, v1::ResourceView view) const {
  if (view == v1::RESOURCE_VIEW_BASIC) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = basic_.find(building_id);
    if (it == basic_.end()) return absl::NotFoundError(absl::StrCat("building_id: no building ", building_id));
    return it->second;
  }
  SITENAV_ASSIGN_OR_RETURN(fs::path folder, StoredFolder(building_id));
  return ReadProto<v1::Building>(folder / kBuilding);
}

std::vector<v1::Building> BuildingStore::List() const {
  std::vector<v1::Building> out;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, building] : basic_) out.push_back(building);
  }
  std::stable_sort(out.begin(), out.end(), [](const v1::Building& a, const v1::Building& b) {
    return a.ingest_time_unix_s() > b.ingest_time_unix_s();
  });
  return out;
}

absl::StatusOr<bool> BuildingStore::Delete(const std::string& building_id) {
  const fs::path doomed = root_ / absl::StrCat(building_id, kDeleting, RandomSuffix());
  std::error_code error;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (basic_.erase(building_id) == 0) return false;
    // Renamed first, so the building disappears at once even if removing its files takes a while.
    fs::rename(FolderOf(building_id), doomed, error);
  }
  SITENAV_RETURN_IF_ERROR(StatusOf(error, absl::StrCat("cannot delete building ", building_id)));
  fs::remove_all(doomed, error);
  return true;
}

absl::StatusOr<v1::SceneGraph> BuildingStore::GetSceneGraph(const std::string& building_id) const {
  SITENAV_ASSIGN_OR_RETURN(fs::path folder, StoredFolder(building_id));
  return ReadProto<v1::SceneGraph>(folder / kSceneGraph);
}

absl::StatusOr<v1::TopDownImage> BuildingStore::GetFloorPlan(const std::string& building_id, int storey) const {
  SITENAV_ASSIGN_OR_RETURN(fs::path folder, StoredFolder(building_id));
  std::error_code error;
  if (!fs::exists(folder / FloorPlanInfo(storey), error)) {
    return absl::NotFoundError(absl::StrCat("building ", building_id, " has no stored floor plan of storey ", storey));
  }
  SITENAV_ASSIGN_OR_RETURN(v1::TopDownImage plan, ReadProto<v1::TopDownImage>(folder / FloorPlanInfo(storey)));
  SITENAV_ASSIGN_OR_RETURN(*plan.mutable_image()->mutable_data(), ReadFile(folder / FloorPlanPng(storey)));
  return plan;
}

absl::StatusOr<std::pair<std::string, v1::WorldMeshInfo>> BuildingStore::GetWorldMesh(
    const std::string& building_id) const {
  SITENAV_ASSIGN_OR_RETURN(fs::path folder, StoredFolder(building_id));
  std::error_code error;
  if (!fs::exists(folder / kWorldMeshInfo, error)) {
    return absl::NotFoundError(absl::StrCat("building ", building_id, " has no stored world mesh"));
  }
  SITENAV_ASSIGN_OR_RETURN(v1::WorldMeshInfo info, ReadProto<v1::WorldMeshInfo>(folder / kWorldMeshInfo));
  SITENAV_ASSIGN_OR_RETURN(std::string glb, ReadFile(folder / kWorldMesh));
  return std::make_pair(std::move(glb), std::move(info));
}

absl::StatusOr<std::string> BuildingStore::GetSource(const std::string& building_id) const {
  SITENAV_ASSIGN_OR_RETURN(fs::path folder, StoredFolder(building_id));
  return ReadFile(folder / kSource);
}

absl::Status BuildingStore::PutWorldMesh(const std::string& building_id, const std::string& glb,
                                         const v1::WorldMeshInfo& info) {
  SITENAV_ASSIGN_OR_RETURN(fs::path folder, StoredFolder(building_id));
  // The GLB first: the info file is what says a mesh is there.
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / kWorldMesh, glb));
  return WriteProto(folder / kWorldMeshInfo, info);
}

}  // namespace sitenav::bim
