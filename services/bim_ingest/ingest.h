// The ingestion of one IFC file, start to end: STEP parse, building model, scene graph, and the products
// that the service stores and `sitenav bim ingest` writes (building and scene graph protos, one floor
// plan per storey, the world mesh as GLB). One function for both, so the two give the same results.
//
//   SITENAV_ASSIGN_OR_RETURN(IngestedBuilding b, IngestIfc(std::move(bytes), "House.ifc", options));
//   b.building.stats().room_count() ... b.floor_plans[0].image().data() ... b.world_glb ...
//
// Malformed input is INVALID_ARGUMENT naming the line; nothing here writes files. Thread-safe (no
// shared state).
#ifndef SITENAV_SERVICES_BIM_INGEST_INGEST_H_
#define SITENAV_SERVICES_BIM_INGEST_INGEST_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"
#include "sitenav/v1/bim.pb.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::bim {

// Metres per pixel of floor plans when IngestOptions leaves it unset (bim.proto).
inline constexpr double kDefaultFloorPlanResolutionM = 0.025;

// The model and topology of a file, for products made later on demand.
struct ReadIfcResult {
  BuildingModel model;
  SceneGraph graph;
  std::string authoring_application;
  double parse_time_s = 0.0;
};

// Parses `bytes` and builds the model and scene graph.
absl::StatusOr<ReadIfcResult> ReadIfc(std::string bytes);

struct IngestedBuilding {
  v1::Building building;                      // view FULL; building_id = SHA-256 of the bytes
  v1::SceneGraph scene_graph;
  std::vector<v1::TopDownImage> floor_plans;  // storeys with something to draw, ascending (skipped: a warning)
  std::string world_glb;                      // empty with skip_world_mesh
  v1::WorldMeshInfo world_mesh;               // unset with skip_world_mesh
  double parse_time_s = 0.0;
  double ingest_time_s = 0.0;
};

// Ingests `bytes` (a whole IFC file). `file_name` is informational (display name fallback).
absl::StatusOr<IngestedBuilding> IngestIfc(std::string bytes, const std::string& file_name,
                                           const v1::IngestOptions& options);

// The floor plan of `storey` as a georeferenced PNG. INVALID_ARGUMENT for a storey out of range or
// with nothing to draw.
absl::StatusOr<v1::TopDownImage> FloorPlanImage(const ReadIfcResult& ifc, int storey, double metres_per_pixel,
                                                bool draw_codes);

// The world mesh as GLB bytes and its description.
absl::StatusOr<std::pair<std::string, v1::WorldMeshInfo>> WorldMeshGlb(const ReadIfcResult& ifc,
                                                                        const std::string& building_id);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_INGEST_H_
