// What an agent's policy sees and does during one episode: the episode's definition, the robot's state
// and goals, and the calls it may make, each with its deadline (never past the episode's wall-time
// limit). A failing downstream call is recorded as the episode's error (service, status, reason) and
// comes back as a non-OK status that the policy returns unchanged; the runner then ends the episode FAILED.
//
//   absl::StatusOr<std::vector<v1::Action>> MyPolicy::Next(EpisodeContext& episode) {
//     SITENAV_ASSIGN_OR_RETURN(double d, episode.GeodesicDistance(episode.state().pose().position()));
//     if (d < episode.success_distance_m()) return std::vector<v1::Action>{v1::ACTION_STOP};
//     episode.pending_step()->set_rationale("...");   // goes into the step event
//     ...
//   }
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_CONTEXT_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_CONTEXT_H_

#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/episode_metrics.h"
#include "sitenav/v1/bim.grpc.pb.h"
#include "sitenav/v1/mapping.grpc.pb.h"
#include "sitenav/v1/orchestrator.pb.h"
#include "sitenav/v1/planner.grpc.pb.h"
#include "sitenav/v1/sim.grpc.pb.h"
#include "sitenav/v1/trigger.grpc.pb.h"
#include "sitenav/v1/vlm.grpc.pb.h"

namespace sitenav::orchestrator {

// Stubs of the services an episode calls, and the deadline of each call. Unset stubs are services the
// episode's agent does not need.
struct Downstream {
  std::shared_ptr<v1::BimService::StubInterface> bim;
  std::shared_ptr<v1::PlannerService::StubInterface> planner;
  std::shared_ptr<v1::SimService::StubInterface> sim;
  std::shared_ptr<v1::MappingService::StubInterface> mapping;
  std::shared_ptr<v1::VlmService::StubInterface> vlm;
  std::shared_ptr<v1::TriggerService::StubInterface> trigger;
  absl::Duration call_timeout = absl::Seconds(30);
  // Session creation fetches the world and builds the navmesh.
  absl::Duration session_timeout = absl::Seconds(180);
  // VLM calls take seconds on real models.
  absl::Duration vlm_timeout = absl::Seconds(120);
};

class EpisodeContext {
 public:
  using EventSink = std::function<void(v1::EpisodeEvent event)>;

  EpisodeContext(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
                 v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled, v1::EpisodeResult* result);

  const Downstream& services() const { return services_; }
  const std::string& episode_id() const { return id_; }
  const v1::EpisodeSpec& spec() const { return spec_; }
  const v1::AgentSpec& agent() const { return agent_; }
  const v1::RunOptions& options() const { return options_; }

  // Set up by the runner before the policy starts.
  const v1::RobotProfile& profile() const { return profile_; }
  const v1::RobotState& state() const { return state_; }
  const std::vector<v1::Point3>& goals() const { return goals_; }
  double success_distance_m() const { return success_distance_m_; }
  uint32_t max_steps() const { return max_steps_; }
  // Inspection: the start and target space codes; empty for other tasks.
  const std::string& start_code() const { return start_code_; }
  const std::string& target_code() const { return target_code_; }
  // Inspection: the building (FULL view) the runner resolved the places in; empty for other tasks.
  const v1::Building& building() const { return building_; }
  // The inspection's route plan, filled by whoever plans it.
  v1::RoutePlan* route_plan() { return result_->mutable_route_plan(); }
  v1::EpisodeResult* result() { return result_; }

  // A client context whose deadline is `timeout` from now, or the episode's limit if that is sooner.
  void Prepare(grpc::ClientContext& context, absl::Duration timeout) const;
  // Records a failed call as the episode's error and returns a status naming it.
  absl::Status CallFailed(const std::string& service, const std::string& what, const grpc::Status& status);
  // One blocking call with Prepare's deadline; a failure is recorded as CallFailed(service, what, ...).
  //   SITENAV_RETURN_IF_ERROR(episode.Call("sim", "Render", *episode.services().sim,
  //                                        &v1::SimService::StubInterface::Render, request, &response,
  //                                        episode.services().call_timeout));
  template <typename Stub, typename Request, typename Response>
  absl::Status Call(const char* service, const char* what, Stub& stub,
                    grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                    const Request& request, Response* response, absl::Duration timeout) {
    grpc::ClientContext context;
    Prepare(context, timeout);
    const grpc::Status status = (stub.*method)(&context, request, response);
    if (!status.ok()) return CallFailed(service, what, status);
    return absl::OkStatus();
  }
  // Records an error without a service (invalid episode, time-out).
  absl::Status Failed(v1::EpisodeErrorReason reason, const std::string& message);
  bool failed() const { return result_->has_error(); }
  bool cancelled() const { return cancelled_ != nullptr && cancelled_->load(); }
  bool out_of_time() const { return absl::Now() >= deadline_; }

  // Geodesic distance from `from` to the nearest goal (infinity when none is reachable); `nearest` gets
  // that goal's index.
  absl::StatusOr<double> GeodesicDistance(const v1::Point3& from, uint32_t* nearest = nullptr);
  // The navmesh shortest path; empty when `to` cannot be reached.
  absl::StatusOr<std::vector<Eigen::Vector3d>> ShortestPath(const v1::Point3& from, const v1::Point3& to);

  // Fields a policy sets for the next step's event (rationale, VLM call, waypoint ...); cleared by Step.
  v1::EpisodeStep* pending_step() { return &pending_step_; }
  // Executes `actions` in the simulator (guarded by the step count), renders `observe` when given,
  // appends the trajectory sample, emits the step event and returns the simulator's answer.
  absl::StatusOr<v1::StepResponse> Step(const std::vector<v1::Action>& actions,
                                        const v1::ObservationSpec* observe = nullptr, bool ground_truth = false);
  bool stop_called() const { return stop_called_; }
  uint32_t steps_done() const { return state_.step_count(); }

  // Sends an event (the caller numbers them).
  void Emit(v1::EpisodeEvent event);

  // Agent counters that go into the result's metrics. A VLM call counts in vlm_calls, vlm_latency_s
  // and (outcome FALLBACK) vlm_fallbacks, and is attached to the next step's event.
  void RecordVlmCall(const v1::VlmCallInfo& call);
  void SetSubtaskProgress(uint32_t completed, uint32_t count);
  // Ends the episode before it moves: no route joins start and target (FAILURE_MODE_NO_ROUTE), `reason`
  // goes into the route plan's selection reason. The runner stops once it sees no_route().
  void EndWithoutRoute(const std::string& reason);
  bool no_route() const { return no_route_; }

  // Runner's part: session and goals.
  void SetSession(v1::RobotProfile profile, uint32_t max_steps, double success_distance_m);
  void SetState(v1::RobotState state) { state_ = std::move(state); }
  void SetPlaces(std::string start_code, std::string target_code);
  void SetBuilding(v1::Building building) { building_ = std::move(building); }
  void AddGoal(v1::Point3 goal) { goals_.push_back(std::move(goal)); }
  void SetStart(double geodesic_distance_m);
  // The metrics of the trajectory so far.
  EpisodeOutcome Outcome() const;

 private:
  const Downstream services_;
  const std::string id_;
  const v1::EpisodeSpec spec_;
  const v1::AgentSpec agent_;
  const v1::RunOptions options_;
  const EventSink sink_;
  const std::atomic<bool>* const cancelled_;
  v1::EpisodeResult* const result_;
  const absl::Time deadline_;

  v1::RobotProfile profile_;
  uint32_t max_steps_ = 500;
  double success_distance_m_ = 1.0;
  v1::RobotState state_;
  std::vector<v1::Point3> goals_;
  std::string start_code_, target_code_;
  v1::Building building_;
  double geodesic_m_ = 0.0;
  std::vector<TrajectorySample> trajectory_;
  bool stop_called_ = false;
  bool no_route_ = false;
  v1::EpisodeStep pending_step_;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_CONTEXT_H_
