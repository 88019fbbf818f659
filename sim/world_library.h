// The worlds the simulator can open (sitenav.v1.WorldSource): GLBs uploaded with UploadWorld, GLBs in
// the data folder, and the world meshes of buildings ingested by the BIM service. Each is decoded once
// and shared, read-only, by every session on it.
//
//   WorldLibrary worlds(data_dir, std::make_unique<BimWorldFetcher>(channel));
//   SITENAV_ASSIGN_OR_RETURN(auto world, worlds.Get(request.world()));    // std::shared_ptr<const LoadedWorld>
//   world->mesh.triangle_count() ...
//
// Uploaded GLBs are kept under <data_dir>/worlds/<world id>.glb (world id = SHA-256 of the bytes), so a
// restart loses none. Building meshes are fetched from the BIM service on first use and kept in memory.
// Thread-safe.
#ifndef SITENAV_SIM_WORLD_LIBRARY_H_
#define SITENAV_SIM_WORLD_LIBRARY_H_

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "common/world_mesh.h"
#include "sim/spaces.h"
#include "sitenav/v1/bim.pb.h"
#include "sitenav/v1/sim.pb.h"

namespace grpc {
class Channel;
}  // namespace grpc

namespace sitenav::sim {

struct LoadedWorld {
  std::string world_id;     // SHA-256 of the GLB bytes
  std::string building_id;  // empty unless it came from the BIM service
  WorldMesh mesh;           // world frame, Z up, metres
  std::vector<SpaceArea> spaces;  // the building's spaces; empty for uploaded GLBs
};

// The spaces of a building as the BIM service describes it (view FULL).
std::vector<SpaceArea> SpacesFromBuilding(const v1::Building& building);

// Where building world meshes come from (the BIM service; an interface so tests can count fetches).
class WorldFetcher {
 public:
  virtual ~WorldFetcher() = default;
  // The GLB bytes of the building's world mesh.
  virtual absl::StatusOr<std::string> FetchBuildingMesh(const std::string& building_id) = 0;
  // The building's spaces with their codes and footprints.
  virtual absl::StatusOr<std::vector<SpaceArea>> FetchBuildingSpaces(const std::string& building_id) = 0;
};

// BimService.GetWorldMesh and GetBuilding over gRPC, with a deadline on every call.
class BimWorldFetcher final : public WorldFetcher {
 public:
  explicit BimWorldFetcher(std::shared_ptr<grpc::Channel> channel, absl::Duration timeout = absl::Seconds(60));
  absl::StatusOr<std::string> FetchBuildingMesh(const std::string& building_id) override;
  absl::StatusOr<std::vector<SpaceArea>> FetchBuildingSpaces(const std::string& building_id) override;

 private:
  std::shared_ptr<grpc::Channel> channel_;
  absl::Duration timeout_;
};

class WorldLibrary {
 public:
  // `fetcher` may be null: building worlds then answer FAILED_PRECONDITION.
  WorldLibrary(std::filesystem::path data_dir, std::unique_ptr<WorldFetcher> fetcher);

  // Decodes and keeps an uploaded GLB. `already_existed` tells whether the same bytes were kept before.
  absl::StatusOr<std::shared_ptr<const LoadedWorld>> Put(const std::string& glb, v1::UpAxis up_axis,
                                                        double length_unit_m, bool* already_existed);

  // The world of `source`: INVALID_ARGUMENT for a malformed source (bad id, path leaving the data
  // folder), NOT_FOUND for an unknown one, the BIM service's status for a building it cannot give.
  absl::StatusOr<std::shared_ptr<const LoadedWorld>> Get(const v1::WorldSource& source);

 private:
  absl::StatusOr<std::shared_ptr<const LoadedWorld>> Decode(const std::string& glb, v1::UpAxis up_axis,
                                                           double length_unit_m, const std::string& world_id,
                                                           const std::string& building_id);

  const std::filesystem::path data_dir_;
  const std::unique_ptr<WorldFetcher> fetcher_;
  std::mutex mutex_;
  // Decoded worlds by key: "world:<id>", "building:<id>", "path:<relative path>:<up axis>".
  std::map<std::string, std::shared_ptr<const LoadedWorld>> worlds_;  // guarded by mutex_
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_WORLD_LIBRARY_H_
