// Hybrid-A* over (x, y, theta) (seed 003 section IV-B: "plans in (x, y, theta) state space ... ensuring that
// the resulting path is both smooth and kinematically feasible"), in the manner of Nav2's Smac Hybrid-A*:
// motion primitives that turn at the minimum radius or go straight (and reverse, for Reeds-Shepp),
// analytic expansions to the goal with Dubins or Reeds-Shepp curves (steering_curves.h), and a heuristic
// that takes the larger of the obstacle-aware cost-to-go of a Dijkstra on the cost map (downsampled by 2,
// as Nav2's) and, near the goal, the obstacle-free non-holonomic distance.
//
//   HybridAStarOptions options;
//   options.min_turning_radius_m = 0.4;
//   options.allow_reverse = true;              // Reeds-Shepp
//   GridPath path = PlanHybridAStar(costs, start, goal, options, control);
//
// The robot is a circle of the cost map's inscribed radius: a pose collides when the cell under its centre
// is inscribed, lethal, outside the grid, or unknown while unknown space is not allowed. Poses of the path
// are at most one cell apart, with the robot's heading as yaw (pointing against the direction of travel on
// reverse pieces); consecutive poses never turn tighter than the minimum radius. Same failure reasons,
// cancel check and best partial path on timeout as PlanGridAStar. Thread-safe: no shared state.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_HYBRID_ASTAR_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_HYBRID_ASTAR_H_

#include "services/route_planner/grid_astar.h"

namespace sitenav::planner {

// Defaults are sitenav.v1.HybridAStarParams' and Nav2 Smac Hybrid-A*'s.
struct HybridAStarOptions {
  // Minimum turning radius, in metres.
  double min_turning_radius_m = 0.4;
  // Forward and reverse motion with Reeds-Shepp expansions; false = forward only, Dubins.
  bool allow_reverse = false;
  // Heading bins of the search lattice.
  int angle_bins = 72;
  // Cost multiplier of reverse motion.
  double reverse_penalty = 2.0;
  // Cost multiplier of turning motion (Nav2 non_straight_penalty).
  double non_straight_penalty = 1.2;
  // Weight of the cell cost in a motion's cost, as in GridSearchOptions.
  double cost_penalty = 2.0;
  // Unknown cells are traversable.
  bool allow_unknown = false;
  // Distance to the goal that counts as reached, in metres; negative = one cell.
  double goal_tolerance_m = -1.0;
  // Heading error at the goal that counts as reached, in radians; pi or more = any heading.
  double goal_yaw_tolerance_rad = M_PI;
  // Analytic expansions are tried from poses this close to the goal (Nav2 analytic_expansion_max_length).
  double analytic_expansion_max_length_m = 3.0;
};

GridPath PlanHybridAStar(const CostMap& costs, const Pose2& start, const Pose2& goal, const HybridAStarOptions& options,
                         const SearchControl& control = {});

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_HYBRID_ASTAR_H_
