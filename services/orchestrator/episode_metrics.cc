#include "services/orchestrator/episode_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sitenav::orchestrator {

double PathLength(const std::vector<Eigen::Vector3d>& points) {
  double length = 0.0;
  for (size_t i = 1; i < points.size(); ++i) length += (points[i] - points[i - 1]).norm();
  return length;
}

double DynamicTimeWarping(const std::vector<Eigen::Vector3d>& reference, const std::vector<Eigen::Vector3d>& query) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (reference.empty() || query.empty()) return kInf;
  // Two rows of the (|R| + 1) x (|Q| + 1) cost table: D[i][j] = d(r_i, q_j) + min(D[i-1][j], D[i][j-1], D[i-1][j-1]).
  std::vector<double> previous(query.size() + 1, kInf), current(query.size() + 1, kInf);
  previous[0] = 0.0;
  for (const Eigen::Vector3d& r : reference) {
    current[0] = kInf;
    for (size_t j = 1; j <= query.size(); ++j) {
      const double best = std::min({previous[j], current[j - 1], previous[j - 1]});
      current[j] = (r - query[j - 1]).norm() + best;
    }
    std::swap(previous, current);
  }
  return previous[query.size()];
}

double NormalizedDtw(const std::vector<Eigen::Vector3d>& reference, const std::vector<Eigen::Vector3d>& query,
                     double threshold_m) {
  if (reference.empty() || query.empty() || !(threshold_m > 0.0)) return 0.0;
  return std::exp(-DynamicTimeWarping(reference, query) / (static_cast<double>(reference.size()) * threshold_m));
}

NavigationMetrics ComputeNavigationMetrics(const EpisodeOutcome& outcome) {
  NavigationMetrics m;
  m.stop_called = outcome.stop_called;
  m.geodesic_distance_m = outcome.geodesic_distance_m;
  if (outcome.trajectory.empty()) return m;
  std::vector<Eigen::Vector3d> positions;
  positions.reserve(outcome.trajectory.size());
  for (const TrajectorySample& s : outcome.trajectory) {
    positions.push_back(s.position);
    if (s.distance_to_goal_m < outcome.success_distance_m) m.oracle_success = true;
  }
  m.path_length_m = PathLength(positions);
  m.distance_to_goal_m = outcome.trajectory.back().distance_to_goal_m;
  m.success = outcome.stop_called && m.distance_to_goal_m < outcome.success_distance_m;
  const double l = outcome.geodesic_distance_m;
  // habitat: l / max(l, p); an episode whose start is its goal (l = p = 0) scores the success alone.
  // An unreachable goal (l infinite) has no efficiency.
  double efficiency = 0.0;
  if (std::isfinite(l)) efficiency = std::max(l, m.path_length_m) > 0.0 ? l / std::max(l, m.path_length_m) : 1.0;
  m.spl = m.success ? efficiency : 0.0;
  const double d0 = outcome.trajectory.front().distance_to_goal_m;
  double soft_success = 0.0;
  if (d0 > 0.0 && std::isfinite(d0) && std::isfinite(m.distance_to_goal_m)) {
    soft_success = std::max(0.0, 1.0 - m.distance_to_goal_m / d0);
  } else if (d0 == 0.0) {
    soft_success = 1.0;
  }
  m.soft_spl = soft_success * efficiency;
  m.ndtw = NormalizedDtw(outcome.reference_path, positions, outcome.success_distance_m);
  m.sdtw = m.success ? m.ndtw : 0.0;
  return m;
}

}  // namespace sitenav::orchestrator
