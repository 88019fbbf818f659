// Episode metrics against habitat-lab's and VLN-CE's definitions on hand-made trajectories.
#include "services/orchestrator/episode_metrics.h"

#include <cmath>
#include <limits>

#include "gtest/gtest.h"

namespace sitenav::orchestrator {
namespace {

// A point goal at `goal` in an open plane: the geodesic distance is the Euclidean one.
EpisodeOutcome OpenPlane(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& goal, bool stop) {
  EpisodeOutcome outcome;
  for (const Eigen::Vector3d& p : points) outcome.trajectory.push_back({p, (p - goal).norm()});
  outcome.stop_called = stop;
  outcome.geodesic_distance_m = (points.front() - goal).norm();
  outcome.success_distance_m = 1.0;
  return outcome;
}

TEST(EpisodeMetricsTest, SuccessNeedsAnExplicitStop) {
  const Eigen::Vector3d goal(4, 0, 0);
  const std::vector<Eigen::Vector3d> straight = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}, {3.5, 0, 0}};
  NavigationMetrics m = ComputeNavigationMetrics(OpenPlane(straight, goal, /*stop=*/false));
  EXPECT_FALSE(m.success);
  EXPECT_EQ(m.spl, 0.0);
  EXPECT_TRUE(m.oracle_success) << "it passed within 1 m";
  EXPECT_DOUBLE_EQ(m.distance_to_goal_m, 0.5);

  m = ComputeNavigationMetrics(OpenPlane(straight, goal, /*stop=*/true));
  EXPECT_TRUE(m.success);
  EXPECT_DOUBLE_EQ(m.path_length_m, 3.5);
  EXPECT_DOUBLE_EQ(m.spl, 1.0) << "p = 3.5 < l = 4: l / max(l, p) = 1";
}

TEST(EpisodeMetricsTest, SplOfADetour) {
  // l = 4; the agent goes 3 m up, 4 m across and 3 m down: p = 10, SPL = 0.4.
  const std::vector<Eigen::Vector3d> detour = {{0, 0, 0}, {0, 3, 0}, {4, 3, 0}, {4, 0.2, 0}};
  const NavigationMetrics m = ComputeNavigationMetrics(OpenPlane(detour, {4, 0, 0}, true));
  EXPECT_TRUE(m.success);
  EXPECT_NEAR(m.path_length_m, 9.8, 1e-12);
  EXPECT_NEAR(m.spl, 4.0 / 9.8, 1e-12);
  EXPECT_NEAR(m.soft_spl, (1.0 - 0.2 / 4.0) * 4.0 / 9.8, 1e-12);
}

TEST(EpisodeMetricsTest, StoppingShortFailsButEarnsSoftSpl) {
  // d_0 = 4, stops at d_T = 1.5 after p = 2.5: soft-SPL = (1 - 1.5 / 4) * 4 / 4.
  const std::vector<Eigen::Vector3d> shortfall = {{0, 0, 0}, {2.5, 0, 0}};
  const NavigationMetrics m = ComputeNavigationMetrics(OpenPlane(shortfall, {4, 0, 0}, true));
  EXPECT_FALSE(m.success);
  EXPECT_FALSE(m.oracle_success);
  EXPECT_EQ(m.spl, 0.0);
  EXPECT_NEAR(m.soft_spl, 0.625, 1e-12);
  // Walking away gives no negative soft success.
  const NavigationMetrics away = ComputeNavigationMetrics(OpenPlane({{0, 0, 0}, {-3, 0, 0}}, {4, 0, 0}, true));
  EXPECT_EQ(away.soft_spl, 0.0);
}

TEST(EpisodeMetricsTest, UnreachableGoalAndEmptyTrajectory) {
  EpisodeOutcome outcome;
  const double inf = std::numeric_limits<double>::infinity();
  outcome.trajectory = {{{0, 0, 0}, inf}, {{1, 0, 0}, inf}};
  outcome.stop_called = true;
  outcome.geodesic_distance_m = inf;
  const NavigationMetrics m = ComputeNavigationMetrics(outcome);
  EXPECT_FALSE(m.success);
  EXPECT_FALSE(m.oracle_success);
  EXPECT_EQ(m.soft_spl, 0.0);
  const NavigationMetrics none = ComputeNavigationMetrics(EpisodeOutcome{});
  EXPECT_FALSE(none.success);
  EXPECT_EQ(none.path_length_m, 0.0);
}

TEST(EpisodeMetricsTest, DynamicTimeWarpingByHand) {
  // R = 0, 1, 2 and Q = 0, 2 on a line: the table gives 1 (r1 to either q costs 1, the ends match).
  EXPECT_DOUBLE_EQ(DynamicTimeWarping({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 0, 0}, {2, 0, 0}}), 1.0);
  EXPECT_TRUE(std::isinf(DynamicTimeWarping({}, {{0, 0, 0}})));
}

TEST(EpisodeMetricsTest, NdtwOfIdenticalAndOffsetPaths) {
  std::vector<Eigen::Vector3d> reference, offset;
  for (int i = 0; i < 5; ++i) {
    reference.emplace_back(i, 0, 0);
    offset.emplace_back(i, 1, 0);
  }
  EXPECT_DOUBLE_EQ(NormalizedDtw(reference, reference, 3.0), 1.0);
  // Every match costs at least 1 m and 5 matches are needed: DTW = 5, nDTW = exp(-5 / (5 * 3)).
  EXPECT_NEAR(NormalizedDtw(reference, offset, 3.0), std::exp(-1.0 / 3.0), 1e-12);
  EXPECT_EQ(NormalizedDtw({}, offset, 3.0), 0.0);

  EpisodeOutcome outcome = OpenPlane(reference, reference.back(), true);
  outcome.reference_path = reference;
  const NavigationMetrics m = ComputeNavigationMetrics(outcome);
  EXPECT_DOUBLE_EQ(m.ndtw, 1.0);
  EXPECT_DOUBLE_EQ(m.sdtw, 1.0);
  outcome.stop_called = false;
  EXPECT_EQ(ComputeNavigationMetrics(outcome).sdtw, 0.0) << "SDTW needs success";
}

}  // namespace
}  // namespace sitenav::orchestrator
