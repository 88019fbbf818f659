#include "services/route_planner/path_smoother.h"

#include <cmath>
#include <random>
#include <vector>

#include "gtest/gtest.h"
#include "services/route_planner/grid_testing.h"
#include "services/route_planner/steering_curves.h"

namespace sitenav::planner {
namespace {

// Sum of squared turning angles between consecutive segments: 0 for a straight line.
double Roughness(const std::vector<Pose2>& poses) {
  double total = 0;
  for (size_t i = 1; i + 1 < poses.size(); ++i) {
    const Eigen::Vector2d a = poses[i].xy() - poses[i - 1].xy(), b = poses[i + 1].xy() - poses[i].xy();
    if (a.norm() < 1e-12 || b.norm() < 1e-12) continue;
    const double turn = std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
    total += turn * turn;
  }
  return total;
}

TEST(PathSmootherTest, SmoothsAStarPathsWithoutLosingClearance) {
  std::mt19937 rng(99);
  int checked = 0;
  for (uint32_t seed = 1; seed <= 12; ++seed) {
    InflationOptions inflation;
    inflation.inscribed_radius_m = 0.1;
    const CostMap costs = Inflate(testing::RandomGrid(80, 60, 0.02, seed, 0.05), inflation);
    const Pose2 start{0.2 + 0.1 * (rng() % 5), 0.3, 0}, goal{3.7, 2.6 - 0.1 * (rng() % 5), 0};
    const GridPath path = PlanGridAStar(costs, start, goal, GridSearchOptions{});
    if (path.status != PlanStatus::kSucceeded || path.poses.size() < 10) continue;
    const std::vector<Pose2> smooth = SmoothPath(costs, path.poses, SmootherOptions{});
    ASSERT_EQ(smooth.size(), path.poses.size());
    EXPECT_EQ(smooth.front().x, path.poses.front().x);
    EXPECT_EQ(smooth.back().y, path.poses.back().y);
    EXPECT_LT(Roughness(smooth), 0.5 * Roughness(path.poses)) << "seed " << seed;
    EXPECT_LE(PathLengthM(smooth), path.length_m + 1e-9);
    EXPECT_EQ(testing::FirstCollision(costs, smooth, false, 0.01), -1) << "seed " << seed;
    // No vertex comes closer to obstacles than the planner's path came within 10 vertices (or 0.5 m);
    // the path as a whole never gets closer than the planner's did (up to interpolation).
    for (size_t i = 0; i < smooth.size(); ++i) {
      double before = 0.5;
      for (size_t k = i >= 10 ? i - 10 : 0; k < std::min(smooth.size(), i + 11); ++k) {
        before = std::min(before, costs.ObstacleDistanceM(path.poses[k].xy()));
      }
      EXPECT_GE(costs.ObstacleDistanceM(smooth[i].xy()), before - 1e-9) << i;
    }
    EXPECT_GE(testing::MinClearanceM(costs, smooth, 0.01), testing::MinClearanceM(costs, path.poses, 0.01) - 0.01);
    ++checked;
  }
  EXPECT_GE(checked, 6);
}

TEST(PathSmootherTest, ZigZagNextToAWallStaysOffTheWall) {
  // A wall along y = 0.5; the path zig-zags just above the inscribed zone.
  std::vector<std::string> rows(20, std::string(60, '.'));
  rows[14] = std::string(60, '#');
  InflationOptions inflation;
  inflation.inscribed_radius_m = 0.15;
  const CostMap costs = Inflate(testing::GridFromText(rows, 0.05), inflation);
  std::vector<Pose2> zigzag;
  for (int i = 0; i <= 50; ++i) zigzag.push_back({0.2 + 0.05 * i, 0.5 + 0.2 + (i % 2) * 0.06, 0});
  ASSERT_EQ(testing::FirstCollision(costs, zigzag, false, 0.01), -1);
  const std::vector<Pose2> smooth = SmoothPath(costs, zigzag, SmootherOptions{});
  EXPECT_LT(Roughness(smooth), 0.2 * Roughness(zigzag));
  EXPECT_EQ(testing::FirstCollision(costs, smooth, false, 0.01), -1);
  EXPECT_GE(testing::MinClearanceM(costs, smooth, 0.01), testing::MinClearanceM(costs, zigzag, 0.01) - 1e-3);
  // Headings are recomputed from the smoothed positions: much closer to east than the zig-zag's
  // segments (+-50 degrees).
  double after = 0;
  for (size_t i = 10; i < 40; ++i) after += std::abs(smooth[i].yaw);
  EXPECT_LT(after / 30, 0.35);
}

TEST(PathSmootherTest, KeepsCuspsOfReversingPaths) {
  const CostMap costs = testing::GridFromText(std::vector<std::string>(40, std::string(80, '.')), 0.05);
  // Forward east with a wiggle, then reverse back west (heading still east).
  std::vector<Pose2> path;
  for (int i = 0; i <= 20; ++i) path.push_back({0.5 + 0.05 * i, 1.0 + (i % 2) * 0.03, 0.0});
  for (int i = 1; i <= 20; ++i) path.push_back({1.5 - 0.05 * i, 1.0 + (i % 2) * 0.03, 0.0});
  const std::vector<Pose2> smooth = SmoothPath(costs, path, SmootherOptions{});
  EXPECT_EQ(smooth[20].x, path[20].x);  // the cusp does not move
  EXPECT_EQ(smooth[20].y, path[20].y);
  EXPECT_LT(Roughness({smooth.begin(), smooth.begin() + 21}), Roughness({path.begin(), path.begin() + 21}));
  // On the reverse piece the robot still faces east.
  EXPECT_LT(std::abs(WrapAngle(smooth[30].yaw)), 0.3);
}

TEST(PathSmootherTest, ShortPathsUnchanged) {
  const CostMap costs = testing::GridFromText({"...."}, 0.1);
  const std::vector<Pose2> two = {{0.05, 0.05, 0}, {0.35, 0.05, 0}};
  const std::vector<Pose2> out = SmoothPath(costs, two, SmootherOptions{});
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].x, 0.35);
}

}  // namespace
}  // namespace sitenav::planner
