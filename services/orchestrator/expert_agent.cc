#include "services/orchestrator/expert_agent.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sitenav::orchestrator {

std::vector<Eigen::Vector3d> ResamplePath(const std::vector<Eigen::Vector3d>& path, double spacing_m) {
  if (path.size() < 2 || !(spacing_m > 0.0)) return path;
  std::vector<Eigen::Vector3d> out = {path.front()};
  for (size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d delta = path[i] - path[i - 1];
    const int pieces = std::max(1, static_cast<int>(std::ceil(delta.norm() / spacing_m)));
    for (int k = 1; k <= pieces; ++k) out.push_back(path[i - 1] + delta * (static_cast<double>(k) / pieces));
  }
  return out;
}

DiscreteAction ExpertAction(const std::vector<Eigen::Vector3d>& path, const Eigen::Vector3d& position,
                            double yaw_rad, const ExpertParams& params) {
  if (path.empty()) return DiscreteAction::kStop;
  const std::vector<Eigen::Vector3d> points = ResamplePath(path, params.point_spacing_m);
  // The nearest point in the ground plane (stairs keep the path above or below the body frame).
  size_t nearest = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < points.size(); ++i) {
    const double d = (points[i] - position).head<2>().squaredNorm();
    if (d < best) {
      best = d;
      nearest = i;
    }
  }
  size_t target = std::min(points.size() - 1, nearest + static_cast<size_t>(std::max(1, params.lookahead_points)));
  // Skip targets on top of the robot (a path that starts where the robot stands).
  while (target + 1 < points.size() && (points[target] - position).head<2>().norm() < 1e-3) ++target;
  const Eigen::Vector2d dp = (points[target] - position).head<2>();
  if (dp.norm() < 1e-6) return DiscreteAction::kMoveForward;
  // Body frame: R^T dp for a rotation about +Z by yaw.
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  const double bx = c * dp.x() + s * dp.y();
  const double by = -s * dp.x() + c * dp.y();
  const double omega = params.yaw_rate_gain_per_s * std::atan2(by, bx);
  if (omega > params.yaw_rate_threshold_rad_per_s) return DiscreteAction::kTurnLeft;
  if (omega < -params.yaw_rate_threshold_rad_per_s) return DiscreteAction::kTurnRight;
  return DiscreteAction::kMoveForward;
}

namespace {
// Recovery ends this far from where the robot was first blocked, in metres.
constexpr double kRecoveredM = 1.0;
// At most half a turn per recovery attempt, in turn steps (15 degrees on the seeds' profiles).
constexpr int kMaxRecoveryTurns = 12;
}  // namespace

std::optional<DiscreteAction> CollisionRecovery::Override(const Eigen::Vector3d& position, uint32_t collision_count,
                                                          double bearing_rad, double step_m) {
  if (attempts_ > 0 && (position - blocked_at_).head<2>().norm() >= kRecoveredM) {
    attempts_ = 0;
    queued_.clear();
  }
  const bool blocked = forward_from_ && collision_count > forward_from_->second &&
                       (position - forward_from_->first).head<2>().norm() < 0.5 * step_m;
  if (blocked) {
    if (attempts_ == 0) {
      blocked_at_ = position;
      offset_ = 0;
      first_left_ = bearing_rad >= 0;
    }
    ++attempts_;
    // Headings 30, -30, 60, -60 ... 180 degrees off the first blocked one (path side first), then again.
    const int k = (attempts_ - 1) % (kMaxRecoveryTurns - 1);
    const int magnitude = 2 * (k / 2 + 1);
    const int target = ((k % 2 == 0) == first_left_ ? 1 : -1) * std::min(magnitude, kMaxRecoveryTurns);
    const int turns = target - offset_;
    offset_ = target;
    queued_.assign(std::abs(turns), turns > 0 ? DiscreteAction::kTurnLeft : DiscreteAction::kTurnRight);
    queued_.insert(queued_.end(), 2, DiscreteAction::kMoveForward);
  }
  if (queued_.empty()) return std::nullopt;
  const DiscreteAction next = queued_.front();
  queued_.pop_front();
  return next;
}

void CollisionRecovery::Took(DiscreteAction action, const Eigen::Vector3d& position, uint32_t collision_count) {
  forward_from_.reset();
  if (action == DiscreteAction::kMoveForward) forward_from_ = std::make_pair(position, collision_count);
}

}  // namespace sitenav::orchestrator
