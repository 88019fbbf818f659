// Scenes for the simulator's tests and benchmarks (not part of the simulator library): synthetic blocks
// and boxes, the sample building's world mesh read from IFC, construction clutter, camera poses along a
// corridor, and PNGs of a render to look at.
//
//   WorldMesh mesh = testing::FloorMesh();
//   testing::AddBlock(&mesh, {3, -5, 0}, {3.2f, 5, 2.5f}, testing::kWall);
//
//   SITENAV_ASSIGN_OR_RETURN(testing::BuildingWorld world, testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING));
//   for (const Eigen::Isometry3d& pose : testing::CorridorViews(world, 5, 1.0)) ...
#ifndef SITENAV_SIM_TESTING_SCENES_H_
#define SITENAV_SIM_TESTING_SCENES_H_

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/world_mesh.h"
#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"
#include "sim/renderer.h"

namespace sitenav::sim::testing {

// Class ids as the BIM world mesh numbers them (services/bim_ingest/world_mesh.h).
constexpr uint16_t kFloor = 1;
constexpr uint16_t kWall = 2;
constexpr uint16_t kStair = 5;

// An empty mesh with the floor, wall and stair classes.
WorldMesh EmptyMesh();

// Appends the 12 triangles of the axis-aligned box [lo, hi] (outward faces counter-clockwise) with the
// class and 1-based instance id; adds the class to `classes` and grows `instances` as needed.
void AppendBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint16_t class_id, uint32_t instance_id,
               WorldMesh* mesh);

// Appends the block [lo, hi] as a new instance of `class_id`; returns the instance id.
uint32_t AddBlock(WorldMesh* mesh, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint16_t class_id);

// A 20 m x 20 m floor slab with its top at z = 0, centred on the origin.
WorldMesh FloorMesh();

struct BuildingWorld {
  bim::BuildingModel model;
  bim::SceneGraph graph;
  WorldMesh mesh;  // bim::BuildWorldMesh of the two
};

// Reads and meshes an IFC file as the BIM service does.
absl::StatusOr<BuildingWorld> LoadBuildingWorld(const std::string& ifc_path);

// Construction clutter: `boxes` boxes of 0.1 to 0.6 m on the floors of the building's spaces, each its own
// instance of `class_id`, placed from `seed` (deterministic).
void AddClutterBoxes(const BuildingWorld& world, int boxes, uint32_t seed, uint16_t class_id, WorldMesh* mesh);

// `count` camera poses (world_from_camera, OpenCV convention) at `height_m` above the floor of the
// building's longest hallway, spread along its long axis and looking along it.
std::vector<Eigen::Isometry3d> CorridorViews(const BuildingWorld& world, int count, double height_m);

// Writes DIR/STEM_rgb.png, STEM_depth.png (16-bit millimetres), STEM_class.png and STEM_instance.png
// (ids as colours) for a person to look at.
absl::Status WriteRenderPngs(const RenderTargets& targets, const std::string& dir, const std::string& stem);

}  // namespace sitenav::sim::testing

#endif  // SITENAV_SIM_TESTING_SCENES_H_
