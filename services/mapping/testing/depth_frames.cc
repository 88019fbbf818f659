#include "services/mapping/testing/depth_frames.h"

#include <unordered_map>

#include "sim/renderer.h"

namespace sitenav::mapping::testing {

Scan DepthFrame::ToScan(const DepthFilter& filter) const {
  return BackProjectDepth(DepthView{depth_m.data(), intrinsics.width_px, intrinsics.height_px}, intrinsics,
                          world_from_camera, filter);
}

Eigen::Isometry3d CameraAt(const Eigen::Vector2d& xy, double height_m, double yaw_rad, double pitch_down_rad) {
  return sim::CameraPose(xy, 0.0, yaw_rad, Eigen::Vector3d(0, 0, height_m), 0.0, pitch_down_rad);
}

DepthFrame RenderDepth(const WorldMesh& mesh, const Eigen::Isometry3d& world_from_camera, int width_px, int height_px,
                       double hfov_rad, double max_depth_m) {
  sim::CpuRasterizer renderer(mesh, sim::RasterizerOptions{1, false});
  sim::PinholeCamera camera;
  camera.width_px = width_px;
  camera.height_px = height_px;
  camera.hfov_rad = hfov_rad;
  camera.max_depth_m = max_depth_m;
  camera.world_from_camera = world_from_camera;
  sim::RenderTargets targets;
  renderer.Render(camera, &targets);
  DepthFrame frame;
  frame.depth_m = std::move(targets.depth_m);
  frame.world_from_camera = world_from_camera;
  const double f = camera.focal_px();
  // The renderer's pixel (u, v) looks through (u + 0.5 - W/2) / f: in OpenCV terms cx = W/2 - 0.5.
  frame.intrinsics = PinholeIntrinsics{width_px, height_px, f, f, width_px / 2.0 - 0.5, height_px / 2.0 - 0.5};
  return frame;
}

namespace {

// Every known leaf voxel with its classification (pruned leaves expanded).
std::unordered_map<octomap::OcTreeKey, bool, octomap::OcTreeKey::KeyHash> Voxels(const octomap::OcTree& tree) {
  std::unordered_map<octomap::OcTreeKey, bool, octomap::OcTreeKey::KeyHash> out;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const octomap::OcTreeKey corner = it.getIndexKey();
    const int n = 1 << (tree.getTreeDepth() - it.getDepth());
    const bool occupied = tree.isNodeOccupied(*it);
    for (int z = 0; z < n; ++z) {
      for (int y = 0; y < n; ++y) {
        for (int x = 0; x < n; ++x) out[octomap::OcTreeKey(corner[0] + x, corner[1] + y, corner[2] + z)] = occupied;
      }
    }
  }
  return out;
}

}  // namespace

Agreement CompareClassification(const octomap::OcTree& a, const octomap::OcTree& b) {
  const auto va = Voxels(a), vb = Voxels(b);
  Agreement out;
  for (const auto& [key, occupied] : va) {
    ++out.union_cells;
    auto it = vb.find(key);
    if (it != vb.end() && it->second == occupied) ++out.same;
  }
  for (const auto& [key, occupied] : vb) {
    if (va.count(key) == 0) ++out.union_cells;
  }
  return out;
}

}  // namespace sitenav::mapping::testing
