#include "services/mapping/depth_scan.h"

#include <cmath>

namespace sitenav::mapping {
namespace {

// Appends one sensor-frame point to `scan` unless a filter drops it.
void AddPoint(const Eigen::Isometry3d& world_from_sensor, const Eigen::Vector3d& p_sensor, const DepthFilter& filter,
              Scan* scan) {
  const double range = p_sensor.norm();
  if (!std::isfinite(range)) {
    ++scan->invalid_pixels;
    return;
  }
  if (range < filter.min_range_m) {
    ++scan->dropped_by_range;
    return;
  }
  Eigen::Vector3d p = world_from_sensor * p_sensor;
  if (filter.height_filter && !filter.height_filter->Contains(p.z() - filter.floor_z_m)) {
    ++scan->dropped_by_height;
    return;
  }
  // A ray beyond max range only clears space up to max range (both insertion paths cut it there): keep its
  // direction, at twice max range, so that absurd depths stay finite in float.
  if (range > 2 * filter.max_range_m) p = world_from_sensor * (p_sensor * (2 * filter.max_range_m / range));
  if (range <= filter.max_range_m) ++scan->hit_points;
  scan->points.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
}

Scan EmptyScan(const Eigen::Isometry3d& world_from_sensor, const DepthFilter& filter) {
  Scan scan;
  scan.origin = world_from_sensor.translation();
  scan.max_range_m = filter.max_range_m;
  return scan;
}

}  // namespace

double PinholeIntrinsics::HorizontalFovRad() const {
  if (fx_px <= 0 || width_px <= 0) return 0.0;
  return std::atan2(cx_px, fx_px) + std::atan2(width_px - cx_px, fx_px);
}

std::optional<ViewCone> CameraCone(const Eigen::Isometry3d& world_from_camera, const PinholeIntrinsics& intrinsics) {
  const Eigen::Vector3d axis = world_from_camera.linear().col(2);
  if (axis.head<2>().norm() < 0.1) return std::nullopt;
  return ViewCone{std::atan2(axis.y(), axis.x()), intrinsics.HorizontalFovRad()};
}

Scan BackProjectDepth(const DepthView& depth, const PinholeIntrinsics& intrinsics,
                      const Eigen::Isometry3d& world_from_camera, const DepthFilter& filter) {
  Scan scan = EmptyScan(world_from_camera, filter);
  scan.cone = CameraCone(world_from_camera, intrinsics);
  if (depth.metres == nullptr || depth.width_px != intrinsics.width_px || depth.height_px != intrinsics.height_px ||
      !(intrinsics.fx_px > 0) || !(intrinsics.fy_px > 0)) {
    return scan;
  }
  scan.points.reserve(static_cast<size_t>(depth.width_px) * depth.height_px);
  const double inv_fx = 1.0 / intrinsics.fx_px;
  const double inv_fy = 1.0 / intrinsics.fy_px;
  for (int v = 0; v < depth.height_px; ++v) {
    const float* row = depth.metres + static_cast<size_t>(v) * depth.width_px;
    const double ray_y = (v - intrinsics.cy_px) * inv_fy;
    for (int u = 0; u < depth.width_px; ++u) {
      const float d = row[u];
      if (!(d > 0.0f) || !std::isfinite(d)) {
        ++scan.invalid_pixels;
        continue;
      }
      AddPoint(world_from_camera, Eigen::Vector3d((u - intrinsics.cx_px) * inv_fx * d, ray_y * d, d), filter, &scan);
    }
  }
  return scan;
}

Scan ScanFromCloud(const std::vector<float>& xyz_m, const Eigen::Isometry3d& world_from_sensor,
                   const DepthFilter& filter) {
  Scan scan = EmptyScan(world_from_sensor, filter);
  scan.points.reserve(xyz_m.size() / 3);
  for (size_t i = 0; i + 2 < xyz_m.size(); i += 3) {
    const Eigen::Vector3d p(xyz_m[i], xyz_m[i + 1], xyz_m[i + 2]);
    if (!p.allFinite()) {
      ++scan.invalid_pixels;
      continue;
    }
    AddPoint(world_from_sensor, p, filter, &scan);
  }
  return scan;
}

}  // namespace sitenav::mapping
