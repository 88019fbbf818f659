// sitenav plan grid: plan a path on an occupancy PNG with the planner service's grid library (no service
// needed), the same PlanGridPath the service runs.
//
//   sitenav plan grid --grid=map.png --resolution=0.05 --from=x,y[,yaw_deg] --to=x,y[,yaw_deg]
//       [--planner=astar|hybrid] [--motion=dubins|reeds_shepp] [--robot_radius=0.28] [--turning_radius=0.4]
//       [--origin=x,y] [--smooth] [--grid_timeout_s=1] [--out=path.csv|path.json]
//
// The PNG reads as a map_server map (dark occupied, light free, mid grey unknown), its bottom-left corner
// at --origin (default 0,0), north up. Prints the reason, length, planning time and expansions; --out
// writes the poses as CSV (x_m,y_m,yaw_rad) or, for a .json name, JSON. Exit code 0 when a full path was
// found, 1 otherwise.
#ifndef SITENAV_TOOLS_SITENAV_PLAN_GRID_COMMAND_H_
#define SITENAV_TOOLS_SITENAV_PLAN_GRID_COMMAND_H_

#include <string>
#include <vector>

namespace sitenav::cli {

// `args`: the positional arguments after "plan grid" (none are expected).
int RunPlanGrid(const std::vector<std::string>& args);

}  // namespace sitenav::cli

#endif  // SITENAV_TOOLS_SITENAV_PLAN_GRID_COMMAND_H_
