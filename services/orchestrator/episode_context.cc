#include "services/orchestrator/episode_context.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "grpcpp/client_context.h"

namespace sitenav::orchestrator {
namespace {

v1::EpisodeErrorReason ReasonFor(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::UNAVAILABLE:
      return v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE;
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return v1::EPISODE_ERROR_REASON_DOWNSTREAM_DEADLINE;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::NOT_FOUND:
      return v1::EPISODE_ERROR_REASON_INVALID_EPISODE;
    default:
      return v1::EPISODE_ERROR_REASON_DOWNSTREAM_ERROR;
  }
}

double UnixNow() { return absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch()); }

}  // namespace

EpisodeContext::EpisodeContext(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
                               v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled,
                               v1::EpisodeResult* result)
    : services_(std::move(services)),
      id_(std::move(episode_id)),
      spec_(std::move(spec)),
      agent_(std::move(agent)),
      options_(std::move(options)),
      sink_(std::move(sink)),
      cancelled_(cancelled),
      result_(result),
      deadline_(absl::Now() + absl::Seconds(options_.has_timeout_s() ? options_.timeout_s() : 3600.0)) {}

void EpisodeContext::Prepare(grpc::ClientContext& context, absl::Duration timeout) const {
  SetDeadline(context, std::min(timeout, std::max(absl::Milliseconds(1), deadline_ - absl::Now())));
}

absl::Status EpisodeContext::CallFailed(const std::string& service, const std::string& what,
                                        const grpc::Status& status) {
  v1::EpisodeError* error = result_->mutable_error();
  error->set_reason(ReasonFor(status.error_code()));
  error->set_service(service);
  error->set_grpc_code(static_cast<int32_t>(status.error_code()));
  error->set_message(absl::StrCat(service, " ", what, ": ", status.error_message()));
  return absl::AbortedError(error->message());
}

absl::Status EpisodeContext::Failed(v1::EpisodeErrorReason reason, const std::string& message) {
  v1::EpisodeError* error = result_->mutable_error();
  error->set_reason(reason);
  error->set_message(message);
  return absl::AbortedError(message);
}

absl::StatusOr<double> EpisodeContext::GeodesicDistance(const v1::Point3& from, uint32_t* nearest) {
  v1::GetGeodesicDistanceRequest request;
  request.set_session_id(id_);
  *request.mutable_start() = from;
  for (const v1::Point3& g : goals_) *request.add_goals() = g;
  v1::GetGeodesicDistanceResponse response;
  SITENAV_RETURN_IF_ERROR(Call("sim", "GetGeodesicDistance", *services_.sim,
                               &v1::SimService::StubInterface::GetGeodesicDistance, request, &response,
                               services_.call_timeout));
  if (nearest) *nearest = response.nearest_goal_index();
  return response.reachable() ? response.distance_m() : std::numeric_limits<double>::infinity();
}

absl::StatusOr<std::vector<Eigen::Vector3d>> EpisodeContext::ShortestPath(const v1::Point3& from, const v1::Point3& to) {
  v1::GetShortestPathRequest request;
  request.set_session_id(id_);
  *request.mutable_start() = from;
  *request.mutable_end() = to;
  v1::GetShortestPathResponse response;
  SITENAV_RETURN_IF_ERROR(Call("sim", "GetShortestPath", *services_.sim, &v1::SimService::StubInterface::GetShortestPath,
                               request, &response, services_.call_timeout));
  std::vector<Eigen::Vector3d> path;
  if (!response.reachable()) return path;
  for (const v1::Point3& p : response.path().points()) path.push_back(FromProto(p));
  return path;
}

absl::StatusOr<v1::StepResponse> EpisodeContext::Step(const std::vector<v1::Action>& actions,
                                                      const v1::ObservationSpec* observe, bool ground_truth) {
  v1::StepRequest request;
  request.set_session_id(id_);
  for (v1::Action a : actions) request.add_actions(a);
  request.set_expected_step_count(state_.step_count());
  if (observe) *request.mutable_observation() = *observe;
  request.set_include_ground_truth(ground_truth);
  v1::StepResponse response;
  SITENAV_RETURN_IF_ERROR(
      Call("sim", "Step", *services_.sim, &v1::SimService::StubInterface::Step, request, &response, services_.call_timeout));
  const uint32_t index = state_.step_count();
  state_ = response.state();
  SITENAV_ASSIGN_OR_RETURN(const double distance_m, GeodesicDistance(state_.pose().position()));
  trajectory_.push_back({FromProto(state_.pose().position()), distance_m});
  for (const v1::ActionResult& r : response.results()) {
    if (r.action() == v1::ACTION_STOP && r.executed()) stop_called_ = true;
  }
  v1::EpisodeEvent event;
  event.set_episode_id(id_);
  event.set_time_unix_s(UnixNow());
  v1::EpisodeStep* step = event.mutable_step();
  *step = std::move(pending_step_);
  pending_step_.Clear();
  step->set_step_index(index);
  step->set_sim_time_s(state_.sim_time_s());
  *step->mutable_pose() = state_.pose();
  step->set_mode(state_.mode());
  step->clear_actions();
  for (const v1::ActionResult& r : response.results()) {
    step->add_actions(r.action());
    if (r.collided()) step->set_collided(true);
  }
  step->set_distance_to_goal_m(distance_m);
  step->set_energy_j(state_.energy().total_energy_j());
  Emit(std::move(event));
  return response;
}

void EpisodeContext::Emit(v1::EpisodeEvent event) {
  if (!sink_) return;
  if (event.episode_id().empty()) event.set_episode_id(id_);
  if (event.time_unix_s() == 0) event.set_time_unix_s(UnixNow());
  sink_(std::move(event));
}

void EpisodeContext::RecordVlmCall(const v1::VlmCallInfo& call) {
  v1::EpisodeMetrics* m = result_->mutable_metrics();
  m->set_vlm_calls(m->vlm_calls() + 1);
  if (call.outcome() == v1::VLM_OUTCOME_FALLBACK) m->set_vlm_fallbacks(m->vlm_fallbacks() + 1);
  m->set_vlm_latency_s(m->vlm_latency_s() + call.latency_s());
  *pending_step_.mutable_vlm_call() = call;
}

void EpisodeContext::SetSubtaskProgress(uint32_t completed, uint32_t count) {
  result_->mutable_metrics()->set_subtasks_completed(completed);
  result_->mutable_metrics()->set_subtask_count(count);
}

void EpisodeContext::EndWithoutRoute(const std::string& reason) {
  result_->set_failure_mode(v1::FAILURE_MODE_NO_ROUTE);
  result_->mutable_route_plan()->set_selection_reason(reason);
  no_route_ = true;
}

void EpisodeContext::SetSession(v1::RobotProfile profile, uint32_t max_steps, double success_distance_m) {
  profile_ = std::move(profile);
  max_steps_ = max_steps;
  success_distance_m_ = success_distance_m;
}

void EpisodeContext::SetPlaces(std::string start_code, std::string target_code) {
  start_code_ = std::move(start_code);
  target_code_ = std::move(target_code);
}

void EpisodeContext::SetStart(double geodesic_distance_m) {
  geodesic_m_ = spec_.info().geodesic_distance_m() > 0 ? spec_.info().geodesic_distance_m() : geodesic_distance_m;
  trajectory_ = {{FromProto(state_.pose().position()), geodesic_distance_m}};
}

EpisodeOutcome EpisodeContext::Outcome() const {
  EpisodeOutcome outcome;
  outcome.trajectory = trajectory_;
  outcome.stop_called = stop_called_;
  outcome.geodesic_distance_m = geodesic_m_;
  outcome.success_distance_m = success_distance_m_;
  for (const v1::Point3& p : spec_.reference_path().points()) outcome.reference_path.push_back(FromProto(p));
  return outcome;
}

}  // namespace sitenav::orchestrator
