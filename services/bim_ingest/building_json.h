// JSON forms of an ingested building: building.json (the model with codes) and scene_graph.json (nodes
// and edges), as `sitenav bim ingest` writes them and the service stores them.
//
// Coordinates are world metres (Z up) as [x, y] or [x, y, z]; every product carries its code, IFC
// GlobalId, STEP id and line, and the names the author gave it.
#ifndef SITENAV_SERVICES_BIM_INGEST_BUILDING_JSON_H_
#define SITENAV_SERVICES_BIM_INGEST_BUILDING_JSON_H_

#include <string>

#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"

namespace sitenav::bim {

// building.json, pretty-printed.
std::string BuildingJson(const BuildingModel& model, const SceneGraph& graph);
// scene_graph.json, pretty-printed.
std::string SceneGraphJson(const BuildingModel& model, const SceneGraph& graph);

// "R" -> "room", "H" -> "hallway", "S" -> "staircase".
const char* SpaceKindName(SpaceKind kind);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_BUILDING_JSON_H_
