#include "services/mode_decision/vlm_query_gate.h"

namespace sitenav::trigger {

QueryDecision VlmQueryGate::Decide(const ControlStep& step) {
  // The no-progress count runs under every policy, so that the answer reports it.
  if (step.subtask_started || !reference_distance_m_.has_value()) {
    reference_distance_m_ = step.distance_to_goal_m;
    steps_without_progress_ = 0;
  } else if (step.distance_to_goal_m <= *reference_distance_m_ - policy_.min_progress_m()) {
    reference_distance_m_ = step.distance_to_goal_m;
    steps_without_progress_ = 0;
  } else {
    ++steps_without_progress_;
  }

  QueryDecision decision;
  const uint32_t k = policy_.no_progress_steps();
  if (policy_.every_step()) {
    decision.cause = v1::VLM_QUERY_CAUSE_EVERY_STEP;
  } else if (step.subtask_started && policy_.at_subtask_start()) {
    decision.cause = v1::VLM_QUERY_CAUSE_SUBTASK_START;
  } else if (step.collided && policy_.after_collision()) {
    decision.cause = v1::VLM_QUERY_CAUSE_COLLISION;
  } else if (k > 0 && steps_without_progress_ >= k) {
    decision.cause = v1::VLM_QUERY_CAUSE_NO_PROGRESS;
  } else if (step.queued_actions == 0 && policy_.when_actions_exhausted()) {
    decision.cause = v1::VLM_QUERY_CAUSE_ACTIONS_EXHAUSTED;
  }
  decision.query = decision.cause != v1::VLM_QUERY_CAUSE_NOT_NEEDED;
  decision.steps_without_progress = steps_without_progress_;
  if (decision.query) {
    // A fresh look: count anew from here.
    steps_without_progress_ = 0;
    reference_distance_m_ = step.distance_to_goal_m;
  }
  return decision;
}

}  // namespace sitenav::trigger
