// The seed 004 PD rule: action choice by the desired yaw rate, and a kinematic robot that follows an
// L-shaped path with the ObjectNav agent's and the quadruped's discrete actions to its end.
#include "services/orchestrator/expert_agent.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "gtest/gtest.h"

namespace sitenav::orchestrator {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<Eigen::Vector3d> Line(const Eigen::Vector3d& from, const Eigen::Vector3d& to) { return {from, to}; }

TEST(ExpertAgentTest, ActionFollowsTheDesiredYawRate) {
  const ExpertParams params;
  const Eigen::Vector3d origin(0, 0, 0);
  // Straight ahead, and 10 degrees off: omega_d = 0.5 / pi * 0.1745 = 0.028 <= 0.05.
  EXPECT_EQ(ExpertAction(Line(origin, {5, 0, 0}), origin, 0.0, params), DiscreteAction::kMoveForward);
  EXPECT_EQ(ExpertAction(Line(origin, {5, 0, 0}), origin, 10 * kPi / 180, params), DiscreteAction::kMoveForward);
  // 20 degrees: omega_d = 0.056 > 0.05; the target is to the right of a robot turned left of it.
  EXPECT_EQ(ExpertAction(Line(origin, {5, 0, 0}), origin, 20 * kPi / 180, params), DiscreteAction::kTurnRight);
  EXPECT_EQ(ExpertAction(Line(origin, {5, 0, 0}), origin, -20 * kPi / 180, params), DiscreteAction::kTurnLeft);
  EXPECT_EQ(ExpertAction(Line(origin, {0, 5, 0}), origin, 0.0, params), DiscreteAction::kTurnLeft);
  EXPECT_EQ(ExpertAction(Line(origin, {0, -5, 0}), origin, 0.0, params), DiscreteAction::kTurnRight);
  // Behind: either turn, never forward.
  EXPECT_NE(ExpertAction(Line(origin, {-5, 0.1, 0}), origin, 0.0, params), DiscreteAction::kMoveForward);
  EXPECT_EQ(ExpertAction({}, origin, 0.0, params), DiscreteAction::kStop);
  // A higher threshold tolerates the 20 degrees.
  ExpertParams lax = params;
  lax.yaw_rate_threshold_rad_per_s = 0.1;
  EXPECT_EQ(ExpertAction(Line(origin, {5, 0, 0}), origin, 20 * kPi / 180, lax), DiscreteAction::kMoveForward);
}

TEST(ExpertAgentTest, ResampledPathKeepsCornersAndSpacing) {
  const std::vector<Eigen::Vector3d> path = {{0, 0, 0}, {1, 0, 0}, {1, 0.55, 0}};
  const auto points = ResamplePath(path, 0.25);
  ASSERT_EQ(points.size(), 1u + 4u + 3u);
  EXPECT_TRUE(points[4].isApprox(Eigen::Vector3d(1, 0, 0)));
  for (size_t i = 1; i < points.size(); ++i) EXPECT_LE((points[i] - points[i - 1]).norm(), 0.25 + 1e-12);
  EXPECT_TRUE(points.back().isApprox(path.back()));
}

// Drives a kinematic robot (exact forward steps and turns) with the rule, re-planning the rest of the
// path from the robot each step like the orchestrator does, until it is within `stop_m` of the goal.
int Follow(const std::vector<Eigen::Vector3d>& corners, double step_m, double turn_rad, double stop_m,
           Eigen::Vector3d* end) {
  Eigen::Vector3d position = corners.front();
  double yaw = -kPi / 2;  // starts facing away from the first leg
  ExpertParams params;
  params.point_spacing_m = step_m;
  size_t leg = 1;
  for (int step = 0; step < 1000; ++step) {
    if ((position - corners.back()).norm() < stop_m) {
      *end = position;
      return step;
    }
    // The remaining path: the robot, then the corners not passed yet.
    while (leg + 1 < corners.size() && (position - corners[leg]).head<2>().norm() < step_m) ++leg;
    std::vector<Eigen::Vector3d> rest = {position};
    rest.insert(rest.end(), corners.begin() + static_cast<long>(leg), corners.end());
    switch (ExpertAction(rest, position, yaw, params)) {
      case DiscreteAction::kMoveForward:
        position += step_m * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0);
        break;
      case DiscreteAction::kTurnLeft:
        yaw += turn_rad;
        break;
      case DiscreteAction::kTurnRight:
        yaw -= turn_rad;
        break;
      case DiscreteAction::kStop:
        *end = position;
        return step;
    }
  }
  *end = position;
  return -1;
}

TEST(ExpertAgentTest, FollowsAnLShapedPathToItsEnd) {
  const std::vector<Eigen::Vector3d> corners = {{0, 0, 0}, {6, 0, 0}, {6, 4.5, 0}, {2.5, 4.5, 0}};
  const double length = 6 + 4.5 + 3.5;
  struct Profile {
    double step_m, turn_deg;
  };
  for (const Profile p : {Profile{0.25, 30}, Profile{0.3, 15}, Profile{0.075, 35}}) {
    Eigen::Vector3d end;
    const int steps = Follow(corners, p.step_m, p.turn_deg * kPi / 180, 0.9, &end);
    ASSERT_GT(steps, 0) << "step " << p.step_m << " turn " << p.turn_deg << " never arrived, at " << end.transpose();
    EXPECT_LT((end - corners.back()).norm(), 0.9);
    // Close to the path's length: forward steps at most 20% above (length - stop) / step, plus turns.
    const int forward_bound = static_cast<int>(1.2 * length / p.step_m);
    EXPECT_LT(steps, forward_bound + 60) << "step " << p.step_m;
  }
}

// A column the path grazes but the body cannot pass as the rule heads (the navmesh's erosion and the
// body differ): without recovery the rule repeats the blocked forward step; with it the robot gets by.
int PastAColumn(bool recover, Eigen::Vector3d* end, int* attempts) {
  const Eigen::Vector3d goal(4, 0, 0), column(1.0, 0.12, 0);
  const double step_m = 0.25, turn_rad = 15 * kPi / 180, clearance_m = 0.4;  // column radius + body radius
  ExpertParams params;
  params.point_spacing_m = step_m;
  CollisionRecovery recovery;
  Eigen::Vector3d position(0, 0, 0);
  double yaw = 0;
  uint32_t collisions = 0;
  for (int step = 0; step < 300; ++step) {
    if ((position - goal).norm() < 0.5) {
      *end = position;
      return step;
    }
    DiscreteAction action = ExpertAction({position, goal}, position, yaw, params);
    const double bearing = std::remainder(std::atan2(goal.y() - position.y(), goal.x() - position.x()) - yaw, 2 * kPi);
    if (recover) {
      if (const auto a = recovery.Override(position, collisions, bearing, step_m)) action = *a;
      recovery.Took(action, position, collisions);
    }
    if (action == DiscreteAction::kMoveForward) {
      const Eigen::Vector3d next = position + step_m * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0);
      // Blocked without sliding: the sub-step into the column does not happen.
      if ((next - column).head<2>().norm() < clearance_m) {
        ++collisions;
      } else {
        position = next;
      }
    } else if (action == DiscreteAction::kTurnLeft) {
      yaw += turn_rad;
    } else if (action == DiscreteAction::kTurnRight) {
      yaw -= turn_rad;
    }
    *attempts = std::max(*attempts, recovery.attempts());
  }
  *end = position;
  return -1;
}

TEST(ExpertAgentTest, CollisionRecoveryGetsPastWhatBlocksTheRule) {
  Eigen::Vector3d end;
  int attempts = 0;
  EXPECT_EQ(PastAColumn(false, &end, &attempts), -1) << "the rule alone is stuck at " << end.transpose();
  EXPECT_LT(end.x(), 1.0);
  const int steps = PastAColumn(true, &end, &attempts);
  ASSERT_GT(steps, 0) << "stuck at " << end.transpose();
  EXPECT_LT(steps, 60);
  EXPECT_GE(attempts, 1);
}

TEST(ExpertAgentTest, CollisionRecoveryTurnsTowardsThePathFirstThenTheOtherWay) {
  CollisionRecovery recovery;
  const Eigen::Vector3d at(0, 0, 0);
  EXPECT_FALSE(recovery.Override(at, 0, 0.1, 0.25).has_value()) << "nothing blocked yet";
  recovery.Took(DiscreteAction::kMoveForward, at, 0);
  // Blocked (one more collision, no motion), the path's next point on the left: two left turns, two steps.
  std::vector<DiscreteAction> taken;
  std::optional<DiscreteAction> a = recovery.Override(at, 1, 0.1, 0.25);
  while (a) {
    taken.push_back(*a);
    recovery.Took(*a, at, 1);
    if (taken.size() == 3) break;  // the first recovery step forward
    a = recovery.Override(at, 1, 0.1, 0.25);
  }
  EXPECT_EQ(taken, (std::vector<DiscreteAction>{DiscreteAction::kTurnLeft, DiscreteAction::kTurnLeft,
                                                DiscreteAction::kMoveForward}));
  // That step is blocked too: the second attempt turns right, twice.
  EXPECT_EQ(recovery.Override(at, 2, 0.1, 0.25), DiscreteAction::kTurnRight);
  EXPECT_EQ(recovery.attempts(), 2);
  // A forward step that moves (a slide along the column counts) is no block; 1 m away recovery ends.
  recovery.Took(DiscreteAction::kMoveForward, at, 2);
  const Eigen::Vector3d far(1.2, 0, 0);
  EXPECT_EQ(recovery.Override(far, 3, 0.1, 0.25), std::nullopt);
  EXPECT_EQ(recovery.attempts(), 0);
}

}  // namespace
}  // namespace sitenav::orchestrator
