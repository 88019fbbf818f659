#include "services/orchestrator/land_air_policy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "grpcpp/client_context.h"

namespace sitenav::orchestrator {
namespace {

// Replanning period on land, in steps (seed 002 replans as the map grows).
constexpr uint32_t kPlanEverySteps = 4;
// Map cell edge; coarse enough for a fast planner call, fine enough for a curtain.
constexpr double kMapResolutionM = 0.1;
// The planning grid covers robot and goal with this margin.
constexpr double kCropMarginM = 3.0;
// Height band of the planning grid above the floor: from above floor noise to the flight ceiling (under
// a 2.7 m room ceiling, above a 2 m curtain and the 0.3 m air clearance).
constexpr double kBandMinM = 0.1;
constexpr double kFlightCeilingM = 2.5;
constexpr unsigned char kUnknownCost = 255;  // Nav2 costmap value (types.proto OccupancyGrid)
// Depth beyond this is inserted as free rays only.
constexpr double kMaxRangeM = 5.0;
// Take off this close to where the trajectory first rises above z_h; land this close to where it ends.
constexpr double kTakeOffWithinM = 1.0;
constexpr double kLandWithinM = 0.4;
constexpr uint32_t kMaxFlightSteps = 80;
// In the air a waypoint this close counts as passed.
constexpr double kWaypointReachedM = 0.3;
// After this many flights blocked in the air the robot keeps to the ground path (a map that only grows
// on land would send it up into the same wall again).
constexpr uint32_t kMaxBlockedFlights = 2;
constexpr double kDefaultCriticalAltitudeM = 0.3;  // trigger.proto OittConfig default z_h
constexpr uint32_t kDefaultFrameCount = 3;         // trigger.proto OittConfig default |O_seq|
// The ground-truth verdict: a soft object counts as the obstacle when an air sample passes within this of
// its bounds (the planner climbs a little ahead of what it flies over), and its bounds are cleared with
// this margin (a map cell, so that the voxels at its faces go too).
constexpr double kSoftUnderAirM = 0.3;
constexpr double kClearMarginM = kMapResolutionM;

double Planar(const v1::Point3& a, const v1::Point3& b) { return std::hypot(a.x_m() - b.x_m(), a.y_m() - b.y_m()); }

// Calls visit(index) for each cell of `g` (row 0 at the largest y) whose centre lies within `margin_m` of
// `box` in plan.
template <typename Visit>
void ForCellsIn(const v1::GridGeometry& g, const v1::Box3& box, double margin_m, Visit visit) {
  if (g.resolution_m() <= 0) return;
  const double r = g.resolution_m();
  // The cells whose centres (index + 0.5) * r lie in [lo, hi] metres from the grid's edge, clipped to it.
  const auto first = [&](double lo) { return std::max<long>(0, static_cast<long>(std::ceil(lo / r - 0.5))); };
  const auto last = [&](double hi, uint32_t cells) {
    return std::min<long>(static_cast<long>(cells) - 1, static_cast<long>(std::floor(hi / r - 0.5)));
  };
  const long col0 = first(box.min().x_m() - margin_m - g.top_left().x_m());
  const long col1 = last(box.max().x_m() + margin_m - g.top_left().x_m(), g.width_cells());
  const long row0 = first(g.top_left().y_m() - box.max().y_m() - margin_m);
  const long row1 = last(g.top_left().y_m() - box.min().y_m() + margin_m, g.height_cells());
  for (long row = row0; row <= row1; ++row) {
    for (long col = col0; col <= col1; ++col) visit(static_cast<size_t>(row) * g.width_cells() + static_cast<size_t>(col));
  }
}

}  // namespace

LandAirPolicy::LandAirPolicy(const v1::AgentSpec& agent, TraversabilitySource source)
    : source_(source),
      land_(agent.expert()),
      frame_count_(std::max<uint32_t>(1, agent.trigger().oitt().has_frame_count() ? agent.trigger().oitt().frame_count()
                                                                                  : kDefaultFrameCount)) {}

LandAirPolicy::~LandAirPolicy() {
  if (trigger_open_) {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::DeleteTriggerSessionRequest request;
    request.set_session_id(session_);
    request.set_allow_missing(true);
    v1::DeleteTriggerSessionResponse response;
    // An outage leaves the session to the service's own limits; the episode's result stands.
    (void)services_.trigger->DeleteTriggerSession(&context, request, &response);
  }
  if (map_open_) {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::DeleteMapSessionRequest request;
    request.set_session_id(session_);
    request.set_allow_missing(true);
    v1::DeleteMapSessionResponse response;
    (void)services_.mapping->DeleteMapSession(&context, request, &response);
  }
}

absl::Status LandAirPolicy::Start(EpisodeContext& episode) {
  services_ = episode.services();
  session_ = episode.episode_id();
  if (!services_.planner || !services_.mapping) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                          "agent.kind: the land-air agents need the planner and mapping services");
  }
  if (source_ == TraversabilitySource::kVlm && !services_.trigger) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                          "agent.kind: the VLM land-air agent needs the trigger service");
  }
  for (const v1::CameraSpec& camera : episode.profile().cameras()) {
    const auto& has = camera.modalities();
    if (!camera.recording_only() && std::find(has.begin(), has.end(), v1::MODALITY_DEPTH) != has.end()) {
      camera_name_ = camera.name();
      break;
    }
  }
  if (camera_name_.empty()) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                          absl::StrCat("robot profile ", episode.profile().name(), ": no navigation depth camera"));
  }
  observe_.add_camera_names(camera_name_);
  observe_.add_modalities(v1::MODALITY_DEPTH);
  if (source_ == TraversabilitySource::kGroundTruth) {
    SITENAV_RETURN_IF_ERROR(ReadSoftObstacles(episode));
  } else {
    // The VLM's frames.
    observe_.add_modalities(v1::MODALITY_RGB);
    observe_.set_rgb_encoding(v1::IMAGE_ENCODING_JPEG);
    v1::CreateTriggerSessionRequest request;
    request.set_session_id(session_);
    v1::TriggerConfig* config = request.mutable_config();
    *config = episode.agent().trigger();
    *config->mutable_energy() = episode.profile().energy();
    config->set_initial_mode(v1::LOCOMOTION_MODE_LAND);
    v1::CreateTriggerSessionResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("trigger", "CreateTriggerSession", *services_.trigger,
                                         &v1::TriggerService::StubInterface::CreateTriggerSession, request,
                                         &response, services_.call_timeout));
    trigger_open_ = true;
  }
  {
    v1::CreateMapSessionRequest request;
    request.set_session_id(session_);
    request.mutable_config()->set_resolution_m(kMapResolutionM);
    v1::CreateMapSessionResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("mapping", "CreateMapSession", *services_.mapping,
                                         &v1::MappingService::StubInterface::CreateMapSession, request, &response,
                                         services_.call_timeout));
    map_open_ = true;
  }
  v1::RenderRequest request;
  request.set_session_id(session_);
  *request.mutable_observation() = observe_;
  v1::RenderResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("sim", "Render", *services_.sim, &v1::SimService::StubInterface::Render, request,
                                       &response, services_.call_timeout));
  KeepFrame(response.observation());
  if (latest_) SITENAV_RETURN_IF_ERROR(Integrate(episode, *latest_));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<v1::Action>> LandAirPolicy::Next(EpisodeContext& episode) {
  SITENAV_ASSIGN_OR_RETURN(const v1::Action action, Decide(episode));
  const bool trigger = source_ == TraversabilitySource::kVlm;
  if (action == v1::ACTION_STOP && trigger) SITENAV_RETURN_IF_ERROR(RecordTriggerCounters(episode));
  const double before_m = episode.state().path_length_m();
  SITENAV_ASSIGN_OR_RETURN(const v1::StepResponse response, episode.Step({action}, &observe_));
  KeepFrame(response.observation());
  if (latest_ && episode.state().mode() == v1::LOCOMOTION_MODE_LAND) SITENAV_RETURN_IF_ERROR(Integrate(episode, *latest_));
  if (trigger) SITENAV_RETURN_IF_ERROR(Report(episode, episode.state().path_length_m() - before_m));
  return std::vector<v1::Action>{};
}

absl::StatusOr<v1::Action> LandAirPolicy::Decide(EpisodeContext& episode) {
  const v1::RobotState& state = episode.state();
  const v1::Point3 ground = Ground(episode);
  if (state.mode() == v1::LOCOMOTION_MODE_AIR) return Fly(episode);
  landing_asked_ = false;
  flight_steps_ = 0;
  air_recovery_ = CollisionRecovery();
  if (take_off_at_) {
    // A fly verdict: keep to the ground path until the obstacle, then take off.
    if (Planar(ground, *take_off_at_) < kTakeOffWithinM ||
        (flight_end_ && Planar(ground, *flight_end_) < Planar(*take_off_at_, *flight_end_))) {
      take_off_at_.reset();
      return v1::ACTION_TAKE_OFF;
    }
  } else if (flight_end_) {
    // Landed: replan from here at once.
    flight_end_.reset();
    flight_path_.clear();
    planned_once_ = false;
  }
  if (!take_off_at_ && !flight_end_ && frames_seen_ >= frame_count_ &&
      (!planned_once_ || state.step_count() - last_plan_step_ >= kPlanEverySteps)) {
    SITENAV_RETURN_IF_ERROR(PlanAndEvaluate(episode));
    if (take_off_at_ && Planar(ground, *take_off_at_) < kTakeOffWithinM) {
      take_off_at_.reset();
      return v1::ACTION_TAKE_OFF;
    }
  }
  SITENAV_ASSIGN_OR_RETURN(const std::vector<v1::Action> actions, land_.Next(episode));
  return actions.empty() ? v1::ACTION_STOP : actions.front();
}

v1::Action LandAirPolicy::Fly(EpisodeContext& episode) {
  const v1::RobotState& state = episode.state();
  const v1::Point3 ground = Ground(episode);
  const bool refused = landing_asked_;  // the last action was LAND and the robot is still in the air
  landing_asked_ = false;
  // The waypoints up to the one nearest the robot are behind it.
  if (!flight_path_.empty()) {
    auto nearest = std::min_element(flight_path_.begin(), flight_path_.end(), [&](const v1::Point3& a, const v1::Point3& b) {
      return Planar(ground, a) < Planar(ground, b);
    });
    flight_path_.erase(flight_path_.begin(), nearest);
    while (flight_path_.size() > 1 && Planar(ground, flight_path_.front()) < kWaypointReachedM) flight_path_.pop_front();
  }
  const Eigen::Vector3d forward = FromProto(state.pose().orientation()) * Eigen::Vector3d::UnitX();
  const double yaw = std::atan2(forward.y(), forward.x());
  double bearing = 0.0;  // of the next waypoint, relative to the heading
  if (!flight_path_.empty()) {
    const v1::Point3& next = flight_path_.front();
    bearing = std::remainder(std::atan2(next.y_m() - ground.y_m(), next.x_m() - ground.x_m()) - yaw, 2 * M_PI);
  }
  const Eigen::Vector3d position = FromProto(ground);
  const uint32_t collisions = state.collision_count();
  const int attempts_before = air_recovery_.attempts();
  const double step_m = episode.profile().action_space().forward_step_m() > 0 ? episode.profile().action_space().forward_step_m() : 0.25;
  std::optional<DiscreteAction> recovering = air_recovery_.Override(position, collisions, bearing, step_m);
  const bool blocked = air_recovery_.attempts() > attempts_before;
  if (blocked && air_recovery_.attempts() == 1) ++blocked_flights_;
  const bool arrived = flight_path_.empty() || Planar(ground, flight_path_.back()) < kLandWithinM;
  // Land at the end of the flight, when it takes too long, or when blocked (the map below is replanned
  // from the ground); a refused landing (over an obstacle) flies on, with the recovery when blocked, and
  // asks again on the next step.
  if (!refused && (arrived || blocked || ++flight_steps_ > kMaxFlightSteps)) {
    air_recovery_.Took(DiscreteAction::kStop, position, collisions);
    landing_asked_ = true;
    return v1::ACTION_LAND;
  }
  DiscreteAction action = DiscreteAction::kMoveForward;
  const double half_turn = 0.5 * episode.profile().action_space().turn_angle_rad();
  if (recovering) {
    action = *recovering;
  } else if (bearing > half_turn) {
    action = DiscreteAction::kTurnLeft;
  } else if (bearing < -half_turn) {
    action = DiscreteAction::kTurnRight;
  }
  air_recovery_.Took(action, position, collisions);
  switch (action) {
    case DiscreteAction::kTurnLeft:
      return v1::ACTION_TURN_LEFT;
    case DiscreteAction::kTurnRight:
      return v1::ACTION_TURN_RIGHT;
    default:
      return v1::ACTION_MOVE_FORWARD;
  }
}

absl::Status LandAirPolicy::PlanAndEvaluate(EpisodeContext& episode) {
  planned_once_ = true;
  last_plan_step_ = episode.state().step_count();
  SITENAV_ASSIGN_OR_RETURN(std::optional<v1::Trajectory> candidate, Optimize(episode));
  if (!candidate) return absl::OkStatus();
  Verdict verdict;
  if (source_ == TraversabilitySource::kGroundTruth) {
    verdict = JudgeFromGroundTruth(episode, *candidate);
  } else {
    SITENAV_ASSIGN_OR_RETURN(verdict, AskTrigger(episode, *candidate));
  }
  if (verdict.clear) {
    // Traversable: clear the obstacle from the map (seed 002 eq. 4) and replan on land.
    v1::ApplyTraversabilityRequest apply;
    apply.set_session_id(session_);
    *apply.mutable_update() = *verdict.clear;
    v1::ApplyTraversabilityResponse applied;
    SITENAV_RETURN_IF_ERROR(episode.Call("mapping", "ApplyTraversability", *services_.mapping,
                                         &v1::MappingService::StubInterface::ApplyTraversability, apply, &applied,
                                         services_.call_timeout));
    SITENAV_RETURN_IF_ERROR(Optimize(episode).status());
    resumed_ = true;
    return absl::OkStatus();
  }
  if (!verdict.event || blocked_flights_ >= kMaxBlockedFlights) return absl::OkStatus();
  // Fly: from the first sample above z_h to the first one back below it, along the samples between.
  const double z_h = CriticalAltitude(episode);
  flight_path_.clear();
  uint32_t index = 0;
  for (const v1::TrajectorySegment& segment : candidate->segments()) {
    for (const v1::TrajectorySample& sample : segment.samples()) {
      if (index++ < verdict.first_event_sample) continue;
      flight_path_.push_back(sample.position());
      if (!take_off_at_) {
        take_off_at_ = sample.position();
      } else if (sample.altitude_m() <= z_h) {
        flight_end_ = sample.position();
        return absl::OkStatus();
      }
    }
  }
  if (!flight_path_.empty()) flight_end_ = flight_path_.back();  // it flies to the goal
  return absl::OkStatus();
}

absl::StatusOr<LandAirPolicy::Verdict> LandAirPolicy::AskTrigger(EpisodeContext& episode,
                                                                  const v1::Trajectory& candidate) {
  v1::EvaluateTrajectoryRequest request;
  request.set_session_id(session_);
  *request.mutable_candidate() = candidate;
  for (const v1::Image& frame : frames_) *request.add_recent_frames() = frame;
  *request.mutable_camera_position() = latest_->camera_pose().position();
  request.set_episode_time_s(EpisodeTime(episode));
  request.set_step_index(episode.state().step_count());
  *request.mutable_latest_frame() = *latest_;
  request.mutable_latest_frame()->clear_rgb();
  v1::EvaluateTrajectoryResponse response;
  // The trigger waits for the VLM while the robot stands braked.
  SITENAV_RETURN_IF_ERROR(episode.Call("trigger", "EvaluateTrajectory", *services_.trigger,
                                       &v1::TriggerService::StubInterface::EvaluateTrajectory, request, &response,
                                       services_.vlm_timeout));
  braked_s_ += response.braked_time_s();
  if (response.event() || response.has_vlm_call()) {
    v1::TriggerDecisionRecord* record = episode.pending_step()->mutable_trigger();
    record->set_event(response.event());
    record->set_source(response.source());
    record->set_decided_mode(response.decided_mode());
    *record->mutable_assessment() = response.assessment();
    record->set_braked_time_s(response.braked_time_s());
    if (response.has_vlm_call()) *episode.pending_step()->mutable_vlm_call() = response.vlm_call();
    *episode.pending_step()->mutable_rationale() = response.assessment().reason();
  }
  Verdict verdict;
  if (response.replan_required() && response.has_map_update()) {
    verdict.clear = response.map_update();
  } else if (response.event() && response.decided_mode() == v1::LOCOMOTION_MODE_AIR) {
    verdict.event = true;
    verdict.first_event_sample = response.first_event_sample();
  }
  return verdict;
}

LandAirPolicy::Verdict LandAirPolicy::JudgeFromGroundTruth(EpisodeContext& episode, const v1::Trajectory& candidate) {
  const double z_h = CriticalAltitude(episode);
  Verdict verdict;
  // The OITT event (seed 002): the first sample above z_h; the air stretch runs until one is back below.
  std::vector<Eigen::Vector2d> air;
  uint32_t index = 0;
  bool landed = false;
  for (const v1::TrajectorySegment& segment : candidate.segments()) {
    for (const v1::TrajectorySample& sample : segment.samples()) {
      if (sample.altitude_m() > z_h) {
        if (!verdict.event) verdict.first_event_sample = index;
        verdict.event = true;
        air.emplace_back(sample.position().x_m(), sample.position().y_m());
      } else if (verdict.event) {
        landed = true;
        break;
      }
      ++index;
    }
    if (landed) break;
  }
  if (!verdict.event) return verdict;
  v1::TriggerDecisionRecord* record = episode.pending_step()->mutable_trigger();
  record->set_event(true);
  record->set_source(v1::MODE_DECISION_SOURCE_GROUND_TRUTH);
  // The soft object the air stretch passes over, if any.
  for (auto it = soft_.begin(); it != soft_.end(); ++it) {
    const v1::Box3& b = it->bounds();
    const bool under = std::any_of(air.begin(), air.end(), [&](const Eigen::Vector2d& p) {
      return p.x() >= b.min().x_m() - kSoftUnderAirM && p.x() <= b.max().x_m() + kSoftUnderAirM &&
             p.y() >= b.min().y_m() - kSoftUnderAirM && p.y() <= b.max().y_m() + kSoftUnderAirM;
    });
    if (!under) continue;
    v1::TraversabilityUpdate update;
    update.set_update_id(absl::StrCat("soft-", it->instance_id()));
    const Eigen::Vector3d lo = FromProto(b.min()) - Eigen::Vector3d::Constant(kClearMarginM);
    const Eigen::Vector3d hi = FromProto(b.max()) + Eigen::Vector3d::Constant(kClearMarginM);
    ToProto(lo, update.mutable_region()->mutable_min());
    ToProto(hi, update.mutable_region()->mutable_max());
    // The clearance ball is centred on the object (not on the camera, which the expert does not need) and
    // just holds its box, so that the box alone bounds what is cleared.
    ToProto(0.5 * (lo + hi), update.mutable_camera_position());
    update.set_d_clear_m(std::min(10.0, 0.5 * (hi - lo).norm() + kClearMarginM));
    verdict.clear = std::move(update);
    record->set_decided_mode(v1::LOCOMOTION_MODE_LAND);
    record->mutable_assessment()->set_traversable(true);
    record->mutable_assessment()->set_mode(v1::LOCOMOTION_MODE_LAND);
    record->mutable_assessment()->set_reason(
        absl::StrCat("ground truth: ", it->category(), " (instance ", it->instance_id(), ") is soft"));
    *episode.pending_step()->mutable_rationale() = record->assessment().reason();
    soft_.erase(it);  // cleared for good
    return verdict;
  }
  record->set_decided_mode(v1::LOCOMOTION_MODE_AIR);
  record->mutable_assessment()->set_mode(v1::LOCOMOTION_MODE_AIR);
  record->mutable_assessment()->set_reason("ground truth: no soft object under the air stretch");
  *episode.pending_step()->mutable_rationale() = record->assessment().reason();
  return verdict;
}

absl::Status LandAirPolicy::ReadSoftObstacles(EpisodeContext& episode) {
  v1::ListObjectInstancesRequest request;
  request.set_session_id(session_);
  v1::ListObjectInstancesResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("sim", "ListObjectInstances", *services_.sim,
                                       &v1::SimService::StubInterface::ListObjectInstances, request, &response,
                                       services_.call_timeout));
  for (const v1::ObjectInstance& instance : response.instances()) {
    if (!instance.soft() || !instance.has_bounds()) continue;
    soft_.push_back(instance);
    soft_bounds_.push_back(instance.bounds());
  }
  return absl::OkStatus();
}

double LandAirPolicy::CriticalAltitude(const EpisodeContext& episode) const {
  const v1::OittConfig& oitt = episode.agent().trigger().oitt();
  return oitt.has_critical_altitude_m() ? oitt.critical_altitude_m() : kDefaultCriticalAltitudeM;
}

absl::StatusOr<std::optional<v1::Trajectory>> LandAirPolicy::Optimize(EpisodeContext& episode) {
  const v1::Point3 start = Ground(episode);
  uint32_t nearest = 0;
  SITENAV_RETURN_IF_ERROR(episode.GeodesicDistance(start, &nearest).status());
  const v1::Point3& goal = episode.goals()[std::min<size_t>(nearest, episode.goals().size() - 1)];
  v1::GetOccupancyGridResponse grid;
  {
    v1::GetOccupancyGridRequest request;
    request.set_session_id(session_);
    request.mutable_region()->set_floor_z_m(start.z_m());
    v1::Box3* crop = request.mutable_region()->mutable_crop();
    crop->mutable_min()->set_x_m(std::min(start.x_m(), goal.x_m()) - kCropMarginM);
    crop->mutable_min()->set_y_m(std::min(start.y_m(), goal.y_m()) - kCropMarginM);
    crop->mutable_max()->set_x_m(std::max(start.x_m(), goal.x_m()) + kCropMarginM);
    crop->mutable_max()->set_y_m(std::max(start.y_m(), goal.y_m()) + kCropMarginM);
    // Up to the flight ceiling, so that obstacle tops tell what can be flown over.
    request.mutable_band()->set_min_height_m(kBandMinM);
    request.mutable_band()->set_max_height_m(kFlightCeilingM);
    request.set_include_obstacle_top_height(true);
    SITENAV_RETURN_IF_ERROR(episode.Call("mapping", "GetOccupancyGrid", *services_.mapping,
                                         &v1::MappingService::StubInterface::GetOccupancyGrid, request, &grid,
                                         services_.call_timeout));
  }
  // Unknown space is planned through as free (it is mapped before the robot gets there).
  for (char& cost : *grid.mutable_grid()->mutable_costs()) {
    if (static_cast<unsigned char>(cost) == kUnknownCost) cost = 0;
  }
  // The privileged expert knows it pushes through soft objects: they are no obstacle to its planner, so
  // the trajectory stays on land through them.
  std::string& costs = *grid.mutable_grid()->mutable_costs();
  v1::ScalarGrid& tops = *grid.mutable_obstacle_top_height_m();
  for (const v1::Box3& box : soft_bounds_) {
    ForCellsIn(grid.grid().geometry(), box, kClearMarginM, [&](size_t i) {
      if (i < costs.size()) costs[i] = 0;
    });
    ForCellsIn(tops.geometry(), box, kClearMarginM, [&](size_t i) {
      if (i < static_cast<size_t>(tops.values_size())) tops.set_values(static_cast<int>(i), std::numeric_limits<float>::quiet_NaN());
    });
  }
  v1::OptimizeTrajectoryRequest request;
  *request.mutable_grid() = grid.grid();
  *request.mutable_obstacle_top_height_m() = grid.obstacle_top_height_m();
  *request.mutable_start() = start;
  *request.mutable_goal() = goal;
  request.set_start_mode(v1::LOCOMOTION_MODE_LAND);
  request.mutable_inflation()->set_inscribed_radius_m(episode.profile().body_radius_m());
  *request.mutable_energy() = episode.profile().energy();
  v1::OptimizeTrajectoryResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("planner", "OptimizeTrajectory", *services_.planner,
                                       &v1::PlannerService::StubInterface::OptimizeTrajectory, request, &response,
                                       services_.call_timeout));
  const bool usable = response.outcome() == v1::TRAJECTORY_OUTCOME_SUCCEEDED || response.outcome() == v1::TRAJECTORY_OUTCOME_TIMEOUT;
  if (!usable || response.trajectory().segments().empty()) return std::optional<v1::Trajectory>();
  return std::optional<v1::Trajectory>(std::move(*response.mutable_trajectory()));
}

absl::Status LandAirPolicy::Integrate(EpisodeContext& episode, const v1::CameraFrame& frame) {
  v1::IntegrateDepthRequest request;
  request.set_session_id(session_);
  *request.mutable_frame() = frame;
  request.mutable_frame()->clear_rgb();
  request.mutable_filter()->set_max_range_m(kMaxRangeM);
  request.set_floor_z_m(Ground(episode).z_m());
  request.set_episode_time_s(EpisodeTime(episode));
  v1::IntegrateDepthResponse response;
  return episode.Call("mapping", "IntegrateDepth", *services_.mapping, &v1::MappingService::StubInterface::IntegrateDepth,
                      request, &response, services_.call_timeout);
}

absl::Status LandAirPolicy::Report(EpisodeContext& episode, double distance_m) {
  v1::ReportProgressRequest request;
  request.set_session_id(session_);
  request.set_step_index(episode.state().step_count());
  request.set_episode_time_s(EpisodeTime(episode));
  request.set_mode(episode.state().mode());
  request.set_distance_m(std::max(0.0, distance_m));
  request.set_resumed_driving(resumed_);
  *request.mutable_pose() = episode.state().pose();
  for (v1::Image& frame : unreported_frames_) *request.add_frames() = std::move(frame);
  unreported_frames_.clear();
  v1::ReportProgressResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("trigger", "ReportProgress", *services_.trigger,
                                       &v1::TriggerService::StubInterface::ReportProgress, request, &response,
                                       services_.call_timeout));
  resumed_ = false;
  return absl::OkStatus();
}

absl::Status LandAirPolicy::RecordTriggerCounters(EpisodeContext& episode) {
  v1::GetTriggerSessionRequest request;
  request.set_session_id(session_);
  v1::GetTriggerSessionResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("trigger", "GetTriggerSession", *services_.trigger,
                                       &v1::TriggerService::StubInterface::GetTriggerSession, request, &response,
                                       services_.call_timeout));
  const v1::TriggerCounters& counters = response.session().counters();
  v1::EpisodeMetrics* metrics = episode.result()->mutable_metrics();
  metrics->set_vlm_calls(static_cast<uint32_t>(counters.vlm_calls()));
  metrics->set_vlm_fallbacks(static_cast<uint32_t>(counters.vlm_fallbacks()));
  metrics->set_vlm_latency_s(counters.vlm_latency_s());
  return absl::OkStatus();
}

void LandAirPolicy::KeepFrame(const v1::Observation& observation) {
  for (const v1::CameraFrame& frame : observation.frames()) {
    if (frame.camera_name() != camera_name_) continue;
    // The VLM verdict needs |O_seq| colour frames; the ground-truth one plans on the same steps.
    if (frame.has_rgb() || source_ == TraversabilitySource::kGroundTruth) ++frames_seen_;
    if (frame.has_rgb()) {
      frames_.push_back(frame.rgb());
      while (frames_.size() > frame_count_) frames_.pop_front();
      unreported_frames_.push_back(frame.rgb());
    }
    latest_ = frame;
  }
}

double LandAirPolicy::EpisodeTime(const EpisodeContext& episode) const {
  // The trigger's clock includes the time stood braked for verdicts.
  return episode.state().sim_time_s() + braked_s_;
}

v1::Point3 LandAirPolicy::Ground(const EpisodeContext& episode) const {
  v1::Point3 p = episode.state().pose().position();
  p.set_z_m(p.z_m() - episode.state().altitude_m());
  return p;
}

}  // namespace sitenav::orchestrator
