// Conversions between the messages of proto/sitenav/v1/mapping.proto and the mapping library, with the
// validation of every request number: errors are INVALID_ARGUMENT naming the field
// ("frame.depth: 320x240 does not match frame.intrinsics 640x480").
//
//   SITENAV_ASSIGN_OR_RETURN(MapConfig config, ConfigFromProto(request.config(), options.max_voxels));
//   SITENAV_ASSIGN_OR_RETURN(Scan scan, ScanFromRequest(request));
#ifndef SITENAV_SERVICES_MAPPING_MAPPING_PROTO_H_
#define SITENAV_SERVICES_MAPPING_MAPPING_PROTO_H_

#include <string_view>

#include "absl/status/statusor.h"
#include "services/mapping/map_session.h"
#include "sitenav/v1/mapping.pb.h"

namespace sitenav::mapping {

// The effective configuration (defaults filled in); max_voxels is capped at `server_max_voxels`.
absl::StatusOr<MapConfig> ConfigFromProto(const v1::MapConfig& proto, uint64_t server_max_voxels);
v1::MapConfig ConfigToProto(const MapConfig& config);

// "field: min_height_m must be below max_height_m" and non-finite numbers are errors.
absl::StatusOr<HeightBand> BandFromProto(const v1::HeightBand& band, std::string_view field);

// The filters of an IntegrateDepth request (`floor_z_m` is the request's).
absl::StatusOr<DepthFilter> FilterFromProto(const v1::DepthFilter& filter, double floor_z_m);

// A camera frame's depth back-projected: the depth image is decoded (DEPTH_U16_MM, DEPTH_F32_M or 16-bit
// PNG) and must match the intrinsics; the pose must be finite.
absl::StatusOr<Scan> ScanFromFrame(const v1::CameraFrame& frame, const DepthFilter& filter);
absl::StatusOr<Scan> ScanFromCloud(const v1::PointCloud& cloud, const DepthFilter& filter);
// The scan of an IntegrateDepth request (frame or cloud, with its filter).
absl::StatusOr<Scan> ScanFromRequest(const v1::IntegrateDepthRequest& request);

absl::StatusOr<PinholeIntrinsics> IntrinsicsFromProto(const v1::CameraIntrinsics& k, std::string_view field);
absl::StatusOr<FloorRegion> RegionFromProto(const v1::FloorRegion& region, std::string_view field);
absl::StatusOr<FusionParams> FusionFromProto(const v1::ValueFusionParams& fusion, std::string_view field);

void GeometryToProto(const CellBox& box, double resolution_m, v1::GridGeometry* out);
void ScalarGridToProto(const Raster<float>& raster, double resolution_m, v1::ScalarGrid* out);
void MapStatsToProto(const MapStats& stats, v1::MapStats* out);
void FrontierToProto(const Frontier& frontier, bool include_cells, v1::FrontierCluster* out);

// PNG renders: costs (free white, lethal black, unknown grey, inflation shaded), explored (white) and
// values (a colour map, black where unobserved).
absl::StatusOr<v1::Image> CostsPng(const Raster<uint8_t>& costs);
absl::StatusOr<v1::Image> ExploredPng(const Raster<uint8_t>& explored);
absl::StatusOr<v1::Image> ValuesPng(const Raster<float>& values);

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_MAPPING_PROTO_H_
