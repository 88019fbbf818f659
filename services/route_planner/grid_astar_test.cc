#include "services/route_planner/grid_astar.h"

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <vector>

#include "gtest/gtest.h"
#include "services/route_planner/grid_testing.h"

namespace sitenav::planner {
namespace {

using testing::CellPose;
using testing::GridFromText;

const std::vector<std::string> kMaze = {
    "###########",
    "#.....#...#",
    "#.###.#.#.#",
    "#.#...#.#.#",
    "#.#.#####.#",
    "#.#.......#",
    "###########",
};

GridSearchOptions ExactGoal() {
  GridSearchOptions options;
  options.goal_tolerance_m = 0;
  return options;
}

// Each step moves to one of the 8 neighbours, on traversable cells.
void ExpectConnected(const CostMap& costs, const GridPath& path) {
  for (size_t i = 1; i < path.poses.size(); ++i) {
    EXPECT_LE((path.poses[i].xy() - path.poses[i - 1].xy()).norm(), std::sqrt(2.0) * costs.resolution_m() + 1e-9);
  }
  EXPECT_EQ(testing::FirstCollision(costs, path.poses, false, costs.resolution_m() / 4), -1);
}

TEST(GridAStarTest, SolvesMaze) {
  const CostMap maze = GridFromText(kMaze, 0.1);
  const Pose2 start = CellPose(maze, 1, 1), goal = CellPose(maze, 9, 1);
  GridPath path = PlanGridAStar(maze, start, goal, ExactGoal());
  ASSERT_EQ(path.status, PlanStatus::kSucceeded) << path.message;
  EXPECT_FALSE(path.is_partial);
  EXPECT_NEAR(path.poses.front().x, start.x, 1e-12);
  EXPECT_NEAR(path.poses.back().y, goal.y, 1e-12);
  ExpectConnected(maze, path);
  // The only way: down the left column, along the bottom, up the right column (22 straight steps and
  // the diagonal shortcuts where corners allow).
  EXPECT_GT(path.length_m, 1.5);
  EXPECT_NEAR(path.length_m, PathLengthM(path.poses), 1e-12);
  EXPECT_GT(path.expanded_nodes, 10u);
}

TEST(GridAStarTest, WalledOffGoalHasNoValidPath) {
  const CostMap maze = GridFromText({"#######", "#..#..#", "#..#..#", "#######"}, 0.1);
  GridPath path = PlanGridAStar(maze, CellPose(maze, 1, 1), CellPose(maze, 5, 2), GridSearchOptions{});
  EXPECT_EQ(path.status, PlanStatus::kNoValidPath);
  EXPECT_TRUE(path.poses.empty());
  EXPECT_EQ(path.expanded_nodes, 4u);  // the four free cells on the start's side
}

TEST(GridAStarTest, DiagonalStepsDoNotCutCorners) {
  // The only link between the halves is a diagonal between two walls.
  const CostMap maze = GridFromText({"....", ".#..", "..#.", "...."}, 0.1);
  const CostMap pinch = GridFromText({"##.", "#.#", ".##"}, 0.1);
  GridPath path = PlanGridAStar(pinch, CellPose(pinch, 0, 2), CellPose(pinch, 2, 0), GridSearchOptions{});
  EXPECT_EQ(path.status, PlanStatus::kNoValidPath);
  path = PlanGridAStar(maze, CellPose(maze, 0, 0), CellPose(maze, 3, 3), ExactGoal());
  EXPECT_EQ(path.status, PlanStatus::kSucceeded);
}

TEST(GridAStarTest, EndpointFailuresHaveTheirReasons) {
  const CostMap maze = GridFromText(kMaze, 0.1);
  const Pose2 free = CellPose(maze, 1, 1), wall = CellPose(maze, 0, 0), outside{-1, 0.3, 0};
  InflationOptions inflation;
  inflation.inscribed_radius_m = 0.1;
  const CostMap inflated = Inflate(maze, inflation);
  struct Case {
    const CostMap* map;
    Pose2 start, goal;
    PlanStatus expected;
  };
  const Case cases[] = {
      {&maze, outside, free, PlanStatus::kStartOutsideMap},
      {&maze, free, outside, PlanStatus::kGoalOutsideMap},
      {&maze, outside, wall, PlanStatus::kStartOutsideMap},  // Nav2's order: outside before occupied
      {&maze, free, Pose2{1.05, 10, 0}, PlanStatus::kGoalOutsideMap},
      {&maze, wall, free, PlanStatus::kStartOccupied},
      {&maze, free, wall, PlanStatus::kGoalOccupied},
      // In the inflated map the cell beside a wall is inscribed (253): occupied too.
      {&inflated, CellPose(maze, 1, 1), CellPose(maze, 2, 1), PlanStatus::kStartOccupied},
  };
  for (const Case& c : cases) {
    GridPath path = PlanGridAStar(*c.map, c.start, c.goal, GridSearchOptions{});
    EXPECT_EQ(path.status, c.expected) << PlanStatusName(c.expected) << " got " << PlanStatusName(path.status);
    EXPECT_TRUE(path.poses.empty());
    EXPECT_FALSE(path.message.empty());
  }
}

TEST(GridAStarTest, UnknownCellsOnlyWhenAllowed) {
  const CostMap grid = GridFromText({"#####", "#.?.#", "#####"}, 0.1);
  GridSearchOptions options = ExactGoal();
  EXPECT_EQ(PlanGridAStar(grid, CellPose(grid, 1, 1), CellPose(grid, 3, 1), options).status,
            PlanStatus::kNoValidPath);
  options.allow_unknown = true;
  EXPECT_EQ(PlanGridAStar(grid, CellPose(grid, 1, 1), CellPose(grid, 3, 1), options).status,
            PlanStatus::kSucceeded);
  EXPECT_EQ(PlanGridAStar(grid, CellPose(grid, 2, 1), CellPose(grid, 3, 1), options).status,
            PlanStatus::kSucceeded);
}

TEST(GridAStarTest, GoalToleranceStopsNearTheGoal) {
  const CostMap grid = GridFromText({"..........."}, 0.1);
  GridSearchOptions options;
  options.goal_tolerance_m = 0.32;
  GridPath path = PlanGridAStar(grid, CellPose(grid, 0, 0), CellPose(grid, 10, 0), options);
  ASSERT_EQ(path.status, PlanStatus::kSucceeded);
  EXPECT_NEAR(path.length_m, 0.7, 1e-9);  // cell 7's centre is 0.3 m from the goal
}

// Cheapest path cost by plain Dijkstra over cells, written independently of the planner with the cost
// model its header documents.
double BruteDijkstra(const CostMap& costs, int start, int goal, double penalty) {
  const int w = costs.width();
  std::vector<double> dist(costs.frame().cell_count(), std::numeric_limits<double>::infinity());
  std::set<std::pair<double, int>> queue;
  dist[start] = 0;
  queue.insert({0, start});
  auto free = [&](int c, int r) { return costs.frame().Contains(c, r) && costs.cost(c, r) < 253; };
  while (!queue.empty()) {
    auto [d, u] = *queue.begin();
    queue.erase(queue.begin());
    if (u == goal) return d;
    const int uc = u % w, ur = u / w;
    for (int dc = -1; dc <= 1; ++dc) {
      for (int dr = -1; dr <= 1; ++dr) {
        if ((dc == 0 && dr == 0) || !free(uc + dc, ur + dr)) continue;
        if (dc != 0 && dr != 0 && (!free(uc + dc, ur) || !free(uc, ur + dr))) continue;
        const int v = (ur + dr) * w + uc + dc;
        const double step = std::hypot(dc, dr) * costs.resolution_m() * (1 + penalty * costs.cost(v) / 252.0);
        if (d + step < dist[v]) {
          queue.erase({dist[v], v});
          dist[v] = d + step;
          queue.insert({dist[v], v});
        }
      }
    }
  }
  return std::numeric_limits<double>::infinity();
}

// The cost of a planned path recomputed from its cells.
double PathCost(const CostMap& costs, const GridPath& path, double penalty) {
  double total = 0;
  for (size_t i = 1; i < path.poses.size(); ++i) {
    int c0, r0, c1, r1;
    costs.frame().WorldToCell(path.poses[i - 1].xy(), &c0, &r0);
    costs.frame().WorldToCell(path.poses[i].xy(), &c1, &r1);
    total += std::hypot(c1 - c0, r1 - r0) * costs.resolution_m() * (1 + penalty * costs.cost(c1, r1) / 252.0);
  }
  return total;
}

TEST(GridAStarTest, OptimalAgainstBruteDijkstraOnRandomGrids) {
  std::mt19937 rng(20240611);
  int solved = 0, unsolvable = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int w = 15 + static_cast<int>(rng() % 30), h = 10 + static_cast<int>(rng() % 25);
    const double density = 0.1 + 0.25 * (rng() % 100) / 100.0;
    InflationOptions inflation;
    inflation.inscribed_radius_m = 0.0;
    inflation.inflation_radius_m = 0.4;
    const CostMap costs = Inflate(testing::RandomGrid(w, h, density, static_cast<uint32_t>(rng()), 0.1), inflation);
    std::vector<int> free_cells;
    for (int i = 0; i < w * h; ++i) {
      if (costs.cost(i) < 253) free_cells.push_back(i);
    }
    if (free_cells.size() < 2) continue;
    const int s = free_cells[rng() % free_cells.size()], g = free_cells[rng() % free_cells.size()];
    GridSearchOptions options = ExactGoal();
    options.cost_penalty = trial % 2 == 0 ? 2.0 : 0.0;
    const GridPath path = PlanGridAStar(costs, CellPose(costs, s % w, s / w), CellPose(costs, g % w, g / w), options);
    const double expected = BruteDijkstra(costs, s, g, options.cost_penalty);
    if (std::isinf(expected)) {
      EXPECT_EQ(path.status, PlanStatus::kNoValidPath) << "trial " << trial;
      ++unsolvable;
      continue;
    }
    ASSERT_EQ(path.status, PlanStatus::kSucceeded) << "trial " << trial << ": " << path.message;
    ExpectConnected(costs, path);
    EXPECT_NEAR(PathCost(costs, path, options.cost_penalty), expected, 1e-9) << "trial " << trial;
    ++solved;
  }
  EXPECT_GT(solved, 15);
  EXPECT_GT(unsolvable, 2);
}

// A serpentine: many expansions before the goal.
CostMap Serpentine() {
  std::vector<std::string> rows;
  for (int r = 0; r < 41; ++r) {
    std::string row(60, '.');
    if (r % 4 == 1) std::fill(row.begin() + 1, row.end(), '#');
    if (r % 4 == 3) std::fill(row.begin(), row.end() - 1, '#');
    rows.push_back(row);
  }
  return GridFromText(rows, 0.05);
}

TEST(GridAStarTest, TimeoutReturnsBestPartialPath) {
  const CostMap grid = Serpentine();
  double now = 0;
  SearchControl control;
  control.time_budget_s = 1.5;
  control.now_s = [&] { return now += 1.0; };  // every clock reading is a second later
  const Pose2 start = CellPose(grid, 0, 0), goal = CellPose(grid, 59, 40);
  GridPath path = PlanGridAStar(grid, start, goal, GridSearchOptions{}, control);
  ASSERT_EQ(path.status, PlanStatus::kTimeout) << path.message;
  EXPECT_TRUE(path.is_partial);
  ASSERT_GE(path.poses.size(), 2u);
  EXPECT_NEAR(path.poses.front().x, start.x, 1e-12);
  EXPECT_LT((path.poses.back().xy() - goal.xy()).norm(), (start.xy() - goal.xy()).norm());
  ExpectConnected(grid, path);
  // Two clock checks (at the 1st and the 257th expansion) then the budget is spent.
  EXPECT_EQ(path.expanded_nodes, 257u);

  control.now_s = nullptr;
  control.time_budget_s = 10;
  EXPECT_EQ(PlanGridAStar(grid, start, goal, GridSearchOptions{}, control).status, PlanStatus::kSucceeded);
}

TEST(GridAStarTest, CancelReturnsPartialPath) {
  const CostMap grid = Serpentine();
  int polls = 0;
  SearchControl control;
  control.is_cancelled = [&] { return ++polls > 3; };
  GridPath path = PlanGridAStar(grid, CellPose(grid, 0, 0), CellPose(grid, 59, 40), GridSearchOptions{}, control);
  EXPECT_EQ(path.status, PlanStatus::kCancelled);
  EXPECT_TRUE(path.is_partial);
  EXPECT_GT(path.poses.size(), 1u);
  EXPECT_EQ(polls, 4);
}

TEST(CostToGoFieldTest, MatchesBruteDijkstraFromEveryCell) {
  InflationOptions inflation;
  inflation.inflation_radius_m = 0.3;
  const CostMap costs = Inflate(testing::RandomGrid(20, 15, 0.2, 77, 0.1), inflation);
  int goal = 0;
  while (costs.cost(goal) >= 253) ++goal;
  const std::vector<float> field = CostToGoField(StepCosts(costs, GridSearchOptions{}), goal);
  for (int i = 0; i < 20 * 15; i += 7) {
    if (costs.cost(i) >= 253) continue;
    // Paths are reversible: the cost from i to the goal charges the cells entered on the way to the goal.
    const double expected = BruteDijkstra(costs, i, goal, 2.0);
    if (std::isinf(expected)) {
      EXPECT_TRUE(std::isinf(field[i]));
    } else {
      EXPECT_NEAR(field[i], expected, 1e-4) << i;
    }
  }
}

}  // namespace
}  // namespace sitenav::planner
