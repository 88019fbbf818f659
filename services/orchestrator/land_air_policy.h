// The land-air point-goal agent (seed 002's loop, AGENT_KIND_EXPERT on TASK_KIND_LAND_AIR_POINT_GOAL):
//
//   observe (front RGB-D) -> mapping integrates depth -> every few steps on land: planner
//   OptimizeTrajectory from the robot to the goal over the mapped floor (land and air segments) ->
//   trigger EvaluateTrajectory (OITT: an event when the land-mode trajectory rises above z_h; the VLM's
//   verdict on the last 3 frames) -> traversable: mapping ApplyTraversability and replan on land;
//   rigid: TAKE_OFF, fly straight to where the trajectory's air segment ends, LAND.
//
// On land the robot follows the navmesh shortest path with the expert's PD rule (expert_policy.h); the
// navmesh of a robot that pushes through soft obstacles runs through curtains, so a traversable verdict
// lets it drive on. Every step is reported to the trigger (mode, distance, frames) for its energy and
// time account; the simulator's RobotState.energy is the episode's metrics.energy, the trigger's counters
// give metrics.vlm_calls, vlm_fallbacks and vlm_latency_s. A planner that finds no trajectory (the map
// still unknown around the goal) leaves the robot on the expert's path until the next planning step.
// The trigger and mapping sessions (named after the episode) are closed when the policy is destroyed.
// Not thread-safe: one instance per episode.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_LAND_AIR_POLICY_H_
#define SITENAV_SERVICES_ORCHESTRATOR_LAND_AIR_POLICY_H_

#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "services/orchestrator/expert_policy.h"
#include "services/orchestrator/policy.h"

namespace sitenav::orchestrator {

class LandAirPolicy final : public Policy {
 public:
  explicit LandAirPolicy(const v1::AgentSpec& agent);
  ~LandAirPolicy() override;
  absl::Status Start(EpisodeContext& episode) override;
  // Steps itself (to render the frames the trigger and mapping need): always returns no actions.
  absl::StatusOr<std::vector<v1::Action>> Next(EpisodeContext& episode) override;

 private:
  absl::StatusOr<v1::Action> Decide(EpisodeContext& episode);
  // Plans, asks the trigger, applies its verdict; sets flight_end_ when the robot must fly.
  absl::Status PlanAndEvaluate(EpisodeContext& episode);
  absl::StatusOr<std::optional<v1::Trajectory>> Optimize(EpisodeContext& episode);
  absl::Status Integrate(EpisodeContext& episode, const v1::CameraFrame& frame);
  absl::Status Report(EpisodeContext& episode, double distance_m);
  absl::Status RecordTriggerCounters(EpisodeContext& episode);
  void KeepFrame(const v1::Observation& observation);
  double EpisodeTime(const EpisodeContext& episode) const;
  v1::Point3 Ground(const EpisodeContext& episode) const;

  ExpertPolicy land_;
  v1::ObservationSpec observe_;
  std::string camera_name_;
  std::deque<v1::Image> frames_;
  std::optional<v1::CameraFrame> latest_;
  std::vector<v1::Image> unreported_frames_;
  const uint32_t frame_count_;
  // A fly verdict: where the trajectory first rises above z_h (take off there) and where it comes back
  // down (land there).
  std::optional<v1::Point3> take_off_at_, flight_end_;
  uint32_t flight_steps_ = 0;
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
