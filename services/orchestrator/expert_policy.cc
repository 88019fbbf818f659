#include "services/orchestrator/expert_policy.h"

#include <algorithm>
#include <cmath>

#include "common/geometry_proto.h"
#include "common/status.h"

namespace sitenav::orchestrator {
namespace {

v1::Action ToProto(DiscreteAction action) {
  switch (action) {
    case DiscreteAction::kMoveForward:
      return v1::ACTION_MOVE_FORWARD;
    case DiscreteAction::kTurnLeft:
      return v1::ACTION_TURN_LEFT;
    case DiscreteAction::kTurnRight:
      return v1::ACTION_TURN_RIGHT;
    case DiscreteAction::kStop:
      return v1::ACTION_STOP;
  }
  return v1::ACTION_STOP;
}

double YawOf(const v1::Pose3& pose) {
  const Eigen::Matrix3d r = FromProto(pose.orientation()).toRotationMatrix();
  return std::atan2(r(1, 0), r(0, 0));
}

}  // namespace

ExpertPolicy::ExpertPolicy(const v1::ExpertConfig& config) {
  if (config.has_yaw_rate_gain_per_s()) params_.yaw_rate_gain_per_s = config.yaw_rate_gain_per_s();
  if (config.has_yaw_rate_threshold_rad_per_s()) {
    params_.yaw_rate_threshold_rad_per_s = config.yaw_rate_threshold_rad_per_s();
  }
  if (config.has_lookahead_points()) params_.lookahead_points = static_cast<int>(config.lookahead_points());
}

absl::StatusOr<std::vector<v1::Action>> ExpertPolicy::Next(EpisodeContext& episode) {
  const v1::Point3& here = episode.state().pose().position();
  uint32_t nearest = 0;
  SITENAV_ASSIGN_OR_RETURN(const double distance_m, episode.GeodesicDistance(here, &nearest));
  // Stop with a margin inside the success distance, as habitat's shortest-path follower does.
  if (distance_m < 0.8 * episode.success_distance_m() || !std::isfinite(distance_m)) {
    return std::vector<v1::Action>{v1::ACTION_STOP};
  }
  const v1::Point3& goal = episode.goals()[std::min<size_t>(nearest, episode.goals().size() - 1)];
  SITENAV_ASSIGN_OR_RETURN(const std::vector<Eigen::Vector3d> path, episode.ShortestPath(here, goal));
  ExpertParams params = params_;
  const double step_m = episode.profile().action_space().forward_step_m();
  params.point_spacing_m = step_m > 0 ? step_m : 0.25;
  *episode.pending_step()->mutable_waypoint() = goal;
  const Eigen::Vector3d position = FromProto(here);
  const double yaw = YawOf(episode.state().pose());
  DiscreteAction action = ExpertAction(path, position, yaw, params);
  double bearing = 0.0;  // of the path's next point
  if (path.size() >= 2) {
    const Eigen::Vector2d next = (path[1] - position).head<2>().norm() > 1e-3 ? (path[1] - position).head<2>()
                                                                              : (path.back() - position).head<2>();
    bearing = std::remainder(std::atan2(next.y(), next.x()) - yaw, 2 * 3.14159265358979323846);
  }
  const uint32_t collisions = episode.state().collision_count();
  if (const std::optional<DiscreteAction> recovering =
          recovery_.Override(position, collisions, bearing, params.point_spacing_m)) {
    action = *recovering;
  }
  recovery_.Took(action, position, collisions);
  return std::vector<v1::Action>{ToProto(action)};
}

}  // namespace sitenav::orchestrator
