// Land-air B-spline trajectories (seed 002 section IV-D, after Zhang et al.): a guide path from start to
// goal that drives where the ground is free and flies over obstacles whose top is known (charged at the
// energy ratio of the two modes, so it detours on the ground when that is cheaper), turned into the control
// points of a uniform B-spline of degree p_b and refined by minimising (eq. 6)
//
//   f_total = ls * f_s + lc * f_c + lf * (f_v + f_a) + ln * f_n
//
// f_s: squared jerk of the control points (third differences); f_c (eq. 7-8): sum over the control points
// P_i, i in [p_b, N - p_b], of (d(P_i) - d_thr)^2 where the clearance d(P_i) <= d_thr, d being the distance
// from P_i to the nearest obstacle minus the robot's radius, in 3-D (obstacles are columns from the floor
// to their top height), plus, for flown control points, the squared shortfall below the altitude needed over
// the obstacles under them (eq. 8 alone has no gradient inside an obstacle); f_v, f_a: squared excess of the velocity and acceleration control points over the
// limits; f_n: squared excess of the curvature of ground control points over the turning limit. The
// optimiser is L-BFGS with a backtracking line search; the knot interval is then stretched until the
// velocity and acceleration control points (which bound the curve's derivatives, by the convex hull
// property) honour the limits.
//
// Ground control points stay on the floor (z constant); control points along the flight are free in 3-D.
// The result is cut into LAND segments (every control point of their spans on the ground, so the curve
// runs on the floor) and AIR segments (take-off, flight, landing), each with its own control points and
// samples whose altitude above the floor a caller compares with z_h.
//
//   TrajectoryProblem problem{&ground, obstacle_top_m, floor_z, band_top, start, goal};
//   LandAirTrajectory t = OptimizeLandAirTrajectory(problem, TrajectoryOptions{});
//   for (const TrajectoryPiece& piece : t.segments) ... piece.mode ... piece.samples[k].altitude_m ...
//
// Thread-safe: no shared state.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_TRAJECTORY_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_TRAJECTORY_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "services/route_planner/cost_map.h"
#include "services/route_planner/grid_astar.h"

namespace sitenav::planner {

enum class LocomotionMode { kLand, kAir };

// Defaults are sitenav.v1.TrajectoryCostWeights' and OptimizeTrajectoryRequest's.
struct TrajectoryOptions {
  double smoothness_weight = 1.0;   // lambda_s
  double collision_weight = 10.0;   // lambda_c
  double feasibility_weight = 1.0;  // lambda_f
  double curvature_weight = 1.0;    // lambda_n
  // d_thr of eq. 8, in metres of clearance beyond the robot's radius.
  double clearance_threshold_m = 0.3;
  double max_speed_mps = 1.0;
  double max_accel_mps2 = 2.0;
  // B-spline degree p_b (3 to 5).
  int degree = 3;
  // Radius of the robot's body, in metres.
  double robot_radius_m = 0.2;
  // Height flown above obstacle tops, in metres.
  double air_clearance_m = 0.3;
  // Highest altitude above the floor the robot may fly; negative = the top of the grid's height band,
  // or 3 m without one. Obstacles whose top plus air_clearance_m exceeds it cannot be flown over.
  double max_altitude_m = -1.0;
  // Largest curvature of ground motion, per metre (1 / minimum turning radius).
  double max_ground_curvature_per_m = 2.5;
  // Cost of a metre flown relative to a metre driven in the guide search; seed 002: 504.3 W / 87.7 W.
  double air_cost_ratio = 504.3 / 87.7;
  // Power drawn per mode and energy per take-off or landing, for the predicted energy (0 = not counted).
  double land_power_w = 0.0;
  double air_power_w = 0.0;
  double mode_switch_energy_j = 0.0;
  // Distance between consecutive control points of the initial spline, in metres.
  double control_point_spacing_m = 0.25;
  // Weight of the cell cost on ground steps of the guide search.
  double cost_penalty = 2.0;
  // Upper bound of L-BFGS iterations per optimisation round.
  int max_iterations = 300;
};

// A waypoint to pass, with the mode wanted there (unset: the planner's choice).
struct TrajectoryKeypoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  bool force_air = false;
  bool force_land = false;
};

// What to plan over.
struct TrajectoryProblem {
  // Ground cost map of the floor (inflated by the robot's radius); not owned, must outlive the call.
  const CostMap* ground = nullptr;
  // Top of the obstacles per cell above the floor, in metres, in `ground`'s cell order; NaN = no
  // obstacle or unknown. Empty: no obstacle can be flown over. A lethal cell without a top height is
  // a wall up to the ceiling.
  std::vector<float> obstacle_top_m;
  double floor_z_m = 0.0;
  // Top of the height band the grid was projected from (the ceiling of flight); 0 = unknown.
  double band_top_m = 0.0;
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();
  // The robot starts flying at start.z (else on the floor below the start).
  bool start_in_air = false;
  std::vector<TrajectoryKeypoint> keypoints;
};

enum class TrajectoryStatus { kSucceeded, kEndpointOccupied, kNoValidTrajectory, kTimeout };
const char* TrajectoryStatusName(TrajectoryStatus status);

struct TrajectoryPoint {
  double time_s = 0.0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double altitude_m = 0.0;  // above the floor
  double speed_mps = 0.0;
};

// A part of the trajectory in one mode: a uniform B-spline of its own.
struct TrajectoryPiece {
  LocomotionMode mode = LocomotionMode::kLand;
  int degree = 3;
  std::vector<Eigen::Vector3d> control_points;
  double knot_interval_s = 0.0;
  std::vector<TrajectoryPoint> samples;  // in time order, times from the trajectory's start
  double length_m = 0.0;
};

// Terms of eq. 6 at the optimum (unweighted, except total).
struct TrajectoryCostTerms {
  double total = 0.0;
  double smoothness = 0.0;
  double collision = 0.0;
  double feasibility = 0.0;
  double curvature = 0.0;
};

struct LandAirTrajectory {
  TrajectoryStatus status = TrajectoryStatus::kNoValidTrajectory;
  std::string message;
  std::vector<TrajectoryPiece> segments;  // travel order
  double length_m = 0.0;
  double land_length_m = 0.0;
  double air_length_m = 0.0;
  double duration_s = 0.0;
  double land_time_s = 0.0;
  double air_time_s = 0.0;
  double max_altitude_m = 0.0;
  int mode_switches = 0;
  double predicted_energy_j = 0.0;
  // Smallest clearance of the sampled curve (distance to obstacles minus the robot's radius), in metres.
  double min_clearance_m = 0.0;
  TrajectoryCostTerms costs;
  double planning_time_s = 0.0;
  // The guide path the spline was initialised from (x, y, altitude above the floor).
  std::vector<Eigen::Vector3d> guide;
};

LandAirTrajectory OptimizeLandAirTrajectory(const TrajectoryProblem& problem, const TrajectoryOptions& options,
                                            const SearchControl& control = {});

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_TRAJECTORY_H_
