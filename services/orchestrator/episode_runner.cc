#include "services/orchestrator/episode_runner.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/client.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/dataset_export.h"
#include "services/orchestrator/episode_metrics.h"
#include "services/orchestrator/episode_set.h"
#include "services/orchestrator/policy.h"

namespace sitenav::orchestrator {
namespace {

// What the set-up stages found out about the places of an inspection.
struct Places {
  std::optional<v1::Point3> start_centre, target_centre;
};

}  // namespace

void AddTriggerAccount(const v1::TriggerSession& session, v1::EpisodeMetrics* metrics) {
  *metrics->mutable_trigger_energy() = session.energy();
  metrics->clear_trigger_states();
  double braked_s = 0;
  for (const v1::StateDuration& d : session.state_durations()) {
    *metrics->add_trigger_states() = d;
    if (d.state() == v1::TRIGGER_STATE_BRAKING || d.state() == v1::TRIGGER_STATE_AWAITING_VERDICT ||
        d.state() == v1::TRIGGER_STATE_REPLANNING) {
      braked_s += d.duration_s();
    }
  }
  metrics->set_braked_time_s(braked_s);
}

class EpisodeRunner::Impl {
 public:
  Impl(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
       v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled)
      : episode_(std::move(services), std::move(episode_id), std::move(spec), std::move(agent), std::move(options),
                 [this, sink = std::move(sink)](v1::EpisodeEvent event) {
                   Record(event);
                   if (sink) sink(std::move(event));
                 },
                 cancelled, &result_) {}

  void SetRecordingFolder(std::filesystem::path folder) { recording_folder_ = std::move(folder); }
  uint64_t recorded_frames() const { return recording_ ? recording_->size() : 0; }

  v1::EpisodeState Run(v1::EpisodeResult* result) {
    start_ = absl::Now();
    absl::Status status = RunStages();
    if (status.ok() && !recording_status_.ok()) status = recording_status_;
    if (policy_ && spec().task() == v1::TASK_KIND_LAND_AIR_POINT_GOAL) RecordTriggerAccount();
    policy_.reset();  // closes the policy's own sessions
    FinishRecording();
    v1::EpisodeState state = v1::EPISODE_STATE_COMPLETED;
    if (episode_.failed()) {
      state = v1::EPISODE_STATE_FAILED;
    } else if (episode_.cancelled()) {
      state = v1::EPISODE_STATE_CANCELLED;
    } else if (!status.ok()) {
      // A policy's own error (not a downstream call): a bug of ours, reported as such.
      (void)episode_.Failed(v1::EPISODE_ERROR_REASON_INTERNAL, status.ToString());
      state = v1::EPISODE_STATE_FAILED;
    }
    if (session_open_) CloseSession();
    FillMetrics();
    *result = std::move(result_);
    return state;
  }

 private:
  const v1::EpisodeSpec& spec() const { return episode_.spec(); }
  const Downstream& services() const { return episode_.services(); }

  absl::Status RunStages() {
    if (spec().building_id().empty() && spec().scene_id().empty()) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec: building_id or scene_id is required");
    }
    auto made = MakePolicy(episode_.agent(), spec().task());
    if (!made.ok()) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, std::string(made.status().message()));
    }
    // Kept past the loop: the land-air trigger session it owns is read after the episode.
    policy_ = *std::move(made);
    Places places;
    if (spec().task() == v1::TASK_KIND_INSPECTION_ROUTE) {
      SITENAV_RETURN_IF_ERROR(ResolvePlaces(&places));
      if (episode_.no_route()) return absl::OkStatus();
    }
    SITENAV_RETURN_IF_ERROR(OpenSession());
    SITENAV_RETURN_IF_ERROR(PlaceRobot(places));
    SITENAV_RETURN_IF_ERROR(ChooseGoals(places));
    if (episode_.options().record_dataset() && !recording_folder_.empty()) SITENAV_RETURN_IF_ERROR(StartRecording());
    SITENAV_RETURN_IF_ERROR(policy_->Start(episode_));
    if (episode_.no_route()) return absl::OkStatus();
    while (episode_.steps_done() < episode_.max_steps() && !episode_.stop_called()) {
      if (episode_.cancelled()) return absl::OkStatus();
      SITENAV_RETURN_IF_ERROR(recording_status_);
      if (episode_.out_of_time()) {
        return episode_.Failed(v1::EPISODE_ERROR_REASON_TIMEOUT,
                               absl::StrCat("options.timeout_s: the episode ran out of wall time after ",
                                            episode_.steps_done(), " steps"));
      }
      SITENAV_ASSIGN_OR_RETURN(std::vector<v1::Action> actions, policy_->Next(episode_));
      // Never past the budget: a policy's action sequence is cut at the last step it allows.
      const uint32_t left = episode_.max_steps() - episode_.steps_done();
      if (actions.size() > left) actions.resize(left);
      if (recording_) {
        // One action per step, so that each recorded action has the frame it was taken from.
        for (size_t i = 0; i < actions.size() && !episode_.stop_called() && recording_status_.ok(); ++i) {
          SITENAV_RETURN_IF_ERROR(episode_.Step({actions[i]}).status());
        }
      } else if (!actions.empty()) {
        SITENAV_RETURN_IF_ERROR(episode_.Step(actions).status());
      }
    }
    return absl::OkStatus();
  }

  // Recording: the camera, and the frame of the start pose.
  absl::Status StartRecording() {
    for (const v1::CameraSpec& camera : episode_.profile().cameras()) {
      const auto& has = camera.modalities();
      if (std::find(has.begin(), has.end(), v1::MODALITY_RGB) != has.end() &&
          std::find(has.begin(), has.end(), v1::MODALITY_DEPTH) != has.end()) {
        recording_camera_ = camera.name();
        break;
      }
    }
    if (recording_camera_.empty()) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                             absl::StrCat("options.record_dataset: robot profile ", episode_.profile().name(),
                                          " has no camera with RGB and depth"));
    }
    recording_ = std::make_unique<DatasetEpisodeWriter>(recording_folder_);
    return RenderRecordingFrame();
  }

  // The frame of the robot's current pose, for the next action.
  absl::Status RenderRecordingFrame() {
    v1::RenderRequest request;
    request.set_session_id(episode_.episode_id());
    v1::ObservationSpec* observe = request.mutable_observation();
    observe->add_camera_names(recording_camera_);
    observe->add_modalities(v1::MODALITY_RGB);
    observe->add_modalities(v1::MODALITY_DEPTH);
    observe->set_rgb_encoding(v1::IMAGE_ENCODING_PNG);
    observe->set_depth_encoding(v1::IMAGE_ENCODING_DEPTH_F32_M);
    v1::RenderResponse response;
    SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "Render", *services().sim, &v1::SimService::StubInterface::Render, request,
                                          &response, services().call_timeout));
    for (v1::CameraFrame& frame : *response.mutable_observation()->mutable_frames()) {
      if (frame.camera_name() != recording_camera_) continue;
      frame_.rgb = std::move(*frame.mutable_rgb());
      frame_.depth = std::move(*frame.mutable_depth());
      return absl::OkStatus();
    }
    return episode_.Failed(v1::EPISODE_ERROR_REASON_INTERNAL,
                           absl::StrCat("options.record_dataset: sim Render returned no frame of ", recording_camera_));
  }

  // Every step event: its actions with the frame they were taken from, then the next frame.
  void Record(const v1::EpisodeEvent& event) {
    if (!recording_ || !event.has_step() || !recording_status_.ok()) return;
    for (int a = 0; a < event.step().actions_size(); ++a) {
      frame_.action = event.step().actions(a);
      if (absl::Status s = recording_->Add(frame_); !s.ok()) {
        recording_status_ = episode_.Failed(v1::EPISODE_ERROR_REASON_INTERNAL,
                                            absl::StrCat("options.record_dataset: ", s.message()));
        return;
      }
    }
    if (!episode_.stop_called()) recording_status_ = RenderRecordingFrame();
  }

  void FinishRecording() {
    if (!recording_ || recording_->size() == 0) return;
    std::string instruction = spec().instruction();
    if (instruction.empty() && !spec().object_category().empty()) instruction = "find the " + spec().object_category();
    if (instruction.empty() && !episode_.goals().empty()) {
      const v1::Point3& g = episode_.goals().front();
      instruction = absl::StrFormat("go to the point (%.2f, %.2f, %.2f)", g.x_m(), g.y_m(), g.z_m());
    }
    if (absl::Status s = recording_->Finish(instruction); !s.ok() && !episode_.failed()) {
      (void)episode_.Failed(v1::EPISODE_ERROR_REASON_INTERNAL, absl::StrCat("options.record_dataset: ", s.message()));
    }
  }

  // Land-air: the trigger's energy account (its clock includes the braked time) and time per state.
  void RecordTriggerAccount() {
    if (!services().trigger) return;
    grpc::ClientContext context;
    SetDeadline(context, services().call_timeout);
    v1::GetTriggerSessionRequest request;
    request.set_session_id(episode_.episode_id());
    v1::GetTriggerSessionResponse response;
    // Best effort: a missing session (the policy never opened one) or an outage leaves the fields unset.
    if (!services().trigger->GetTriggerSession(&context, request, &response).ok()) return;
    AddTriggerAccount(response.session(), result_.mutable_metrics());
  }

  // Inspection: start and target codes (from the spec or the planner's parse of the instruction), and
  // the building's spaces for their centres.
  absl::Status ResolvePlaces(Places* places) {
    std::string start_code = spec().start_code();
    std::string target_code = spec().target_code();
    if ((start_code.empty() || target_code.empty()) && !spec().instruction().empty()) {
      if (!services().planner) {
        return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                               "spec.instruction: parsing it needs the planner service");
      }
      v1::ParseInstructionRequest request;
      request.set_building_id(spec().building_id());
      request.set_instruction(spec().instruction());
      request.set_default_start_code(start_code);
      v1::ParseInstructionResponse response;
      SITENAV_RETURN_IF_ERROR(episode_.Call("planner", "ParseInstruction", *services().planner,
                                            &v1::PlannerService::StubInterface::ParseInstruction, request, &response,
                                            services().call_timeout));
      if (response.outcome() != v1::PARSE_OUTCOME_RESOLVED) {
        episode_.EndWithoutRoute(absl::StrCat("instruction: ", response.message()));
        return absl::OkStatus();
      }
      if (start_code.empty()) start_code = response.start().place().code();
      if (target_code.empty()) target_code = response.target().place().code();
    }
    if (target_code.empty()) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                             "spec: an inspection needs target_code or an instruction");
    }
    if (spec().building_id().empty()) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.building_id: an inspection needs a building");
    }
    v1::GetBuildingRequest request;
    request.set_building_id(spec().building_id());
    request.set_view(v1::RESOURCE_VIEW_FULL);
    v1::GetBuildingResponse response;
    SITENAV_RETURN_IF_ERROR(episode_.Call("bim", "GetBuilding", *services().bim, &v1::BimService::StubInterface::GetBuilding,
                                          request, &response, services().call_timeout));
    for (const v1::Space& space : response.building().spaces()) {
      if (space.place().code() == start_code) places->start_centre = space.centre();
      if (space.place().code() == target_code) places->target_centre = space.centre();
    }
    if (!start_code.empty() && !places->start_centre) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                             absl::StrCat("start code ", start_code, " is no space of the building"));
    }
    if (!places->target_centre) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                             absl::StrCat("target code ", target_code, " is no space of the building"));
    }
    episode_.SetPlaces(start_code, target_code);
    episode_.SetBuilding(std::move(*response.mutable_building()));
    episode_.route_plan()->set_start_code(start_code);
    episode_.route_plan()->set_target_code(target_code);
    return absl::OkStatus();
  }

  absl::Status OpenSession() {
    v1::CreateSimSessionRequest request;
    request.set_session_id(episode_.episode_id());
    if (!spec().building_id().empty()) {
      request.mutable_world()->set_building_id(spec().building_id());
    } else {
      request.mutable_world()->set_world_id(spec().scene_id());
    }
    const std::string profile_name = spec().robot_profile().empty() ? DefaultRobotProfile(spec().task()) : spec().robot_profile();
    const bool recording = episode_.options().record_dataset() && !recording_folder_.empty();
    if (episode_.agent().kind() == v1::AGENT_KIND_VLM || recording) {
      SITENAV_ASSIGN_OR_RETURN(*request.mutable_robot_profile(), ProfileWithDepth(profile_name));
    } else {
      request.set_robot_profile_name(profile_name);
    }
    request.set_seed(spec().seed());
    *request.mutable_clutter() = spec().clutter();
    *request.mutable_placements() = spec().placements();
    v1::CreateSimSessionResponse response;
    SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "CreateSimSession", *services().sim,
                                          &v1::SimService::StubInterface::CreateSimSession, request, &response,
                                          services().session_timeout));
    session_open_ = true;
    const v1::RobotProfile& profile = response.session().profile();
    uint32_t max_steps = spec().has_max_steps() ? spec().max_steps() : profile.default_max_steps();
    if (max_steps == 0) max_steps = 500;
    double success_m = spec().has_success_distance_m() ? spec().success_distance_m() : profile.default_success_distance_m();
    if (!(success_m > 0)) success_m = 1.0;
    episode_.SetSession(profile, max_steps, success_m);
    return absl::OkStatus();
  }

  // The VLM agent's structured context (what the baseline backend reads) needs depth and semantics from
  // the navigation cameras, and a recording needs depth; the seeds' quadruped front camera is RGB only, so
  // they are added to it.
  absl::StatusOr<v1::RobotProfile> ProfileWithDepth(const std::string& name) {
    v1::ListRobotProfilesResponse response;
    SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "ListRobotProfiles", *services().sim,
                                          &v1::SimService::StubInterface::ListRobotProfiles, v1::ListRobotProfilesRequest(),
                                          &response, services().call_timeout));
    for (v1::RobotProfile& profile : *response.mutable_profiles()) {
      if (profile.name() != name) continue;
      for (v1::CameraSpec& camera : *profile.mutable_cameras()) {
        if (camera.recording_only()) continue;
        for (v1::Modality m : {v1::MODALITY_DEPTH, v1::MODALITY_SEMANTIC}) {
          const auto& has = camera.modalities();
          if (std::find(has.begin(), has.end(), m) == has.end()) camera.add_modalities(m);
        }
      }
      return std::move(profile);
    }
    return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                           absl::StrCat("spec.robot_profile: no built-in robot '", name, "'"));
  }

  absl::Status PlaceRobot(const Places& places) {
    v1::PlaceRobotRequest request;
    request.set_session_id(episode_.episode_id());
    v1::Pose3* pose = request.mutable_pose();
    if (spec().has_start_position()) {
      *pose->mutable_position() = spec().start_position();
    } else if (places.start_centre) {
      *pose->mutable_position() = *places.start_centre;
    } else {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                             "spec.start_position: required without a start_code");
    }
    if (spec().has_start_rotation()) {
      *pose->mutable_orientation() = spec().start_rotation();
    } else {
      pose->mutable_orientation()->set_w(1.0);
    }
    request.set_snap_to_navmesh(true);
    request.set_reset_world(true);
    v1::PlaceRobotResponse response;
    SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "PlaceRobot", *services().sim, &v1::SimService::StubInterface::PlaceRobot,
                                          request, &response, services().call_timeout));
    episode_.SetState(response.state());
    return absl::OkStatus();
  }

  // Goals: the spec's, the target space's navigable point nearest its centre (inspection), or the
  // instances of the category (object search, snapped to the navmesh).
  absl::Status ChooseGoals(const Places& places) {
    for (const v1::EpisodeGoal& goal : spec().goals()) episode_.AddGoal(goal.position());
    std::vector<v1::Point3> candidates;
    const bool given = !episode_.goals().empty();
    if (!given && places.target_centre) candidates.push_back(*places.target_centre);
    if (!given && !spec().object_category().empty()) {
      v1::ListObjectInstancesRequest request;
      request.set_session_id(episode_.episode_id());
      request.add_categories(spec().object_category());
      v1::ListObjectInstancesResponse response;
      SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "ListObjectInstances", *services().sim,
                                            &v1::SimService::StubInterface::ListObjectInstances, request, &response,
                                            services().call_timeout));
      for (const v1::ObjectInstance& instance : response.instances()) candidates.push_back(instance.position());
    }
    if (!candidates.empty()) {
      v1::SnapToNavmeshRequest request;
      request.set_session_id(episode_.episode_id());
      for (const v1::Point3& p : candidates) *request.add_points() = p;
      request.set_max_distance_m(3.0);
      v1::SnapToNavmeshResponse response;
      SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "SnapToNavmesh", *services().sim,
                                            &v1::SimService::StubInterface::SnapToNavmesh, request, &response,
                                            services().call_timeout));
      for (const v1::SnappedPoint& p : response.points()) {
        if (p.found()) episode_.AddGoal(p.point());
      }
    }
    if (episode_.goals().empty() && !episode_.target_code().empty()) {
      // A space whose centre is far from its floor's navigable part (an L-shaped room): any point of it.
      v1::SampleNavigablePointsRequest request;
      request.set_session_id(episode_.episode_id());
      request.set_count(1);
      request.set_seed(spec().seed());
      request.add_space_codes(episode_.target_code());
      v1::SampleNavigablePointsResponse response;
      SITENAV_RETURN_IF_ERROR(episode_.Call("sim", "SampleNavigablePoints", *services().sim,
                                            &v1::SimService::StubInterface::SampleNavigablePoints, request, &response,
                                            services().call_timeout));
      for (const v1::SnappedPoint& p : response.points()) episode_.AddGoal(p.point());
    }
    if (episode_.goals().empty()) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.goals: no navigable goal");
    }
    SITENAV_ASSIGN_OR_RETURN(const double l, episode_.GeodesicDistance(episode_.state().pose().position()));
    if (!std::isfinite(l)) {
      return episode_.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "spec.goals: no goal is reachable from the start");
    }
    episode_.SetStart(l);
    return absl::OkStatus();
  }

  void CloseSession() {
    grpc::ClientContext context;
    SetDeadline(context, services().call_timeout);
    v1::DeleteSimSessionRequest request;
    request.set_session_id(episode_.episode_id());
    request.set_allow_missing(true);
    v1::DeleteSimSessionResponse response;
    // An outage here leaves the session to the simulator's own limits; the result stands.
    (void)services().sim->DeleteSimSession(&context, request, &response);
    session_open_ = false;
  }

  void FillMetrics() {
    const EpisodeOutcome outcome = episode_.Outcome();
    const NavigationMetrics m = ComputeNavigationMetrics(outcome);
    const v1::RobotState& state = episode_.state();
    v1::EpisodeMetrics* out = result_.mutable_metrics();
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
    out->set_steps(state.step_count());
    out->set_collisions(state.collision_count());
    out->set_object_interactions(state.object_interactions());
    out->set_sim_time_s(state.sim_time_s());
    out->set_wall_time_s(absl::ToDoubleSeconds(absl::Now() - start_));
    *out->mutable_energy() = state.energy();
    if (outcome.trajectory.empty() || result_.has_error()) return;
    if (!m.success && result_.failure_mode() == v1::FAILURE_MODE_UNSPECIFIED) {
      result_.set_failure_mode(m.stop_called ? v1::FAILURE_MODE_STOPPED_OUTSIDE_GOAL
                                             : v1::FAILURE_MODE_STEP_BUDGET_EXHAUSTED);
    }
  }

  v1::EpisodeResult result_;
  EpisodeContext episode_;
  absl::Time start_;
  bool session_open_ = false;
  std::unique_ptr<Policy> policy_;
  std::filesystem::path recording_folder_;
  std::unique_ptr<DatasetEpisodeWriter> recording_;  // set when recording
  std::string recording_camera_;
  RecordedStep frame_;  // the frame of the current pose (its action set when it is recorded)
  absl::Status recording_status_;
};

EpisodeRunner::EpisodeRunner(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
                             v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled)
    : impl_(std::make_unique<Impl>(std::move(services), std::move(episode_id), std::move(spec), std::move(agent),
                                   std::move(options), std::move(sink), cancelled)) {}

EpisodeRunner::~EpisodeRunner() = default;

void EpisodeRunner::SetRecordingFolder(std::filesystem::path folder) { impl_->SetRecordingFolder(std::move(folder)); }

uint64_t EpisodeRunner::recorded_frames() const { return impl_->recorded_frames(); }

v1::EpisodeResult EpisodeRunner::Run() {
  v1::EpisodeResult result;
  outcome_ = impl_->Run(&result);
  return result;
}

}  // namespace sitenav::orchestrator
