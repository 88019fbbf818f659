// Physics cost of one simulator action on the sample building with clutter (issue 4: an action step,
// physics plus one render, under 10 ms; the physics share should be well under 5 ms):
//   world      building the Bullet world (BVH over the mesh) from the sample building's world mesh
//   forward    MOVE_FORWARD of the quadruped (sweeps, ground following, sliding), wandering the
//              ground floor: forward, and after a collision a random turn
//   turn       TURN_LEFT / TURN_RIGHT
//   air        MOVE_FORWARD of the land-air robot at flight altitude
// Each line gives the median, mean and 99th percentile over the walk (one core, Release build).
//
//   build/bin/sim_motion_bench [--actions=N]   (default 20000)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "sim/motion.h"
#include "sim/testing/scenes.h"

namespace {

using sitenav::sim::Action;
using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point start) { return std::chrono::duration<double, std::milli>(Clock::now() - start).count(); }

void Report(const char* what, std::vector<double> ms) {
  if (ms.empty()) return;
  std::sort(ms.begin(), ms.end());
  double total = 0;
  for (double m : ms) total += m;
  std::printf("%-8s %7zu actions  median %.4f ms  mean %.4f ms  p99 %.4f ms\n", what, ms.size(), ms[ms.size() / 2],
              total / ms.size(), ms[ms.size() * 99 / 100]);
}

}  // namespace

int main(int argc, char** argv) {
  int actions = 20000;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--actions=", 10) == 0) actions = std::atoi(argv[i] + 10);
  }
  auto building = sitenav::sim::testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
  if (!building.ok()) return std::fprintf(stderr, "%s\n", building.status().ToString().c_str()), 1;
  sitenav::WorldMesh mesh = std::move(building->mesh);
  const size_t triangles = mesh.triangle_count();
  Clock::time_point start = Clock::now();
  auto world = sitenav::sim::World::Create(std::move(mesh));
  if (!world.ok()) return std::fprintf(stderr, "%s\n", world.status().ToString().c_str()), 1;
  std::printf("world    %zu triangles, built in %.2f ms\n", triangles, Ms(start));

  // Clutter: 60 boxes (0.3-0.8 m, seed 003's obstacle heights) along the ground-floor corridor.
  std::mt19937 random(7);
  std::uniform_real_distribution<double> along(1.0, 40.0), side(6.3, 8.7), size(0.15, 0.4);
  for (int i = 0; i < 60; ++i) {
    const double h = size(random);
    (void)(*world)->AddBox({.center = {along(random), side(random), h}, .half_extents = {size(random), size(random), h},
                            .yaw_rad = along(random), .class_id = 20, .instance_id = static_cast<uint32_t>(100 + i),
                            .passable = i % 5 == 0});
  }

  std::vector<double> forward, turn, air;
  for (const char* name : {"quadruped", "land_air"}) {
    auto motion = sitenav::sim::MotionModel::Create(world->get(), *sitenav::sim::FindRobotProfile(name));
    if (!motion.ok()) return std::fprintf(stderr, "%s\n", motion.status().ToString().c_str()), 1;
    auto state = motion->Place({{0.8, 7.5, 0}, 0});
    if (!state.ok()) return std::fprintf(stderr, "%s\n", state.status().ToString().c_str()), 1;
    const bool flies = std::strcmp(name, "land_air") == 0;
    if (flies) motion->Step(Action::kTakeOff, &*state);
    // Wander: mostly forward; after a collision turn away by a random number of steps.
    int turns_left = 0, restarts = 0;
    Action turn_action = Action::kTurnLeft;
    for (int i = 0; i < actions; ++i) {
      Action action = Action::kMoveForward;
      if (turns_left > 0) {
        action = turn_action;
        --turns_left;
      } else if (std::uniform_int_distribution<int>(0, 9)(random) == 0) {
        action = std::uniform_int_distribution<int>(0, 1)(random) == 0 ? Action::kTurnLeft : Action::kTurnRight;
      }
      start = Clock::now();
      const sitenav::sim::ActionOutcome out = motion->Step(action, &*state);
      const double ms = Ms(start);
      (action != Action::kMoveForward ? turn : flies ? air : forward).push_back(ms);
      // Flying out through a door leaves the building: start again inside.
      const auto [lo, hi] = (*world)->Bounds();
      if ((state->pose.position.head<2>().array() < lo.head<2>().array()).any() ||
          (state->pose.position.head<2>().array() > hi.head<2>().array()).any()) {
        state = motion->Place({{0.8, 7.5, 0}, 0});
        if (flies) motion->Step(Action::kTakeOff, &*state);
        ++restarts;
      }
      if (out.collided) {
        turns_left = std::uniform_int_distribution<int>(2, 12)(random);
        turn_action = std::uniform_int_distribution<int>(0, 1)(random) == 0 ? Action::kTurnLeft : Action::kTurnRight;
      }
    }
    std::printf("%-8s %d restarts; last walk %.1f m, %u collisions, ended at (%.2f, %.2f, %.2f)\n", name, restarts,
                state->distance_m, state->collision_count, state->pose.position.x(), state->pose.position.y(),
                state->pose.position.z());
  }
  Report("forward", forward);
  Report("turn", turn);
  Report("air", air);
  return 0;
}
