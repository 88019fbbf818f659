#include "sim/motion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <random>
#include <set>

#include "Eigen/Geometry"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "sim/testing/scenes.h"

namespace sitenav::sim {
namespace {

using ::testing::HasSubstr;
using testing::AddBlock;
using testing::FloorMesh;
using testing::kFloor;
using testing::kStair;
using testing::kWall;
using testing::LoadBuildingWorld;
using Eigen::Vector2d;
using Eigen::Vector3d;

std::unique_ptr<World> MakeWorld(WorldMesh mesh) {
  auto world = World::Create(std::move(mesh));
  EXPECT_TRUE(world.ok()) << world.status();
  return world.ok() ? std::move(*world) : nullptr;
}

MotionModel MakeMotion(const World* world, const std::string& profile, MotionOptions options = {}) {
  auto motion = MotionModel::Create(world, *FindRobotProfile(profile), options);
  EXPECT_TRUE(motion.ok()) << motion.status();
  return std::move(*motion);
}

RobotState PlaceAt(const MotionModel& motion, const Vector3d& position, double yaw,
                   LocomotionMode mode = LocomotionMode::kLand) {
  auto state = motion.Place({position, yaw}, mode);
  EXPECT_TRUE(state.ok()) << state.status();
  return state.ok() ? *state : RobotState();
}

// Steps forward until a collision (or `limit` steps); returns the number of steps.
int ForwardUntilCollision(const MotionModel& motion, RobotState* state, int limit = 100) {
  for (int i = 1; i <= limit; ++i) {
    if (motion.Step(Action::kMoveForward, state).collided) return i;
  }
  return limit;
}

TEST(MotionTest, ForwardStepsCoverTheStepLengthInFreeSpace) {
  auto world = MakeWorld(FloorMesh());
  for (const RobotProfile& profile : RobotProfiles()) {
    SCOPED_TRACE(profile.name);
    const MotionModel motion = MakeMotion(world.get(), profile.name);
    const double yaw = 0.7;
    RobotState state = PlaceAt(motion, {1, -2, 0}, yaw);
    for (int i = 0; i < 3; ++i) {
      const ActionOutcome out = motion.Step(Action::kMoveForward, &state);
      EXPECT_TRUE(out.executed);
      EXPECT_FALSE(out.collided);
      EXPECT_NEAR(out.moved_m, profile.action_space.forward_step_m, 1e-9);
    }
    const double length = 3 * profile.action_space.forward_step_m;
    EXPECT_NEAR(state.pose.position.x(), 1 + length * std::cos(yaw), 1e-9);
    EXPECT_NEAR(state.pose.position.y(), -2 + length * std::sin(yaw), 1e-9);
    EXPECT_NEAR(state.pose.position.z(), 0, 1e-9);
    EXPECT_NEAR(state.distance_m, length, 1e-9);
    EXPECT_EQ(state.collision_count, 0u);
    const ActionOutcome turn = motion.Step(Action::kTurnLeft, &state);
    EXPECT_NEAR(turn.turned_rad, profile.action_space.turn_angle_rad, 1e-12);
    EXPECT_NEAR(state.pose.yaw_rad, yaw + profile.action_space.turn_angle_rad, 1e-12);
    motion.Step(Action::kTurnRight, &state);
    motion.Step(Action::kTurnRight, &state);
    EXPECT_NEAR(state.pose.yaw_rad, yaw - profile.action_space.turn_angle_rad, 1e-12);
    EXPECT_EQ(state.step_count, 6u);
  }
}

// A floor with a wall whose face is at x = 3.
std::unique_ptr<World> WallWorld() {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {3, -5, 0}, {3.3f, 5, 2.5f}, kWall);
  return MakeWorld(std::move(mesh));
}

TEST(MotionTest, WallStopsTheRobotOneRadiusAway) {
  auto world = WallWorld();
  const MotionModel motion = MakeMotion(world.get(), "quadruped", {.allow_sliding = false});
  RobotState state = PlaceAt(motion, {0, 0, 0}, 0);
  const int steps = ForwardUntilCollision(motion, &state);
  EXPECT_EQ(steps, 10);  // 9 free steps reach x = 2.7; the tenth meets the wall
  EXPECT_TRUE(state.collided);
  EXPECT_NEAR(state.pose.position.x(), 3 - 0.28, 0.01);
  EXPECT_NEAR(state.pose.position.y(), 0, 1e-9);
  // Pushing on does not move it, and every push counts.
  const double x = state.pose.position.x();
  const ActionOutcome again = motion.Step(Action::kMoveForward, &state);
  EXPECT_TRUE(again.collided);
  EXPECT_LT(again.moved_m, 1e-3);
  EXPECT_NEAR(state.pose.position.x(), x, 1e-3);
  EXPECT_EQ(state.collision_count, 2u);
}

TEST(MotionTest, SlidingAlongTheWallMovesSideways) {
  auto world = WallWorld();
  for (bool sliding : {true, false}) {
    SCOPED_TRACE(sliding ? "sliding" : "not sliding");
    const MotionModel motion = MakeMotion(world.get(), "quadruped", {.allow_sliding = sliding});
    RobotState state = PlaceAt(motion, {2, 0, 0}, M_PI / 4);  // 45 degrees into the wall
    ForwardUntilCollision(motion, &state);
    const Vector3d contact = state.pose.position;
    EXPECT_NEAR(contact.x(), 3 - 0.28, 0.01);
    const ActionOutcome out = motion.Step(Action::kMoveForward, &state);
    EXPECT_TRUE(out.collided);
    EXPECT_NEAR(state.pose.position.x(), 3 - 0.28, 0.01);
    const double lateral = state.pose.position.y() - contact.y();
    if (sliding) {
      // The step's component along the wall, less what the skin costs at each contact.
      EXPECT_NEAR(lateral, 0.3 * std::cos(M_PI / 4), 0.03);
    } else {
      EXPECT_LT(std::abs(lateral), 1e-3);
    }
  }
}

// A floor with a block of `height` from x = 2 onwards.
std::unique_ptr<World> StepWorld(float height) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {2, -3, 0}, {6, 3, height}, kStair);
  return MakeWorld(std::move(mesh));
}

TEST(MotionTest, QuadrupedClimbsAStepOfFifteenCentimetresButNotForty) {
  {
    auto world = StepWorld(0.15f);
    const MotionModel motion = MakeMotion(world.get(), "quadruped");
    RobotState state = PlaceAt(motion, {0.5, 0, 0}, 0);
    for (int i = 0; i < 10; ++i) EXPECT_FALSE(motion.Step(Action::kMoveForward, &state).collided) << i;
    EXPECT_NEAR(state.pose.position.x(), 3.5, 1e-9);
    EXPECT_NEAR(state.pose.position.z(), 0.15, 1e-6);
    EXPECT_NEAR(state.climbed_m, 0.15, 1e-6);
    // And back down: a drop below the step height is taken.
    for (int i = 0; i < 12; ++i) motion.Step(Action::kTurnLeft, &state);
    for (int i = 0; i < 10; ++i) EXPECT_FALSE(motion.Step(Action::kMoveForward, &state).collided) << i;
    EXPECT_NEAR(state.pose.position.z(), 0, 1e-6);
  }
  {
    auto world = StepWorld(0.4f);
    const MotionModel motion = MakeMotion(world.get(), "quadruped");
    RobotState state = PlaceAt(motion, {0.5, 0, 0}, 0);
    ForwardUntilCollision(motion, &state);
    EXPECT_TRUE(state.collided);
    EXPECT_NEAR(state.pose.position.x(), 2 - 0.28, 0.01);
    EXPECT_NEAR(state.pose.position.z(), 0, 1e-9);
  }
  {
    // The mobile manipulator rolls over thresholds only: seed 003's obstacles from 0.1 m block it.
    auto world = StepWorld(0.1f);
    const MotionModel motion = MakeMotion(world.get(), "mobile_manipulator");
    RobotState state = PlaceAt(motion, {1.5, 0, 0}, 0);
    ForwardUntilCollision(motion, &state);
    EXPECT_NEAR(state.pose.position.x(), 2 - 0.27, 0.01);
  }
}

TEST(MotionTest, LedgeDeeperThanTheStepHeightIsRefused) {
  // A platform at z = 0 up to x = 2, the floor 0.5 m lower beyond.
  WorldMesh mesh = testing::EmptyMesh();
  AddBlock(&mesh, {-5, -5, -0.7f}, {10, 5, -0.5f}, kFloor);
  AddBlock(&mesh, {-5, -5, -0.5f}, {2, 5, 0}, kFloor);
  auto world = MakeWorld(std::move(mesh));
  const MotionModel motion = MakeMotion(world.get(), "quadruped");
  RobotState state = PlaceAt(motion, {0, 0, 0}, 0);
  ForwardUntilCollision(motion, &state);
  EXPECT_TRUE(state.collided);
  // The centre stays on the platform, within one sub-step of its edge.
  EXPECT_LE(state.pose.position.x(), 2.0 + 1e-9);
  EXPECT_GT(state.pose.position.x(), 2.0 - 0.06);
  EXPECT_NEAR(state.pose.position.z(), 0, 1e-9);
  const Vector3d edge = state.pose.position;
  EXPECT_TRUE(motion.Step(Action::kMoveForward, &state).collided);
  EXPECT_EQ(state.pose.position, edge);
}

TEST(MotionTest, RigidBoxBlocksAndPassableBoxOfTheSameSizeLetsThrough) {
  for (bool passable : {false, true}) {
    SCOPED_TRACE(passable ? "passable" : "rigid");
    auto world = MakeWorld(FloorMesh());
    // A curtain (or a plywood panel looking like one) across the way at x = 2.
    ASSERT_TRUE(world->AddBox({.center = {2, 0, 1}, .half_extents = {0.02, 2, 1}, .class_id = 40, .instance_id = 77,
                               .passable = passable})
                    .ok());
    const MotionModel motion = MakeMotion(world.get(), "quadruped", {.allow_sliding = false});
    RobotState state = PlaceAt(motion, {0, 0, 0}, 0);
    std::set<uint32_t> pushed;
    for (int i = 0; i < 14; ++i) {
      const ActionOutcome out = motion.Step(Action::kMoveForward, &state);
      EXPECT_LE(out.pushed_through.size(), 1u);  // once per action
      pushed.insert(out.pushed_through.begin(), out.pushed_through.end());
    }
    if (passable) {
      EXPECT_NEAR(state.pose.position.x(), 14 * 0.3, 1e-9);
      EXPECT_EQ(state.collision_count, 0u);
      EXPECT_THAT(pushed, ::testing::ElementsAre(77u));
    } else {
      EXPECT_NEAR(state.pose.position.x(), 2 - 0.02 - 0.28, 0.01);
      EXPECT_GT(state.collision_count, 0u);
      EXPECT_TRUE(pushed.empty());
    }
    // A robot that does not push through soft obstacles is stopped by either.
    const MotionModel agent = MakeMotion(world.get(), "objectnav_agent", {.allow_sliding = false});
    RobotState other = PlaceAt(agent, {0, 0, 0}, 0);
    ForwardUntilCollision(agent, &other);
    EXPECT_NEAR(other.pose.position.x(), 2 - 0.02 - 0.18, 0.01);
  }
}

TEST(MotionTest, LandAirRobotFliesOverABoxItCannotDriveThrough) {
  auto world = MakeWorld(FloorMesh());
  ASSERT_TRUE(world->AddBox({.center = {3, 0, 0.5}, .half_extents = {0.5, 3, 0.5}, .class_id = 41, .instance_id = 5})
                  .ok());
  const MotionModel motion = MakeMotion(world.get(), "land_air", {.allow_sliding = false});
  const RobotProfile& p = motion.profile();
  RobotState state = PlaceAt(motion, {0, 0, 0}, 0);
  // On the ground the box blocks.
  ForwardUntilCollision(motion, &state);
  EXPECT_NEAR(state.pose.position.x(), 2.5 - 0.3, 0.01);
  EXPECT_EQ(motion.Step(Action::kLand, &state).executed, false);
  // Take off, fly over, land behind it.
  ActionOutcome out = motion.Step(Action::kTakeOff, &state);
  ASSERT_TRUE(out.executed);
  EXPECT_FALSE(out.collided);
  EXPECT_EQ(state.mode, LocomotionMode::kAir);
  EXPECT_NEAR(state.altitude_m, p.action_space.flight_altitude_m, 1e-6);
  EXPECT_FALSE(motion.Step(Action::kTakeOff, &state).executed);
  EXPECT_TRUE(motion.Step(Action::kAscend, &state).executed);
  EXPECT_NEAR(state.altitude_m, p.action_space.flight_altitude_m + p.action_space.vertical_step_m, 1e-6);
  EXPECT_TRUE(motion.Step(Action::kDescend, &state).executed);
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(motion.Step(Action::kMoveForward, &state).collided) << i;
  EXPECT_GT(state.pose.position.x(), 3.5 + 0.3);
  EXPECT_NEAR(state.pose.position.z(), p.action_space.flight_altitude_m, 1e-6);
  out = motion.Step(Action::kLand, &state);
  ASSERT_TRUE(out.executed) << out.refusal_reason;
  EXPECT_EQ(state.mode, LocomotionMode::kLand);
  EXPECT_NEAR(state.pose.position.z(), 0, 1e-9);
  EXPECT_EQ(state.mode_switches, 2u);
  // Energy: seed 002's power per mode times the time in it.
  EXPECT_GT(state.land_time_s, 0);
  EXPECT_GT(state.air_time_s, 0);
  EXPECT_NEAR(state.land_time_s + state.air_time_s, state.sim_time_s, 1e-12);
  EXPECT_NEAR(state.energy_j(), 87.7 * state.land_time_s + 504.3 * state.air_time_s, 1e-9);
  // Air time: take-off, ascend, descend, 10 steps, landing from 1.5 m.
  const double air_s = (1.5 + 0.25 + 0.25 + 1.5) / 0.5 + 10 * 0.25 / 1.0;
  EXPECT_NEAR(state.air_time_s, air_s, 0.02);
  // Distance per mode: the drive up to the box on land, the flight (10 steps of 0.25 m at least) in the air.
  EXPECT_NEAR(state.land_distance_m, 2.5 - 0.3, 0.01);
  EXPECT_GE(state.air_distance_m, 10 * 0.25 - 1e-6);
  EXPECT_NEAR(state.land_distance_m + state.air_distance_m, state.distance_m, 1e-9);
}

TEST(MotionTest, TakeOffStopsUnderTheCeilingAndLandingSetsDownOnWhatIsBelow) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {-10, -10, 1.0f}, {0, 10, 1.2f}, kFloor);  // a 1 m high ceiling over x < 0
  auto world = MakeWorld(std::move(mesh));
  const MotionModel motion = MakeMotion(world.get(), "land_air");
  RobotState state = PlaceAt(motion, {-2, 0, 0}, 0);
  const ActionOutcome out = motion.Step(Action::kTakeOff, &state);
  EXPECT_TRUE(out.collided);
  EXPECT_NEAR(state.pose.position.z() + 0.3, 1.0, 0.01);  // body top just under the ceiling
  EXPECT_EQ(state.mode, LocomotionMode::kAir);
  // Hovering is not walking: no step height below the ceiling's edge matters in the air.
  for (int i = 0; i < 12; ++i) motion.Step(Action::kMoveForward, &state);
  EXPECT_GT(state.pose.position.x(), 0.5);
  EXPECT_TRUE(motion.Step(Action::kLand, &state).executed);
  EXPECT_NEAR(state.pose.position.z(), 0, 1e-9);
}

TEST(MotionTest, RefusedActionsLeaveTheStateAlone) {
  auto world = MakeWorld(FloorMesh());
  const MotionModel motion = MakeMotion(world.get(), "quadruped");
  RobotState state = PlaceAt(motion, {0, 0, 0}, 0);
  const ActionOutcome out = motion.Step(Action::kTakeOff, &state);
  EXPECT_FALSE(out.executed);
  EXPECT_THAT(out.refusal_reason, HasSubstr("TAKE_OFF"));
  EXPECT_FALSE(motion.Step(Action::kUnspecified, &state).executed);
  EXPECT_EQ(state.step_count, 0u);
  EXPECT_EQ(state.sim_time_s, 0);
  // OPEN has nothing to open yet.
  const MotionModel arm = MakeMotion(world.get(), "mobile_manipulator");
  RobotState s = PlaceAt(arm, {0, 0, 0}, 0);
  const ActionOutcome open = arm.Step(Action::kOpen, &s);
  EXPECT_TRUE(open.executed);
  EXPECT_EQ(open.opened_instance_id, 0u);
  EXPECT_GT(s.sim_time_s, 0);
}

TEST(MotionTest, BadPosesAreRejected) {
  auto world = WallWorld();
  const RobotProfile& q = *FindRobotProfile("quadruped");
  const MotionModel motion = MakeMotion(world.get(), "quadruped");
  EXPECT_TRUE(ValidatePose(*world, q, {{0, 0, 0}, 0}).ok());
  const absl::Status nan = ValidatePose(*world, q, {{std::nan(""), 0, 0}, 0});
  EXPECT_EQ(nan.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(nan.message(), HasSubstr("not finite"));
  EXPECT_EQ(ValidatePose(*world, q, {{0, 0, 0}, INFINITY}).code(), absl::StatusCode::kInvalidArgument);
  const absl::Status in_wall = ValidatePose(*world, q, {{3.1, 0, 0}, 0});
  EXPECT_EQ(in_wall.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(in_wall.message(), HasSubstr("overlaps mesh wall instance 2"));
  // A thin robot fits inside the 0.3 m wall without touching a face.
  RobotProfile thin = q;
  thin.body_radius_m = 0.1;
  const absl::Status inside = ValidatePose(*world, thin, {{3.15, 0, 0}, 0});
  EXPECT_THAT(inside.message(), HasSubstr("inside a closed solid"));
  EXPECT_THAT(ValidatePose(*world, q, {{0, 0, 1}, 0}).message(), HasSubstr("no ground"));
  EXPECT_THAT(ValidatePose(*world, q, {{100, 0, 0}, 0}).message(), HasSubstr("outside the world"));
  EXPECT_EQ(motion.Place({{3.1, 0, 0}, 0}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(motion.Place({{0, 0, 1}, 0}, LocomotionMode::kAir).status().code(), absl::StatusCode::kInvalidArgument);
  // A pose a little above the ground is snapped onto it.
  auto placed = motion.Place({{0, 0, 0.1}, 0});
  ASSERT_TRUE(placed.ok());
  EXPECT_NEAR(placed->pose.position.z(), 0, 1e-6);
}

// ---- the sample building ----

struct Building {
  bim::BuildingModel model;
  std::unique_ptr<World> world;
};

const Building& SampleBuilding() {
  static const Building* building = [] {
    auto* b = new Building;
    auto loaded = LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
    EXPECT_TRUE(loaded.ok()) << loaded.status();
    if (!loaded.ok()) return b;
    b->model = std::move(loaded->model);
    b->world = MakeWorld(std::move(loaded->mesh));
    return b;
  }();
  return *building;
}

// Drives a robot with discrete actions, timing each.
struct Driver {
  const MotionModel& motion;
  RobotState state;
  std::vector<double> ms;

  ActionOutcome Do(Action action) {
    const auto start = std::chrono::steady_clock::now();
    ActionOutcome out = motion.Step(action, &state);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    return out;
  }
  // Turns in place until the heading is within half a turn step of `direction`.
  void TurnTo(const Vector2d& direction) {
    const double target = std::atan2(direction.y(), direction.x());
    for (int i = 0; i < 30; ++i) {
      const double error = std::remainder(target - state.pose.yaw_rad, 2 * M_PI);
      if (std::abs(error) <= 0.5 * motion.profile().action_space.turn_angle_rad + 1e-9) return;
      Do(error > 0 ? Action::kTurnLeft : Action::kTurnRight);
    }
  }
  // Steps forward while `go` holds, at most `limit` steps.
  template <typename Predicate>
  void ForwardWhile(const Predicate& go, int limit) {
    for (int i = 0; i < limit && go(); ++i) Do(Action::kMoveForward);
  }
  Vector2d xy() const { return state.pose.position.head<2>(); }
};

// Extent of a flight along its walking direction: (bottom end, top end).
std::pair<double, double> Along(const bim::Element& flight) {
  return flight.solid.footprint.Extent(flight.axis_x);
}

// Walks one half-turn stair: up the first flight, across the landing, up the second, and down again.
void WalkHalfTurnStair(const bim::Stair& stair, double top_m) {
  const Building& b = SampleBuilding();
  const MotionModel motion = MakeMotion(b.world.get(), "quadruped");
  ASSERT_EQ(stair.flights.size(), 2u);
  const bim::Element& f1 = stair.flights[0];
  const bim::Element& f2 = stair.flights[1];
  const Vector2d d1 = f1.axis_x, d2 = f2.axis_x;
  const Vector2d c1 = f1.solid.footprint.Centroid(), c2 = f2.solid.footprint.Centroid();
  const double bottom_m = f1.solid.z_min_m;
  // From 0.6 m before the first riser, facing up the flight.
  const Vector2d start = c1 + d1 * (Along(f1).first - c1.dot(d1) - 0.6);
  Driver drive{motion, PlaceAt(motion, {start.x(), start.y(), bottom_m}, std::atan2(d1.y(), d1.x())), {}};
  ASSERT_NEAR(drive.state.pose.position.z(), bottom_m, 1e-6);
  const double landing_along = Along(f1).second + 0.75;  // the middle of the 1.58 m landing
  const Vector2d across = c2 - c1 - (c2 - c1).dot(d1) * d1;

  drive.ForwardWhile([&] { return drive.xy().dot(d1) < landing_along; }, 30);
  EXPECT_NEAR(drive.state.pose.position.z(), f1.solid.z_max_m, 0.02) << "on the landing";
  drive.TurnTo(across.normalized());
  const Vector2d lane2 = c2 - (c2.dot(d1) - drive.xy().dot(d1)) * d1;  // f2's centre line, level with us
  drive.ForwardWhile([&] { return (lane2 - drive.xy()).dot(across.normalized()) > 0.15; }, 20);
  drive.TurnTo(d2);
  drive.ForwardWhile([&] { return drive.xy().dot(d2) < Along(f2).second + 0.6; }, 30);
  EXPECT_NEAR(drive.state.pose.position.z(), top_m, 0.03) << "on the next storey";
  EXPECT_GT(drive.state.climbed_m, top_m - bottom_m - 0.03);
  const uint32_t collisions_up = drive.state.collision_count;

  // Back down the same way.
  drive.TurnTo(-d2);
  drive.ForwardWhile([&] { return drive.xy().dot(-d2) < -Along(f2).first + 0.75; }, 30);
  EXPECT_NEAR(drive.state.pose.position.z(), f1.solid.z_max_m, 0.02) << "back on the landing";
  drive.TurnTo(-across.normalized());
  const Vector2d lane1 = c1 - (c1.dot(d1) - drive.xy().dot(d1)) * d1;
  drive.ForwardWhile([&] { return (lane1 - drive.xy()).dot(-across.normalized()) > 0.15; }, 20);
  drive.TurnTo(-d1);
  drive.ForwardWhile([&] { return drive.xy().dot(-d1) < -Along(f1).first + 0.6; }, 30);
  EXPECT_NEAR(drive.state.pose.position.z(), bottom_m, 0.03) << "back at the bottom";

  std::vector<double> ms = drive.ms;
  std::sort(ms.begin(), ms.end());
  double total = 0;
  for (double m : ms) total += m;
  std::cout << stair.id.name << ": " << ms.size() << " actions (" << collisions_up << " collisions up, "
            << drive.state.collision_count - collisions_up << " down), mean " << total / ms.size()
            << " ms, median " << ms[ms.size() / 2] << " ms, max " << ms.back() << " ms per action\n";
}

TEST(MotionTest, QuadrupedWalksUpAndDownTheSampleStairsToTheNextStorey) {
  const Building& b = SampleBuilding();
  ASSERT_NE(b.world, nullptr);
  ASSERT_GE(b.model.storeys.size(), 2u);
  const double level2 = b.model.storeys[1].elevation_m;
  ASSERT_NEAR(level2, 3.6, 1e-9);
  int walked = 0;
  for (const bim::Stair& stair : b.model.stairs) {
    if (stair.storey != 0) continue;
    SCOPED_TRACE(stair.id.name);
    WalkHalfTurnStair(stair, level2);
    ++walked;
  }
  EXPECT_EQ(walked, 2);  // West and East
  const std::vector<double> floors = b.world->FloorHeights(100);
  ASSERT_GE(floors.size(), 3u);
  EXPECT_NEAR(floors[1], level2, 1e-4);
}

// Ground under (x, y) within 5 cm of `z`.
bool FloorAt(const World& world, double x, double y, double z) {
  const auto hit = world.CastRay({x, y, z + 0.05}, {x, y, z - 0.05});
  return hit.has_value();
}

// Every door with floor on both sides (the exterior doors open onto nothing), both ways, straight
// through at the middle and as far off it as the body fits, for every robot on land: a door the navmesh
// leads through must let the body through. Turning in the opening always works.
TEST(MotionTest, EveryRobotPassesEveryInteriorDoorOfTheSampleBuildingBothWays) {
  const Building& b = SampleBuilding();
  ASSERT_NE(b.world, nullptr);
  constexpr double kApproachM = 0.8;  // start and end this far from the door's centre line
  for (const RobotProfile& profile : RobotProfiles()) {
    SCOPED_TRACE(profile.name);
    const MotionModel motion = MakeMotion(b.world.get(), profile.name);
    const double r = profile.body_radius_m, step = profile.action_space.forward_step_m;
    int doors = 0;
    for (const bim::Opening& door : b.model.doors) {
      const Vector2d centre = door.position.head<2>(), n = door.normal.normalized(), along(-n.y(), n.x());
      const double z = door.position.z();
      const Vector2d a = centre - kApproachM * n, c = centre + kApproachM * n;
      if (!FloorAt(*b.world, a.x(), a.y(), z) || !FloorAt(*b.world, c.x(), c.y(), z)) continue;
      ++doors;
      const double slack = 0.5 * door.width_m - r - 0.02;  // off the middle, 2 cm from the jamb
      ASSERT_GT(slack, 0) << "door at " << door.position.transpose() << " is narrower than " << profile.name;
      for (double side : {1.0, -1.0}) {
        for (double offset : {0.0, slack, -slack}) {
          const Vector2d dir = side * n;
          const Vector2d start = centre - kApproachM * dir + offset * along;
          SCOPED_TRACE(::testing::Message() << "door at " << door.position.transpose() << " heading "
                                            << dir.transpose() << " offset " << offset);
          auto placed = motion.Place({{start.x(), start.y(), z}, std::atan2(dir.y(), dir.x())});
          ASSERT_TRUE(placed.ok()) << placed.status();
          Driver drive{motion, *placed, {}};
          const int limit = static_cast<int>(std::ceil(2 * kApproachM / step)) + 2;
          drive.ForwardWhile([&] { return (drive.xy() - centre).dot(dir) < kApproachM - 1e-6; }, limit);
          EXPECT_GE((drive.xy() - centre).dot(dir), kApproachM - 1e-6)
              << "stuck at " << drive.state.pose.position.transpose();
          EXPECT_NEAR((drive.xy() - centre).dot(along), offset, 1e-6);
          EXPECT_NEAR(drive.state.pose.position.z(), z, 0.02);
          EXPECT_EQ(drive.state.collision_count, 0u);
          // In the opening itself (the body reaching into the jambs' plane), turns execute either way.
          auto inside = motion.Place({{centre.x() + offset * along.x(), centre.y() + offset * along.y(), z}, 0});
          ASSERT_TRUE(inside.ok()) << inside.status();
          RobotState turning = *inside;
          for (Action turn : {Action::kTurnLeft, Action::kTurnRight}) {
            const ActionOutcome out = motion.Step(turn, &turning);
            EXPECT_TRUE(out.executed);
            EXPECT_FALSE(out.collided);
            EXPECT_NE(out.turned_rad, 0);
          }
        }
      }
    }
    EXPECT_GE(doors, 50) << "interior doors of the sample building";
  }
}

// Where benchmark episodes' expert got stuck on the sample building (no clutter): the navmesh says
// navigable, and the quadruped could not move in any direction there, walls or not (the ground probe
// fell through the long slab triangles). Now a heading is blocked only where the body, swept along it
// above the step height, meets something.
TEST(MotionTest, RobotsAreNeverStuckWhereTheExpertWasStuck) {
  const Building& b = SampleBuilding();
  ASSERT_NE(b.world, nullptr);
  for (const char* name : {"quadruped", "land_air", "objectnav_agent"}) {
    const MotionModel motion = MakeMotion(b.world.get(), name);
    const RobotProfile& p = motion.profile();
    const Cylinder lifted{p.body_radius_m, 0.5 * (p.body_height_m - p.max_step_height_m)};
    for (const Vector3d& where : {Vector3d(7.8, 9.4, 3.6), Vector3d(19.8, 8.5, 7.2), Vector3d(16.4, 8.6, 3.6),
                                  Vector3d(34.8, 3.9, 3.6), Vector3d(36.7, 3.6, 7.2), Vector3d(10.54, 6.40, 0.01),
                                  Vector3d(18.6, 7.71, 7.21)}) {
      // (10.54, 6.40) and (18.6, 7.71): beside door jambs (D105, storey 2's corridor), where the ground probe
      // of the land-air and ObjectNav robots read the wall's face as ground.
      SCOPED_TRACE(::testing::Message() << name << " at " << where.transpose());
      int free_headings = 0;
      for (int k = 0; k < 24; ++k) {
        const double yaw = k * M_PI / 12;
        auto placed = motion.Place({where, yaw});
        ASSERT_TRUE(placed.ok()) << placed.status();
        RobotState state = *placed;
        EXPECT_LT(std::abs(state.pose.position.z() - where.z()), 0.02) << "placed above the floor, on a wall's face";
        const ActionOutcome forward = motion.Step(Action::kMoveForward, &state);
        // Grazing a wall the body touches is a collision (losing the skin), yet the robot goes on.
        if ((state.pose.position - where).head<2>().norm() > 0.95 * p.action_space.forward_step_m) {
          ++free_headings;
        } else {
          const Vector3d centre = where + (p.max_step_height_m + lifted.half_height_m) * Vector3d::UnitZ();
          const Vector3d ahead = p.action_space.forward_step_m * Vector3d(std::cos(yaw), std::sin(yaw), 0);
          EXPECT_TRUE(b.world->SweepCylinder(lifted, centre, centre + ahead).has_value())
              << "blocked at yaw " << yaw << " with nothing in the way, moved " << forward.moved_m;
        }
        const ActionOutcome turn = motion.Step(Action::kTurnLeft, &state);
        EXPECT_TRUE(turn.executed);
        EXPECT_FALSE(turn.collided);
      }
      EXPECT_GE(free_headings, 8) << "of 24";
    }
  }
}

TEST(MotionTest, SameActionsGiveBitIdenticalStates) {
  const Building& b = SampleBuilding();
  ASSERT_NE(b.world, nullptr);
  const MotionModel motion = MakeMotion(b.world.get(), "quadruped");
  auto run = [&] {
    std::mt19937 random(42);
    RobotState state = PlaceAt(motion, {3.1, 7.5, 0}, 0.3);  // in the ground-floor corridor
    std::vector<RobotState> states;
    for (int i = 0; i < 300; ++i) {
      const int pick = std::uniform_int_distribution<int>(0, 5)(random);
      motion.Step(pick < 4 ? Action::kMoveForward : pick == 4 ? Action::kTurnLeft : Action::kTurnRight, &state);
      states.push_back(state);
    }
    return states;
  };
  const std::vector<RobotState> a = run(), b2 = run();
  ASSERT_EQ(a.size(), b2.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(std::memcmp(a[i].pose.position.data(), b2[i].pose.position.data(), sizeof(double) * 3), 0) << i;
    ASSERT_EQ(std::memcmp(&a[i].pose.yaw_rad, &b2[i].pose.yaw_rad, sizeof(double)), 0) << i;
    ASSERT_EQ(a[i].collision_count, b2[i].collision_count) << i;
    ASSERT_EQ(std::memcmp(&a[i].distance_m, &b2[i].distance_m, sizeof(double)), 0) << i;
  }
  EXPECT_GT(a.back().collision_count, 0u);  // the walk met walls, so collisions were part of it
  EXPECT_GT(a.back().distance_m, 5.0);
}

}  // namespace
}  // namespace sitenav::sim
