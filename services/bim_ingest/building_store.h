// The service's buildings on disk, keyed by content hash, so that a restart loses nothing and ingesting
// the same file twice is idempotent.
//
//   SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<BuildingStore> store, BuildingStore::Open("/var/lib/sitenav/bim"));
//   if (!store->Contains(id)) SITENAV_RETURN_IF_ERROR(store->Put(ingested, source_bytes));
//   SITENAV_ASSIGN_OR_RETURN(v1::Building building, store->Get(id, v1::RESOURCE_VIEW_FULL));
//
// Layout: <root>/buildings/<building id>/ holds source.ifc, building.json and scene_graph.json (the
// documented products, proto JSON), floor_<storey>.png, world.glb, and the binary protos the service
// reads back (building.binpb, scene_graph.binpb, floor_<storey>.binpb without pixels, world_mesh.binpb).
// A building is written into a temporary folder and renamed into place, so a crash leaves either the
// whole building or none of it (leftovers are removed by Open). Thread-safe.
#ifndef SITENAV_SERVICES_BIM_INGEST_BUILDING_STORE_H_
#define SITENAV_SERVICES_BIM_INGEST_BUILDING_STORE_H_

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "services/bim_ingest/ingest.h"
#include "sitenav/v1/bim.pb.h"

namespace sitenav::bim {

class BuildingStore {
 public:
  // Opens (creating it if needed) the store under `root` and indexes the buildings in it. Folders that
  // cannot be read back are skipped and reported by warnings(), never deleted.
  static absl::StatusOr<std::unique_ptr<BuildingStore>> Open(const std::filesystem::path& root);

  // Whether the building is stored.
  bool Contains(const std::string& building_id) const;
  // Number of buildings.
  size_t size() const;

  // Stores an ingested building with its source bytes. ALREADY_EXISTS when it is already stored (by
  // another call, possibly at the same time); the stored one stays as it is.
  absl::Status Put(const IngestedBuilding& building, std::string_view source_bytes);

  // NOT_FOUND when it is not stored.
  absl::StatusOr<v1::Building> Get(const std::string& building_id, v1::ResourceView view) const;
  // View BASIC, newest first.
  std::vector<v1::Building> List() const;
  // Removes the building and all its products; false when it was not stored.
  absl::StatusOr<bool> Delete(const std::string& building_id);

  absl::StatusOr<v1::SceneGraph> GetSceneGraph(const std::string& building_id) const;
  // The stored floor plan of `storey`; NOT_FOUND when none was rendered at ingestion.
  absl::StatusOr<v1::TopDownImage> GetFloorPlan(const std::string& building_id, int storey) const;
  // The stored world mesh; NOT_FOUND when it was skipped at ingestion.
  absl::StatusOr<std::pair<std::string, v1::WorldMeshInfo>> GetWorldMesh(const std::string& building_id) const;
  // The source IFC bytes (to make products on demand).
  absl::StatusOr<std::string> GetSource(const std::string& building_id) const;
  // Adds a world mesh made on demand to a stored building (replacing none that exists).
  absl::Status PutWorldMesh(const std::string& building_id, const std::string& glb, const v1::WorldMeshInfo& info);

  // What Open skipped, one line per folder.
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  explicit BuildingStore(std::filesystem::path root);
  std::filesystem::path FolderOf(const std::string& building_id) const;
  absl::StatusOr<std::filesystem::path> StoredFolder(const std::string& building_id) const;

  const std::filesystem::path root_;
  std::vector<std::string> warnings_;
  mutable std::mutex mutex_;
  std::map<std::string, v1::Building> basic_;  // guarded by mutex_; id -> view BASIC
};

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_BUILDING_STORE_H_
