#include "services/vlm_proxy/baseline.h"

#include <cmath>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sitenav::vlm {
namespace {

using ::testing::ElementsAre;

constexpr int kW = 160;
constexpr int kH = 120;
constexpr double kHfov = M_PI / 2;  // f = 80 px

// A flat wall `z` metres ahead filling the image, with an opening (no return) where body-frame lateral
// offsets lie in [open_from, open_to] (left positive) at the wall's distance.
DepthView Wall(float z, double open_from = 1e9, double open_to = 1e9) {
  DepthView view{kW, kH, std::vector<float>(kW * kH, z), kHfov};
  const double f = (kW / 2.0) / std::tan(kHfov / 2);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      const double lateral = -(u + 0.5 - kW / 2.0) / f * z;
      if (lateral >= open_from && lateral <= open_to) view.depth_m[v * kW + u] = 0.0f;
    }
  }
  return view;
}

DecideActionsInput Input() {
  DecideActionsInput input;
  input.forward_step_m = 0.25;
  input.turn_angle_deg = 30;
  input.max_actions = 2;
  return input;
}

TEST(BaselineTest, FreeDepthIsTheNearestPointInTheBodysCorridor) {
  EXPECT_NEAR(FreeDepthAhead(Wall(2.0f), 0.3), 2.0, 1e-6);
  // An opening 0.5-1.5 m to the left: the straight corridor still meets the wall, the left one does not.
  const DepthView door = Wall(1.0f, 0.4, 1.6);
  EXPECT_NEAR(FreeDepthAhead(door, 0.3), 1.0, 1e-6);
  EXPECT_TRUE(std::isinf(FreeDepthAhead(door, 0.3, 1.0)));
  EXPECT_TRUE(std::isinf(FreeDepthAhead(DepthView{}, 0.3)));
}

TEST(BaselineTest, DoneWithinTheGoalRadius) {
  BaselineContext context;
  context.goal_in_body = Eigen::Vector2d(0.3, 0.1);
  const DecideActionsAnswer answer = BaselineDecideActions(Input(), context);
  EXPECT_TRUE(answer.subtask_done);
  EXPECT_TRUE(answer.actions.empty());
  EXPECT_NE(answer.rationale.find("baseline"), std::string::npos);
}

TEST(BaselineTest, TurnsTowardTheGoalThenWalks) {
  BaselineContext context;
  context.goal_in_body = Eigen::Vector2d(0.0, -3.0);  // 90 deg to the right
  EXPECT_THAT(BaselineDecideActions(Input(), context).actions, ElementsAre(NavAction::kTurnRight, NavAction::kTurnRight));
  context.goal_in_body = Eigen::Vector2d(2.0, 0.5);  // 14 deg left: within half a turn of 30 deg
  context.depth = Wall(5.0f);
  EXPECT_THAT(BaselineDecideActions(Input(), context).actions,
              ElementsAre(NavAction::kMoveForward, NavAction::kMoveForward));
  // No more steps than the goal is away.
  context.goal_in_body = Eigen::Vector2d(0.8, 0.0);
  DecideActionsInput one = Input();
  one.max_actions = 5;
  EXPECT_EQ(BaselineDecideActions(one, context).actions.size(), 3u);
}

TEST(BaselineTest, BlockedItTurnsTowardTheOpening) {
  BaselineContext context;
  context.goal_in_body = Eigen::Vector2d(4.0, 0.0);
  context.depth = Wall(0.4f, 0.35, 2.0);  // wall close ahead, a doorway on the left
  DecideActionsAnswer answer = BaselineDecideActions(Input(), context);
  EXPECT_THAT(answer.actions, ElementsAre(NavAction::kTurnLeft));
  context.depth = Wall(0.4f, -2.0, -0.35);  // the doorway on the right
  EXPECT_THAT(BaselineDecideActions(Input(), context).actions, ElementsAre(NavAction::kTurnRight));
}

TEST(BaselineTest, OnlyAllowedActions) {
  BaselineContext context;
  context.goal_in_body = Eigen::Vector2d(0.0, 3.0);
  DecideActionsInput input = Input();
  input.allowed_actions = {NavAction::kMoveForward, NavAction::kTurnRight, NavAction::kStop};
  EXPECT_TRUE(BaselineDecideActions(input, context).actions.empty()) << "no TURN_LEFT in this robot's set";
}

TEST(BaselineTest, FreeDepthTowardAHeadingLooksAlongItsOwnCorridor) {
  // A wall 2 m ahead with an opening 0.5-1.5 m to the left: 30 deg left the corridor reaches the opening.
  const DepthView door = Wall(2.0f, 0.5, 1.5);
  EXPECT_NEAR(FreeDepthToward(door, 0.3, 0.0), FreeDepthAhead(door, 0.3), 1e-9);
  EXPECT_NEAR(FreeDepthToward(Wall(2.0f), 0.3, 0.0), 2.0, 1e-6);
  // 30 deg off, the wall 2 m ahead meets the corridor's near edge at 2 / cos(30) - 0.2 tan(30) along it.
  EXPECT_NEAR(FreeDepthToward(Wall(2.0f), 0.2, M_PI / 6), 2.0 / std::cos(M_PI / 6) - 0.2 * std::tan(M_PI / 6), 0.02);
  EXPECT_TRUE(std::isinf(FreeDepthToward(door, 0.3, std::atan2(1.0, 2.0))));
}

TEST(BaselineTest, AroundAnObstacleItTakesTheClearHeadingNearestTheGoal) {
  BaselineContext context;
  context.goal_in_body = Eigen::Vector2d(4.0, 0.0);
  // A pillar 0.5 m wide 0.5 m straight ahead, open elsewhere (no return = far): turn to a side.
  DepthView view{kW, kH, std::vector<float>(kW * kH, 0.0f), kHfov};
  const double f = (kW / 2.0) / std::tan(kHfov / 2);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      if (std::abs(-(u + 0.5 - kW / 2.0) / f * 0.5) <= 0.25) view.depth_m[v * kW + u] = 0.5f;
    }
  }
  context.depth = view;
  DecideActionsInput input = Input();
  input.turn_angle_deg = 15;
  const DecideActionsAnswer first = BaselineDecideActions(input, context);
  ASSERT_FALSE(first.actions.empty());
  EXPECT_NE(first.actions[0], NavAction::kMoveForward) << first.rationale;
  EXPECT_NE(first.rationale.find("[detour"), std::string::npos) << first.rationale;
  // The detour keeps its side: with the goal now off to the other side of the view, no turning back.
  input.memory = {first.rationale};
  context.goal_in_body = Eigen::Vector2d(4.0, first.actions[0] == NavAction::kTurnLeft ? -1.2 : 1.2);
  const DecideActionsAnswer second = BaselineDecideActions(input, context);
  ASSERT_FALSE(second.actions.empty());
  const NavAction back = first.actions[0] == NavAction::kTurnLeft ? NavAction::kTurnRight : NavAction::kTurnLeft;
  EXPECT_NE(second.actions[0], back) << second.rationale;
}

}  // namespace
}  // namespace sitenav::vlm
