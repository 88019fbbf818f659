// The world mesh of a building for the simulator (seed 000 section 3.1.1): floors, walls with their door
// and window openings cut, window panes, columns and stairs as steps, each triangle tagged with its
// semantic class and element instance.
//
//   SITENAV_ASSIGN_OR_RETURN(BuildingModel model, ReadBuildingModel(step));
//   SceneGraph graph = BuildSceneGraph(model);
//   WorldMesh mesh = BuildWorldMesh(model, graph);
//   SITENAV_ASSIGN_OR_RETURN(std::string glb, EncodeGlb(mesh));     // common/world_mesh.h
//
// Elements without geometry are left out. Floors come from the slabs; a storey without slabs gets its
// spaces' footprints as floor. Doors leave a hole through their wall from the sill up; a stair flight
// becomes one block per riser along its walking direction (its placement X axis, IFC's convention,
// when that runs along the flight). Thread-compatible.
#ifndef SITENAV_SERVICES_BIM_INGEST_WORLD_MESH_H_
#define SITENAV_SERVICES_BIM_INGEST_WORLD_MESH_H_

#include "common/world_mesh.h"
#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"

namespace sitenav::bim {

// Class ids of the world mesh (stable: semantic images of the simulator use them).
enum MeshClassId : uint16_t {
  kMeshClassFloor = 1,   // slab tops or space footprints
  kMeshClassWall = 2,
  kMeshClassWindow = 3,  // the pane in a window opening
  kMeshClassColumn = 4,
  kMeshClassStair = 5,   // steps and landings
  kMeshClassSlab = 6,    // slab sides and undersides (ceilings of the storey below)
};

WorldMesh BuildWorldMesh(const BuildingModel& model, const SceneGraph& graph);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_WORLD_MESH_H_
