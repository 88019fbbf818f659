#include "services/route_planner/hybrid_astar.h"

#include <cmath>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "services/route_planner/grid_testing.h"
#include "services/route_planner/steering_curves.h"

namespace sitenav::planner {
namespace {

using testing::CellPose;
using testing::GridFromText;

// An L-shaped corridor 1 m wide at 5 cm cells: west-east along the bottom, then north.
CostMap LCorridor() {
  std::vector<std::string> rows(80, std::string(80, '#'));
  for (int r = 0; r < 80; ++r) {
    for (int c = 0; c < 80; ++c) {
      const bool bottom = r >= 60 && r < 80 && c >= 0 && c < 80;
      const bool east = c >= 60 && r >= 0;
      if ((bottom && r < 79 && c > 0) || (east && c < 79 && r > 0 && r < 79)) rows[r][c] = '.';
    }
  }
  return GridFromText(rows, 0.05);
}

// Heading change between consecutive poses never exceeds what the minimum radius allows over their
// distance (with the slack of chord versus arc); returns the largest ratio found.
double MaxCurvatureRatio(const std::vector<Pose2>& poses, double radius) {
  double worst = 0;
  for (size_t i = 1; i < poses.size(); ++i) {
    const double ds = (poses[i].xy() - poses[i - 1].xy()).norm();
    const double dyaw = std::abs(WrapAngle(poses[i].yaw - poses[i - 1].yaw));
    if (ds < 1e-9) {
      EXPECT_LT(dyaw, 1e-9) << "turn on the spot at pose " << i;
      continue;
    }
    worst = std::max(worst, dyaw * radius / ds);
  }
  return worst;
}

void ExpectFeasible(const CostMap& costs, const GridPath& path, double radius) {
  EXPECT_EQ(testing::FirstCollision(costs, path.poses, false, costs.resolution_m() / 4), -1);
  EXPECT_LE(MaxCurvatureRatio(path.poses, radius), 1.01);
  for (size_t i = 1; i < path.poses.size(); ++i) {
    EXPECT_LE((path.poses[i].xy() - path.poses[i - 1].xy()).norm(), costs.resolution_m() + 1e-9);
  }
}

TEST(HybridAStarTest, OpenFloorWithHeadingConstraint) {
  const CostMap costs = GridFromText(std::vector<std::string>(60, std::string(60, '.')), 0.05);
  const Pose2 start{0.5, 0.5, 0.0}, goal{2.5, 2.5, M_PI};  // ends facing west
  HybridAStarOptions options;
  options.min_turning_radius_m = 0.4;
  options.goal_yaw_tolerance_rad = 0.1;
  const GridPath path = PlanHybridAStar(costs, start, goal, options);
  ASSERT_EQ(path.status, PlanStatus::kSucceeded) << path.message;
  ExpectFeasible(costs, path, 0.4);
  EXPECT_NEAR(path.poses.back().x, goal.x, 1e-6);
  EXPECT_NEAR(path.poses.back().y, goal.y, 1e-6);
  EXPECT_LT(std::abs(WrapAngle(path.poses.back().yaw - goal.yaw)), 0.1 + 1e-9);
  EXPECT_NEAR(path.poses.front().yaw, 0.0, 1e-12);
  // Never shorter than the obstacle-free Dubins curve.
  EXPECT_GE(path.length_m, ShortestDubins(start, goal, 0.4).length_m() - 0.05);
}

TEST(HybridAStarTest, TurnsTheCornerOfACorridorWithoutTouchingIt) {
  InflationOptions inflation;
  inflation.inscribed_radius_m = 0.2;
  const CostMap costs = Inflate(LCorridor(), inflation);
  const Pose2 start = CellPose(costs, 5, 70, 0.0), goal = CellPose(costs, 70, 5, M_PI / 2);
  for (bool reverse : {false, true}) {
    HybridAStarOptions options;
    options.min_turning_radius_m = 0.5;
    options.allow_reverse = reverse;
    const GridPath path = PlanHybridAStar(costs, start, goal, options);
    ASSERT_EQ(path.status, PlanStatus::kSucceeded) << path.message;
    ExpectFeasible(costs, path, 0.5);
    // Close to the corridor's centre-line length (3.25 m east, 3.25 m north, minus the cut corner).
    EXPECT_GT(path.length_m, 5.5);
    EXPECT_LT(path.length_m, 7.5);
    EXPECT_GT(path.expanded_nodes, 10u);
  }
}

TEST(HybridAStarTest, DeadEndNeedsReverse) {
  // A corridor 0.45 m wide (too narrow to turn with r = 0.4), closed at the east; the robot faces the
  // closed end and must go west.
  std::vector<std::string> rows(13, std::string(60, '#'));
  for (int r = 2; r < 11; ++r) {
    for (int c = 1; c < 59; ++c) rows[r][c] = '.';
  }
  const CostMap costs = GridFromText(rows, 0.05);
  const Pose2 start = CellPose(costs, 50, 6, 0.0), goal = CellPose(costs, 5, 6, 0.0);
  HybridAStarOptions options;
  options.min_turning_radius_m = 0.4;
  options.goal_yaw_tolerance_rad = 0.2;  // and arrive facing east, as it started
  GridPath forward = PlanHybridAStar(costs, start, goal, options);
  EXPECT_EQ(forward.status, PlanStatus::kNoValidPath) << forward.message;
  options.allow_reverse = true;
  GridPath reverse = PlanHybridAStar(costs, start, goal, options);
  ASSERT_EQ(reverse.status, PlanStatus::kSucceeded) << reverse.message;
  ExpectFeasible(costs, reverse, 0.4);
  EXPECT_NEAR(reverse.length_m, 2.25, 0.1);
  // Driving backwards: the heading points east while the path goes west.
  const Pose2& mid = reverse.poses[reverse.poses.size() / 2];
  EXPECT_LT(std::abs(WrapAngle(mid.yaw)), 0.3);
}

TEST(HybridAStarTest, EndpointFailuresAndNoPath) {
  const CostMap costs = GridFromText({"##########", "#....#...#", "#....#...#", "##########"}, 0.1);
  HybridAStarOptions options;
  options.min_turning_radius_m = 0.2;
  EXPECT_EQ(PlanHybridAStar(costs, {-1, 0, 0}, CellPose(costs, 2, 1), options).status, PlanStatus::kStartOutsideMap);
  EXPECT_EQ(PlanHybridAStar(costs, CellPose(costs, 2, 1), {0.5, 9, 0}, options).status, PlanStatus::kGoalOutsideMap);
  EXPECT_EQ(PlanHybridAStar(costs, CellPose(costs, 0, 0), CellPose(costs, 2, 1), options).status,
            PlanStatus::kStartOccupied);
  EXPECT_EQ(PlanHybridAStar(costs, CellPose(costs, 2, 1), CellPose(costs, 5, 1), options).status,
            PlanStatus::kGoalOccupied);
  const GridPath none = PlanHybridAStar(costs, CellPose(costs, 2, 1), CellPose(costs, 7, 1), options);
  EXPECT_EQ(none.status, PlanStatus::kNoValidPath);
  EXPECT_TRUE(none.poses.empty());
}

TEST(HybridAStarTest, TimeoutAndCancelReturnPartialPaths) {
  InflationOptions inflation;
  inflation.inscribed_radius_m = 0.2;
  const CostMap costs = Inflate(LCorridor(), inflation);
  const Pose2 start = CellPose(costs, 5, 70, 0.0), goal = CellPose(costs, 70, 5, M_PI / 2);
  HybridAStarOptions options;
  options.min_turning_radius_m = 0.5;
  // Count the clock reads of a full search (one per search step with poll_every = 1), then let time
  // run out ten steps before the end.
  int reads = 0;
  SearchControl control;
  control.poll_every = 1;
  control.now_s = [&] { return ++reads, 0.0; };
  ASSERT_EQ(PlanHybridAStar(costs, start, goal, options, control).status, PlanStatus::kSucceeded);
  const int total = reads;
  reads = 0;
  control.time_budget_s = 0.5;
  control.now_s = [&] { return ++reads < total - 10 ? 0.0 : 1.0; };
  GridPath path = PlanHybridAStar(costs, start, goal, options, control);
  ASSERT_EQ(path.status, PlanStatus::kTimeout) << path.message;
  EXPECT_TRUE(path.is_partial);
  ASSERT_GT(path.poses.size(), 2u);
  EXPECT_NEAR(path.poses.front().x, start.x, 1e-12);
  EXPECT_LT((path.poses.back().xy() - goal.xy()).norm(), (start.xy() - goal.xy()).norm());
  ExpectFeasible(costs, path, 0.5);

  SearchControl cancel;
  cancel.is_cancelled = [] { return true; };
  path = PlanHybridAStar(costs, start, goal, options, cancel);
  EXPECT_EQ(path.status, PlanStatus::kCancelled);
  EXPECT_TRUE(path.is_partial);
  EXPECT_FALSE(path.poses.empty());
}

}  // namespace
}  // namespace sitenav::planner
