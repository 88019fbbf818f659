#include "services/route_planner/grid_testing.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace sitenav::planner::testing {
namespace {

GridFrame Frame(int width, int height, double resolution_m) {
  GridFrame frame;
  frame.width = width;
  frame.height = height;
  frame.resolution_m = resolution_m;
  frame.top_left = Eigen::Vector2d(0, height * resolution_m);
  return frame;
}

// Calls visit(point) every `step_m` along the polyline, the vertices included.
template <typename Visit>
void Walk(const std::vector<Pose2>& poses, double step_m, Visit&& visit) {
  for (size_t i = 0; i < poses.size(); ++i) {
    visit(static_cast<int>(i), poses[i].xy());
    if (i + 1 == poses.size()) break;
    const Eigen::Vector2d a = poses[i].xy(), b = poses[i + 1].xy();
    const int n = static_cast<int>(std::ceil((b - a).norm() / step_m));
    for (int k = 1; k < n; ++k) visit(static_cast<int>(i), a + (b - a) * (static_cast<double>(k) / n));
  }
}

}  // namespace

CostMap GridFromText(const std::vector<std::string>& rows, double resolution_m) {
  const int height = static_cast<int>(rows.size());
  const int width = height == 0 ? 0 : static_cast<int>(rows[0].size());
  std::vector<uint8_t> costs(static_cast<size_t>(width) * height, kFreeCost);
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      const char ch = c < static_cast<int>(rows[r].size()) ? rows[r][c] : '.';
      costs[r * width + c] = ch == '#' ? kLethalCost : ch == '?' ? kUnknownCost : kFreeCost;
    }
  }
  return CostMap(Frame(width, height, resolution_m), std::move(costs));
}

CostMap RandomGrid(int width, int height, double density, uint32_t seed, double resolution_m) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution lethal(density);
  std::vector<uint8_t> costs(static_cast<size_t>(width) * height);
  for (uint8_t& c : costs) c = lethal(rng) ? kLethalCost : kFreeCost;
  return CostMap(Frame(width, height, resolution_m), std::move(costs));
}

Pose2 CellPose(const CostMap& costs, int col, int row, double yaw) {
  const Eigen::Vector2d p = costs.frame().CellCentre(col, row);
  return {p.x(), p.y(), yaw};
}

int FirstCollision(const CostMap& costs, const std::vector<Pose2>& poses, bool allow_unknown, double step_m) {
  int hit = -1;
  Walk(poses, step_m, [&](int i, const Eigen::Vector2d& p) {
    if (hit < 0 && !IsTraversable(costs.CostAt(p), allow_unknown)) hit = i;
  });
  return hit;
}

double MinClearanceM(const CostMap& costs, const std::vector<Pose2>& poses, double step_m) {
  double least = std::numeric_limits<double>::infinity();
  Walk(poses, step_m, [&](int, const Eigen::Vector2d& p) { least = std::min(least, costs.ObstacleDistanceM(p)); });
  return least;
}

}  // namespace sitenav::planner::testing
