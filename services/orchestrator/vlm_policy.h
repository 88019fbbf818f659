// The VLM agent of inspection episodes (seed 000 section 2.3). Start plans the route (route_stage.h);
// then each control step observes (the profile's first navigation camera: RGB for the video memory of
// the last m frames, depth and semantics for the structured context), decides whether to ask the VLM
// (the trigger service's ShouldQueryVlm when Downstream::trigger is set; else at a sub-task's start,
// when the queued actions are used up and after a collision), asks DecideActions for up to L actions
// with the frames, the last omega rationales, the sub-task, its scene instructions and the local goal,
// and executes one action. A done flag advances the sub-task (SubtaskAdvanced event); after the last one
// the agent calls STOP.
//
// The local goal given in the structured context is the next point of the chosen route inside the
// current sub-task: points before, in and beyond each door (BIM doors), a line-up point, the foot and
// head of each stair flight (BIM stairs), space centres, and the episode's goal at the end. Points are
// passed once the robot comes near them. The runner gives the VLM agent's navigation camera depth and
// semantics (episode_runner.cc), which only the structured context carries.
//
// Answers without actions (fallbacks, a VLM call past its deadline) move nothing; three in a row end
// the episode FAILED with the VLM named. Not thread-safe: one instance per episode.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_VLM_POLICY_H_
#define SITENAV_SERVICES_ORCHESTRATOR_VLM_POLICY_H_

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "services/orchestrator/policy.h"

namespace sitenav::orchestrator {

class VlmPolicy final : public Policy {
 public:
  // A point of the route, world frame, and how near it the robot has to come to pass it.
  struct RoutePoint {
    v1::Point3 at;
    double pass_m = 0.5;
  };

  explicit VlmPolicy(const v1::VlmAgentConfig& config);
  ~VlmPolicy() override;  // closes the trigger session, when one was opened
  absl::Status Start(EpisodeContext& episode) override;
  absl::StatusOr<std::vector<v1::Action>> Next(EpisodeContext& episode) override;

 private:
  absl::Status OpenTrigger(EpisodeContext& episode);
  absl::StatusOr<v1::VlmQueryCause> QueryCause(EpisodeContext& episode, double local_goal_m);
  absl::Status Ask(EpisodeContext& episode, v1::VlmQueryCause cause, const v1::Point3& local_goal);
  absl::Status AdvanceSubtask(EpisodeContext& episode);
  void KeepFrame(const v1::Observation& observation);
  // The current sub-task's next route point, world frame; passes points the robot has reached.
  v1::Point3 LocalGoal(const EpisodeContext& episode);

  const v1::VlmAgentConfig config_;
  const uint32_t frame_count_, actions_per_call_, memory_capacity_;
  v1::ObservationSpec observe_;
  v1::CameraSpec camera_;
  std::deque<v1::Image> frames_;
  v1::CameraFrame latest_;
  std::deque<std::string> memory_;
  std::deque<v1::Action> queued_;
  // Route points of each sub-task, world frame; the last one is the sub-task's end.
  std::vector<std::vector<RoutePoint>> points_;
  size_t subtask_ = 0, point_ = 0;
  bool subtask_started_ = true, collided_ = false;
  int empty_answers_ = 0;
  std::shared_ptr<v1::TriggerService::StubInterface> trigger_;
  std::string trigger_session_;
  absl::Duration trigger_timeout_;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_VLM_POLICY_H_
