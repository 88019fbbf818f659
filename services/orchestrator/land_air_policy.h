// The land-air point-goal agents on TASK_KIND_LAND_AIR_POINT_GOAL (seed 002's loop):
//
//   observe (front RGB-D; depth alone for the expert) -> mapping integrates depth -> every few steps on
//   land: planner OptimizeTrajectory from the robot to the goal over the mapped floor (land and air
//   segments) -> a verdict on the obstacle the land-mode trajectory rises over (above z_h) -> traversable:
//   mapping ApplyTraversability and replan on land; rigid: TAKE_OFF, fly along the trajectory's samples
//   to where its air segment ends, LAND. A blocked forward step in the air lands and replans from the
//   ground (a refused landing flies on with CollisionRecovery and asks again); after kMaxBlockedFlights
//   blocked flights the robot keeps to the ground path.
//
// The verdict's source tells the two agents apart:
//   - TraversabilitySource::kVlm (AGENT_KIND_VLM): the trigger's EvaluateTrajectory (OITT event, the
//     VLM's multi-frame consensus on the last 3 frames, seed 002), d_clear's map update from the trigger;
//   - TraversabilitySource::kGroundTruth (AGENT_KIND_EXPERT, privileged): the simulator's object
//     instances (ListObjectInstances) say which obstacles are soft; their bounds are cleared from every
//     planning grid, so that it pushes through them on land; when the air stretch of the
//     trajectory passes over a soft one the agent clears that object's bounds in the map and replans on
//     land, otherwise it flies. No trigger session and no VLM call (metrics.vlm_calls stays 0).
//
// On land the robot follows the navmesh shortest path with the expert's PD rule (expert_policy.h); the
// navmesh of a robot that pushes through soft obstacles runs through curtains, so a traversable verdict
// lets it drive on. With the VLM verdict every step is reported to the trigger (mode, distance, frames)
// for its energy and time account, and the trigger's counters give metrics.vlm_calls, vlm_fallbacks and
// vlm_latency_s; the simulator's RobotState.energy is the episode's metrics.energy. Both verdicts are
// asked on the same steps (from the |O_seq|-th frame on, every few steps), so on the same episode the two
// agents differ only in them. A planner that finds no trajectory (the map still unknown around the goal)
// leaves the robot on the expert's path until the next planning step.
// The trigger and mapping sessions (named after the episode) are closed when the policy is destroyed.
// Not thread-safe: one instance per episode.
//
//   auto policy = std::make_unique<LandAirPolicy>(agent, TraversabilitySource::kGroundTruth);  // MakePolicy
#ifndef SITENAV_SERVICES_ORCHESTRATOR_LAND_AIR_POLICY_H_
#define SITENAV_SERVICES_ORCHESTRATOR_LAND_AIR_POLICY_H_

#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "services/orchestrator/expert_agent.h"
#include "services/orchestrator/expert_policy.h"
#include "services/orchestrator/policy.h"

namespace sitenav::orchestrator {

// Where the verdict on an obstacle in the way comes from.
enum class TraversabilitySource {
  kVlm,          // the trigger's OITT and VLM consensus (seed 002)
  kGroundTruth,  // the simulator's soft flags (the privileged expert)
};

class LandAirPolicy final : public Policy {
 public:
  LandAirPolicy(const v1::AgentSpec& agent, TraversabilitySource source);
  ~LandAirPolicy() override;
  absl::Status Start(EpisodeContext& episode) override;
  // Steps itself (to render the frames the trigger and mapping need): always returns no actions.
  absl::StatusOr<std::vector<v1::Action>> Next(EpisodeContext& episode) override;

 private:
  absl::StatusOr<v1::Action> Decide(EpisodeContext& episode);
  // In the air: along the flight's waypoints; lands at their end or when blocked.
  v1::Action Fly(EpisodeContext& episode);
  // The verdict on a candidate trajectory: whether it rises above z_h on land (from which sample), and
  // either the map update that clears the obstacle (drive on) or none (fly).
  struct Verdict {
    bool event = false;
    uint32_t first_event_sample = 0;
    std::optional<v1::TraversabilityUpdate> clear;
  };
  // Plans, gets a verdict, applies it; sets take_off_at_ and flight_end_ when the robot must fly.
  absl::Status PlanAndEvaluate(EpisodeContext& episode);
  absl::StatusOr<Verdict> AskTrigger(EpisodeContext& episode, const v1::Trajectory& candidate);
  Verdict JudgeFromGroundTruth(EpisodeContext& episode, const v1::Trajectory& candidate);
  absl::Status ReadSoftObstacles(EpisodeContext& episode);
  double CriticalAltitude(const EpisodeContext& episode) const;
  absl::StatusOr<std::optional<v1::Trajectory>> Optimize(EpisodeContext& episode);
  absl::Status Integrate(EpisodeContext& episode, const v1::CameraFrame& frame);
  absl::Status Report(EpisodeContext& episode, double distance_m);
  absl::Status RecordTriggerCounters(EpisodeContext& episode);
  void KeepFrame(const v1::Observation& observation);
  double EpisodeTime(const EpisodeContext& episode) const;
  v1::Point3 Ground(const EpisodeContext& episode) const;

  const TraversabilitySource source_;
  ExpertPolicy land_;
  // kGroundTruth: the soft object instances of the world not yet cleared from the map.
  std::vector<v1::ObjectInstance> soft_;
  v1::ObservationSpec observe_;
  std::string camera_name_;
  std::deque<v1::Image> frames_;
  // Frames kept so far (colour ones for the VLM verdict): planning starts at frame_count_.
  uint32_t frames_seen_ = 0;
  std::optional<v1::CameraFrame> latest_;
  std::vector<v1::Image> unreported_frames_;
  const uint32_t frame_count_;
  // A fly verdict: where the trajectory first rises above z_h (take off there) and where it comes back
  // down (land there), and the trajectory's samples between them (the flight's waypoints).
  std::optional<v1::Point3> take_off_at_, flight_end_;
  std::deque<v1::Point3> flight_path_;
  uint32_t flight_steps_ = 0;
  // In the air: the last action was LAND (still in the air now = refused), blocked forward steps.
  bool landing_asked_ = false;
  CollisionRecovery air_recovery_;
  // Flights that ended blocked; after kMaxBlockedFlights the robot keeps to the ground path.
  uint32_t blocked_flights_ = 0;
  // kGroundTruth: the bounds of every soft object, kept out of the planning grid.
  std::vector<v1::Box3> soft_bounds_;
  bool resumed_ = false;
  uint32_t last_plan_step_ = 0;
  bool planned_once_ = false;
  double braked_s_ = 0.0;
  Downstream services_;
  std::string session_;
  bool trigger_open_ = false, map_open_ = false;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_LAND_AIR_POLICY_H_
