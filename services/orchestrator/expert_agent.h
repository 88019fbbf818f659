// The expert agent of seed 004: a PD rule that follows a shortest path with discrete actions.
//
//   target  = the path point `lookahead_points` ahead of the point nearest the robot (path resampled
//             at the forward step length);
//   theta_d = atan2(dp_body.y, dp_body.x) with dp_body the target in the body frame;
//   omega_d = K_p * theta_d (K_p = 0.5 / pi per second);
//   |omega_d| <= threshold (0.05 rad/s) -> move forward, omega_d > threshold -> turn left, else right.
//
// The rule itself never stops; the expert calls STOP once the geodesic distance to the goal is below its
// stop distance (the success distance with a margin).
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EXPERT_AGENT_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EXPERT_AGENT_H_

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "Eigen/Core"

namespace sitenav::orchestrator {

enum class DiscreteAction { kMoveForward, kTurnLeft, kTurnRight, kStop };

struct ExpertParams {
  double yaw_rate_gain_per_s = 0.5 / 3.14159265358979323846;  // K_p
  double yaw_rate_threshold_rad_per_s = 0.05;
  int lookahead_points = 2;
  double point_spacing_m = 0.25;  // resampling of the path: the profile's forward step
};

// `path` with consecutive points at most `spacing_m` apart (the original points kept, in order).
std::vector<Eigen::Vector3d> ResamplePath(const std::vector<Eigen::Vector3d>& path, double spacing_m);

// The PD rule's action for a robot at `position` with heading `yaw_rad` following `path` (robot to goal,
// world frame). An empty path gives kStop.
DiscreteAction ExpertAction(const std::vector<Eigen::Vector3d>& path, const Eigen::Vector3d& position,
                            double yaw_rad, const ExpertParams& params);

// Collision recovery around the rule (not in seed 004): the rule heads up to its threshold off the path,
// so it can drive into a column or a clutter corner the path grazes, and a forward step the body cannot
// take would then repeat until the step budget ends. After a blocked forward step (the collision count
// rose and the robot moved less than half a step) it turns away and steps on: attempt k heads 2, 2, 4,
// 4 ... 12 turn steps off the heading first blocked (30, 60 ... 180 degrees on the seeds' profiles),
// towards the side of the path's next point first, alternating sides, then moves forward twice; the
// sequence repeats while blocked and ends once the robot is 1 m from where it was first blocked. One per
// episode; not thread-safe.
class CollisionRecovery {
 public:
  // The action to take instead of the rule's now, if any. `bearing_rad`: the path's next point relative
  // to the heading (counter-clockwise positive); `step_m`: the forward step length.
  std::optional<DiscreteAction> Override(const Eigen::Vector3d& position, uint32_t collision_count, double bearing_rad,
                                         double step_m);
  // Records the action taken from `position` with the collision count before it.
  void Took(DiscreteAction action, const Eigen::Vector3d& position, uint32_t collision_count);
  // Recovery attempts since the robot was last free.
  int attempts() const { return attempts_; }

 private:
  std::optional<std::pair<Eigen::Vector3d, uint32_t>> forward_from_;  // the last action was a forward step
  std::deque<DiscreteAction> queued_;
  int attempts_ = 0;
  int offset_ = 0;  // turn steps left of the heading first blocked
  bool first_left_ = true;
  Eigen::Vector3d blocked_at_ = Eigen::Vector3d::Zero();
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EXPERT_AGENT_H_
