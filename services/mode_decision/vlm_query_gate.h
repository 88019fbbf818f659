// When the walking robot's control step needs a VLM call (seed 000's control loop; a call per step is
// slow and costly, so only some steps ask): at a sub-task start, when the queued actions are used up,
// after a collision, after k steps without progress toward the local goal, or at every step.
//
//   VlmQueryGate gate(EffectiveQueryPolicy(config.query_policy()));
//   QueryDecision d = gate.Decide({.subtask_started = true, .queued_actions = 0, .distance_to_goal_m = 7.2});
//   if (d.query) ... ask the VLM; record d.cause in the episode trace ...
//
// Progress is a decrease of the distance to the local goal by at least min_progress_m below the distance
// at the last progress (or at the sub-task start), so slow steady progress counts too. Any query resets
// the no-progress count: the VLM has just had a fresh look. When several causes hold, the most specific
// is reported: sub-task start, collision, no progress, actions used up. Not thread-safe.
#ifndef SITENAV_SERVICES_MODE_DECISION_VLM_QUERY_GATE_H_
#define SITENAV_SERVICES_MODE_DECISION_VLM_QUERY_GATE_H_

#include <cstdint>
#include <optional>

#include "sitenav/v1/trigger.pb.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::trigger {

// One control step as the walking robot reports it.
struct ControlStep {
  bool subtask_started = false;
  uint32_t queued_actions = 0;
  bool collided = false;
  // Distance to the sub-task's local goal now, in metres (finite, >= 0).
  double distance_to_goal_m = 0.0;
};

struct QueryDecision {
  bool query = false;
  v1::VlmQueryCause cause = v1::VLM_QUERY_CAUSE_NOT_NEEDED;
  uint32_t steps_without_progress = 0;
};

class VlmQueryGate {
 public:
  // `policy` with its defaults filled in (see EffectiveQueryPolicy in trigger_session.h).
  explicit VlmQueryGate(const v1::VlmQueryPolicy& policy) : policy_(policy) {}

  QueryDecision Decide(const ControlStep& step);

 private:
  const v1::VlmQueryPolicy policy_;
  std::optional<double> reference_distance_m_;  // distance at the last progress or sub-task start
  uint32_t steps_without_progress_ = 0;
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_VLM_QUERY_GATE_H_
