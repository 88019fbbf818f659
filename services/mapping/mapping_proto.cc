#include "services/mapping/mapping_proto.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/geometry_proto.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav::mapping {
namespace {

// Largest range a scan may have: beyond it the scratch of one scan grows past what a frame needs.
constexpr double kMaxRangeM = 30.0;
constexpr size_t kMaxCloudPoints = size_t{1} << 23;

absl::Status Invalid(std::string_view field, std::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": ", std::string(what)));
}

// `value` finite and within [lo, hi].
absl::Status CheckNumber(double value, double lo, double hi, std::string_view field) {
  if (!std::isfinite(value) || value < lo || value > hi) {
    return Invalid(field, absl::StrCat(value, " is not in [", lo, ", ", hi, "]"));
  }
  return absl::OkStatus();
}

// Probabilities strictly inside (lo, hi).
absl::Status CheckOpen(double value, double lo, double hi, std::string_view field) {
  if (!std::isfinite(value) || value <= lo || value >= hi) {
    return Invalid(field, absl::StrCat(value, " is not in (", lo, ", ", hi, ")"));
  }
  return absl::OkStatus();
}

// A PNG of `mat`; an empty image (no cells) for an empty matrix.
absl::StatusOr<v1::Image> Png(const cv::Mat& mat) {
  if (mat.empty()) {
    v1::Image empty;
    empty.set_encoding(v1::IMAGE_ENCODING_PNG);
    return empty;
  }
  return MatToImage(mat, v1::IMAGE_ENCODING_PNG);
}

std::string Field(std::string_view parent, std::string_view child) {
  return parent.empty() ? std::string(child) : absl::StrCat(std::string(parent), ".", std::string(child));
}

}  // namespace

absl::StatusOr<HeightBand> BandFromProto(const v1::HeightBand& band, std::string_view field) {
  SITENAV_RETURN_IF_ERROR(CheckNumber(band.min_height_m(), -100, 100, Field(field, "min_height_m")));
  SITENAV_RETURN_IF_ERROR(CheckNumber(band.max_height_m(), -100, 100, Field(field, "max_height_m")));
  if (band.min_height_m() >= band.max_height_m()) return Invalid(field, "min_height_m must be below max_height_m");
  return HeightBand{band.min_height_m(), band.max_height_m()};
}

absl::StatusOr<MapConfig> ConfigFromProto(const v1::MapConfig& proto, uint64_t server_max_voxels) {
  MapConfig config;
  if (proto.has_resolution_m()) {
    SITENAV_RETURN_IF_ERROR(CheckNumber(proto.resolution_m(), 0.01, 1.0, "config.resolution_m"));
    config.resolution_m = proto.resolution_m();
  }
  const v1::SensorModel& m = proto.sensor_model();
  SensorModel& s = config.sensor_model;
  if (m.has_prob_hit()) s.prob_hit = m.prob_hit();
  if (m.has_prob_miss()) s.prob_miss = m.prob_miss();
  if (m.has_clamp_min()) s.clamp_min = m.clamp_min();
  if (m.has_clamp_max()) s.clamp_max = m.clamp_max();
  if (m.has_occupancy_threshold()) s.occupancy_threshold = m.occupancy_threshold();
  SITENAV_RETURN_IF_ERROR(CheckOpen(s.prob_hit, 0.5, 1.0, "config.sensor_model.prob_hit"));
  SITENAV_RETURN_IF_ERROR(CheckOpen(s.prob_miss, 0.0, 0.5, "config.sensor_model.prob_miss"));
  SITENAV_RETURN_IF_ERROR(CheckOpen(s.clamp_min, 0.0, 1.0, "config.sensor_model.clamp_min"));
  SITENAV_RETURN_IF_ERROR(CheckOpen(s.clamp_max, 0.0, 1.0, "config.sensor_model.clamp_max"));
  SITENAV_RETURN_IF_ERROR(CheckOpen(s.occupancy_threshold, 0.0, 1.0, "config.sensor_model.occupancy_threshold"));
  if (s.clamp_min >= s.occupancy_threshold || s.clamp_max <= s.occupancy_threshold) {
    return Invalid("config.sensor_model", "clamp_min < occupancy_threshold < clamp_max is required");
  }
  switch (proto.insertion_method()) {
    case v1::INSERTION_METHOD_UNSPECIFIED:
    case v1::INSERTION_METHOD_FAST: config.insertion_method = InsertionMethod::kFast; break;
    case v1::INSERTION_METHOD_NAIVE: config.insertion_method = InsertionMethod::kNaive; break;
    default: return Invalid("config.insertion_method", absl::StrCat("unknown value ", proto.insertion_method()));
  }
  if (proto.has_obstacle_band()) {
    SITENAV_ASSIGN_OR_RETURN(config.obstacle_band, BandFromProto(proto.obstacle_band(), "config.obstacle_band"));
  }
  if (proto.has_occupied_decay_s()) {
    SITENAV_RETURN_IF_ERROR(CheckNumber(proto.occupied_decay_s(), 1e-3, 1e7, "config.occupied_decay_s"));
    config.occupied_decay_s = proto.occupied_decay_s();
  }
  if (proto.has_min_frontier_cells()) {
    if (proto.min_frontier_cells() < 1 || proto.min_frontier_cells() > 1'000'000) {
      return Invalid("config.min_frontier_cells", "must be in [1, 1000000]");
    }
    config.min_frontier_cells = static_cast<int>(proto.min_frontier_cells());
  }
  config.max_voxels = server_max_voxels;
  if (proto.has_max_voxels()) {
    if (proto.max_voxels() == 0) return Invalid("config.max_voxels", "must be positive");
    config.max_voxels = std::min<uint64_t>(proto.max_voxels(), server_max_voxels);
  }
  return config;
}

v1::MapConfig ConfigToProto(const MapConfig& config) {
  v1::MapConfig out;
  out.set_resolution_m(config.resolution_m);
  v1::SensorModel* m = out.mutable_sensor_model();
  m->set_prob_hit(config.sensor_model.prob_hit);
  m->set_prob_miss(config.sensor_model.prob_miss);
  m->set_clamp_min(config.sensor_model.clamp_min);
  m->set_clamp_max(config.sensor_model.clamp_max);
  m->set_occupancy_threshold(config.sensor_model.occupancy_threshold);
  out.set_insertion_method(config.insertion_method == InsertionMethod::kNaive ? v1::INSERTION_METHOD_NAIVE
                                                                             : v1::INSERTION_METHOD_FAST);
  out.mutable_obstacle_band()->set_min_height_m(config.obstacle_band.min_m);
  out.mutable_obstacle_band()->set_max_height_m(config.obstacle_band.max_m);
  if (config.occupied_decay_s) out.set_occupied_decay_s(*config.occupied_decay_s);
  out.set_min_frontier_cells(static_cast<uint32_t>(config.min_frontier_cells));
  out.set_max_voxels(config.max_voxels);
  return out;
}

absl::StatusOr<DepthFilter> FilterFromProto(const v1::DepthFilter& filter, double floor_z_m) {
  DepthFilter out;
  SITENAV_RETURN_IF_ERROR(CheckNumber(filter.min_range_m(), 0, kMaxRangeM, "filter.min_range_m"));
  out.min_range_m = filter.min_range_m();
  if (filter.has_max_range_m()) {
    SITENAV_RETURN_IF_ERROR(CheckNumber(filter.max_range_m(), 0.01, kMaxRangeM, "filter.max_range_m"));
    out.max_range_m = filter.max_range_m();
  }
  if (out.min_range_m >= out.max_range_m) return Invalid("filter", "min_range_m must be below max_range_m");
  if (filter.has_height_filter()) {
    SITENAV_ASSIGN_OR_RETURN(out.height_filter, BandFromProto(filter.height_filter(), "filter.height_filter"));
  }
  SITENAV_RETURN_IF_ERROR(CheckNumber(floor_z_m, -1e4, 1e4, "floor_z_m"));
  out.floor_z_m = floor_z_m;
  return out;
}

absl::StatusOr<PinholeIntrinsics> IntrinsicsFromProto(const v1::CameraIntrinsics& k, std::string_view field) {
  if (k.width_px() == 0 || k.height_px() == 0 || k.width_px() > kMaxImageSidePx || k.height_px() > kMaxImageSidePx) {
    return Invalid(field, absl::StrCat("size ", k.width_px(), "x", k.height_px(), " is not in 1..", kMaxImageSidePx));
  }
  SITENAV_RETURN_IF_ERROR(CheckNumber(k.fx_px(), 1e-3, 1e7, Field(field, "fx_px")));
  SITENAV_RETURN_IF_ERROR(CheckNumber(k.fy_px(), 1e-3, 1e7, Field(field, "fy_px")));
  SITENAV_RETURN_IF_ERROR(CheckNumber(k.cx_px(), -1e6, 1e6, Field(field, "cx_px")));
  SITENAV_RETURN_IF_ERROR(CheckNumber(k.cy_px(), -1e6, 1e6, Field(field, "cy_px")));
  return PinholeIntrinsics{static_cast<int>(k.width_px()), static_cast<int>(k.height_px()), k.fx_px(), k.fy_px(),
                           k.cx_px(), k.cy_px()};
}

absl::StatusOr<Scan> ScanFromFrame(const v1::CameraFrame& frame, const DepthFilter& filter) {
  SITENAV_ASSIGN_OR_RETURN(PinholeIntrinsics k, IntrinsicsFromProto(frame.intrinsics(), "frame.intrinsics"));
  SITENAV_RETURN_IF_ERROR(ValidatePose(frame.camera_pose(), "frame.camera_pose"));
  if (!frame.has_depth()) return Invalid("frame.depth", "required");
  SITENAV_ASSIGN_OR_RETURN(cv::Mat metres, DepthToMetres(frame.depth(), "frame.depth"));
  if (metres.cols != k.width_px || metres.rows != k.height_px) {
    return Invalid("frame.depth", absl::StrCat(metres.cols, "x", metres.rows, " does not match frame.intrinsics ",
                                               k.width_px, "x", k.height_px));
  }
  if (!metres.isContinuous()) metres = metres.clone();
  return BackProjectDepth(DepthView{metres.ptr<float>(), metres.cols, metres.rows}, k, FromProto(frame.camera_pose()),
                          filter);
}

absl::StatusOr<Scan> ScanFromCloud(const v1::PointCloud& cloud, const DepthFilter& filter) {
  SITENAV_RETURN_IF_ERROR(ValidatePose(cloud.sensor_pose(), "cloud.sensor_pose"));
  if (cloud.xyz_m_size() % 3 != 0) {
    return Invalid("cloud.xyz_m", absl::StrCat(cloud.xyz_m_size(), " values are not x, y, z triplets"));
  }
  if (static_cast<size_t>(cloud.xyz_m_size()) / 3 > kMaxCloudPoints) {
    return Invalid("cloud.xyz_m", absl::StrCat("more than ", kMaxCloudPoints, " points"));
  }
  const std::vector<float> xyz(cloud.xyz_m().begin(), cloud.xyz_m().end());
  return mapping::ScanFromCloud(xyz, FromProto(cloud.sensor_pose()), filter);
}

absl::StatusOr<Scan> ScanFromRequest(const v1::IntegrateDepthRequest& request) {
  SITENAV_ASSIGN_OR_RETURN(DepthFilter filter, FilterFromProto(request.filter(), request.floor_z_m()));
  switch (request.scan_case()) {
    case v1::IntegrateDepthRequest::kFrame: return ScanFromFrame(request.frame(), filter);
    case v1::IntegrateDepthRequest::kCloud: return ScanFromCloud(request.cloud(), filter);
    default: return Invalid("scan", "required: a frame or a cloud");
  }
}

absl::StatusOr<FloorRegion> RegionFromProto(const v1::FloorRegion& region, std::string_view field) {
  FloorRegion out;
  SITENAV_RETURN_IF_ERROR(CheckNumber(region.floor_z_m(), -1e4, 1e4, Field(field, "floor_z_m")));
  out.floor_z_m = region.floor_z_m();
  if (region.has_crop()) {
    const std::string crop = Field(field, "crop");
    SITENAV_RETURN_IF_ERROR(ValidatePoint(region.crop().min(), crop + ".min"));
    SITENAV_RETURN_IF_ERROR(ValidatePoint(region.crop().max(), crop + ".max"));
    const Eigen::Vector2d lo = FromProto(region.crop().min()).head<2>();
    const Eigen::Vector2d hi = FromProto(region.crop().max()).head<2>();
    if ((lo.array() >= hi.array()).any()) return Invalid(crop, "min must be below max in x and y");
    out.crop = Eigen::AlignedBox2d(lo, hi);
  }
  return out;
}

absl::StatusOr<FusionParams> FusionFromProto(const v1::ValueFusionParams& fusion, std::string_view field) {
  FusionParams out;
  if (fusion.has_delta()) {
    SITENAV_RETURN_IF_ERROR(CheckNumber(fusion.delta(), 0, 1, Field(field, "delta")));
    out.delta = fusion.delta();
  }
  if (fusion.has_entropy_window_m()) {
    SITENAV_RETURN_IF_ERROR(CheckNumber(fusion.entropy_window_m(), 0.01, 100, Field(field, "entropy_window_m")));
    out.entropy_window_m = fusion.entropy_window_m();
  }
  return out;
}

void GeometryToProto(const CellBox& box, double resolution_m, v1::GridGeometry* out) {
  out->mutable_top_left()->set_x_m(box.i_min * resolution_m);
  out->mutable_top_left()->set_y_m((box.j_max + 1) * resolution_m);
  out->set_resolution_m(resolution_m);
  out->set_width_cells(box.width());
  out->set_height_cells(box.height());
}

void ScalarGridToProto(const Raster<float>& raster, double resolution_m, v1::ScalarGrid* out) {
  GeometryToProto(raster.box, resolution_m, out->mutable_geometry());
  out->mutable_values()->Assign(raster.cells.begin(), raster.cells.end());
}

void MapStatsToProto(const MapStats& stats, v1::MapStats* out) {
  out->set_integrated_scans(stats.integrated_scans);
  out->set_voxel_count(stats.voxel_count);
  out->set_occupied_voxel_count(stats.occupied_voxel_count);
  out->set_memory_bytes(stats.memory_bytes);
  if (stats.known_bounds) ToProto(*stats.known_bounds, out->mutable_known_bounds());
  out->set_mean_integration_time_s(stats.mean_integration_time_s);
  for (double z : stats.floor_elevations_m) out->add_floor_elevations_m(z);
  out->set_traversability_update_count(stats.traversability_update_count);
}

void FrontierToProto(const Frontier& f, bool include_cells, v1::FrontierCluster* out) {
  out->set_frontier_id(f.frontier_id);
  ToProto(f.midpoint, out->mutable_midpoint());
  out->set_cell_count(f.cell_count);
  out->set_length_m(f.length_m);
  out->set_value(f.value);
  out->set_distance_m(f.distance_m);
  if (include_cells) {
    for (const Eigen::Vector2d& c : f.cells) ToProto(c, out->add_cells());
  }
}

absl::StatusOr<v1::Image> CostsPng(const Raster<uint8_t>& costs) {
  cv::Mat grey(costs.box.height(), costs.box.width(), CV_8UC1);
  for (size_t k = 0; k < costs.cells.size(); ++k) {
    const uint8_t c = costs.cells[k];
    grey.data[k] = c == kUnknownCost ? 128 : c == kLethalCost ? 0 : c == kInscribedCost ? 64 : 255 - c / 2;
  }
  return Png(grey);
}

absl::StatusOr<v1::Image> ExploredPng(const Raster<uint8_t>& explored) {
  cv::Mat grey(explored.box.height(), explored.box.width(), CV_8UC1);
  for (size_t k = 0; k < explored.cells.size(); ++k) grey.data[k] = explored.cells[k] ? 255 : 0;
  return Png(grey);
}

absl::StatusOr<v1::Image> ValuesPng(const Raster<float>& values) {
  cv::Mat grey(values.box.height(), values.box.width(), CV_8UC1);
  cv::Mat observed(grey.size(), CV_8UC1);
  for (size_t k = 0; k < values.cells.size(); ++k) {
    const float v = values.cells[k];
    grey.data[k] = std::isnan(v) ? 0 : static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255));
    observed.data[k] = std::isnan(v) ? 0 : 255;
  }
  if (grey.empty()) return Png(grey);
  cv::Mat colour;
  cv::applyColorMap(grey, colour, cv::COLORMAP_VIRIDIS);
  colour.setTo(cv::Scalar(0, 0, 0), observed == 0);
  return Png(colour);
}

}  // namespace sitenav::mapping
