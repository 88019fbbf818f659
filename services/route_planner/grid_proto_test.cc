#include "services/route_planner/grid_proto.h"

#include <cmath>
#include <string>

#include "gtest/gtest.h"
#include "services/route_planner/grid_testing.h"

namespace sitenav::planner {
namespace {

// A 4 m x 2 m room at 5 cm with a wall across it, open at the north end.
v1::OccupancyGrid Room(bool gap = true) {
  std::vector<std::string> rows(40, std::string(80, '.'));
  for (auto& row : rows) row.front() = row.back() = '#';
  rows.front() = rows.back() = std::string(80, '#');
  for (int r = gap ? 14 : 1; r < 39; ++r) rows[r][40] = '#';
  v1::OccupancyGrid grid;
  ToProto(testing::GridFromText(rows, 0.05), &grid);
  return grid;
}

v1::PlanGridPathRequest PlanRequest() {
  v1::PlanGridPathRequest request;
  *request.mutable_grid() = Room();
  request.mutable_start()->set_x_m(0.5);
  request.mutable_start()->set_y_m(0.5);
  request.mutable_goal()->set_x_m(3.5);
  request.mutable_goal()->set_y_m(0.5);
  request.mutable_inflation()->set_inscribed_radius_m(0.15);
  return request;
}

TEST(PlanGridPathTest, AStarAndHybridFindPathsAroundTheWall) {
  for (v1::GridPlanner planner : {v1::GRID_PLANNER_ASTAR, v1::GRID_PLANNER_HYBRID_ASTAR}) {
    v1::PlanGridPathRequest request = PlanRequest();
    request.set_planner(planner);
    request.mutable_hybrid()->set_min_turning_radius_m(0.3);
    request.set_smooth(planner == v1::GRID_PLANNER_ASTAR);
    v1::PlanGridPathResponse response;
    ASSERT_TRUE(PlanGridPath(request, &response).ok());
    ASSERT_EQ(response.reason(), v1::PATH_PLAN_REASON_SUCCEEDED) << response.message();
    EXPECT_FALSE(response.is_partial());
    ASSERT_GT(response.poses_size(), 10);
    EXPECT_NEAR(response.poses(0).x_m(), 0.5, 1e-9);
    EXPECT_LT(std::hypot(response.poses(response.poses_size() - 1).x_m() - 3.5,
                         response.poses(response.poses_size() - 1).y_m() - 0.5),
              0.051);
    // Round the wall's north end (y = 1.3 m) and back down: about 2 x hypot(1.5, 0.95) = 3.55 m.
    double top = 0;
    for (const v1::Pose2& p : response.poses()) top = std::max(top, p.y_m());
    EXPECT_GT(top, 1.3);
    EXPECT_GT(response.length_m(), 3.4);
    EXPECT_GT(response.expanded_nodes(), 0u);
    EXPECT_GT(response.cost(), 0);
  }
}

TEST(PlanGridPathTest, DomainFailuresAreReasonsNotErrors) {
  v1::PlanGridPathRequest request = PlanRequest();
  *request.mutable_grid() = Room(/*gap=*/false);
  v1::PlanGridPathResponse response;
  ASSERT_TRUE(PlanGridPath(request, &response).ok());
  EXPECT_EQ(response.reason(), v1::PATH_PLAN_REASON_NO_VALID_PATH);
  request = PlanRequest();
  request.mutable_goal()->set_x_m(2.0);  // on the wall
  ASSERT_TRUE(PlanGridPath(request, &response).ok());
  EXPECT_EQ(response.reason(), v1::PATH_PLAN_REASON_GOAL_OCCUPIED);
  request.mutable_goal()->set_x_m(-3.0);
  ASSERT_TRUE(PlanGridPath(request, &response).ok());
  EXPECT_EQ(response.reason(), v1::PATH_PLAN_REASON_GOAL_OUTSIDE_MAP);
  // Cancelled from the start: the partial path is the start.
  request = PlanRequest();
  CallControl cancelled;
  cancelled.is_cancelled = [] { return true; };
  ASSERT_TRUE(PlanGridPath(request, &response, cancelled).ok());
  EXPECT_EQ(response.reason(), v1::PATH_PLAN_REASON_CANCELLED);
  EXPECT_TRUE(response.is_partial());
  // A deadline already passed: TIMEOUT.
  CallControl late;
  late.deadline = absl::Now() - absl::Seconds(1);
  ASSERT_TRUE(PlanGridPath(request, &response, late).ok());
  EXPECT_EQ(response.reason(), v1::PATH_PLAN_REASON_TIMEOUT);
}

TEST(PlanGridPathTest, AlreadyInflatedGridsAreNotInflatedAgain) {
  v1::PlanGridPathRequest request = PlanRequest();
  request.mutable_inflation()->set_inscribed_radius_m(0.6);  // would close the 1.3 m gap... and the room
  v1::PlanGridPathResponse response;
  ASSERT_TRUE(PlanGridPath(request, &response).ok());
  EXPECT_NE(response.reason(), v1::PATH_PLAN_REASON_SUCCEEDED);
  request.mutable_inflation()->set_already_inflated(true);
  ASSERT_TRUE(PlanGridPath(request, &response).ok());
  EXPECT_EQ(response.reason(), v1::PATH_PLAN_REASON_SUCCEEDED);
}

TEST(PlanGridPathTest, BadInputIsInvalidArgumentNamingTheField) {
  struct Case {
    std::function<void(v1::PlanGridPathRequest*)> spoil;
    std::string field;
  };
  const Case cases[] = {
      {[](auto* r) { r->mutable_grid()->mutable_geometry()->set_resolution_m(0); }, "grid.geometry.resolution_m"},
      {[](auto* r) { r->mutable_grid()->mutable_geometry()->set_resolution_m(NAN); }, "grid.geometry.resolution_m"},
      {[](auto* r) { r->mutable_grid()->mutable_geometry()->set_width_cells(0); }, "grid.geometry"},
      {[](auto* r) { r->mutable_grid()->mutable_costs()->pop_back(); }, "grid.costs"},
      {[](auto* r) { r->mutable_grid()->mutable_geometry()->set_width_cells(1u << 22); }, "grid.geometry"},
      {[](auto* r) { r->mutable_grid()->mutable_geometry()->mutable_top_left()->set_x_m(INFINITY); },
       "grid.geometry.top_left"},
      {[](auto* r) { r->mutable_start()->set_x_m(NAN); }, "start.x_m"},
      {[](auto* r) { r->mutable_goal()->set_yaw_rad(INFINITY); }, "goal.yaw_rad"},
      {[](auto* r) { r->set_planner(static_cast<v1::GridPlanner>(9)); }, "planner"},
      {[](auto* r) { r->mutable_inflation()->set_inscribed_radius_m(-1); }, "inflation.inscribed_radius_m"},
      {[](auto* r) { r->mutable_inflation()->set_inflation_radius_m(0.1); }, "inflation.inflation_radius_m"},
      {[](auto* r) { r->mutable_inflation()->set_cost_scaling_factor_per_m(0); }, "inflation.cost_scaling_factor_per_m"},
      {[](auto* r) { r->mutable_hybrid()->set_min_turning_radius_m(0); }, "hybrid.min_turning_radius_m"},
      {[](auto* r) { r->mutable_hybrid()->set_angle_bins(3); }, "hybrid.angle_bins"},
      {[](auto* r) { r->mutable_hybrid()->set_reverse_penalty(0.5); }, "hybrid.reverse_penalty"},
      {[](auto* r) { r->set_goal_tolerance_m(-0.1); }, "goal_tolerance_m"},
      {[](auto* r) { r->set_timeout_s(0); }, "timeout_s"},
  };
  for (const Case& c : cases) {
    v1::PlanGridPathRequest request = PlanRequest();
    c.spoil(&request);
    v1::PlanGridPathResponse response;
    const grpc::Status status = PlanGridPath(request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field;
    EXPECT_EQ(status.error_message().rfind(c.field + ":", 0), 0u) << status.error_message();
  }
}

v1::OptimizeTrajectoryRequest TrajectoryRequest(float top) {
  v1::OptimizeTrajectoryRequest request;
  *request.mutable_grid() = Room(/*gap=*/false);
  request.mutable_grid()->set_floor_z_m(3.0);
  request.mutable_grid()->mutable_band()->set_max_height_m(2.0);
  v1::ScalarGrid* tops = request.mutable_obstacle_top_height_m();
  *tops->mutable_geometry() = request.grid().geometry();
  for (int i = 0; i < 80 * 40; ++i) tops->add_values((i % 80) == 40 && i / 80 > 0 && i / 80 < 39 ? top : NAN);
  request.mutable_start()->set_x_m(0.5);
  request.mutable_start()->set_y_m(1.0);
  request.mutable_start()->set_z_m(3.0);
  request.mutable_goal()->set_x_m(3.5);
  request.mutable_goal()->set_y_m(1.0);
  request.mutable_goal()->set_z_m(3.0);
  request.mutable_inflation()->set_inscribed_radius_m(0.15);
  request.mutable_energy()->set_land_power_w(87.7);
  request.mutable_energy()->set_air_power_w(504.3);
  return request;
}

TEST(OptimizeTrajectoryTest, FliesOverALowWallWithAltitudes) {
  v1::OptimizeTrajectoryResponse response;
  ASSERT_TRUE(OptimizeTrajectory(TrajectoryRequest(0.5f), &response).ok());
  ASSERT_EQ(response.outcome(), v1::TRAJECTORY_OUTCOME_SUCCEEDED) << response.message();
  const v1::Trajectory& t = response.trajectory();
  ASSERT_EQ(t.segments_size(), 3);
  EXPECT_EQ(t.segments(0).mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_EQ(t.segments(1).mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_EQ(t.segments(2).mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_EQ(t.segments(0).degree(), 3u);
  EXPECT_GT(t.max_altitude_m(), 0.5);
  EXPECT_NEAR(t.segments(0).samples(0).position().z_m(), 3.0, 1e-9);
  bool above = false;
  for (const v1::TrajectorySample& s : t.segments(1).samples()) above |= s.altitude_m() > 0.3;
  EXPECT_TRUE(above);
  EXPECT_GT(t.predicted_energy_j(), 0);
  EXPECT_NEAR(t.length_m(), t.land_length_m() + t.air_length_m(), 1e-9);
  EXPECT_GT(response.costs().total(), 0);
}

TEST(OptimizeTrajectoryTest, WallsWithoutHeightsHaveNoTrajectory) {
  v1::OptimizeTrajectoryRequest request = TrajectoryRequest(0.5f);
  request.clear_obstacle_top_height_m();
  v1::OptimizeTrajectoryResponse response;
  ASSERT_TRUE(OptimizeTrajectory(request, &response).ok());
  EXPECT_EQ(response.outcome(), v1::TRAJECTORY_OUTCOME_NO_VALID_TRAJECTORY);
  request = TrajectoryRequest(0.5f);
  request.mutable_start()->set_x_m(2.0);
  ASSERT_TRUE(OptimizeTrajectory(request, &response).ok());
  EXPECT_EQ(response.outcome(), v1::TRAJECTORY_OUTCOME_ENDPOINT_OCCUPIED);
}

TEST(OptimizeTrajectoryTest, BadInputIsInvalidArgumentNamingTheField) {
  struct Case {
    std::function<void(v1::OptimizeTrajectoryRequest*)> spoil;
    std::string field;
  };
  const Case cases[] = {
      {[](auto* r) { r->mutable_grid()->clear_costs(); }, "grid.costs"},
      {[](auto* r) { r->mutable_start()->set_z_m(NAN); }, "start"},
      {[](auto* r) { r->add_keypoints()->mutable_position()->set_x_m(INFINITY); }, "keypoints[0].position"},
      {[](auto* r) { r->mutable_obstacle_top_height_m()->mutable_geometry()->set_width_cells(3); },
       "obstacle_top_height_m.geometry"},
      {[](auto* r) { r->mutable_obstacle_top_height_m()->add_values(1); }, "obstacle_top_height_m.values"},
      {[](auto* r) { r->mutable_obstacle_top_height_m()->set_values(5, INFINITY); }, "obstacle_top_height_m.values[5]"},
      {[](auto* r) { r->mutable_weights()->set_max_speed_mps(0); }, "weights.max_speed_mps"},
      {[](auto* r) { r->mutable_weights()->set_collision(-1); }, "weights.collision"},
      {[](auto* r) { r->mutable_weights()->set_degree(7); }, "weights.degree"},
      {[](auto* r) { r->mutable_energy()->set_air_power_w(NAN); }, "energy.air_power_w"},
      {[](auto* r) { r->set_start_mode(static_cast<v1::LocomotionMode>(8)); }, "start_mode"},
      {[](auto* r) { r->set_timeout_s(-1); }, "timeout_s"},
  };
  for (const Case& c : cases) {
    v1::OptimizeTrajectoryRequest request = TrajectoryRequest(0.5f);
    c.spoil(&request);
    v1::OptimizeTrajectoryResponse response;
    const grpc::Status status = OptimizeTrajectory(request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field;
    EXPECT_EQ(status.error_message().rfind(c.field, 0), 0u) << status.error_message();
  }
}

}  // namespace
}  // namespace sitenav::planner
