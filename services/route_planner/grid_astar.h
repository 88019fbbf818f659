// 8-connected A* over an inflated cost map, with Nav2's typed failure reasons (ComputePathToPose: start or
// goal outside the map or occupied, no valid path, timeout, cancelled), a cancel check and a time budget
// that returns the best partial path. Also the types both grid planners share (hybrid_astar.h).
//
//   GridSearchOptions options;                  // unknown cells blocked, goal within one cell
//   SearchControl control;
//   control.time_budget_s = 0.5;
//   control.is_cancelled = [&] { return context->IsCancelled(); };
//   GridPath path = PlanGridAStar(costs, {x0, y0, 0}, {x1, y1, 0}, options, control);
//   if (path.status == PlanStatus::kSucceeded) ... path.poses ...
//
// A step from a cell into a neighbour costs its length in metres times (1 + cost_penalty * cost / 252),
// the cost being the entered cell's (unknown counts as 252 when allowed); diagonal steps never cut the
// corner of an untraversable cell. The search is optimal for that cost. Thread-safe: no shared state.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_GRID_ASTAR_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_GRID_ASTAR_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "services/route_planner/cost_map.h"

namespace sitenav::planner {

// Why a grid search ended; mirrors sitenav.v1.PathPlanReason.
enum class PlanStatus {
  kSucceeded,
  kStartOutsideMap,
  kGoalOutsideMap,
  kStartOccupied,
  kGoalOccupied,
  kNoValidPath,
  kTimeout,
  kCancelled,
};
const char* PlanStatusName(PlanStatus status);

// A planar pose in the world frame.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;  // radians, counter-clockwise from +X
  Eigen::Vector2d xy() const { return {x, y}; }
};

// When a search must stop early.
struct SearchControl {
  // Wall time the search may take, in seconds; on expiry the best partial path is returned (TIMEOUT).
  double time_budget_s = 1.0;
  // Polled during the search; true ends it with CANCELLED and the best partial path. Null = never.
  std::function<bool()> is_cancelled;
  // Monotonic clock in seconds; null = std::chrono::steady_clock. Tests inject their own.
  std::function<double()> now_s;
  // Search steps between two looks at the clock and the cancel check (they cost more than a step).
  uint32_t poll_every = 256;
};

// Polls a SearchControl every few hundred calls: what a search loop asks once per expansion.
class SearchDeadline {
 public:
  explicit SearchDeadline(const SearchControl& control);
  // kSucceeded while the search may go on, else kTimeout or kCancelled.
  PlanStatus Poll();
  // The same, checked now.
  PlanStatus Check();
  // Seconds since construction.
  double Elapsed() const;

 private:
  double Now() const;
  const SearchControl& control_;
  double start_s_ = 0.0;
  uint32_t calls_ = 0;
};

// The result of a grid planner.
struct GridPath {
  PlanStatus status = PlanStatus::kNoValidPath;
  // From the start towards the goal, world frame; the best partial path for TIMEOUT / CANCELLED, empty
  // for the other failures.
  std::vector<Pose2> poses;
  bool is_partial = false;  // poses end short of the goal
  double length_m = 0.0;
  double cost = 0.0;        // sum of the cost values of the cells the poses lie in
  uint64_t expanded_nodes = 0;
  double planning_time_s = 0.0;
  std::string message;      // human-readable explanation
};

struct GridSearchOptions {
  // Unknown cells (255) are traversable.
  bool allow_unknown = false;
  // A cell whose centre lies this close to the goal counts as reached, in metres; negative = one cell.
  double goal_tolerance_m = -1.0;
  // Weight of the cell cost in a step's cost (Nav2 Smac cost_travel_multiplier).
  double cost_penalty = 2.0;
};

// Plans from `start` to `goal` (yaw of the poses is ignored on input; on output each pose faces the
// next and the last takes the goal's yaw when the goal cell is reached).
GridPath PlanGridAStar(const CostMap& costs, const Pose2& start, const Pose2& goal, const GridSearchOptions& options,
                       const SearchControl& control = {});

// The cost per metre of entering each cell of a grid; +inf = untraversable. What the search runs on: a
// cost map gives 1 + cost_penalty * cost / 252 (StepCosts), other callers their own (the land-air guide
// of trajectory.h charges flying over an obstacle at the energy ratio of the modes).
struct StepCostGrid {
  GridFrame frame;
  std::vector<float> per_m;
};
StepCostGrid StepCosts(const CostMap& costs, const GridSearchOptions& options);

// A* on step costs; cells whose step cost is +inf are blocked (start or goal there: START_OCCUPIED /
// GOAL_OCCUPIED). GridPath::cost is the sum of the step costs of the cells the poses lie in.
GridPath PlanOnStepCosts(const StepCostGrid& grid, const Pose2& start, const Pose2& goal, double goal_tolerance_m,
                         const SearchControl& control = {});

// Cost of the cheapest 8-connected path from every cell to `goal_index` (Dijkstra from the goal); +inf
// where the goal cannot be reached. The obstacle-aware heuristic of Hybrid-A*. Stops early and returns
// what it has when `deadline` expires.
std::vector<float> CostToGoField(const StepCostGrid& grid, int goal_index, SearchDeadline* deadline = nullptr);

// Length of a polyline through the poses, in metres.
double PathLengthM(const std::vector<Pose2>& poses);

// What both planners check first, in Nav2's order: start outside the map, goal outside, start occupied,
// goal occupied (not traversable); kSucceeded when both are usable. Fills `message` on failure.
PlanStatus CheckEndpoints(const CostMap& costs, const Pose2& start, const Pose2& goal, bool allow_unknown,
                          std::string* message);

// Sets length_m, cost (the sum of the cost values under the poses), planning_time_s and a default
// message of a finished path.
void FinishGridPath(const CostMap& costs, const SearchDeadline& deadline, GridPath* path);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_GRID_ASTAR_H_
