#include "services/mapping/mapping_service.h"

#include <algorithm>
#include <cmath>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/geometry_proto.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "google/protobuf/util/message_differencer.h"
#include "grpcpp/server_context.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "services/mapping/map_session.h"
#include "services/mapping/mapping_proto.h"

ABSL_FLAG(int, max_map_sessions, 16, "Map sessions open at once; more are refused with RESOURCE_EXHAUSTED");
ABSL_FLAG(uint64_t, max_map_voxels, 20'000'000,
          "Octree nodes one map session may hold (about 40 bytes each); MapConfig.max_voxels is capped at it");

namespace sitenav::mapping {

struct MappingMetrics {
  explicit MappingMetrics(prometheus::Registry& registry)
      : sessions(prometheus::BuildGauge()
                     .Name("sitenav_mapping_sessions")
                     .Help("Map sessions open")
                     .Register(registry)
                     .Add({})),
        scans(prometheus::BuildCounter()
                  .Name("sitenav_mapping_scans_total")
                  .Help("Depth images and clouds integrated, by insertion method")
                  .Register(registry)),
        fast_scans(scans.Add({{"method", "fast"}})),
        naive_scans(scans.Add({{"method", "naive"}})),
        points(prometheus::BuildCounter()
                   .Name("sitenav_mapping_points_total")
                   .Help("Points integrated as hits")
                   .Register(registry)
                   .Add({})),
        seconds(prometheus::BuildHistogram()
                    .Name("sitenav_mapping_integration_seconds")
                    .Help("Time to integrate one scan (octree and explored area), by insertion method")
                    .Register(registry)),
        fast_seconds(seconds.Add({{"method", "fast"}}, Buckets())),
        naive_seconds(seconds.Add({{"method", "naive"}}, Buckets())),
        traversability(prometheus::BuildCounter()
                           .Name("sitenav_mapping_traversability_updates_total")
                           .Help("Traversability updates applied (not counting repeats)")
                           .Register(registry)
                           .Add({})) {}
  static prometheus::Histogram::BucketBoundaries Buckets() { return {0.003, 0.01, 0.03, 0.1, 0.3, 1, 3}; }

  prometheus::Gauge& sessions;
  prometheus::Family<prometheus::Counter>& scans;
  prometheus::Counter& fast_scans;
  prometheus::Counter& naive_scans;
  prometheus::Counter& points;
  prometheus::Family<prometheus::Histogram>& seconds;
  prometheus::Histogram& fast_seconds;
  prometheus::Histogram& naive_seconds;
  prometheus::Counter& traversability;
};

struct MappingServiceImpl::Entry {
  std::mutex mutex;
  std::string id;
  v1::MapConfig config;  // effective
  double create_time_unix_s = 0.0;
  std::unique_ptr<MapSession> session;

  v1::MapSession Proto() const {
    v1::MapSession out;
    out.set_session_id(id);
    *out.mutable_config() = config;
    MapStatsToProto(session->Stats(), out.mutable_stats());
    out.set_create_time_unix_s(create_time_unix_s);
    return out;
  }
};

namespace {

constexpr size_t kMaxIdLength = 128;
// Largest traversability region, in voxels (a 2 m sphere at 5 cm is ~270k).
constexpr uint64_t kMaxClearanceVoxels = 4'000'000;
constexpr uint32_t kDefaultChunkBytes = 1u << 20;
constexpr uint32_t kMaxChunkBytes = 4u << 20;

absl::Status CheckId(const std::string& id, const char* field) {
  if (id.empty() || id.size() > kMaxIdLength) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": must be 1-", kMaxIdLength, " characters"));
  }
  for (char c : id) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-') {
      return absl::InvalidArgumentError(absl::StrCat(field, ": '", id.substr(0, 40), "' has a character outside [A-Za-z0-9._-]"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckFinite(double value, const char* field) {
  if (!std::isfinite(value)) return absl::InvalidArgumentError(absl::StrCat(field, ": ", value, " is not finite"));
  return absl::OkStatus();
}

absl::StatusOr<std::optional<HeightBand>> OptionalBand(bool has, const v1::HeightBand& band, const char* field) {
  if (!has) return std::optional<HeightBand>();
  SITENAV_ASSIGN_OR_RETURN(HeightBand b, BandFromProto(band, field));
  return std::optional<HeightBand>(b);
}

absl::StatusOr<ValueLayerKind> LayerFromProto(v1::ValueLayer layer, bool writable) {
  switch (layer) {
    case v1::VALUE_LAYER_SCENE_TARGET: return ValueLayerKind::kSceneTarget;
    case v1::VALUE_LAYER_OBJECT_TARGET: return ValueLayerKind::kObjectTarget;
    case v1::VALUE_LAYER_INTEGRATED:
      if (!writable) return ValueLayerKind::kIntegrated;
      return absl::InvalidArgumentError("layer: INTEGRATED is computed from the others and cannot be updated");
    default: return absl::InvalidArgumentError("layer: required (SCENE_TARGET, OBJECT_TARGET or INTEGRATED)");
  }
}

// The FOV cone of an UpdateValueMap frame on the floor plane, stopped by its depth when it has one.
absl::StatusOr<ValueObservation> ObservationFromRequest(const v1::UpdateValueMapRequest& request, double resolution_m) {
  const v1::CameraFrame& frame = request.frame();
  SITENAV_ASSIGN_OR_RETURN(PinholeIntrinsics k, IntrinsicsFromProto(frame.intrinsics(), "frame.intrinsics"));
  SITENAV_RETURN_IF_ERROR(ValidatePose(frame.camera_pose(), "frame.camera_pose"));
  const Eigen::Isometry3d pose = FromProto(frame.camera_pose());
  ValueObservation obs;
  if (!std::isfinite(request.score()) || request.score() < 0 || request.score() > 1) {
    return absl::InvalidArgumentError(absl::StrCat("score: ", request.score(), " is not in [0, 1]"));
  }
  obs.score = request.score();
  if (request.has_max_range_m()) {
    if (!std::isfinite(request.max_range_m()) || request.max_range_m() <= 0 || request.max_range_m() > 30) {
      return absl::InvalidArgumentError(absl::StrCat("max_range_m: ", request.max_range_m(), " is not in (0, 30]"));
    }
    obs.max_range_m = request.max_range_m();
  }
  const std::optional<ViewCone> cone = CameraCone(pose, k);
  if (!cone) return absl::InvalidArgumentError("frame.camera_pose: the optical axis is vertical, no cone on the floor");
  obs.cone = *cone;
  obs.origin = pose.translation().head<2>();
  if (frame.has_depth() && !frame.depth().data().empty()) {
    DepthFilter filter;
    filter.max_range_m = obs.max_range_m;
    SITENAV_ASSIGN_OR_RETURN(Scan scan, ScanFromFrame(frame, filter));
    obs.reach_m = AzimuthReach(scan, obs.cone, FanSectors(obs.cone, obs.max_range_m, resolution_m), obs.max_range_m);
  }
  return obs;
}

}  // namespace

MappingServiceOptions MappingServiceOptions::FromFlags() {
  MappingServiceOptions options;
  options.max_sessions = std::max(1, absl::GetFlag(FLAGS_max_map_sessions));
  options.max_voxels = std::max<uint64_t>(1, absl::GetFlag(FLAGS_max_map_voxels));
  return options;
}

MappingServiceImpl::MappingServiceImpl(MappingServiceOptions options, prometheus::Registry* metrics)
    : options_(options) {
  if (metrics != nullptr) metrics_ = std::make_unique<MappingMetrics>(*metrics);
}

MappingServiceImpl::~MappingServiceImpl() = default;

absl::StatusOr<std::shared_ptr<MappingServiceImpl::Entry>> MappingServiceImpl::Find(const std::string& id) const {
  SITENAV_RETURN_IF_ERROR(CheckId(id, "session_id"));
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return absl::NotFoundError(absl::StrCat("session_id: no map session '", id, "'"));
  return it->second;
}

grpc::Status MappingServiceImpl::CreateMapSession(grpc::ServerContext*, const v1::CreateMapSessionRequest* request,
                                                  v1::CreateMapSessionResponse* response) {
  if (absl::Status s = CheckId(request->session_id(), "session_id"); !s.ok()) return ToGrpcStatus(s);
  absl::StatusOr<MapConfig> config = ConfigFromProto(request->config(), options_.max_voxels);
  if (!config.ok()) return ToGrpcStatus(config.status());
  const v1::MapConfig effective = ConfigToProto(*config);
  std::shared_ptr<Entry> entry;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = sessions_.find(request->session_id());
    if (it != sessions_.end()) {
      if (!google::protobuf::util::MessageDifferencer::Equals(it->second->config, effective)) {
        return ToGrpcStatus(absl::AlreadyExistsError(
            absl::StrCat("session_id: map session '", request->session_id(), "' exists with another config")));
      }
      entry = it->second;
    } else {
      if (static_cast<int>(sessions_.size()) >= options_.max_sessions) {
        return ToGrpcStatus(absl::ResourceExhaustedError(
            absl::StrCat(sessions_.size(), " map sessions are open, the server's maximum (--max_map_sessions)")));
      }
      entry = std::make_shared<Entry>();
      entry->id = request->session_id();
      entry->config = effective;
      entry->create_time_unix_s = absl::ToUnixMicros(absl::Now()) * 1e-6;
      entry->session = std::make_unique<MapSession>(*config);
      sessions_[entry->id] = entry;
      if (metrics_) metrics_->sessions.Set(static_cast<double>(sessions_.size()));
    }
  }
  std::lock_guard<std::mutex> lock(entry->mutex);
  *response->mutable_session() = entry->Proto();
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::DeleteMapSession(grpc::ServerContext*, const v1::DeleteMapSessionRequest* request,
                                                  v1::DeleteMapSessionResponse* response) {
  if (absl::Status s = CheckId(request->session_id(), "session_id"); !s.ok()) return ToGrpcStatus(s);
  std::shared_ptr<Entry> entry;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = sessions_.find(request->session_id());
    if (it == sessions_.end()) {
      if (request->allow_missing()) return grpc::Status::OK;
      return ToGrpcStatus(absl::NotFoundError(absl::StrCat("session_id: no map session '", request->session_id(), "'")));
    }
    entry = std::move(it->second);
    sessions_.erase(it);
    if (metrics_) metrics_->sessions.Set(static_cast<double>(sessions_.size()));
  }
  // Calls in flight on the session finish first; the last reference frees the map.
  std::lock_guard<std::mutex> lock(entry->mutex);
  response->set_deleted(true);
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::GetMapSession(grpc::ServerContext*, const v1::GetMapSessionRequest* request,
                                               v1::GetMapSessionResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  *response->mutable_session() = (*entry)->Proto();
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::ListMapSessions(grpc::ServerContext*, const v1::ListMapSessionsRequest* request,
                                                 v1::ListMapSessionsResponse* response) {
  if (request->page_size() < 0) return ToGrpcStatus(absl::InvalidArgumentError("page_size: must not be negative"));
  std::vector<std::shared_ptr<Entry>> page;
  bool more = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // Ids are ordered: the token is the last id of the previous page.
    for (auto it = sessions_.upper_bound(request->page_token()); it != sessions_.end(); ++it) {
      if (request->page_size() > 0 && static_cast<int>(page.size()) == request->page_size()) {
        more = true;
        break;
      }
      page.push_back(it->second);
    }
  }
  for (const auto& entry : page) {
    std::lock_guard<std::mutex> lock(entry->mutex);
    *response->add_sessions() = entry->Proto();
  }
  if (more) response->set_next_page_token(page.back()->id);
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::IntegrateDepth(grpc::ServerContext*, const v1::IntegrateDepthRequest* request,
                                                v1::IntegrateDepthResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  if (absl::Status s = CheckFinite(request->episode_time_s(), "episode_time_s"); !s.ok()) return ToGrpcStatus(s);
  std::optional<InsertionMethod> method;
  switch (request->insertion_method()) {
    case v1::INSERTION_METHOD_UNSPECIFIED: break;
    case v1::INSERTION_METHOD_FAST: method = InsertionMethod::kFast; break;
    case v1::INSERTION_METHOD_NAIVE: method = InsertionMethod::kNaive; break;
    default:
      return ToGrpcStatus(absl::InvalidArgumentError(
          absl::StrCat("insertion_method: unknown value ", request->insertion_method())));
  }
  absl::StatusOr<Scan> scan = ScanFromRequest(*request);
  if (!scan.ok()) return ToGrpcStatus(scan.status());
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  MapSession& session = *(*entry)->session;
  if (!session.map().InBounds(scan->origin)) {
    return ToGrpcStatus(absl::InvalidArgumentError(
        absl::StrCat(request->has_frame() ? "frame.camera_pose" : "cloud.sensor_pose",
                     ": the position lies outside the octree's range at this resolution")));
  }
  absl::StatusOr<IntegrationResult> result =
      session.Integrate(*scan, request->floor_z_m(), request->episode_time_s(), method);
  if (!result.ok()) return ToGrpcStatus(result.status());
  response->set_inserted_points(result->inserted_points);
  response->set_dropped_by_range(result->dropped_by_range);
  response->set_dropped_by_height(result->dropped_by_height);
  response->set_invalid_pixels(result->invalid_pixels);
  response->set_updated_voxels(result->updated_voxels);
  response->set_integration_time_s(result->integration_time_s);
  response->set_explored_area_m2(result->explored_area_m2);
  if (metrics_) {
    const bool naive = method.value_or(session.config().insertion_method) == InsertionMethod::kNaive;
    (naive ? metrics_->naive_scans : metrics_->fast_scans).Increment();
    (naive ? metrics_->naive_seconds : metrics_->fast_seconds).Observe(result->integration_time_s);
    metrics_->points.Increment(static_cast<double>(result->inserted_points));
  }
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::GetOccupancyGrid(grpc::ServerContext*, const v1::GetOccupancyGridRequest* request,
                                                  v1::GetOccupancyGridResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  absl::StatusOr<FloorRegion> region = RegionFromProto(request->region(), "region");
  if (!region.ok()) return ToGrpcStatus(region.status());
  auto band = OptionalBand(request->has_band(), request->band(), "band");
  if (!band.ok()) return ToGrpcStatus(band.status());
  const double radius = request->inflation_radius_m();
  if (!std::isfinite(radius) || radius < 0 || radius > 10) {
    return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("inflation_radius_m: ", radius, " is not in [0, 10]")));
  }
  const double scaling = request->has_cost_scaling_factor_per_m() ? request->cost_scaling_factor_per_m() : 3.0;
  if (!std::isfinite(scaling) || scaling < 0) {
    return ToGrpcStatus(absl::InvalidArgumentError("cost_scaling_factor_per_m: must be finite and not negative"));
  }
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  const MapSession& session = *(*entry)->session;
  absl::StatusOr<GridProduct> grid =
      session.OccupancyGrid(*region, *band, radius, scaling, request->include_obstacle_top_height());
  if (!grid.ok()) return ToGrpcStatus(grid.status());
  const double r = session.config().resolution_m;
  v1::OccupancyGrid* out = response->mutable_grid();
  GeometryToProto(grid->costs.box, r, out->mutable_geometry());
  out->set_costs(grid->costs.cells.data(), grid->costs.cells.size());
  out->set_floor_z_m(region->floor_z_m);
  out->mutable_band()->set_min_height_m(grid->band.min_m);
  out->mutable_band()->set_max_height_m(grid->band.max_m);
  out->set_inflation_radius_m(radius);
  if (request->include_png()) {
    absl::StatusOr<v1::Image> png = CostsPng(grid->costs);
    if (!png.ok()) return ToGrpcStatus(png.status());
    *response->mutable_png() = *std::move(png);
  }
  if (request->include_obstacle_top_height()) ScalarGridToProto(grid->top_height_m, r, response->mutable_obstacle_top_height_m());
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::GetExploredArea(grpc::ServerContext*, const v1::GetExploredAreaRequest* request,
                                                 v1::GetExploredAreaResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  absl::StatusOr<FloorRegion> region = RegionFromProto(request->region(), "region");
  if (!region.ok()) return ToGrpcStatus(region.status());
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  const MapSession& session = *(*entry)->session;
  absl::StatusOr<Raster<uint8_t>> explored = session.ExploredArea(*region);
  if (!explored.ok()) return ToGrpcStatus(explored.status());
  GeometryToProto(explored->box, session.config().resolution_m, response->mutable_geometry());
  response->set_explored(explored->cells.data(), explored->cells.size());
  response->set_explored_area_m2(session.ExploredAreaM2(region->floor_z_m));
  if (request->include_png()) {
    absl::StatusOr<v1::Image> png = ExploredPng(*explored);
    if (!png.ok()) return ToGrpcStatus(png.status());
    *response->mutable_png() = *std::move(png);
  }
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::GetFrontiers(grpc::ServerContext*, const v1::GetFrontiersRequest* request,
                                              v1::GetFrontiersResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  FrontierQuery query;
  absl::StatusOr<FloorRegion> region = RegionFromProto(request->region(), "region");
  if (!region.ok()) return ToGrpcStatus(region.status());
  query.region = *region;
  auto band = OptionalBand(request->has_band(), request->band(), "band");
  if (!band.ok()) return ToGrpcStatus(band.status());
  query.band = *band;
  if (absl::Status s = ValidatePoint(request->robot_position(), "robot_position"); !s.ok()) return ToGrpcStatus(s);
  query.robot_position = FromProto(request->robot_position());
  switch (request->value_source()) {
    case v1::FRONTIER_VALUE_SOURCE_UNSPECIFIED:
    case v1::FRONTIER_VALUE_SOURCE_NONE: query.value_source = FrontierValueSource::kNone; break;
    case v1::FRONTIER_VALUE_SOURCE_SCENE_TARGET: query.value_source = FrontierValueSource::kSceneTarget; break;
    case v1::FRONTIER_VALUE_SOURCE_INTEGRATED: query.value_source = FrontierValueSource::kIntegrated; break;
    default:
      return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("value_source: unknown value ", request->value_source())));
  }
  if (request->has_value_radius_m()) {
    if (!std::isfinite(request->value_radius_m()) || request->value_radius_m() < 0 || request->value_radius_m() > 10) {
      return ToGrpcStatus(absl::InvalidArgumentError("value_radius_m: must be in [0, 10]"));
    }
    query.value_radius_m = request->value_radius_m();
  }
  absl::StatusOr<FusionParams> fusion = FusionFromProto(request->fusion(), "fusion");
  if (!fusion.ok()) return ToGrpcStatus(fusion.status());
  query.fusion = *fusion;
  if (request->has_min_frontier_cells()) {
    if (request->min_frontier_cells() < 1 || request->min_frontier_cells() > 1'000'000) {
      return ToGrpcStatus(absl::InvalidArgumentError("min_frontier_cells: must be in [1, 1000000]"));
    }
    query.min_cells = static_cast<int>(request->min_frontier_cells());
  }
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  const MapSession& session = *(*entry)->session;
  absl::StatusOr<std::vector<Frontier>> frontiers = session.Frontiers(query);
  if (!frontiers.ok()) return ToGrpcStatus(frontiers.status());
  for (const Frontier& f : *frontiers) FrontierToProto(f, request->include_cells(), response->add_frontiers());
  response->set_explored_area_m2(session.ExploredAreaM2(query.region.floor_z_m));
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::UpdateValueMap(grpc::ServerContext*, const v1::UpdateValueMapRequest* request,
                                                v1::UpdateValueMapResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  ValueUpdate update;
  absl::StatusOr<ValueLayerKind> layer = LayerFromProto(request->layer(), /*writable=*/true);
  if (!layer.ok()) return ToGrpcStatus(layer.status());
  update.layer = *layer;
  if (update.layer == ValueLayerKind::kObjectTarget) {
    if (absl::Status s = CheckId(request->object_id(), "object_id"); !s.ok()) return ToGrpcStatus(s);
    update.object_id = request->object_id();
    ObjectSector sector;
    sector.azimuth_rad = request->object_azimuth_rad();
    sector.sector_rad = request->object_sector_rad();
    if (request->has_decay_rate_per_rad()) sector.decay_rate_per_rad = request->decay_rate_per_rad();
    if (!std::isfinite(sector.azimuth_rad) || std::fabs(sector.azimuth_rad) > M_PI) {
      return ToGrpcStatus(absl::InvalidArgumentError("object_azimuth_rad: must be in [-pi, pi]"));
    }
    if (!std::isfinite(sector.sector_rad) || sector.sector_rad < 0 || sector.sector_rad > 2 * M_PI) {
      return ToGrpcStatus(absl::InvalidArgumentError("object_sector_rad: must be in [0, 2 pi]"));
    }
    if (!std::isfinite(sector.decay_rate_per_rad) || sector.decay_rate_per_rad < 0) {
      return ToGrpcStatus(absl::InvalidArgumentError("decay_rate_per_rad: must be finite and not negative"));
    }
    update.sector = sector;
  }
  if (absl::Status s = CheckFinite(request->floor_z_m(), "floor_z_m"); !s.ok()) return ToGrpcStatus(s);
  update.floor_z_m = request->floor_z_m();
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  MapSession& session = *(*entry)->session;
  absl::StatusOr<ValueObservation> obs = ObservationFromRequest(*request, session.config().resolution_m);
  if (!obs.ok()) return ToGrpcStatus(obs.status());
  update.observation = *std::move(obs);
  absl::StatusOr<uint64_t> changed = session.UpdateValues(update);
  if (!changed.ok()) return ToGrpcStatus(changed.status());
  response->set_updated_cells(*changed);
  response->set_object_map_count(session.ObjectMapCount(update.floor_z_m));
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::GetValueMap(grpc::ServerContext*, const v1::GetValueMapRequest* request,
                                             v1::GetValueMapResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  ValueQuery query;
  absl::StatusOr<ValueLayerKind> layer = LayerFromProto(request->layer(), /*writable=*/false);
  if (!layer.ok()) return ToGrpcStatus(layer.status());
  query.layer = *layer;
  query.object_id = request->object_id();
  absl::StatusOr<FloorRegion> region = RegionFromProto(request->region(), "region");
  if (!region.ok()) return ToGrpcStatus(region.status());
  query.region = *region;
  if (absl::Status s = ValidatePoint(request->robot_position(), "robot_position"); !s.ok()) return ToGrpcStatus(s);
  query.robot_position = FromProto(request->robot_position());
  absl::StatusOr<FusionParams> fusion = FusionFromProto(request->fusion(), "fusion");
  if (!fusion.ok()) return ToGrpcStatus(fusion.status());
  query.fusion = *fusion;
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  const MapSession& session = *(*entry)->session;
  absl::StatusOr<ValueProduct> values = session.Values(query);
  if (!values.ok()) return ToGrpcStatus(values.status());
  const double r = session.config().resolution_m;
  ScalarGridToProto(values->values, r, response->mutable_values());
  if (request->include_confidence()) ScalarGridToProto(values->confidence, r, response->mutable_confidence());
  response->set_spatial_entropy(values->weight.differentiation);
  response->set_scene_weight(values->weight.w_st);
  response->set_object_map_count(values->object_map_count);
  if (request->include_png()) {
    absl::StatusOr<v1::Image> png = ValuesPng(values->values);
    if (!png.ok()) return ToGrpcStatus(png.status());
    *response->mutable_png() = *std::move(png);
  }
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::ApplyTraversability(grpc::ServerContext*, const v1::ApplyTraversabilityRequest* request,
                                                     v1::ApplyTraversabilityResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  const v1::TraversabilityUpdate& update = request->update();
  if (absl::Status s = CheckId(update.update_id(), "update.update_id"); !s.ok()) return ToGrpcStatus(s);
  if (absl::Status s = ValidatePoint(update.camera_position(), "update.camera_position"); !s.ok()) return ToGrpcStatus(s);
  if (!std::isfinite(update.d_clear_m()) || update.d_clear_m() <= 0 || update.d_clear_m() > 10) {
    return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("update.d_clear_m: ", update.d_clear_m(), " is not in (0, 10]")));
  }
  ClearanceRegion region;
  region.centre = FromProto(update.camera_position());
  region.radius_m = update.d_clear_m();
  if (update.has_region()) {
    if (absl::Status s = ValidatePoint(update.region().min(), "update.region.min"); !s.ok()) return ToGrpcStatus(s);
    if (absl::Status s = ValidatePoint(update.region().max(), "update.region.max"); !s.ok()) return ToGrpcStatus(s);
    region.box = FromProto(update.region());
    if ((region.box->min().array() > region.box->max().array()).any()) {
      return ToGrpcStatus(absl::InvalidArgumentError("update.region: min must not exceed max"));
    }
  }
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  OccupancyMap& map = (*entry)->session->map();
  if (!map.InBounds(region.centre)) {
    return ToGrpcStatus(absl::InvalidArgumentError("update.camera_position: outside the octree's range"));
  }
  if (map.RegionVoxelCount(region) > kMaxClearanceVoxels) {
    return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat(
        "update.d_clear_m: the region spans more than ", kMaxClearanceVoxels, " voxels at this resolution")));
  }
  if (map.IsApplied(update.update_id())) {
    response->set_already_applied(true);
    return grpc::Status::OK;
  }
  response->set_cleared_voxels(map.ApplyClearance(update.update_id(), region, !update.allow_later_hits()));
  if (metrics_) metrics_->traversability.Increment();
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::RevokeTraversability(grpc::ServerContext*, const v1::RevokeTraversabilityRequest* request,
                                                      v1::RevokeTraversabilityResponse* response) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  if (absl::Status s = CheckId(request->update_id(), "update_id"); !s.ok()) return ToGrpcStatus(s);
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  response->set_revoked((*entry)->session->map().Revoke(request->update_id()));
  return grpc::Status::OK;
}

grpc::Status MappingServiceImpl::ExportOctree(grpc::ServerContext* context, const v1::ExportOctreeRequest* request,
                                              grpc::ServerWriter<v1::ExportOctreeResponse>* writer) {
  auto entry = Find(request->session_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  OctreeFormat format = OctreeFormat::kBinary;
  switch (request->format()) {
    case v1::OCTREE_FORMAT_UNSPECIFIED:
    case v1::OCTREE_FORMAT_BT: break;
    case v1::OCTREE_FORMAT_OT: format = OctreeFormat::kFull; break;
    default: return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("format: unknown value ", request->format())));
  }
  const uint32_t chunk = request->max_chunk_bytes() == 0 ? kDefaultChunkBytes
                                                         : std::min(request->max_chunk_bytes(), kMaxChunkBytes);
  std::string bytes;
  v1::ExportOctreeResponse first;
  {
    std::lock_guard<std::mutex> lock((*entry)->mutex);
    const MapSession& session = *(*entry)->session;
    bytes = session.map().Serialize(format);
    v1::OctreeInfo* info = first.mutable_info();
    info->set_format(format == OctreeFormat::kFull ? v1::OCTREE_FORMAT_OT : v1::OCTREE_FORMAT_BT);
    info->set_size_bytes(bytes.size());
    info->set_resolution_m(session.config().resolution_m);
    info->set_voxel_count(session.map().tree().getNumLeafNodes());
  }
  if (!writer->Write(first)) return grpc::Status(grpc::StatusCode::CANCELLED, "the client went away");
  for (size_t offset = 0; offset < bytes.size(); offset += chunk) {
    if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "cancelled by the client");
    v1::ExportOctreeResponse part;
    part.set_data(bytes.substr(offset, chunk));
    if (!writer->Write(part)) return grpc::Status(grpc::StatusCode::CANCELLED, "the client went away");
  }
  return grpc::Status::OK;
}

}  // namespace sitenav::mapping
