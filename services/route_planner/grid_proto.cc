#include "services/route_planner/grid_proto.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "services/route_planner/hybrid_astar.h"
#include "services/route_planner/path_smoother.h"
#include "services/route_planner/trajectory.h"

namespace sitenav::planner {
namespace {

absl::Status Invalid(std::string_view field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": ", what));
}

// An optional field: absent, or finite and at least `min` (strictly more when `strict`).
absl::Status CheckOptional(bool has, double value, double min, bool strict, std::string_view field) {
  if (!has) return absl::OkStatus();
  if (!std::isfinite(value) || value < min || (strict && value == min)) {
    return Invalid(field, absl::StrCat("must be a finite number ", strict ? "above " : "of at least ", min, ", got ",
                                       value));
  }
  return absl::OkStatus();
}

absl::Status CheckPose(const v1::Pose2& pose, std::string_view field) {
  for (const auto& [name, v] : {std::pair<const char*, double>{"x_m", pose.x_m()}, {"y_m", pose.y_m()},
                                {"yaw_rad", pose.yaw_rad()}}) {
    if (!std::isfinite(v)) return Invalid(absl::StrCat(std::string(field), ".", name), "must be finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<InflationOptions> Inflation(const v1::InflationParams& p, std::string_view field) {
  const std::string f(field);
  SITENAV_RETURN_IF_ERROR(CheckOptional(true, p.inscribed_radius_m(), 0, false, f + ".inscribed_radius_m"));
  SITENAV_RETURN_IF_ERROR(CheckOptional(p.has_inflation_radius_m(), p.inflation_radius_m(), p.inscribed_radius_m(),
                                        false, f + ".inflation_radius_m"));
  SITENAV_RETURN_IF_ERROR(CheckOptional(p.has_cost_scaling_factor_per_m(), p.cost_scaling_factor_per_m(), 0, true,
                                        f + ".cost_scaling_factor_per_m"));
  InflationOptions options;
  options.inscribed_radius_m = p.inscribed_radius_m();
  if (p.has_inflation_radius_m()) options.inflation_radius_m = p.inflation_radius_m();
  if (p.has_cost_scaling_factor_per_m()) options.cost_scaling_factor_per_m = p.cost_scaling_factor_per_m();
  return options;
}

// The grid as the planners search it: inflated unless it already is a cost map.
absl::StatusOr<CostMap> PlanningCosts(const v1::OccupancyGrid& grid, const v1::InflationParams& params,
                                      std::string_view inflation_field) {
  SITENAV_ASSIGN_OR_RETURN(CostMap costs, CostMapFromProto(grid, "grid"));
  SITENAV_ASSIGN_OR_RETURN(InflationOptions inflation, Inflation(params, inflation_field));
  if (params.already_inflated() || grid.inflation_radius_m() > 0) return costs;
  return Inflate(costs, inflation);
}

// The search's time budget: the request's (or `default_s`), cut to the call's deadline.
SearchControl Budget(bool has_timeout, double timeout_s, double default_s, const CallControl& call) {
  SearchControl control;
  control.is_cancelled = call.is_cancelled;
  control.time_budget_s = has_timeout ? timeout_s : default_s;
  if (call.deadline != absl::InfiniteFuture()) {
    control.time_budget_s = std::min(control.time_budget_s, absl::ToDoubleSeconds(call.deadline - absl::Now()));
  }
  control.time_budget_s = std::max(0.0, control.time_budget_s);
  return control;
}

v1::LocomotionMode ToProto(LocomotionMode mode) {
  return mode == LocomotionMode::kAir ? v1::LOCOMOTION_MODE_AIR : v1::LOCOMOTION_MODE_LAND;
}

v1::TrajectoryOutcome ToProto(TrajectoryStatus status) {
  switch (status) {
    case TrajectoryStatus::kSucceeded: return v1::TRAJECTORY_OUTCOME_SUCCEEDED;
    case TrajectoryStatus::kEndpointOccupied: return v1::TRAJECTORY_OUTCOME_ENDPOINT_OCCUPIED;
    case TrajectoryStatus::kNoValidTrajectory: return v1::TRAJECTORY_OUTCOME_NO_VALID_TRAJECTORY;
    case TrajectoryStatus::kTimeout: return v1::TRAJECTORY_OUTCOME_TIMEOUT;
  }
  return v1::TRAJECTORY_OUTCOME_UNSPECIFIED;
}

absl::Status CheckPlanRequest(const v1::PlanGridPathRequest& r) {
  SITENAV_RETURN_IF_ERROR(CheckPose(r.start(), "start"));
  SITENAV_RETURN_IF_ERROR(CheckPose(r.goal(), "goal"));
  if (!v1::GridPlanner_IsValid(r.planner())) return Invalid("planner", absl::StrCat("unknown value ", r.planner()));
  const v1::HybridAStarParams& h = r.hybrid();
  SITENAV_RETURN_IF_ERROR(CheckOptional(h.has_min_turning_radius_m(), h.min_turning_radius_m(), 0, true,
                                        "hybrid.min_turning_radius_m"));
  if (!v1::MotionModel_IsValid(h.motion_model())) {
    return Invalid("hybrid.motion_model", absl::StrCat("unknown value ", h.motion_model()));
  }
  if (h.has_angle_bins() && (h.angle_bins() < 8 || h.angle_bins() > 1440)) {
    return Invalid("hybrid.angle_bins", absl::StrCat("must be 8 to 1440, got ", h.angle_bins()));
  }
  SITENAV_RETURN_IF_ERROR(CheckOptional(h.has_reverse_penalty(), h.reverse_penalty(), 1, false, "hybrid.reverse_penalty"));
  SITENAV_RETURN_IF_ERROR(CheckOptional(h.has_non_straight_penalty(), h.non_straight_penalty(), 1, false,
                                        "hybrid.non_straight_penalty"));
  SITENAV_RETURN_IF_ERROR(CheckOptional(r.has_goal_tolerance_m(), r.goal_tolerance_m(), 0, false, "goal_tolerance_m"));
  SITENAV_RETURN_IF_ERROR(CheckOptional(r.has_goal_yaw_tolerance_rad(), r.goal_yaw_tolerance_rad(), 0, false,
                                        "goal_yaw_tolerance_rad"));
  return CheckOptional(r.has_timeout_s(), r.timeout_s(), 0, true, "timeout_s");
}

absl::Status CheckTrajectoryRequest(const v1::OptimizeTrajectoryRequest& r, const CostMap& ground) {
  SITENAV_RETURN_IF_ERROR(ValidatePoint(r.start(), "start"));
  SITENAV_RETURN_IF_ERROR(ValidatePoint(r.goal(), "goal"));
  for (int i = 0; i < r.keypoints_size(); ++i) {
    SITENAV_RETURN_IF_ERROR(ValidatePoint(r.keypoints(i).position(), absl::StrCat("keypoints[", i, "].position")));
  }
  if (!v1::LocomotionMode_IsValid(r.start_mode())) {
    return Invalid("start_mode", absl::StrCat("unknown value ", r.start_mode()));
  }
  const v1::ScalarGrid& tops = r.obstacle_top_height_m();
  if (tops.values_size() > 0) {
    const v1::GridGeometry& g = tops.geometry();
    const GridFrame& f = ground.frame();
    if (static_cast<int>(g.width_cells()) != f.width || static_cast<int>(g.height_cells()) != f.height ||
        std::abs(g.resolution_m() - f.resolution_m) > 1e-9 || std::abs(g.top_left().x_m() - f.top_left.x()) > 1e-9 ||
        std::abs(g.top_left().y_m() - f.top_left.y()) > 1e-9) {
      return Invalid("obstacle_top_height_m.geometry", "must equal grid.geometry");
    }
    if (static_cast<size_t>(tops.values_size()) != f.cell_count()) {
      return Invalid("obstacle_top_height_m.values",
                     absl::StrCat(tops.values_size(), " values for ", f.width, "x", f.height, " cells"));
    }
    for (int i = 0; i < tops.values_size(); ++i) {
      if (std::isinf(tops.values(i))) {
        return Invalid(absl::StrCat("obstacle_top_height_m.values[", i, "]"), "must be finite or NaN");
      }
    }
  }
  const v1::TrajectoryCostWeights& w = r.weights();
  for (const auto& [has, value, name] :
       {std::tuple<bool, double, const char*>{w.has_smoothness(), w.smoothness(), "weights.smoothness"},
        {w.has_collision(), w.collision(), "weights.collision"},
        {w.has_feasibility(), w.feasibility(), "weights.feasibility"},
        {w.has_curvature(), w.curvature(), "weights.curvature"},
        {w.has_clearance_threshold_m(), w.clearance_threshold_m(), "weights.clearance_threshold_m"},
        {r.has_air_clearance_m(), r.air_clearance_m(), "air_clearance_m"},
        {true, r.energy().land_power_w(), "energy.land_power_w"},
        {true, r.energy().air_power_w(), "energy.air_power_w"},
        {true, r.energy().mode_switch_energy_j(), "energy.mode_switch_energy_j"}}) {
    SITENAV_RETURN_IF_ERROR(CheckOptional(has, value, 0, false, name));
  }
  SITENAV_RETURN_IF_ERROR(CheckOptional(w.has_max_speed_mps(), w.max_speed_mps(), 0, true, "weights.max_speed_mps"));
  SITENAV_RETURN_IF_ERROR(CheckOptional(w.has_max_accel_mps2(), w.max_accel_mps2(), 0, true, "weights.max_accel_mps2"));
  if (w.has_degree() && (w.degree() < 3 || w.degree() > 5)) {
    return Invalid("weights.degree", absl::StrCat("must be 3 to 5, got ", w.degree()));
  }
  return CheckOptional(r.has_timeout_s(), r.timeout_s(), 0, true, "timeout_s");
}

}  // namespace

CallControl ControlOf(const grpc::ServerContext* context) {
  CallControl control;
  if (context == nullptr) return control;
  control.is_cancelled = [context] { return context->IsCancelled(); };
  const auto deadline = context->deadline();
  if (deadline != std::chrono::system_clock::time_point::max()) control.deadline = absl::FromChrono(deadline);
  return control;
}

absl::StatusOr<CostMap> CostMapFromProto(const v1::OccupancyGrid& grid, std::string_view field) {
  const std::string f(field);
  const v1::GridGeometry& g = grid.geometry();
  if (!std::isfinite(g.resolution_m()) || g.resolution_m() <= 0) {
    return Invalid(f + ".geometry.resolution_m", absl::StrCat("must be a positive number of metres, got ", g.resolution_m()));
  }
  if (g.width_cells() == 0 || g.height_cells() == 0) {
    return Invalid(f + ".geometry", absl::StrCat("the grid is empty (", g.width_cells(), "x", g.height_cells(), " cells)"));
  }
  const uint64_t cells = static_cast<uint64_t>(g.width_cells()) * g.height_cells();
  if (cells > kMaxGridCells) {
    return Invalid(f + ".geometry", absl::StrCat(cells, " cells is more than ", kMaxGridCells));
  }
  if (!std::isfinite(g.top_left().x_m()) || !std::isfinite(g.top_left().y_m())) {
    return Invalid(f + ".geometry.top_left", "must be finite");
  }
  if (grid.costs().size() != cells) {
    return Invalid(f + ".costs", absl::StrCat(grid.costs().size(), " bytes for ", g.width_cells(), "x",
                                              g.height_cells(), " cells"));
  }
  GridFrame frame;
  frame.top_left = FromProto(g.top_left());
  frame.resolution_m = g.resolution_m();
  frame.width = static_cast<int>(g.width_cells());
  frame.height = static_cast<int>(g.height_cells());
  return CostMap(frame, std::vector<uint8_t>(grid.costs().begin(), grid.costs().end()));
}

void ToProto(const CostMap& costs, v1::OccupancyGrid* out) {
  v1::GridGeometry* g = out->mutable_geometry();
  sitenav::ToProto(costs.frame().top_left, g->mutable_top_left());
  g->set_resolution_m(costs.resolution_m());
  g->set_width_cells(costs.width());
  g->set_height_cells(costs.height());
  out->set_costs(std::string(costs.costs().begin(), costs.costs().end()));
}

v1::PathPlanReason ToProto(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSucceeded: return v1::PATH_PLAN_REASON_SUCCEEDED;
    case PlanStatus::kStartOutsideMap: return v1::PATH_PLAN_REASON_START_OUTSIDE_MAP;
    case PlanStatus::kGoalOutsideMap: return v1::PATH_PLAN_REASON_GOAL_OUTSIDE_MAP;
    case PlanStatus::kStartOccupied: return v1::PATH_PLAN_REASON_START_OCCUPIED;
    case PlanStatus::kGoalOccupied: return v1::PATH_PLAN_REASON_GOAL_OCCUPIED;
    case PlanStatus::kNoValidPath: return v1::PATH_PLAN_REASON_NO_VALID_PATH;
    case PlanStatus::kTimeout: return v1::PATH_PLAN_REASON_TIMEOUT;
    case PlanStatus::kCancelled: return v1::PATH_PLAN_REASON_CANCELLED;
  }
  return v1::PATH_PLAN_REASON_UNSPECIFIED;
}

grpc::Status PlanGridPath(const v1::PlanGridPathRequest& request, v1::PlanGridPathResponse* response,
                          const CallControl& control) {
  absl::Status valid = CheckPlanRequest(request);
  absl::StatusOr<CostMap> costs = valid.ok() ? PlanningCosts(request.grid(), request.inflation(), "inflation") : valid;
  if (!costs.ok()) return ToGrpcStatus(costs.status());
  const SearchControl search = Budget(request.has_timeout_s(), request.timeout_s(), 1.0, control);
  const Pose2 start{request.start().x_m(), request.start().y_m(), request.start().yaw_rad()};
  const Pose2 goal{request.goal().x_m(), request.goal().y_m(), request.goal().yaw_rad()};
  const double tolerance = request.has_goal_tolerance_m() ? request.goal_tolerance_m() : -1.0;
  GridPath path;
  if (request.planner() == v1::GRID_PLANNER_HYBRID_ASTAR) {
    const v1::HybridAStarParams& h = request.hybrid();
    HybridAStarOptions options;
    if (h.has_min_turning_radius_m()) options.min_turning_radius_m = h.min_turning_radius_m();
    options.allow_reverse = h.motion_model() == v1::MOTION_MODEL_REEDS_SHEPP;
    if (h.has_angle_bins()) options.angle_bins = static_cast<int>(h.angle_bins());
    if (h.has_reverse_penalty()) options.reverse_penalty = h.reverse_penalty();
    if (h.has_non_straight_penalty()) options.non_straight_penalty = h.non_straight_penalty();
    options.allow_unknown = request.allow_unknown();
    options.goal_tolerance_m = tolerance;
    if (request.has_goal_yaw_tolerance_rad()) options.goal_yaw_tolerance_rad = request.goal_yaw_tolerance_rad();
    path = PlanHybridAStar(*costs, start, goal, options, search);
  } else {
    GridSearchOptions options;
    options.allow_unknown = request.allow_unknown();
    options.goal_tolerance_m = tolerance;
    path = PlanGridAStar(*costs, start, goal, options, search);
  }
  if (request.smooth() && path.poses.size() > 2) {
    SmootherOptions smoother;
    smoother.allow_unknown = request.allow_unknown();
    path.poses = SmoothPath(*costs, path.poses, smoother);
    path.length_m = PathLengthM(path.poses);
  }
  response->Clear();
  response->set_reason(ToProto(path.status));
  for (const Pose2& pose : path.poses) {
    v1::Pose2* out = response->add_poses();
    out->set_x_m(pose.x);
    out->set_y_m(pose.y);
    out->set_yaw_rad(pose.yaw);
  }
  response->set_is_partial(path.is_partial);
  response->set_length_m(path.length_m);
  response->set_cost(path.cost);
  response->set_planning_time_s(path.planning_time_s);
  response->set_expanded_nodes(path.expanded_nodes);
  response->set_message(path.message);
  return grpc::Status::OK;
}

grpc::Status OptimizeTrajectory(const v1::OptimizeTrajectoryRequest& request, v1::OptimizeTrajectoryResponse* response,
                                const CallControl& control) {
  absl::StatusOr<CostMap> ground = PlanningCosts(request.grid(), request.inflation(), "inflation");
  if (!ground.ok()) return ToGrpcStatus(ground.status());
  if (absl::Status valid = CheckTrajectoryRequest(request, *ground); !valid.ok()) return ToGrpcStatus(valid);
  const v1::TrajectoryCostWeights& w = request.weights();
  TrajectoryOptions options;
  if (w.has_smoothness()) options.smoothness_weight = w.smoothness();
  if (w.has_collision()) options.collision_weight = w.collision();
  if (w.has_feasibility()) options.feasibility_weight = w.feasibility();
  if (w.has_curvature()) options.curvature_weight = w.curvature();
  if (w.has_clearance_threshold_m()) options.clearance_threshold_m = w.clearance_threshold_m();
  if (w.has_max_speed_mps()) options.max_speed_mps = w.max_speed_mps();
  if (w.has_max_accel_mps2()) options.max_accel_mps2 = w.max_accel_mps2();
  if (w.has_degree()) options.degree = static_cast<int>(w.degree());
  options.robot_radius_m = request.inflation().inscribed_radius_m();
  if (request.has_air_clearance_m()) options.air_clearance_m = request.air_clearance_m();
  const v1::EnergyModel& energy = request.energy();
  options.land_power_w = energy.land_power_w();
  options.air_power_w = energy.air_power_w();
  options.mode_switch_energy_j = energy.mode_switch_energy_j();
  if (energy.land_power_w() > 0 && energy.air_power_w() > 0) {
    options.air_cost_ratio = energy.air_power_w() / energy.land_power_w();
  }
  TrajectoryProblem problem;
  problem.ground = &*ground;
  problem.obstacle_top_m.assign(request.obstacle_top_height_m().values().begin(),
                                request.obstacle_top_height_m().values().end());
  problem.floor_z_m = request.grid().floor_z_m();
  problem.band_top_m = request.grid().band().max_height_m();
  problem.start = FromProto(request.start());
  problem.goal = FromProto(request.goal());
  problem.start_in_air = request.start_mode() == v1::LOCOMOTION_MODE_AIR;
  for (const v1::TrajectoryKeypoint& k : request.keypoints()) {
    problem.keypoints.push_back({FromProto(k.position()), k.mode() == v1::LOCOMOTION_MODE_AIR,
                                 k.mode() == v1::LOCOMOTION_MODE_LAND});
  }
  const LandAirTrajectory t =
      OptimizeLandAirTrajectory(problem, options, Budget(request.has_timeout_s(), request.timeout_s(), 0.5, control));

  response->Clear();
  response->set_outcome(ToProto(t.status));
  v1::Trajectory* out = response->mutable_trajectory();
  for (const TrajectoryPiece& piece : t.segments) {
    v1::TrajectorySegment* seg = out->add_segments();
    seg->set_mode(ToProto(piece.mode));
    seg->set_degree(piece.degree);
    for (const Eigen::Vector3d& p : piece.control_points) sitenav::ToProto(p, seg->add_control_points());
    seg->set_knot_interval_s(piece.knot_interval_s);
    for (const TrajectoryPoint& s : piece.samples) {
      v1::TrajectorySample* sample = seg->add_samples();
      sample->set_time_s(s.time_s);
      sitenav::ToProto(s.position, sample->mutable_position());
      sample->set_altitude_m(s.altitude_m);
      sample->set_speed_mps(s.speed_mps);
    }
    seg->set_length_m(piece.length_m);
  }
  out->set_length_m(t.length_m);
  out->set_land_length_m(t.land_length_m);
  out->set_air_length_m(t.air_length_m);
  out->set_duration_s(t.duration_s);
  out->set_max_altitude_m(t.max_altitude_m);
  out->set_predicted_energy_j(t.predicted_energy_j);
  v1::TrajectoryCosts* costs = response->mutable_costs();
  costs->set_total(t.costs.total);
  costs->set_smoothness(t.costs.smoothness);
  costs->set_collision(t.costs.collision);
  costs->set_feasibility(t.costs.feasibility);
  costs->set_curvature(t.costs.curvature);
  response->set_planning_time_s(t.planning_time_s);
  response->set_message(t.message);
  return grpc::Status::OK;
}

}  // namespace sitenav::planner
