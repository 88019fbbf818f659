// Top-down map of an episode, one image per storey: the floor plan (or a blank metric canvas when the
// building has none), the candidate routes thin and the chosen one thick in blue, the trajectory in red,
// the start as a green dot and each goal as a red ring of its success radius.
//
//   TopDownMapScene scene;
//   scene.trajectory = {...};  scene.goals = {...};  scene.storey_elevations_m = {0.0, 3.6};
//   for (int storey : StoreysVisited(scene)) {
//     SITENAV_ASSIGN_OR_RETURN(v1::TopDownImage png, DrawTopDownMap(scene, storey, &floor_plan));
//   }
//
// Points belong to the highest storey whose elevation is at most 0.5 m above them. Pure: no I/O.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_TOP_DOWN_MAP_H_
#define SITENAV_SERVICES_ORCHESTRATOR_TOP_DOWN_MAP_H_

#include <vector>

#include "absl/status/statusor.h"
#include "sitenav/v1/geometry.pb.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::orchestrator {

struct TopDownMapScene {
  // Robot positions in order (the start first), world frame.
  std::vector<v1::Point3> trajectory;
  // Goal positions, world frame, and the success radius drawn around them, in metres.
  std::vector<v1::Point3> goals;
  double success_distance_m = 1.0;
  // Candidate route polylines (RoutePlan.candidates[i].waypoints) and the index of the chosen one (-1: none).
  std::vector<std::vector<v1::Point3>> candidate_routes;
  int chosen_route = -1;
  // Floor elevations of the storeys in ascending order, in metres; empty = one storey.
  std::vector<double> storey_elevations_m;
};

// The storey index of a point at height `z_m`.
int StoreyOf(const TopDownMapScene& scene, double z_m);
// Storeys holding a trajectory point or a goal, lowest first.
std::vector<int> StoreysVisited(const TopDownMapScene& scene);

// The map of `storey` as a PNG, drawn over `floor_plan` (its geometry places the drawing) or, when it is
// null, over a white canvas around every point of the scene at `canvas_resolution_m` per pixel.
// INVALID_ARGUMENT when the floor plan does not decode.
absl::StatusOr<v1::TopDownImage> DrawTopDownMap(const TopDownMapScene& scene, int storey,
                                                const v1::TopDownImage* floor_plan,
                                                double canvas_resolution_m = 0.05);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_TOP_DOWN_MAP_H_
