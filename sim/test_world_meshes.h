// Synthetic world meshes for the world and motion tests: axis-aligned blocks, one instance each.
#ifndef SITENAV_SIM_TEST_WORLD_MESHES_H_
#define SITENAV_SIM_TEST_WORLD_MESHES_H_

#include <cstdint>

#include "Eigen/Core"
#include "common/world_mesh.h"
#include "sim/render_test_scenes.h"

namespace sitenav::sim::testing {

// Class ids as the BIM world mesh numbers them (services/bim_ingest/world_mesh.h).
constexpr uint16_t kFloor = 1;
constexpr uint16_t kWall = 2;
constexpr uint16_t kStair = 5;

// An empty mesh with the floor, wall and stair classes.
inline WorldMesh EmptyMesh() {
  WorldMesh mesh;
  mesh.classes = {{kFloor, "floor", 0}, {kWall, "wall", 'W'}, {kStair, "stair", 0}};
  return mesh;
}

// Appends a closed block from `lo` to `hi` as a new instance of `class_id`; returns the instance id.
inline uint32_t AddBlock(WorldMesh* mesh, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint16_t class_id) {
  const auto instance = static_cast<uint32_t>(mesh->instances.size() + 1);
  AppendBox(lo, hi, class_id, instance, mesh);
  return instance;
}

// A 20 m x 20 m floor slab with its top at z = 0, centred on the origin.
inline WorldMesh FloorMesh() {
  WorldMesh mesh = EmptyMesh();
  AddBlock(&mesh, {-10, -10, -0.2f}, {10, 10, 0}, kFloor);
  return mesh;
}

}  // namespace sitenav::sim::testing

#endif  // SITENAV_SIM_TEST_WORLD_MESHES_H_
