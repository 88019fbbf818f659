#include "services/orchestrator/episode_runner.h"

#include <cmath>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/episode_metrics.h"
#include "services/orchestrator/expert_agent.h"

namespace sitenav::orchestrator {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The robot profile a task runs with when the episode names none (ARCHITECTURE.md parameters).
std::string DefaultProfile(v1::TaskKind task) {
  switch (task) {
    case v1::TASK_KIND_INSPECTION_ROUTE:
      return "quadruped";
    case v1::TASK_KIND_INTERACTIVE_OBJECT_NAV:
      return "mobile_manipulator";
    case v1::TASK_KIND_LAND_AIR_POINT_GOAL:
      return "land_air";
    default:
      return "objectnav_agent";
  }
}

v1::EpisodeErrorReason ReasonFor(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::UNAVAILABLE:
      return v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE;
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return v1::EPISODE_ERROR_REASON_DOWNSTREAM_DEADLINE;
    default:
      return v1::EPISODE_ERROR_REASON_DOWNSTREAM_ERROR;
  }
}

v1::Action ToProto(DiscreteAction action) {
  switch (action) {
    case DiscreteAction::kMoveForward:
      return v1::ACTION_MOVE_FORWARD;
    case DiscreteAction::kTurnLeft:
      return v1::ACTION_TURN_LEFT;
    case DiscreteAction::kTurnRight:
      return v1::ACTION_TURN_RIGHT;
    case DiscreteAction::kStop:
      return v1::ACTION_STOP;
  }
  return v1::ACTION_STOP;
}

double YawOf(const v1::Pose3& pose) {
  const Eigen::Matrix3d r = FromProto(pose.orientation()).toRotationMatrix();
  return std::atan2(r(1, 0), r(0, 0));
}

}  // namespace

class EpisodeRunner::Impl {
 public:
  Impl(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
       v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled)
      : services_(std::move(services)),
        id_(std::move(episode_id)),
        spec_(std::move(spec)),
        agent_(std::move(agent)),
        options_(std::move(options)),
        sink_(std::move(sink)),
        cancelled_(cancelled) {}

  v1::EpisodeState Run(v1::EpisodeResult* result) {
    result_ = result;
    start_ = absl::Now();
    deadline_ = start_ + absl::Seconds(options_.has_timeout_s() ? options_.timeout_s() : 3600.0);
    const v1::EpisodeState state = RunStages();
    if (session_open_) CloseSession();
    FillMetrics();
    return state;
  }

 private:
  // Fails the episode with `reason` (no service involved).
  v1::EpisodeState Fail(v1::EpisodeErrorReason reason, std::string message) {
    v1::EpisodeError* error = result_->mutable_error();
    error->set_reason(reason);
    error->set_message(std::move(message));
    return v1::EPISODE_STATE_FAILED;
  }

  // Records a failed call of `service` (`what` says which call) as the episode's error.
  v1::EpisodeState FailCall(const std::string& service, const std::string& what, const grpc::Status& status) {
    v1::EpisodeError* error = result_->mutable_error();
    error->set_reason(status.error_code() == grpc::StatusCode::INVALID_ARGUMENT ||
                              status.error_code() == grpc::StatusCode::NOT_FOUND
                          ? v1::EPISODE_ERROR_REASON_INVALID_EPISODE
                          : ReasonFor(status.error_code()));
    error->set_service(service);
    error->set_grpc_code(static_cast<int32_t>(status.error_code()));
    error->set_message(absl::StrCat(service, " ", what, ": ", status.error_message()));
    return v1::EPISODE_STATE_FAILED;
  }

  // A client context with the call deadline, never past the episode's wall-time limit.
  void Prepare(grpc::ClientContext& context, absl::Duration timeout) const {
    SetDeadline(context, std::min(timeout, std::max(absl::Milliseconds(1), deadline_ - absl::Now())));
  }

  v1::EpisodeState RunStages() {
    if (spec_.building_id().empty() && spec_.scene_id().empty()) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec: building_id or scene_id is required");
    }
    if (agent_.kind() != v1::AGENT_KIND_EXPERT) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                  absl::StrCat("agent.kind: ", v1::AgentKind_Name(agent_.kind()), " does not run here yet"));
    }
    if (spec_.task() == v1::TASK_KIND_INSPECTION_ROUTE) {
      if (const auto state = ResolvePlaces(); state != v1::EPISODE_STATE_UNSPECIFIED) return state;
    }
    if (const auto state = OpenSession(); state != v1::EPISODE_STATE_UNSPECIFIED) return state;
    if (const auto state = PlaceRobot(); state != v1::EPISODE_STATE_UNSPECIFIED) return state;
    if (const auto state = ChooseGoals(); state != v1::EPISODE_STATE_UNSPECIFIED) return state;
    return ControlLoop();
  }

  // Inspection: start and target codes (from the spec or the planner's parse of the instruction), and
  // the building's spaces for their centres.
  v1::EpisodeState ResolvePlaces() {
    start_code_ = spec_.start_code();
    target_code_ = spec_.target_code();
    if ((start_code_.empty() || target_code_.empty()) && !spec_.instruction().empty()) {
      grpc::ClientContext context;
      Prepare(context, services_.call_timeout);
      v1::ParseInstructionRequest request;
      request.set_building_id(spec_.building_id());
      request.set_instruction(spec_.instruction());
      request.set_default_start_code(start_code_);
      v1::ParseInstructionResponse response;
      const grpc::Status status = services_.planner->ParseInstruction(&context, request, &response);
      if (!status.ok()) return FailCall("planner", "ParseInstruction", status);
      if (response.outcome() != v1::PARSE_OUTCOME_RESOLVED) {
        result_->set_failure_mode(v1::FAILURE_MODE_NO_ROUTE);
        result_->mutable_route_plan()->set_selection_reason(absl::StrCat("instruction: ", response.message()));
        return v1::EPISODE_STATE_COMPLETED;
      }
      if (start_code_.empty()) start_code_ = response.start().place().code();
      if (target_code_.empty()) target_code_ = response.target().place().code();
    }
    if (target_code_.empty()) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec: an inspection needs target_code or an instruction");
    }
    if (spec_.building_id().empty()) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.building_id: an inspection needs a building");
    }
    grpc::ClientContext context;
    Prepare(context, services_.call_timeout);
    v1::GetBuildingRequest request;
    request.set_building_id(spec_.building_id());
    request.set_view(v1::RESOURCE_VIEW_FULL);
    v1::GetBuildingResponse response;
    const grpc::Status status = services_.bim->GetBuilding(&context, request, &response);
    if (!status.ok()) return FailCall("bim", "GetBuilding", status);
    for (const v1::Space& space : response.building().spaces()) {
      if (space.place().code() == start_code_) start_centre_ = space.centre();
      if (space.place().code() == target_code_) target_centre_ = space.centre();
    }
    if (!start_code_.empty() && !start_centre_) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, absl::StrCat("start code ", start_code_, " is no space of the building"));
    }
    if (!target_centre_) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, absl::StrCat("target code ", target_code_, " is no space of the building"));
    }
    v1::RoutePlan* plan = result_->mutable_route_plan();
    plan->set_start_code(start_code_);
    plan->set_target_code(target_code_);
    return v1::EPISODE_STATE_UNSPECIFIED;
  }

  v1::EpisodeState OpenSession() {
    grpc::ClientContext context;
    Prepare(context, services_.session_timeout);
    v1::CreateSimSessionRequest request;
    request.set_session_id(id_);
    if (!spec_.building_id().empty()) {
      request.mutable_world()->set_building_id(spec_.building_id());
    } else {
      request.mutable_world()->set_world_id(spec_.scene_id());
    }
    request.set_robot_profile_name(spec_.robot_profile().empty() ? DefaultProfile(spec_.task()) : spec_.robot_profile());
    request.set_seed(spec_.seed());
    *request.mutable_clutter() = spec_.clutter();
    *request.mutable_placements() = spec_.placements();
    v1::CreateSimSessionResponse response;
    const grpc::Status status = services_.sim->CreateSimSession(&context, request, &response);
    if (!status.ok()) return FailCall("sim", "CreateSimSession", status);
    session_open_ = true;
    profile_ = response.session().profile();
    max_steps_ = spec_.has_max_steps() ? spec_.max_steps() : profile_.default_max_steps();
    if (max_steps_ == 0) max_steps_ = 500;
    success_distance_m_ = spec_.has_success_distance_m() ? spec_.success_distance_m()
                                                         : profile_.default_success_distance_m();
    if (!(success_distance_m_ > 0)) success_distance_m_ = 1.0;
    return v1::EPISODE_STATE_UNSPECIFIED;
  }

  v1::EpisodeState PlaceRobot() {
    v1::PlaceRobotRequest request;
    request.set_session_id(id_);
    v1::Pose3* pose = request.mutable_pose();
    if (spec_.has_start_position()) {
      *pose->mutable_position() = spec_.start_position();
    } else if (start_centre_) {
      *pose->mutable_position() = *start_centre_;
    } else {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.start_position: required without a start_code");
    }
    if (spec_.has_start_rotation()) {
      *pose->mutable_orientation() = spec_.start_rotation();
    } else {
      pose->mutable_orientation()->set_w(1.0);
    }
    request.set_snap_to_navmesh(true);
    request.set_reset_world(true);
    grpc::ClientContext context;
    Prepare(context, services_.call_timeout);
    v1::PlaceRobotResponse response;
    const grpc::Status status = services_.sim->PlaceRobot(&context, request, &response);
    if (!status.ok()) return FailCall("sim", "PlaceRobot", status);
    state_ = response.state();
    return v1::EPISODE_STATE_UNSPECIFIED;
  }

  // Goals: the spec's, the target space's navigable point nearest its centre (inspection), or the
  // instances of the category (object search, snapped to the navmesh).
  v1::EpisodeState ChooseGoals() {
    for (const v1::EpisodeGoal& goal : spec_.goals()) goals_.push_back(goal.position());
    std::vector<v1::Point3> candidates;
    if (goals_.empty() && target_centre_) candidates.push_back(*target_centre_);
    if (goals_.empty() && !spec_.object_category().empty()) {
      grpc::ClientContext context;
      Prepare(context, services_.call_timeout);
      v1::ListObjectInstancesRequest request;
      request.set_session_id(id_);
      request.add_categories(spec_.object_category());
      v1::ListObjectInstancesResponse response;
      const grpc::Status status = services_.sim->ListObjectInstances(&context, request, &response);
      if (!status.ok()) return FailCall("sim", "ListObjectInstances", status);
      for (const v1::ObjectInstance& instance : response.instances()) candidates.push_back(instance.position());
    }
    if (!candidates.empty()) {
      grpc::ClientContext context;
      Prepare(context, services_.call_timeout);
      v1::SnapToNavmeshRequest request;
      request.set_session_id(id_);
      for (const v1::Point3& p : candidates) *request.add_points() = p;
      request.set_max_distance_m(3.0);
      v1::SnapToNavmeshResponse response;
      const grpc::Status status = services_.sim->SnapToNavmesh(&context, request, &response);
      if (!status.ok()) return FailCall("sim", "SnapToNavmesh", status);
      for (const v1::SnappedPoint& p : response.points()) {
        if (p.found()) goals_.push_back(p.point());
      }
    }
    if (goals_.empty() && !target_code_.empty()) {
      // A space whose centre is far from its floor's navigable part (an L-shaped room): any point of it.
      grpc::ClientContext context;
      Prepare(context, services_.call_timeout);
      v1::SampleNavigablePointsRequest request;
      request.set_session_id(id_);
      request.set_count(1);
      request.set_seed(spec_.seed());
      request.add_space_codes(target_code_);
      v1::SampleNavigablePointsResponse response;
      const grpc::Status status = services_.sim->SampleNavigablePoints(&context, request, &response);
      if (!status.ok()) return FailCall("sim", "SampleNavigablePoints", status);
      for (const v1::SnappedPoint& p : response.points()) goals_.push_back(p.point());
    }
    if (goals_.empty()) return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.goals: no navigable goal");
    double l = 0;
    if (const auto state = Distance(state_.pose().position(), &l, nullptr); state != v1::EPISODE_STATE_UNSPECIFIED) {
      return state;
    }
    if (!std::isfinite(l)) {
      return Fail(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.goals: no goal is reachable from the start");
    }
    geodesic_m_ = spec_.info().geodesic_distance_m() > 0 ? spec_.info().geodesic_distance_m() : l;
    trajectory_.push_back({FromProto(state_.pose().position()), l});
    return v1::EPISODE_STATE_UNSPECIFIED;
  }

  // Geodesic distance from `from` to the nearest goal (infinity when none is reachable).
  v1::EpisodeState Distance(const v1::Point3& from, double* distance_m, uint32_t* nearest) {
    grpc::ClientContext context;
    Prepare(context, services_.call_timeout);
    v1::GetGeodesicDistanceRequest request;
    request.set_session_id(id_);
    *request.mutable_start() = from;
    for (const v1::Point3& g : goals_) *request.add_goals() = g;
    v1::GetGeodesicDistanceResponse response;
    const grpc::Status status = services_.sim->GetGeodesicDistance(&context, request, &response);
    if (!status.ok()) return FailCall("sim", "GetGeodesicDistance", status);
    *distance_m = response.reachable() ? response.distance_m() : kInf;
    if (nearest) *nearest = response.nearest_goal_index();
    return v1::EPISODE_STATE_UNSPECIFIED;
  }

  // The expert's next action: STOP inside the goal radius, else the PD rule along the shortest path.
  v1::EpisodeState ExpertNext(double distance_m, uint32_t nearest, v1::Action* action) {
    // Stop with a margin inside the success distance, as habitat's shortest-path follower does.
    if (distance_m < 0.8 * success_distance_m_) {
      *action = v1::ACTION_STOP;
      return v1::EPISODE_STATE_UNSPECIFIED;
    }
    grpc::ClientContext context;
    Prepare(context, services_.call_timeout);
    v1::GetShortestPathRequest request;
    request.set_session_id(id_);
    *request.mutable_start() = state_.pose().position();
    *request.mutable_end() = goals_[std::min<size_t>(nearest, goals_.size() - 1)];
    v1::GetShortestPathResponse response;
    const grpc::Status status = services_.sim->GetShortestPath(&context, request, &response);
    if (!status.ok()) return FailCall("sim", "GetShortestPath", status);
    std::vector<Eigen::Vector3d> path;
    for (const v1::Point3& p : response.path().points()) path.push_back(FromProto(p));
    ExpertParams params;
    const v1::ExpertConfig& config = agent_.expert();
    if (config.has_yaw_rate_gain_per_s()) params.yaw_rate_gain_per_s = config.yaw_rate_gain_per_s();
    if (config.has_yaw_rate_threshold_rad_per_s()) {
      params.yaw_rate_threshold_rad_per_s = config.yaw_rate_threshold_rad_per_s();
    }
    if (config.has_lookahead_points()) params.lookahead_points = static_cast<int>(config.lookahead_points());
    params.point_spacing_m = profile_.action_space().forward_step_m() > 0 ? profile_.action_space().forward_step_m() : 0.25;
    *action = response.reachable() ? ToProto(ExpertAction(path, FromProto(state_.pose().position()),
                                                          YawOf(state_.pose()), params))
                                   : v1::ACTION_STOP;
    return v1::EPISODE_STATE_UNSPECIFIED;
  }

  v1::EpisodeState ControlLoop() {
    for (uint32_t step = 0; step < max_steps_; ++step) {
      if (cancelled_ != nullptr && cancelled_->load()) return v1::EPISODE_STATE_CANCELLED;
      if (absl::Now() >= deadline_) {
        return Fail(v1::EPISODE_ERROR_REASON_TIMEOUT, absl::StrCat("options.timeout_s: the episode ran out of wall time after ", step, " steps"));
      }
      double distance_m = trajectory_.back().distance_to_goal_m;
      uint32_t nearest = 0;
      if (const auto state = Distance(state_.pose().position(), &distance_m, &nearest); state != v1::EPISODE_STATE_UNSPECIFIED) {
        return state;
      }
      v1::Action action = v1::ACTION_STOP;
      if (const auto state = ExpertNext(distance_m, nearest, &action); state != v1::EPISODE_STATE_UNSPECIFIED) {
        return state;
      }
      v1::StepRequest request;
      request.set_session_id(id_);
      request.add_actions(action);
      request.set_expected_step_count(state_.step_count());
      v1::StepResponse response;
      grpc::ClientContext context;
      Prepare(context, services_.call_timeout);
      const grpc::Status status = services_.sim->Step(&context, request, &response);
      if (!status.ok()) return FailCall("sim", "Step", status);
      state_ = response.state();
      double after_m = distance_m;
      if (const auto state = Distance(state_.pose().position(), &after_m, nullptr); state != v1::EPISODE_STATE_UNSPECIFIED) {
        return state;
      }
      trajectory_.push_back({FromProto(state_.pose().position()), after_m});
      EmitStep(step, response, after_m);
      if (action == v1::ACTION_STOP) {
        stop_called_ = true;
        break;
      }
    }
    return v1::EPISODE_STATE_COMPLETED;
  }

  void EmitStep(uint32_t index, const v1::StepResponse& response, double distance_m) {
    if (!sink_) return;
    v1::EpisodeEvent event;
    event.set_episode_id(id_);
    event.set_time_unix_s(absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch()));
    v1::EpisodeStep* step = event.mutable_step();
    step->set_step_index(index);
    step->set_sim_time_s(response.state().sim_time_s());
    *step->mutable_pose() = response.state().pose();
    step->set_mode(response.state().mode());
    for (const v1::ActionResult& r : response.results()) {
      step->add_actions(r.action());
      if (r.collided()) step->set_collided(true);
    }
    step->set_distance_to_goal_m(distance_m);
    step->set_energy_j(response.state().energy().total_energy_j());
    sink_(std::move(event));
  }

  void CloseSession() {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::DeleteSimSessionRequest request;
    request.set_session_id(id_);
    request.set_allow_missing(true);
    v1::DeleteSimSessionResponse response;
    // An outage here leaves the session to the simulator's own limits; the result stands.
    (void)services_.sim->DeleteSimSession(&context, request, &response);
    session_open_ = false;
  }

  void FillMetrics() {
    EpisodeOutcome outcome;
    outcome.trajectory = trajectory_;
    outcome.stop_called = stop_called_;
    outcome.geodesic_distance_m = geodesic_m_;
    outcome.success_distance_m = success_distance_m_;
    for (const v1::Point3& p : spec_.reference_path().points()) outcome.reference_path.push_back(FromProto(p));
    const NavigationMetrics m = ComputeNavigationMetrics(outcome);
    v1::EpisodeMetrics* out = result_->mutable_metrics();
    out->set_success(m.success);
    out->set_spl(m.spl);
    out->set_soft_spl(m.soft_spl);
    out->set_distance_to_goal_m(m.distance_to_goal_m);
    out->set_oracle_success(m.oracle_success);
    out->set_path_length_m(m.path_length_m);
    out->set_geodesic_distance_m(m.geodesic_distance_m);
    out->set_ndtw(m.ndtw);
    out->set_sdtw(m.sdtw);
    out->set_stop_called(m.stop_called);
    out->set_steps(state_.step_count());
    out->set_collisions(state_.collision_count());
    out->set_object_interactions(state_.object_interactions());
    out->set_sim_time_s(state_.sim_time_s());
    out->set_wall_time_s(absl::ToDoubleSeconds(absl::Now() - start_));
    *out->mutable_energy() = state_.energy();
    if (trajectory_.empty() || result_->has_error()) return;
    if (!m.success && result_->failure_mode() == v1::FAILURE_MODE_UNSPECIFIED) {
      result_->set_failure_mode(m.stop_called ? v1::FAILURE_MODE_STOPPED_OUTSIDE_GOAL
                                              : v1::FAILURE_MODE_STEP_BUDGET_EXHAUSTED);
    }
  }

  const Downstream services_;
  const std::string id_;
  const v1::EpisodeSpec spec_;
  const v1::AgentSpec agent_;
  const v1::RunOptions options_;
  const EventSink sink_;
  const std::atomic<bool>* const cancelled_;

  v1::EpisodeResult* result_ = nullptr;
  absl::Time start_;
  absl::Time deadline_;
  std::string start_code_, target_code_;
  std::optional<v1::Point3> start_centre_, target_centre_;
  bool session_open_ = false;
  v1::RobotProfile profile_;
  uint32_t max_steps_ = 500;
  double success_distance_m_ = 1.0;
  v1::RobotState state_;
  std::vector<v1::Point3> goals_;
  double geodesic_m_ = 0.0;
  std::vector<TrajectorySample> trajectory_;
  bool stop_called_ = false;
};

EpisodeRunner::EpisodeRunner(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
                             v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled)
    : impl_(std::make_unique<Impl>(std::move(services), std::move(episode_id), std::move(spec), std::move(agent),
                                   std::move(options), std::move(sink), cancelled)) {}

EpisodeRunner::~EpisodeRunner() = default;

v1::EpisodeResult EpisodeRunner::Run() {
  v1::EpisodeResult result;
  outcome_ = impl_->Run(&result);
  return result;
}

}  // namespace sitenav::orchestrator
