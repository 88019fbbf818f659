// Floor plans of an ingested building, one PNG per storey, as seed 000's figure 4(b) shows them: spaces
// shaded by kind, walls, columns, windows, doors and stairs drawn to scale, and the Type-Floor-ID codes
// in red. They are the visual prompt of route selection, so every plan records its scale and origin.
//
//   SITENAV_ASSIGN_OR_RETURN(FloorPlan plan, RenderFloorPlan(model, graph, /*storey=*/0));
//   // pixel (u, v) = ((x - plan.origin_m.x()) / plan.metres_per_pixel, (plan.origin_m.y() - y) / ...)
#ifndef SITENAV_SERVICES_BIM_INGEST_FLOOR_PLAN_H_
#define SITENAV_SERVICES_BIM_INGEST_FLOOR_PLAN_H_

#include <string>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"

namespace sitenav::bim {

struct FloorPlanOptions {
  // Scale; raised automatically when the plan would exceed max_side_px.
  double metres_per_pixel = 0.04;
  // Largest width or height of the image.
  int max_side_px = 4096;
  // White border around the building, in pixels.
  int margin_px = 24;
  // Draw the codes of spaces, doors, windows and columns.
  bool draw_codes = true;
};

struct FloorPlan {
  int storey = -1;
  std::string png;  // PNG file bytes (8-bit RGB)
  int width_px = 0;
  int height_px = 0;
  double metres_per_pixel = 0.0;
  // World coordinates (metres) of the top-left corner of pixel (0, 0); north (+Y) is up.
  Eigen::Vector2d origin_m = Eigen::Vector2d::Zero();
};

// INVALID_ARGUMENT for a storey index out of range or a storey with nothing to draw.
absl::StatusOr<FloorPlan> RenderFloorPlan(const BuildingModel& model, const SceneGraph& graph, int storey,
                                          const FloorPlanOptions& options = {});

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_FLOOR_PLAN_H_
