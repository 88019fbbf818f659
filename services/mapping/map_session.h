// One per-episode map: the octree (occupancy_map.h) and, per floor, the explored area and the value-map
// layers (floor_map.h, value_map.h), with the 2-D products computed on demand. The gRPC layer
// (mapping_service.h) converts protos to these types and back; nothing here knows gRPC.
//
//   MapSession session(MapConfig{});
//   SITENAV_ASSIGN_OR_RETURN(IntegrationResult r, session.Integrate(scan, floor_z, t, std::nullopt));
//   SITENAV_ASSIGN_OR_RETURN(std::vector<Frontier> f, session.Frontiers(query));
//
// Not thread-safe: the caller serialises the calls of one session.
#ifndef SITENAV_SERVICES_MAPPING_MAP_SESSION_H_
#define SITENAV_SERVICES_MAPPING_MAP_SESSION_H_

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "services/mapping/depth_scan.h"
#include "services/mapping/floor_map.h"
#include "services/mapping/occupancy_map.h"
#include "services/mapping/value_map.h"

namespace sitenav::mapping {

struct MapConfig {
  // Voxel and 2-D cell edge, in metres (octomap_server's 5 cm).
  double resolution_m = 0.05;
  SensorModel sensor_model;
  InsertionMethod insertion_method = InsertionMethod::kFast;
  // Obstacle band above the floor for the explored area and the default of the 2-D products (seed 003).
  HeightBand obstacle_band{0.1, 0.8};
  // Occupied voxels not hit again for this long (episode time) decay to unknown; nullopt = never.
  std::optional<double> occupied_decay_s;
  // Frontier clusters smaller than this are dropped, in cells.
  int min_frontier_cells = 5;
  // Octree nodes beyond which integration is refused (RESOURCE_EXHAUSTED).
  uint64_t max_voxels = 20'000'000;
};

struct IntegrationResult {
  uint64_t inserted_points = 0;
  uint64_t dropped_by_range = 0;
  uint64_t dropped_by_height = 0;
  uint64_t invalid_pixels = 0;
  // Voxels updated (hits + misses; 0 for the naive path, which does not count them).
  uint64_t updated_voxels = 0;
  double integration_time_s = 0.0;
  // Explored area of the scan's floor afterwards.
  double explored_area_m2 = 0.0;
};

struct MapStats {
  uint64_t integrated_scans = 0;
  uint64_t voxel_count = 0;
  uint64_t occupied_voxel_count = 0;
  uint64_t memory_bytes = 0;
  std::optional<Eigen::AlignedBox3d> known_bounds;
  double mean_integration_time_s = 0.0;
  std::vector<double> floor_elevations_m;
  uint32_t traversability_update_count = 0;
};

// Which part of a floor a 2-D product covers.
struct FloorRegion {
  double floor_z_m = 0.0;
  // XY rectangle; nullopt = the known bounds (octree and the floor's layers) with one cell of margin.
  std::optional<Eigen::AlignedBox2d> crop;
};

struct GridProduct {
  Raster<uint8_t> costs;
  // Top of the highest occupied voxel in the band per cell, when asked for.
  Raster<float> top_height_m;
  HeightBand band;
};

enum class FrontierValueSource { kNone, kSceneTarget, kIntegrated };

// VLION eq. (8)-(10) parameters.
struct FusionParams {
  double delta = 0.5;
  double entropy_window_m = 3.0;
};

struct FrontierQuery {
  FloorRegion region;
  std::optional<HeightBand> band;  // nullopt = the session's obstacle band
  Eigen::Vector3d robot_position = Eigen::Vector3d::Zero();
  FrontierValueSource value_source = FrontierValueSource::kNone;
  double value_radius_m = 0.5;
  FusionParams fusion;
  std::optional<int> min_cells;  // nullopt = the session's
};

struct Frontier {
  uint32_t frontier_id = 0;
  Eigen::Vector3d midpoint = Eigen::Vector3d::Zero();
  uint32_t cell_count = 0;
  double length_m = 0.0;
  double value = 0.0;
  // From the robot, in the XY plane.
  double distance_m = 0.0;
  std::vector<Eigen::Vector2d> cells;
};

enum class ValueLayerKind { kSceneTarget, kObjectTarget, kIntegrated };

struct ValueUpdate {
  ValueLayerKind layer = ValueLayerKind::kSceneTarget;
  std::string object_id;  // kObjectTarget
  ValueObservation observation;
  std::optional<ObjectSector> sector;  // kObjectTarget
  double floor_z_m = 0.0;
};

struct ValueQuery {
  ValueLayerKind layer = ValueLayerKind::kSceneTarget;
  // kObjectTarget: empty = the mean over all objects.
  std::string object_id;
  FloorRegion region;
  Eigen::Vector3d robot_position = Eigen::Vector3d::Zero();
  FusionParams fusion;
};

struct ValueProduct {
  Raster<float> values;
  Raster<float> confidence;
  SceneWeight weight;  // kIntegrated
  uint32_t object_map_count = 0;
};

// Object-target layers a floor may hold.
inline constexpr size_t kMaxObjectLayers = 256;

class MapSession {
 public:
  explicit MapSession(const MapConfig& config);
  ~MapSession();

  const MapConfig& config() const { return config_; }

  // Inserts a scan into the octree and the explored area of the floor at floor_z_m. RESOURCE_EXHAUSTED
  // when the octree holds max_voxels nodes.
  absl::StatusOr<IntegrationResult> Integrate(const Scan& scan, double floor_z_m, double episode_time_s,
                                              std::optional<InsertionMethod> method);

  // The occupancy grid of `band` (nullopt = the session's), inflated when inflation_radius_m > 0.
  absl::StatusOr<GridProduct> OccupancyGrid(const FloorRegion& region, std::optional<HeightBand> band,
                                            double inflation_radius_m, double cost_scaling_per_m,
                                            bool with_top_height) const;
  // 1 = explored.
  absl::StatusOr<Raster<uint8_t>> ExploredArea(const FloorRegion& region) const;
  double ExploredAreaM2(double floor_z_m) const;
  // Frontier clusters, highest value first (nearest first without a value source).
  absl::StatusOr<std::vector<Frontier>> Frontiers(const FrontierQuery& query) const;

  // Returns the cells changed. RESOURCE_EXHAUSTED beyond kMaxObjectLayers objects on a floor.
  absl::StatusOr<uint64_t> UpdateValues(const ValueUpdate& update);
  // NOT_FOUND for an object id without a layer.
  absl::StatusOr<ValueProduct> Values(const ValueQuery& query) const;
  uint32_t ObjectMapCount(double floor_z_m) const;

  OccupancyMap& map() { return *map_; }
  const OccupancyMap& map() const { return *map_; }
  MapStats Stats() const;

 private:
  struct Floor;
  Floor* FindFloor(double floor_z_m, bool create);
  const Floor* FindFloor(double floor_z_m) const;
  absl::StatusOr<CellBox> RegionBox(const FloorRegion& region, const Floor* floor, bool with_values) const;

  MapConfig config_;
  std::unique_ptr<OccupancyMap> map_;
  std::vector<std::unique_ptr<Floor>> floors_;
  uint64_t integrated_scans_ = 0;
  double integration_time_s_ = 0.0;
};

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_MAP_SESSION_H_
