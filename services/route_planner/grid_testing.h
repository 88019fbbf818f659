// Test support for the grid planners' tests (not part of the library): grids drawn as text, random
// grids, and checks of paths against a cost map.
//
//   CostMap maze = testing::GridFromText({"#####",
//                                         "#..?#",
//                                         "#####"}, 0.1);   // '#' lethal, '.' free, '?' unknown
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_GRID_TESTING_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_GRID_TESTING_H_

#include <cstdint>
#include <string>
#include <vector>

#include "services/route_planner/cost_map.h"
#include "services/route_planner/grid_astar.h"

namespace sitenav::planner::testing {

// Row 0 of `rows` is the northern row; the grid's bottom-left corner is at the world origin.
CostMap GridFromText(const std::vector<std::string>& rows, double resolution_m);

// A width x height grid whose cells are lethal with probability `density`, bottom-left at the origin.
CostMap RandomGrid(int width, int height, double density, uint32_t seed, double resolution_m);

// The world centre of cell (col, row).
Pose2 CellPose(const CostMap& costs, int col, int row, double yaw = 0.0);

// The first pose of `poses`, or a point between consecutive poses sampled every `step_m`, that lies on
// an untraversable cell; -1 when there is none.
int FirstCollision(const CostMap& costs, const std::vector<Pose2>& poses, bool allow_unknown, double step_m);

// Smallest obstacle distance (metres) along the poses, sampled every `step_m`.
double MinClearanceM(const CostMap& costs, const std::vector<Pose2>& poses, double step_m);

}  // namespace sitenav::planner::testing

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_GRID_TESTING_H_
