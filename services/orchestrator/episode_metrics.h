// Episode metrics exactly as habitat-lab computes them (habitat/tasks/nav/nav.py) and as VLN-CE adds for
// instruction episodes, from a trajectory and the simulator's geodesic distances:
//
//   success        STOP called and the final geodesic distance to the nearest goal below the success
//                  distance (habitat's Success: an explicit STOP is required);
//   SPL            S * l / max(l, p), l the geodesic start-goal distance, p the executed path length;
//   soft-SPL       max(0, 1 - d_T / d_0) * l / max(l, p) (habitat's SoftSPL, no success factor);
//   oracle success some sample of the trajectory within the success distance;
//   nDTW           exp(-DTW(R, Q) / (|R| * d_th)) against a reference path R (VLN-CE, Ilharco et al. 2019),
//                  with d_th the success distance; SDTW = success * nDTW.
//
// The path length sums the displacements between consecutive samples, as habitat's SPL measure does
// between consecutive steps.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_METRICS_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_METRICS_H_

#include <vector>

#include "Eigen/Core"

namespace sitenav::orchestrator {

// One sample of an agent's trajectory: where it was after a step (the first sample is the start) and the
// geodesic distance from there to the nearest goal (infinity when no goal is reachable).
struct TrajectorySample {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double distance_to_goal_m = 0.0;
};

struct EpisodeOutcome {
  std::vector<TrajectorySample> trajectory;  // start first
  bool stop_called = false;
  double geodesic_distance_m = 0.0;  // l: from the start to the nearest goal
  double success_distance_m = 1.0;
  std::vector<Eigen::Vector3d> reference_path;  // empty: no nDTW / SDTW
};

struct NavigationMetrics {
  bool success = false;
  double spl = 0.0;
  double soft_spl = 0.0;
  double distance_to_goal_m = 0.0;
  bool oracle_success = false;
  double path_length_m = 0.0;
  double geodesic_distance_m = 0.0;
  double ndtw = 0.0;
  double sdtw = 0.0;
  bool stop_called = false;
};

// Metrics of one episode. An empty trajectory gives all zeros (no success).
NavigationMetrics ComputeNavigationMetrics(const EpisodeOutcome& outcome);

// Sum of the distances between consecutive points.
double PathLength(const std::vector<Eigen::Vector3d>& points);

// Dynamic time warping distance between two point sequences with Euclidean point distance (exact, O(n m));
// infinity when either is empty.
double DynamicTimeWarping(const std::vector<Eigen::Vector3d>& reference, const std::vector<Eigen::Vector3d>& query);

// nDTW of `query` against `reference` with threshold distance `threshold_m`; 0 for an empty reference.
double NormalizedDtw(const std::vector<Eigen::Vector3d>& reference, const std::vector<Eigen::Vector3d>& query,
                     double threshold_m);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_METRICS_H_
