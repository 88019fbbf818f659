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

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EXPERT_AGENT_H_
