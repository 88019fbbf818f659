// A path smoother in the manner of Nav2's simple smoother: gradient descent that pulls every vertex
// towards the midpoint of its neighbours (smoothness) and back towards where it was (data), vertex by
// vertex, until the change falls below a tolerance. It never moves a vertex into collision and never lets
// the path lose clearance: a vertex stays at least min(keep_clearance_m, the smallest original clearance of
// the vertices within clearance_window of it) from obstacles, so the smoothed path comes no closer to an
// obstacle than the planner's path came there. Pieces between cusps (where a
// Reeds-Shepp path changes direction) are smoothed separately with their ends fixed, and headings are
// recomputed from the smoothed positions.
//
//   std::vector<Pose2> smooth = SmoothPath(costs, path.poses, SmootherOptions{});
//
// Thread-safe: no shared state.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_PATH_SMOOTHER_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_PATH_SMOOTHER_H_

#include <vector>

#include "services/route_planner/cost_map.h"
#include "services/route_planner/grid_astar.h"

namespace sitenav::planner {

// Defaults are Nav2 simple smoother's.
struct SmootherOptions {
  // Weight pulling a vertex back to its original position.
  double w_data = 0.2;
  // Weight pulling a vertex towards the midpoint of its neighbours.
  double w_smooth = 0.3;
  // Stop when the summed movement of one sweep falls below this, in metres.
  double tolerance_m = 1e-10;
  // Upper bound of sweeps.
  int max_iterations = 1000;
  // Clearance kept where the planner's path had more, in metres (see the file comment).
  double keep_clearance_m = 0.5;
  // Vertices either side whose original clearance bounds how close a vertex may come to obstacles.
  int clearance_window = 10;
  // Unknown cells count as free.
  bool allow_unknown = false;
};

// The smoothed path (same number of poses, same first and last pose).
std::vector<Pose2> SmoothPath(const CostMap& costs, const std::vector<Pose2>& path, const SmootherOptions& options);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_PATH_SMOOTHER_H_
