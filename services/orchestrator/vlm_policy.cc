#include "services/orchestrator/vlm_policy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/route_stage.h"

namespace sitenav::orchestrator {
namespace {

// Seed 000 section 3.1.2: m = 20 frames, L = 2 actions per call, omega = 10 memory entries.
constexpr uint32_t kDefaultFrames = 20;
constexpr uint32_t kDefaultActionsPerCall = 2;
constexpr uint32_t kDefaultMemory = 10;
// A route point counts as passed within this horizontal distance and storey height difference; the
// sub-task's own radius given to the VLM is smaller, so it never reports done at a point to be passed.
// The point before a door is passed nearer, so that the robot walks through the opening's middle.
constexpr double kPassBeforeDoorM = 0.3;
constexpr double kPassHeightM = 0.6;
constexpr double kSubtaskRadiusM = 0.4;
// Stair points lie this far before a flight's first step and beyond its last one.
constexpr double kStairApproachM = 0.4;
// The first flight is lined up with from this much farther out.
constexpr double kStairLineUpM = 1.0;
// Door points lie this far before and beyond the opening, on its centre line.
constexpr double kDoorApproachM = 1.0;
// Answers without actions in a row that end the episode.
constexpr int kMaxEmptyAnswers = 3;

double YawOf(const v1::Pose3& pose) {
  const Eigen::Matrix3d r = FromProto(pose.orientation()).toRotationMatrix();
  return std::atan2(r(1, 0), r(0, 0));
}

v1::Point3 Point(double x, double y, double z) {
  v1::Point3 p;
  p.set_x_m(x);
  p.set_y_m(y);
  p.set_z_m(z);
  return p;
}

// The two ends of a flight on the footprint's middle line along its walking axis, just outside its
// first and last steps, at its bottom and top heights (which end is the foot is decided by the caller).
std::pair<Eigen::Vector2d, Eigen::Vector2d> FlightEnds(const v1::StairFlight& flight) {
  Eigen::Vector2d u(std::cos(flight.up_yaw_rad()), std::sin(flight.up_yaw_rad()));
  Eigen::Vector2d n(-u.y(), u.x());
  double s0, s1, t0, t1;
  auto extents = [&] {
    s0 = t0 = std::numeric_limits<double>::infinity();
    s1 = t1 = -s0;
    for (const v1::Point2& v : flight.footprint().vertices()) {
      const Eigen::Vector2d p = FromProto(v);
      s0 = std::min(s0, p.dot(u));
      s1 = std::max(s1, p.dot(u));
      t0 = std::min(t0, p.dot(n));
      t1 = std::max(t1, p.dot(n));
    }
  };
  extents();
  // A flight is longer than wide: its walking axis is the footprint's long one, whatever yaw the file gives.
  if (t1 - t0 > s1 - s0) {
    std::swap(u, n);
    extents();
  }
  return {(s0 - kStairApproachM) * u + 0.5 * (t0 + t1) * n, (s1 + kStairApproachM) * u + 0.5 * (t0 + t1) * n};
}

// The stair points of a stair leg in walking order (foot and head of each flight), entered from
// `from`; empty when no stair of the building joins the two spaces. A flight's foot is its end nearer
// to where the walk comes from (the previous flight's head), so a flight's recorded direction does not
// matter.
std::vector<VlmPolicy::RoutePoint> StairPoints(const v1::RouteLeg& leg, const v1::Building& building,
                                               const v1::Point3& from) {
  std::vector<VlmPolicy::RoutePoint> points;
  for (const v1::Stair& stair : building.stairs()) {
    const auto& codes = stair.space_codes();
    if (std::find(codes.begin(), codes.end(), leg.from_code()) == codes.end() ||
        std::find(codes.begin(), codes.end(), leg.to_code()) == codes.end()) {
      continue;
    }
    std::vector<const v1::StairFlight*> flights;
    for (const v1::StairFlight& flight : stair.flights()) {
      if (flight.top_z_m() - flight.bottom_z_m() >= 0.1 && flight.footprint().vertices_size() >= 3) {
        flights.push_back(&flight);  // landings have no rise
      }
    }
    std::sort(flights.begin(), flights.end(),
              [](const v1::StairFlight* a, const v1::StairFlight* b) { return a->bottom_z_m() < b->bottom_z_m(); });
    const bool down = leg.floor_delta() < 0;
    if (down) std::reverse(flights.begin(), flights.end());
    Eigen::Vector2d at(from.x_m(), from.y_m());
    for (const v1::StairFlight* flight : flights) {
      auto [a, b] = FlightEnds(*flight);
      if ((b - at).norm() < (a - at).norm()) std::swap(a, b);
      const double z_in = down ? flight->top_z_m() : flight->bottom_z_m();
      const double z_out = down ? flight->bottom_z_m() : flight->top_z_m();
      if (points.empty()) {
        // Line up with the first flight from farther out, so that the walk does not reach its foot from the side.
        const Eigen::Vector2d out = a + kStairLineUpM * (a - b).normalized();
        points.push_back({Point(out.x(), out.y(), z_in)});
      }
      points.push_back({Point(a.x(), a.y(), z_in)});
      points.push_back({Point(b.x(), b.y(), z_out)});
      at = b;
    }
    return points;
  }
  return points;
}

// The points before, in and beyond a door on the line through its centre along the host wall's normal,
// ordered from `from` toward `to`; the opening alone when the building does not know the door.
std::vector<VlmPolicy::RoutePoint> DoorPoints(const std::string& code, const v1::Building& building,
                                              const v1::Point3& via, const v1::Point3& from, const v1::Point3& to) {
  for (const v1::Door& door : building.doors()) {
    if (door.place().code() != code) continue;
    Eigen::Vector2d n(std::cos(door.normal_yaw_rad()), std::sin(door.normal_yaw_rad()));
    if (n.dot(Eigen::Vector2d(to.x_m() - from.x_m(), to.y_m() - from.y_m())) < 0) n = -n;
    const v1::Point3& c = door.position();
    return {{Point(c.x_m() - kDoorApproachM * n.x(), c.y_m() - kDoorApproachM * n.y(), c.z_m()), kPassBeforeDoorM},
            {c},
            {Point(c.x_m() + kDoorApproachM * n.x(), c.y_m() + kDoorApproachM * n.y(), c.z_m())}};
  }
  return {{via}};
}

bool IsStairLeg(const v1::RouteLeg& leg) { return leg.access() == v1::ACCESS_TYPE_STAIR || leg.floor_delta() != 0; }

// Route points per sub-task (see the header): the route polyline centre, via, centre ... with stair legs
// replaced by their stair points (and the staircase centres they stand for dropped), split at each
// sub-task's goal code; the episode's goal ends the last sub-task.
std::vector<std::vector<VlmPolicy::RoutePoint>> SubtaskPoints(const v1::RoutePlan& plan, const v1::Building& building,
                                                              const v1::Point3& goal) {
  const size_t count = static_cast<size_t>(plan.subtasks_size());
  std::vector<std::vector<VlmPolicy::RoutePoint>> out(count);
  const v1::Route* route = plan.candidates_size() > static_cast<int>(plan.chosen_index())
                               ? &plan.candidates(static_cast<int>(plan.chosen_index()))
                               : nullptr;
  const bool polyline = route != nullptr && route->legs_size() + 1 == route->node_codes_size() &&
                        route->waypoints().points_size() == 1 + 2 * route->legs_size();
  if (polyline) {
    // Tags: node k is 2k, leg i (its door) is 2i + 1.
    std::map<std::string, int> tag;
    std::vector<std::pair<int, VlmPolicy::RoutePoint>> tagged;
    std::vector<bool> stair_node(route->node_codes_size(), false);
    std::vector<std::vector<VlmPolicy::RoutePoint>> leg_points(route->legs_size());
    for (int i = 0; i < route->legs_size(); ++i) {
      const v1::RouteLeg& leg = route->legs(i);
      // The walk enters the staircase through the previous leg's door, a better hint of the first
      // flight's foot than the staircase's centre (which lies between the flights of a half-turn stair).
      if (IsStairLeg(leg)) leg_points[i] = StairPoints(leg, building, route->waypoints().points(i > 0 ? 2 * i - 1 : 0));
      if (!leg_points[i].empty()) stair_node[i] = stair_node[i + 1] = true;
      if (leg_points[i].empty()) {
        const auto& p = route->waypoints().points();
        leg_points[i] = leg.door_code().empty() ? std::vector<VlmPolicy::RoutePoint>{{p[2 * i + 1]}}
                                                : DoorPoints(leg.door_code(), building, p[2 * i + 1], p[2 * i], p[2 * i + 2]);
      }
      if (!leg.door_code().empty()) tag[leg.door_code()] = 2 * i + 1;
    }
    for (int k = 0; k < route->node_codes_size(); ++k) {
      tag[route->node_codes(k)] = 2 * k;
      if (k > 0) {
        for (const VlmPolicy::RoutePoint& p : leg_points[k - 1]) tagged.emplace_back(2 * k - 1, p);
      }
      if (!stair_node[k]) tagged.emplace_back(2 * k, VlmPolicy::RoutePoint{route->waypoints().points(2 * k)});
    }
    int previous_end = 0;
    for (size_t j = 0; j < count; ++j) {
      const v1::SubTask& s = plan.subtasks(static_cast<int>(j));
      auto it = tag.find(s.goal_code());
      if (it == tag.end() && s.node_codes_size() > 0) it = tag.find(s.node_codes(s.node_codes_size() - 1));
      const int end = it == tag.end() ? previous_end : it->second;
      for (const auto& [t, p] : tagged) {
        if (t > previous_end && t <= end) out[j].push_back(p);
      }
      previous_end = std::max(previous_end, end);
    }
  }
  for (size_t j = 0; j < count; ++j) {
    if (out[j].empty() && plan.subtasks(static_cast<int>(j)).has_goal_point()) {
      out[j].push_back({plan.subtasks(static_cast<int>(j)).goal_point()});
    }
  }
  if (count > 0) out.back().push_back({goal});
  // A sub-task without any point keeps the previous one's end (the VLM only has to say it is done).
  for (size_t j = 0; j < count; ++j) {
    if (out[j].empty()) out[j].push_back(j > 0 ? out[j - 1].back() : VlmPolicy::RoutePoint{goal});
  }
  return out;
}

bool NavigationAction(v1::Action a) {
  return a == v1::ACTION_MOVE_FORWARD || a == v1::ACTION_TURN_LEFT || a == v1::ACTION_TURN_RIGHT ||
         a == v1::ACTION_STOP;
}

}  // namespace

VlmPolicy::VlmPolicy(const v1::VlmAgentConfig& config)
    : config_(config),
      frame_count_(std::max<uint32_t>(1, config.has_video_frames() ? config.video_frames() : kDefaultFrames)),
      actions_per_call_(std::max<uint32_t>(1, config.has_actions_per_call() ? config.actions_per_call()
                                                                             : kDefaultActionsPerCall)),
      memory_capacity_(config.has_memory_capacity() ? config.memory_capacity() : kDefaultMemory) {}

VlmPolicy::~VlmPolicy() {
  if (!trigger_ || trigger_session_.empty()) return;
  grpc::ClientContext context;
  SetDeadline(context, trigger_timeout_);
  v1::DeleteTriggerSessionRequest request;
  request.set_session_id(trigger_session_);
  request.set_allow_missing(true);
  v1::DeleteTriggerSessionResponse response;
  // An outage leaves the session to the trigger service's own limits; the episode's result stands.
  (void)trigger_->DeleteTriggerSession(&context, request, &response);
}

absl::Status VlmPolicy::Start(EpisodeContext& episode) {
  if (!episode.services().vlm) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "agent.kind: the vlm agent needs the VLM proxy");
  }
  SITENAV_RETURN_IF_ERROR(PlanInspectionRoute(episode));
  if (episode.no_route()) return absl::OkStatus();
  points_ = SubtaskPoints(*episode.route_plan(), episode.building(), episode.goals().front());
  // The first navigation camera feeds the agent; recording-only cameras never do.
  for (const v1::CameraSpec& camera : episode.profile().cameras()) {
    if (!camera.recording_only()) {
      camera_ = camera;
      break;
    }
  }
  if (camera_.name().empty()) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                          absl::StrCat("robot profile ", episode.profile().name(), ": no navigation camera"));
  }
  observe_.add_camera_names(camera_.name());
  for (v1::Modality m : {v1::MODALITY_RGB, v1::MODALITY_DEPTH, v1::MODALITY_SEMANTIC}) {
    const auto& has = camera_.modalities();
    if (has.empty() || std::find(has.begin(), has.end(), m) != has.end()) observe_.add_modalities(m);
  }
  SITENAV_RETURN_IF_ERROR(OpenTrigger(episode));
  v1::RenderRequest request;
  request.set_session_id(episode.episode_id());
  *request.mutable_observation() = observe_;
  v1::RenderResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("sim", "Render", *episode.services().sim, &v1::SimService::StubInterface::Render,
                                       request, &response, episode.services().call_timeout));
  KeepFrame(response.observation());
  return absl::OkStatus();
}

absl::Status VlmPolicy::OpenTrigger(EpisodeContext& episode) {
  if (!episode.services().trigger) return absl::OkStatus();
  v1::CreateTriggerSessionRequest request;
  request.set_session_id(episode.episode_id());
  *request.mutable_config() = episode.agent().trigger();
  *request.mutable_config()->mutable_query_policy() = config_.query_policy();
  v1::CreateTriggerSessionResponse response;
  SITENAV_RETURN_IF_ERROR(episode.Call("trigger", "CreateTriggerSession", *episode.services().trigger,
                                       &v1::TriggerService::StubInterface::CreateTriggerSession, request, &response,
                                       episode.services().call_timeout));
  trigger_ = episode.services().trigger;
  trigger_session_ = episode.episode_id();
  trigger_timeout_ = episode.services().call_timeout;
  return absl::OkStatus();
}

void VlmPolicy::KeepFrame(const v1::Observation& observation) {
  for (const v1::CameraFrame& frame : observation.frames()) {
    if (frame.camera_name() != camera_.name()) continue;
    if (frame.has_rgb()) {
      frames_.push_back(frame.rgb());
      while (frames_.size() > frame_count_) frames_.pop_front();
    }
    latest_ = frame;
    latest_.clear_rgb();  // the structured context needs depth and semantics only
  }
}

v1::Point3 VlmPolicy::LocalGoal(const EpisodeContext& episode) {
  const std::vector<RoutePoint>& points = points_[subtask_];
  const v1::Point3& here = episode.state().pose().position();
  while (point_ + 1 < points.size()) {
    const v1::Point3& p = points[point_].at;
    if (std::hypot(p.x_m() - here.x_m(), p.y_m() - here.y_m()) > points[point_].pass_m ||
        std::abs(p.z_m() - here.z_m()) > kPassHeightM) {
      break;
    }
    ++point_;
  }
  return points[std::min(point_, points.size() - 1)].at;
}

absl::StatusOr<v1::VlmQueryCause> VlmPolicy::QueryCause(EpisodeContext& episode, double local_goal_m) {
  if (trigger_) {
    v1::ShouldQueryVlmRequest request;
    request.set_session_id(trigger_session_);
    request.set_step_index(episode.steps_done());
    request.set_subtask_started(subtask_started_);
    request.set_queued_actions(static_cast<uint32_t>(queued_.size()));
    request.set_collided(collided_);
    request.set_distance_to_local_goal_m(local_goal_m);
    v1::ShouldQueryVlmResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("trigger", "ShouldQueryVlm", *trigger_,
                                         &v1::TriggerService::StubInterface::ShouldQueryVlm, request, &response,
                                         episode.services().call_timeout));
    if (response.query()) return response.cause();
    // Nothing left to execute: the agent has to ask whatever the trigger thinks.
    return queued_.empty() ? v1::VLM_QUERY_CAUSE_ACTIONS_EXHAUSTED : v1::VLM_QUERY_CAUSE_NOT_NEEDED;
  }
  const v1::VlmQueryPolicy& policy = config_.query_policy();
  if (policy.every_step()) return v1::VLM_QUERY_CAUSE_EVERY_STEP;
  if (subtask_started_ && (!policy.has_at_subtask_start() || policy.at_subtask_start())) {
    return v1::VLM_QUERY_CAUSE_SUBTASK_START;
  }
  if (collided_ && (!policy.has_after_collision() || policy.after_collision())) return v1::VLM_QUERY_CAUSE_COLLISION;
  if (queued_.empty()) return v1::VLM_QUERY_CAUSE_ACTIONS_EXHAUSTED;
  return v1::VLM_QUERY_CAUSE_NOT_NEEDED;
}

absl::Status VlmPolicy::Ask(EpisodeContext& episode, v1::VlmQueryCause cause, const v1::Point3& local_goal) {
  const v1::RoutePlan& plan = *episode.route_plan();
  const bool last = subtask_ + 1 == points_.size();
  v1::DecideActionsRequest request;
  for (const v1::Image& frame : frames_) *request.add_frames() = frame;
  request.set_draw_direction_prompts(!config_.disable_direction_prompts());
  for (const std::string& entry : memory_) request.add_memory(entry);
  v1::SubTask* subtask = request.mutable_subtask();
  *subtask = plan.subtasks(static_cast<int>(subtask_));
  // At the end of the route stop well inside the success distance.
  subtask->set_goal_radius_m(last ? std::min(kSubtaskRadiusM, 0.6 * episode.success_distance_m()) : kSubtaskRadiusM);
  *request.mutable_scene_instructions() = subtask->instructions();
  request.set_global_description(plan.global_description());
  *request.mutable_action_space() = episode.profile().action_space();
  request.mutable_action_space()->clear_allowed_actions();
  for (int a : episode.profile().action_space().allowed_actions()) {
    if (NavigationAction(static_cast<v1::Action>(a))) request.mutable_action_space()->add_allowed_actions(static_cast<v1::Action>(a));
  }
  *request.mutable_camera() = camera_;
  request.set_max_actions(actions_per_call_);
  v1::StructuredContext* structured = request.mutable_context();
  *structured->mutable_latest_frame() = latest_;
  const v1::Point3& here = episode.state().pose().position();
  const double yaw = YawOf(episode.state().pose());
  const double dx = local_goal.x_m() - here.x_m(), dy = local_goal.y_m() - here.y_m();
  *structured->mutable_goal_in_body() = Point(std::cos(yaw) * dx + std::sin(yaw) * dy,
                                              -std::sin(yaw) * dx + std::cos(yaw) * dy, local_goal.z_m() - here.z_m());
  if (subtask->door_codes_size() > 0) structured->set_next_door_code(subtask->door_codes(0));
  v1::VlmCallOptions* options = request.mutable_options();
  options->set_backend(config_.backend());
  if (config_.has_temperature()) options->set_temperature(config_.temperature());
  options->set_episode_id(episode.episode_id());
  options->set_step_index(episode.steps_done());

  v1::DecideActionsResponse response;
  grpc::ClientContext context;
  episode.Prepare(context, episode.services().vlm_timeout);
  const absl::Time start = absl::Now();
  const grpc::Status status = episode.services().vlm->DecideActions(&context, request, &response);
  episode.pending_step()->set_query_cause(cause);
  if (status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED && !episode.out_of_time()) {
    // A model slower than the call's deadline: the safe fallback (no motion), as the proxy would answer.
    v1::VlmCallInfo call;
    call.set_task(v1::VLM_TASK_DECIDE_ACTIONS);
    call.set_latency_s(absl::ToDoubleSeconds(absl::Now() - start));
    call.set_outcome(v1::VLM_OUTCOME_FALLBACK);
    call.set_fallback_reason(v1::FALLBACK_REASON_TIMEOUT);
    call.set_detail(absl::StrCat("orchestrator: DecideActions exceeded its deadline: ", status.error_message()));
    episode.RecordVlmCall(call);
    return absl::OkStatus();
  }
  if (!status.ok()) return episode.CallFailed("vlm", "DecideActions", status);
  episode.RecordVlmCall(response.call());
  if (!response.rationale().empty()) {
    episode.pending_step()->set_rationale(response.rationale());
    memory_.push_back(response.rationale());
    while (memory_.size() > memory_capacity_) memory_.pop_front();
  }
  queued_.clear();
  for (int a : response.actions()) {
    if (queued_.size() < actions_per_call_ && NavigationAction(static_cast<v1::Action>(a))) {
      queued_.push_back(static_cast<v1::Action>(a));
    }
  }
  if (response.subtask_done()) SITENAV_RETURN_IF_ERROR(AdvanceSubtask(episode));
  return absl::OkStatus();
}

absl::Status VlmPolicy::AdvanceSubtask(EpisodeContext& episode) {
  v1::EpisodeEvent event;
  v1::SubtaskAdvanced* advanced = event.mutable_subtask_advanced();
  advanced->set_finished_index(static_cast<uint32_t>(subtask_));
  advanced->set_next_index(static_cast<uint32_t>(subtask_ + 1));
  advanced->set_step_index(episode.steps_done());
  episode.Emit(std::move(event));
  ++subtask_;
  point_ = 0;
  subtask_started_ = true;
  episode.SetSubtaskProgress(static_cast<uint32_t>(subtask_), static_cast<uint32_t>(points_.size()));
  if (subtask_ == points_.size()) {
    // The route is done: nothing else runs but STOP.
    queued_.assign(1, v1::ACTION_STOP);
  } else {
    queued_.clear();
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<v1::Action>> VlmPolicy::Next(EpisodeContext& episode) {
  if (subtask_ >= points_.size()) return std::vector<v1::Action>{v1::ACTION_STOP};
  v1::Point3 goal = LocalGoal(episode);
  const v1::Point3& here = episode.state().pose().position();
  SITENAV_ASSIGN_OR_RETURN(v1::VlmQueryCause cause,
                           QueryCause(episode, (FromProto(goal) - FromProto(here)).norm()));
  if (cause != v1::VLM_QUERY_CAUSE_NOT_NEEDED) {
    if (collided_) queued_.clear();
    SITENAV_RETURN_IF_ERROR(Ask(episode, cause, goal));
    // A finished sub-task with nothing queued asks again at once for the next one.
    while (queued_.empty() && subtask_started_ && subtask_ < points_.size()) {
      goal = LocalGoal(episode);
      const size_t before = subtask_;
      SITENAV_RETURN_IF_ERROR(Ask(episode, v1::VLM_QUERY_CAUSE_SUBTASK_START, goal));
      if (subtask_ == before) break;
    }
    if (queued_.empty()) {
      if (++empty_answers_ >= kMaxEmptyAnswers) {
        const absl::Status failed =
            episode.Failed(v1::EPISODE_ERROR_REASON_DOWNSTREAM_ERROR,
                           absl::StrCat("vlm DecideActions: ", empty_answers_, " answers in a row without actions (",
                                        episode.pending_step()->vlm_call().detail(), ")"));
        episode.result()->mutable_error()->set_service("vlm");
        return failed;
      }
      return Next(episode);
    }
    empty_answers_ = 0;
  } else {
    episode.pending_step()->set_query_cause(cause);
  }
  const v1::Action action = queued_.front();
  queued_.pop_front();
  episode.pending_step()->set_subtask_index(static_cast<uint32_t>(std::min(subtask_, points_.size() - 1)));
  *episode.pending_step()->mutable_waypoint() = goal;
  if (action == v1::ACTION_STOP) return std::vector<v1::Action>{v1::ACTION_STOP};
  SITENAV_ASSIGN_OR_RETURN(const v1::StepResponse stepped, episode.Step({action}, &observe_));
  KeepFrame(stepped.observation());
  subtask_started_ = false;
  collided_ = false;
  for (const v1::ActionResult& r : stepped.results()) collided_ = collided_ || r.collided();
  return std::vector<v1::Action>{};
}

}  // namespace sitenav::orchestrator
