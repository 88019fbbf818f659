// Depth frames of known geometry for the mapping tests and benchmark (not part of the service): the
// simulator's CPU renderer (sim/renderer.h) on synthetic blocks or the sample building, with the
// matching pinhole intrinsics; and the cell-by-cell comparison of two octrees.
//
//   WorldMesh mesh = sim::testing::FloorMesh();
//   sim::testing::AddBlock(&mesh, {2, -5, 0}, {2.2f, 5, 2.5f}, sim::testing::kWall);
//   DepthFrame frame = RenderDepth(mesh, LevelCamera({0, 0}, 0.8, 0.0, 0.2));
//   Scan scan = frame.Scan(DepthFilter{});
#ifndef SITENAV_SERVICES_MAPPING_TESTING_DEPTH_FRAMES_H_
#define SITENAV_SERVICES_MAPPING_TESTING_DEPTH_FRAMES_H_

#include <vector>

#include "Eigen/Geometry"
#include "common/world_mesh.h"
#include "octomap/OcTree.h"
#include "services/mapping/depth_scan.h"

namespace sitenav::mapping::testing {

struct DepthFrame {
  std::vector<float> depth_m;  // row-major z-depth, 0 = nothing within range
  PinholeIntrinsics intrinsics;
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();

  Scan ToScan(const DepthFilter& filter) const;
};

// world_from_camera of a camera at (xy, height_m) looking along yaw_rad, tilted down by pitch_down_rad.
Eigen::Isometry3d CameraAt(const Eigen::Vector2d& xy, double height_m, double yaw_rad, double pitch_down_rad);

// Renders `mesh` at `world_from_camera` with a width x height camera of horizontal FOV hfov_rad; depth
// beyond max_depth_m (0 = no limit) reads 0, as on an RGB-D sensor.
DepthFrame RenderDepth(const WorldMesh& mesh, const Eigen::Isometry3d& world_from_camera, int width_px = 640,
                       int height_px = 480, double hfov_rad = 1.5707963267948966, double max_depth_m = 0.0);

// How two maps classify the cells either marks (free or occupied), counted per leaf voxel (pruned nodes
// expanded): the fast path's acceptance measure against insertPointCloud.
struct Agreement {
  size_t union_cells = 0;  // known in either map
  size_t same = 0;         // known in both, both free or both occupied
  double fraction() const { return union_cells == 0 ? 1.0 : static_cast<double>(same) / union_cells; }
};
Agreement CompareClassification(const octomap::OcTree& a, const octomap::OcTree& b);

}  // namespace sitenav::mapping::testing

#endif  // SITENAV_SERVICES_MAPPING_TESTING_DEPTH_FRAMES_H_
