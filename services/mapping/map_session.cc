#include "services/mapping/map_session.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace sitenav::mapping {
namespace {

// Scans whose floor_z lie this close to a known floor update that floor.
constexpr double kFloorMatchM = 0.25;

}  // namespace

struct MapSession::Floor {
  double z_m = 0.0;
  CellGrid<uint8_t> explored{0};
  uint64_t explored_cells = 0;
  ValueLayer scene;
  std::map<std::string, ValueLayer> objects;

  std::vector<const ValueLayer*> ObjectLayers() const {
    std::vector<const ValueLayer*> out;
    for (const auto& [id, layer] : objects) out.push_back(&layer);
    return out;
  }
};

MapSession::MapSession(const MapConfig& config)
    : config_(config), map_(std::make_unique<OccupancyMap>(config.resolution_m, config.sensor_model)) {
  map_->set_occupied_decay(config.occupied_decay_s);
}

MapSession::~MapSession() = default;

MapSession::Floor* MapSession::FindFloor(double floor_z_m, bool create) {
  const Floor* found = static_cast<const MapSession*>(this)->FindFloor(floor_z_m);
  if (found != nullptr || !create) return const_cast<Floor*>(found);
  floors_.push_back(std::make_unique<Floor>());
  floors_.back()->z_m = floor_z_m;
  return floors_.back().get();
}

const MapSession::Floor* MapSession::FindFloor(double floor_z_m) const {
  const Floor* best = nullptr;
  for (const auto& floor : floors_) {
    const double d = std::fabs(floor->z_m - floor_z_m);
    if (d <= kFloorMatchM && (best == nullptr || d < std::fabs(best->z_m - floor_z_m))) best = floor.get();
  }
  return best;
}

absl::StatusOr<IntegrationResult> MapSession::Integrate(const Scan& scan, double floor_z_m, double episode_time_s,
                                                        std::optional<InsertionMethod> method) {
  if (map_->tree().size() >= config_.max_voxels) {
    return absl::ResourceExhaustedError(absl::StrCat("the octree holds ", map_->tree().size(),
                                                     " nodes, the session's max_voxels"));
  }
  const auto start = std::chrono::steady_clock::now();
  const InsertionStats stats = map_->Insert(scan, method.value_or(config_.insertion_method), episode_time_s);
  Floor* floor = FindFloor(floor_z_m, /*create=*/true);
  floor->explored_cells += RevealExplored(scan, floor_z_m, config_.obstacle_band, config_.resolution_m, &floor->explored);
  IntegrationResult result;
  result.integration_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.inserted_points = scan.hit_points;
  result.dropped_by_range = scan.dropped_by_range;
  result.dropped_by_height = scan.dropped_by_height;
  result.invalid_pixels = scan.invalid_pixels;
  result.updated_voxels = stats.hit_voxels + stats.miss_voxels;
  result.explored_area_m2 = ExploredAreaM2(floor_z_m);
  ++integrated_scans_;
  integration_time_s_ += result.integration_time_s;
  return result;
}

absl::StatusOr<CellBox> MapSession::RegionBox(const FloorRegion& region, const Floor* floor, bool with_values) const {
  const double r = config_.resolution_m;
  CellBox box;
  if (region.crop) {
    box = CellBox::OfRect(region.crop->min(), region.crop->max(), r);
    if (box.cells() > kMaxGridCells) {
      return absl::InvalidArgumentError(absl::StrCat("region.crop: ", box.cells(), " cells at ", r,
                                                     " m is more than ", kMaxGridCells));
    }
    return box;
  }
  box = TreeBounds(map_->tree());
  if (floor != nullptr) {
    box.Extend(floor->explored.bounds());
    if (with_values) {
      box.Extend(floor->scene.value.bounds());
      for (const auto& [id, layer] : floor->objects) box.Extend(layer.value.bounds());
    }
  }
  box = box.Padded(1);
  if (box.cells() > kMaxGridCells) {
    return absl::FailedPreconditionError(absl::StrCat("the known area spans ", box.cells(), " cells (more than ",
                                                      kMaxGridCells, "): give region.crop"));
  }
  return box;
}

absl::StatusOr<GridProduct> MapSession::OccupancyGrid(const FloorRegion& region, std::optional<HeightBand> band,
                                                      double inflation_radius_m, double cost_scaling_per_m,
                                                      bool with_top_height) const {
  auto box = RegionBox(region, FindFloor(region.floor_z_m), /*with_values=*/false);
  if (!box.ok()) return box.status();
  GridProduct out;
  out.band = band.value_or(config_.obstacle_band);
  out.costs = ProjectOccupancy(map_->tree(), *box, region.floor_z_m, out.band,
                               with_top_height ? &out.top_height_m : nullptr);
  InflateCosts(inflation_radius_m, cost_scaling_per_m, config_.resolution_m, &out.costs);
  return out;
}

absl::StatusOr<Raster<uint8_t>> MapSession::ExploredArea(const FloorRegion& region) const {
  const Floor* floor = FindFloor(region.floor_z_m);
  auto box = RegionBox(region, floor, /*with_values=*/false);
  if (!box.ok()) return box.status();
  if (floor == nullptr) return Raster<uint8_t>(*box, 0);
  return floor->explored.Crop(*box);
}

double MapSession::ExploredAreaM2(double floor_z_m) const {
  const Floor* floor = FindFloor(floor_z_m);
  return floor == nullptr ? 0.0 : floor->explored_cells * config_.resolution_m * config_.resolution_m;
}

absl::StatusOr<std::vector<Frontier>> MapSession::Frontiers(const FrontierQuery& query) const {
  const double r = config_.resolution_m;
  const Floor* floor = FindFloor(query.region.floor_z_m);
  auto box = RegionBox(query.region, floor, /*with_values=*/false);
  if (!box.ok()) return box.status();
  std::vector<Frontier> out;
  if (floor == nullptr) return out;
  const Raster<uint8_t> costs =
      ProjectOccupancy(map_->tree(), *box, query.region.floor_z_m, query.band.value_or(config_.obstacle_band), nullptr);
  const std::vector<FrontierCells> clusters =
      FindFrontiers(costs, floor->explored.Crop(*box), query.min_cells.value_or(config_.min_frontier_cells));

  // Values around the frontier points: the box plus the value radius.
  Raster<float> values;
  const CellBox value_box = box->Padded(static_cast<int>(std::ceil(query.value_radius_m / r)) + 1);
  if (query.value_source == FrontierValueSource::kSceneTarget) {
    values = floor->scene.value.Crop(value_box);
  } else if (query.value_source == FrontierValueSource::kIntegrated) {
    const SceneWeight w = ComputeSceneWeight(floor->scene, query.robot_position.head<2>(), query.fusion.entropy_window_m,
                                             query.fusion.delta, r);
    values = IntegratedValues(floor->scene, floor->ObjectLayers(), w.w_st, value_box);
  }
  for (const FrontierCells& cluster : clusters) {
    Frontier f;
    const Eigen::Vector2d mid(CellCentre(cluster.midpoint.x(), r), CellCentre(cluster.midpoint.y(), r));
    f.midpoint = Eigen::Vector3d(mid.x(), mid.y(), query.region.floor_z_m);
    f.cell_count = static_cast<uint32_t>(cluster.cells.size());
    f.length_m = cluster.cells.size() * r;
    f.distance_m = (mid - query.robot_position.head<2>()).norm();
    if (query.value_source != FrontierValueSource::kNone) {
      const double v = MaxValueWithin(values, mid, query.value_radius_m, r);
      f.value = std::isnan(v) ? 0.0 : v;
    }
    for (const Eigen::Vector2i& c : cluster.cells) f.cells.emplace_back(CellCentre(c.x(), r), CellCentre(c.y(), r));
    out.push_back(std::move(f));
  }
  std::sort(out.begin(), out.end(), [](const Frontier& a, const Frontier& b) {
    return a.value != b.value ? a.value > b.value : a.distance_m < b.distance_m;
  });
  for (size_t i = 0; i < out.size(); ++i) out[i].frontier_id = static_cast<uint32_t>(i);
  return out;
}

absl::StatusOr<uint64_t> MapSession::UpdateValues(const ValueUpdate& update) {
  Floor* floor = FindFloor(update.floor_z_m, /*create=*/true);
  ValueLayer* layer = &floor->scene;
  if (update.layer == ValueLayerKind::kObjectTarget) {
    auto it = floor->objects.find(update.object_id);
    if (it == floor->objects.end()) {
      if (floor->objects.size() >= kMaxObjectLayers) {
        return absl::ResourceExhaustedError(
            absl::StrCat("object_id: the floor already has ", kMaxObjectLayers, " object-target maps"));
      }
      it = floor->objects.emplace(update.object_id, ValueLayer{}).first;
    }
    layer = &it->second;
  }
  return UpdateLayer(update.observation, update.layer == ValueLayerKind::kObjectTarget ? update.sector : std::nullopt,
                     config_.resolution_m, layer);
}

uint32_t MapSession::ObjectMapCount(double floor_z_m) const {
  const Floor* floor = FindFloor(floor_z_m);
  return floor == nullptr ? 0 : static_cast<uint32_t>(floor->objects.size());
}

absl::StatusOr<ValueProduct> MapSession::Values(const ValueQuery& query) const {
  static const Floor* const kEmpty = new Floor();
  const Floor* found = FindFloor(query.region.floor_z_m);
  const Floor& floor = found != nullptr ? *found : *kEmpty;
  auto box = RegionBox(query.region, &floor, /*with_values=*/true);
  if (!box.ok()) return box.status();
  ValueProduct out;
  out.object_map_count = static_cast<uint32_t>(floor.objects.size());
  switch (query.layer) {
    case ValueLayerKind::kSceneTarget:
      out.values = floor.scene.value.Crop(*box);
      out.confidence = floor.scene.confidence.Crop(*box);
      break;
    case ValueLayerKind::kObjectTarget:
      if (query.object_id.empty()) {
        out.values = MeanValues(floor.ObjectLayers(), *box);
        std::vector<const ValueLayer*> layers = floor.ObjectLayers();
        out.confidence = Raster<float>(*box, 0.0f);
        for (const ValueLayer* layer : layers) {
          const Raster<float> c = layer->confidence.Crop(*box);
          for (size_t k = 0; k < c.cells.size(); ++k) out.confidence.cells[k] += c.cells[k] / layers.size();
        }
      } else {
        auto it = floor.objects.find(query.object_id);
        if (it == floor.objects.end()) {
          return absl::NotFoundError(absl::StrCat("object_id: no object-target map '", query.object_id, "'"));
        }
        out.values = it->second.value.Crop(*box);
        out.confidence = it->second.confidence.Crop(*box);
      }
      break;
    case ValueLayerKind::kIntegrated:
      out.weight = ComputeSceneWeight(floor.scene, query.robot_position.head<2>(), query.fusion.entropy_window_m,
                                      query.fusion.delta, config_.resolution_m);
      out.values = IntegratedValues(floor.scene, floor.ObjectLayers(), out.weight.w_st, *box);
      out.confidence = floor.scene.confidence.Crop(*box);
      break;
  }
  return out;
}

MapStats MapSession::Stats() const {
  MapStats stats;
  const octomap::OcTree& tree = map_->tree();
  stats.integrated_scans = integrated_scans_;
  stats.memory_bytes = tree.memoryUsage();
  if (tree.size() > 0) {
    for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
      ++stats.voxel_count;
      if (tree.isNodeOccupied(*it)) ++stats.occupied_voxel_count;
    }
    double x0, y0, z0, x1, y1, z1;
    tree.getMetricMin(x0, y0, z0);
    tree.getMetricMax(x1, y1, z1);
    stats.known_bounds = Eigen::AlignedBox3d(Eigen::Vector3d(x0, y0, z0), Eigen::Vector3d(x1, y1, z1));
  }
  stats.mean_integration_time_s = integrated_scans_ > 0 ? integration_time_s_ / integrated_scans_ : 0.0;
  for (const auto& floor : floors_) stats.floor_elevations_m.push_back(floor->z_m);
  std::sort(stats.floor_elevations_m.begin(), stats.floor_elevations_m.end());
  stats.traversability_update_count = static_cast<uint32_t>(map_->active_clearances());
  return stats;
}

}  // namespace sitenav::mapping
