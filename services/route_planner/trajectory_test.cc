#include "services/route_planner/trajectory.h"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "services/route_planner/grid_testing.h"

namespace sitenav::planner {
namespace {

constexpr double kRes = 0.05;

// A 6 m x 3 m room at 5 cm cells with walls around it.
std::vector<std::string> Room() {
  std::vector<std::string> rows(60, std::string(120, '.'));
  for (auto& row : rows) row.front() = row.back() = '#';
  rows.front() = rows.back() = std::string(120, '#');
  return rows;
}

// The room inflated by the robot's radius, with `top_m` for every lethal cell inside `box` (cols and
// rows) and NaN elsewhere (walls: up to the ceiling).
struct Scene {
  CostMap ground;
  std::vector<float> top_m;
};
Scene MakeScene(std::vector<std::string> rows, int c0, int c1, int r0, int r1, float top) {
  for (int r = r0; r < r1; ++r) {
    for (int c = c0; c < c1; ++c) rows[r][c] = '#';
  }
  InflationOptions inflation;
  inflation.inscribed_radius_m = 0.2;
  Scene scene{Inflate(testing::GridFromText(rows, kRes), inflation), {}};
  scene.top_m.assign(scene.ground.frame().cell_count(), NAN);
  for (int r = r0; r < r1; ++r) {
    for (int c = c0; c < c1; ++c) scene.top_m[scene.ground.frame().Index(c, r)] = top;
  }
  return scene;
}

TrajectoryProblem Problem(const Scene& scene, Eigen::Vector3d start, Eigen::Vector3d goal) {
  TrajectoryProblem problem;
  problem.ground = &scene.ground;
  problem.obstacle_top_m = scene.top_m;
  problem.floor_z_m = 1.5;  // a first floor
  problem.band_top_m = 2.5;
  problem.start = start;
  problem.goal = goal;
  return problem;
}

// Sum of squared turning angles of a polyline.
double Roughness(const std::vector<Eigen::Vector3d>& p) {
  double total = 0;
  for (size_t i = 1; i + 1 < p.size(); ++i) {
    const Eigen::Vector3d a = p[i] - p[i - 1], b = p[i + 1] - p[i];
    if (a.norm() < 1e-9 || b.norm() < 1e-9) continue;
    const double turn = std::acos(std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0));
    total += turn * turn;
  }
  return total;
}

std::vector<TrajectoryPoint> AllSamples(const LandAirTrajectory& t) {
  std::vector<TrajectoryPoint> out;
  for (const TrajectoryPiece& piece : t.segments) out.insert(out.end(), piece.samples.begin(), piece.samples.end());
  return out;
}

// Clearance of a sample against the scene (computed here from the grid, independently of the library):
// horizontal distance to lethal cells whose top the sample does not clear.
double SampleClearance(const Scene& scene, const TrajectoryPoint& s) {
  const GridFrame& f = scene.ground.frame();
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < static_cast<int>(f.cell_count()); ++i) {
    if (scene.ground.cost(i) != kLethalCost) continue;
    const double top = std::isnan(scene.top_m[i]) ? 1e9 : scene.top_m[i];
    const Eigen::Vector2d c = f.CellCentre(i % f.width, i / f.width);
    const double dz = std::max(0.0, s.altitude_m - top);
    best = std::min(best, std::hypot((c - s.position.head<2>()).norm(), dz));
  }
  return best;
}

TEST(TrajectoryTest, LowBoxIsDrivenAroundOnLand) {
  // A 0.5 m box in the middle of the room, room to pass on both sides: no flight.
  const Scene scene = MakeScene(Room(), 55, 65, 25, 35, 0.5f);
  const TrajectoryProblem problem = Problem(scene, {0.5, 1.5, 1.5}, {5.5, 1.5, 1.5});
  TrajectoryOptions options;
  const LandAirTrajectory t = OptimizeLandAirTrajectory(problem, options);
  ASSERT_EQ(t.status, TrajectoryStatus::kSucceeded) << t.message;
  ASSERT_EQ(t.segments.size(), 1u);
  EXPECT_EQ(t.segments[0].mode, LocomotionMode::kLand);
  EXPECT_EQ(t.mode_switches, 0);
  EXPECT_EQ(t.air_length_m, 0.0);
  const std::vector<TrajectoryPoint> samples = AllSamples(t);
  for (const TrajectoryPoint& s : samples) {
    EXPECT_EQ(s.altitude_m, 0.0);
    EXPECT_DOUBLE_EQ(s.position.z(), 1.5);
    EXPECT_GE(SampleClearance(scene, s), options.robot_radius_m - 1e-6);
    EXPECT_LE(s.speed_mps, options.max_speed_mps * (1 + 1e-6));
  }
  EXPECT_NEAR(samples.front().position.x(), 0.5, 1e-9);
  EXPECT_NEAR(samples.back().position.x(), 5.5, 1e-9);
  EXPECT_NEAR(samples.back().position.y(), 1.5, 1e-9);
  EXPECT_GT(t.length_m, 5.0);
  // Smoother than the grid guide it started from.
  std::vector<Eigen::Vector3d> curve;
  for (const TrajectoryPoint& s : samples) curve.push_back(s.position);
  EXPECT_LT(Roughness(curve), 0.5 * Roughness(t.guide));
}

TEST(TrajectoryTest, WallOfBoxesForcesFlightAboveTheBox) {
  // A 0.6 m high barrier across the whole room: the only way is over it.
  const Scene scene = MakeScene(Room(), 58, 62, 1, 59, 0.6f);
  const TrajectoryProblem problem = Problem(scene, {0.6, 1.5, 1.5}, {5.4, 1.2, 1.5});
  TrajectoryOptions options;
  options.land_power_w = 87.7;
  options.air_power_w = 504.3;
  const LandAirTrajectory t = OptimizeLandAirTrajectory(problem, options);
  ASSERT_EQ(t.status, TrajectoryStatus::kSucceeded) << t.message;
  ASSERT_EQ(t.segments.size(), 3u);
  EXPECT_EQ(t.segments[0].mode, LocomotionMode::kLand);
  EXPECT_EQ(t.segments[1].mode, LocomotionMode::kAir);
  EXPECT_EQ(t.segments[2].mode, LocomotionMode::kLand);
  EXPECT_EQ(t.mode_switches, 2);
  // Flies clear of the top (0.6 m) by about the air clearance; z_h = 0.3 m is crossed.
  EXPECT_GT(t.max_altitude_m, 0.6 + options.robot_radius_m);
  EXPECT_LT(t.max_altitude_m, 2.5);
  bool above_zh = false;
  for (const TrajectoryPoint& s : t.segments[1].samples) above_zh |= s.altitude_m > 0.3;
  EXPECT_TRUE(above_zh);
  // Land segments stay on the floor, with their control points at floor height.
  for (int k : {0, 2}) {
    for (const Eigen::Vector3d& p : t.segments[k].control_points) EXPECT_DOUBLE_EQ(p.z(), 1.5);
    for (const TrajectoryPoint& s : t.segments[k].samples) EXPECT_EQ(s.altitude_m, 0.0);
  }
  for (const TrajectoryPoint& s : AllSamples(t)) {
    EXPECT_GE(SampleClearance(scene, s), options.robot_radius_m - 1e-6) << s.position.transpose();
    EXPECT_LE(s.speed_mps, options.max_speed_mps * (1 + 1e-6));
    EXPECT_GE(s.altitude_m, 0.0);
  }
  // Consecutive segments meet; times increase.
  EXPECT_NEAR((t.segments[0].samples.back().position - t.segments[1].samples.front().position).norm(), 0, 1e-9);
  EXPECT_GT(t.segments[2].samples.front().time_s, t.segments[0].samples.back().time_s);
  EXPECT_GT(t.air_length_m, 0.3);
  EXPECT_NEAR(t.predicted_energy_j, 87.7 * t.land_time_s + 504.3 * t.air_time_s, 1e-6);
  EXPECT_NEAR(t.duration_s, AllSamples(t).back().time_s, 1e-9);
}

TEST(TrajectoryTest, DetoursOnLandWhenThatCostsLessThanFlying) {
  // The same barrier with a gap at the south end: driving round is far cheaper than flying 5.75x.
  const Scene scene = MakeScene(Room(), 58, 62, 1, 45, 0.6f);
  const LandAirTrajectory t = OptimizeLandAirTrajectory(Problem(scene, {0.6, 2.5, 1.5}, {5.4, 2.5, 1.5}), {});
  ASSERT_EQ(t.status, TrajectoryStatus::kSucceeded) << t.message;
  EXPECT_EQ(t.air_length_m, 0.0);
  EXPECT_EQ(t.max_altitude_m, 0.0);
}

TEST(TrajectoryTest, FeasibilityLimitsAreHonoured) {
  const Scene scene = MakeScene(Room(), 58, 62, 1, 59, 0.6f);
  TrajectoryOptions options;
  options.max_speed_mps = 0.4;
  options.max_accel_mps2 = 0.3;
  const LandAirTrajectory t = OptimizeLandAirTrajectory(Problem(scene, {0.6, 1.5, 1.5}, {5.4, 1.5, 1.5}), options);
  ASSERT_EQ(t.status, TrajectoryStatus::kSucceeded) << t.message;
  const std::vector<TrajectoryPoint> samples = AllSamples(t);
  for (size_t i = 0; i < samples.size(); ++i) {
    EXPECT_LE(samples[i].speed_mps, 0.4 * (1 + 1e-6));
    if (i >= 2) {
      // Acceleration by finite differences of the sampled speed vector.
      const double dt = samples[i].time_s - samples[i - 1].time_s;
      if (dt < 1e-9 || samples[i - 1].time_s - samples[i - 2].time_s < 1e-9) continue;
      const Eigen::Vector3d v1 = (samples[i].position - samples[i - 1].position) / dt;
      const Eigen::Vector3d v0 = (samples[i - 1].position - samples[i - 2].position) / (samples[i - 1].time_s - samples[i - 2].time_s);
      EXPECT_LE((v1 - v0).norm() / dt, 0.3 * 1.1) << i;
    }
  }
  // Slower limits, longer trajectory in time.
  EXPECT_GT(t.duration_s, 4.8 / 0.4);
}

TEST(TrajectoryTest, OccupiedEndpointsAndUnflyableWalls) {
  const Scene scene = MakeScene(Room(), 58, 62, 1, 59, 0.6f);
  EXPECT_EQ(OptimizeLandAirTrajectory(Problem(scene, {3.0, 1.5, 1.5}, {5.4, 1.5, 1.5}), {}).status,
            TrajectoryStatus::kEndpointOccupied);
  EXPECT_EQ(OptimizeLandAirTrajectory(Problem(scene, {0.6, 1.5, 1.5}, {9.0, 1.5, 1.5}), {}).status,
            TrajectoryStatus::kEndpointOccupied);
  // A goal in the air above the barrier is fine.
  EXPECT_EQ(OptimizeLandAirTrajectory(Problem(scene, {0.6, 1.5, 1.5}, {3.0, 1.5, 1.5 + 1.2}), {}).status,
            TrajectoryStatus::kSucceeded);
  // Without obstacle heights the barrier is a wall to the ceiling: no way through.
  Scene walls = scene;
  walls.top_m.assign(walls.top_m.size(), NAN);
  EXPECT_EQ(OptimizeLandAirTrajectory(Problem(walls, {0.6, 1.5, 1.5}, {5.4, 1.5, 1.5}), {}).status,
            TrajectoryStatus::kNoValidTrajectory);
  // Too tall to fly over below the band's top.
  TrajectoryOptions low_ceiling;
  low_ceiling.max_altitude_m = 0.7;
  EXPECT_EQ(OptimizeLandAirTrajectory(Problem(scene, {0.6, 1.5, 1.5}, {5.4, 1.5, 1.5}), low_ceiling).status,
            TrajectoryStatus::kNoValidTrajectory);
}

TEST(TrajectoryTest, TimeoutReturnsBestSoFar) {
  const Scene scene = MakeScene(Room(), 58, 62, 1, 59, 0.6f);
  // Count the clock reads of a whole run, then let time run out a few reads before its end (in the
  // optimisation, which reads the clock every iteration).
  int reads = 0;
  SearchControl control;
  control.now_s = [&] { return ++reads, 0.0; };
  ASSERT_EQ(OptimizeLandAirTrajectory(Problem(scene, {0.6, 1.5, 1.5}, {5.4, 1.5, 1.5}), {}, control).status,
            TrajectoryStatus::kSucceeded);
  const int total = reads;
  reads = 0;
  control.time_budget_s = 0.5;
  control.now_s = [&] { return ++reads > total - 5 ? 1.0 : 0.0; };
  const LandAirTrajectory t = OptimizeLandAirTrajectory(Problem(scene, {0.6, 1.5, 1.5}, {5.4, 1.5, 1.5}), {}, control);
  EXPECT_EQ(t.status, TrajectoryStatus::kTimeout) << t.message;
  EXPECT_FALSE(t.segments.empty());
}

}  // namespace
}  // namespace sitenav::planner
