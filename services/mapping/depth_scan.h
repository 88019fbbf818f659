// Scans for the occupancy map: a metric depth image back-projected through pinhole intrinsics and a camera
// pose, or a point cloud in a sensor frame, turned into world points with the range and height filters
// applied. What OctoMap's insertPointCloud takes, plus the counters IntegrateDepth reports.
//
//   DepthView depth{metres.ptr<float>(), 640, 480};
//   Scan scan = BackProjectDepth(depth, intrinsics, world_from_camera, filter);
//   map.Insert(scan, InsertionMethod::kFast, episode_time_s);
//
// Camera convention (OpenCV): x right, y down, z forward; pixel (u, v) looks along
// ((u - cx) / fx, (v - cy) / fy, 1); depth is z-depth in metres, 0 or NaN = no return.
#ifndef SITENAV_SERVICES_MAPPING_DEPTH_SCAN_H_
#define SITENAV_SERVICES_MAPPING_DEPTH_SCAN_H_

#include <cstdint>
#include <optional>
#include <vector>

#include "Eigen/Geometry"
#include "octomap/Pointcloud.h"

namespace sitenav::mapping {

// A height interval above a floor, in metres.
struct HeightBand {
  double min_m = 0.0;
  double max_m = 0.0;
  bool Contains(double height_m) const { return height_m >= min_m && height_m <= max_m; }
};

struct PinholeIntrinsics {
  int width_px = 0;
  int height_px = 0;
  double fx_px = 0.0;
  double fy_px = 0.0;
  double cx_px = 0.0;
  double cy_px = 0.0;
  // Horizontal field of view, in radians.
  double HorizontalFovRad() const;
};

// Filters applied to the 3-D points before insertion (independent of the 2-D height bands).
struct DepthFilter {
  // Points nearer than this to the sensor are dropped (no ray), in metres.
  double min_range_m = 0.0;
  // Points farther than this become free rays of this length (OctoMap's maxrange), in metres.
  double max_range_m = 5.0;
  // Only points whose height above `floor_z_m` lies in the band are kept; unset = no height filter.
  // Points outside the band are dropped with their ray, as octomap_server's pass-through filter does.
  std::optional<HeightBand> height_filter;
  double floor_z_m = 0.0;
};

// A row-major depth image in metres (not owned).
struct DepthView {
  const float* metres = nullptr;
  int width_px = 0;
  int height_px = 0;
};

// Where a camera looked, for the 2-D products (explored area, value-map cones).
struct ViewCone {
  // Heading of the optical axis in the XY plane, counter-clockwise from +X, in radians.
  double heading_rad = 0.0;
  // Horizontal field of view, in radians.
  double hfov_rad = 0.0;
};

struct Scan {
  // Sensor origin, world frame.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  // World points that passed the filters (those beyond max_range_m included: they become free rays).
  octomap::Pointcloud points;
  double max_range_m = 5.0;
  // Set for camera frames whose optical axis is not vertical.
  std::optional<ViewCone> cone;
  // Counters: pixels with no return, points dropped by the range and the height filters.
  uint64_t invalid_pixels = 0;
  uint64_t dropped_by_range = 0;
  uint64_t dropped_by_height = 0;
  // Points inserted as hits (within max range).
  uint64_t hit_points = 0;
};

// The cone of a camera at `world_from_camera`; nullopt when its optical axis is (nearly) vertical.
std::optional<ViewCone> CameraCone(const Eigen::Isometry3d& world_from_camera, const PinholeIntrinsics& intrinsics);

// Back-projects every pixel of `depth` (same size as `intrinsics`) into the world and filters the points.
Scan BackProjectDepth(const DepthView& depth, const PinholeIntrinsics& intrinsics,
                      const Eigen::Isometry3d& world_from_camera, const DepthFilter& filter);

// Transforms sensor-frame points (x, y, z triplets) into the world and filters them; non-finite points count
// as invalid.
Scan ScanFromCloud(const std::vector<float>& xyz_m, const Eigen::Isometry3d& world_from_sensor,
                   const DepthFilter& filter);

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_DEPTH_SCAN_H_
