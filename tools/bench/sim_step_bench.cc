// An action step of a simulator session (sim/session.h) on the sample building: SimSession::Step with
// one action (physics) followed by Render (issue 4: physics plus one render under 10 ms), for
//   quadruped, front          the 1280x720 front camera alone
//   quadruped, all            front and the 640x480 back camera
//   objectnav_agent, all      its 640x480 RGB-D camera
// on the building alone and with the clutter a session generates (clutter enabled, layout seed 1, default
// density: issue 4's "sample building with clutter"), over a seeded random walk along the ground-floor
// corridor (forward, or a turn; re-placed in the corridor when stuck). Medians of --steps steps: wall clock and the calling thread's CPU time, with
// the physics and render shares. The renderer's own frames-per-second table is sim_render_bench's.
//
//   build/bin/sim_step_bench [--steps=N] [--render_threads=N]   (defaults 300, 1)
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "common/file.h"
#include "common/world_mesh.h"
#include "services/bim_ingest/ingest.h"
#include "sim/session.h"

namespace {

using sitenav::sim::Action;
using sitenav::sim::Pose;

constexpr double kTargetMs = 10.0;

double WallMs() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e3 + 1e-6 * t.tv_nsec;
}

double ThreadCpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + 1e-6 * t.tv_nsec;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

double Percentile90(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() * 9 / 10];
}

// The sample building as the BIM service gives it to the simulator (as sim/session_test.cc loads it).
std::shared_ptr<const sitenav::sim::LoadedWorld> SampleWorld() {
  sitenav::v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  auto bytes = sitenav::ReadFile(SITENAV_SAMPLE_BUILDING);
  if (!bytes.ok()) return nullptr;
  auto building = sitenav::bim::IngestIfc(*bytes, "sample_building.ifc", options);
  if (!building.ok()) return nullptr;
  auto mesh = sitenav::DecodeGlb(building->world_glb);
  if (!mesh.ok()) return nullptr;
  auto world = std::make_shared<sitenav::sim::LoadedWorld>();
  world->world_id = building->world_mesh.sha256_hex();
  world->building_id = building->building.building_id();
  world->mesh = *std::move(mesh);
  return world;
}

// A pose in the ground-floor corridor (along y = 7.5, sim/session_test.cc), somewhere along it.
Pose CorridorPose(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> along(4.0, 20.0), yaw(-3.14159, 3.14159);
  return Pose{{along(rng), 7.5, 0.0}, yaw(rng)};
}

struct Walk {
  std::vector<double> step_ms, step_cpu_ms, physics_ms, render_ms;
  int placements = 0;
};

// `steps` timed steps of a random walk: MOVE_FORWARD (60 %) or a turn, re-placed after 4 blocked moves.
bool RandomWalk(sitenav::sim::SimSession& session, const std::vector<std::string>& cameras, int steps, Walk* walk) {
  std::mt19937_64 rng(2024);
  auto place = [&]() {
    for (int attempt = 0; attempt < 50; ++attempt) {
      sitenav::sim::PlaceRequest request;
      request.pose = CorridorPose(rng);
      if (session.Place(request).ok()) return ++walk->placements, true;
    }
    return false;
  };
  if (!place()) return false;
  int blocked = 0;
  std::uniform_int_distribution<int> pick(0, 9);
  for (int i = 0; i < steps; ++i) {
    const int p = pick(rng);
    const Action action = p < 6 ? Action::kMoveForward : (p < 8 ? Action::kTurnLeft : Action::kTurnRight);
    const double cpu0 = ThreadCpuMs(), wall0 = WallMs();
    auto step = session.Step({action}, {});
    const double wall1 = WallMs();
    auto frames = session.Render(cameras, std::nullopt);
    const double wall2 = WallMs(), cpu2 = ThreadCpuMs();
    if (!step.ok() || !frames.ok()) {
      std::fprintf(stderr, "sim_step_bench: %s\n",
                   std::string((step.ok() ? frames.status() : step.status()).message()).c_str());
      return false;
    }
    walk->step_ms.push_back(wall2 - wall0);
    walk->step_cpu_ms.push_back(cpu2 - cpu0);
    walk->physics_ms.push_back(wall1 - wall0);
    walk->render_ms.push_back(wall2 - wall1);
    const sitenav::sim::ActionOutcome& out = step->results[0];
    blocked = (action == Action::kMoveForward && out.moved_m < 0.05) ? blocked + 1 : 0;
    if (blocked >= 4 && !place()) return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 300;
  int render_threads = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--steps=", 8) == 0) {
      steps = std::max(1, std::atoi(argv[i] + 8));
    } else if (std::strncmp(argv[i], "--render_threads=", 17) == 0) {
      render_threads = std::max(1, std::atoi(argv[i] + 17));
    } else {
      std::fprintf(stderr, "usage: %s [--steps=N] [--render_threads=N]\n", argv[0]);
      return 2;
    }
  }
  const std::shared_ptr<const sitenav::sim::LoadedWorld> world = SampleWorld();
  if (world == nullptr) return std::fprintf(stderr, "sim_step_bench: cannot load the sample building\n"), 1;

  struct Case {
    const char* profile;
    const char* label;
    std::vector<std::string> cameras;  // empty: all
    bool clutter;
  };
  const Case cases[] = {{"quadruped", "front 1280x720", {"front"}, false},
                        {"quadruped", "front 1280x720, clutter", {"front"}, true},
                        {"quadruped", "all: front + back 640x480", {}, false},
                        {"quadruped", "all, clutter", {}, true},
                        {"objectnav_agent", "all: rgbd 640x480", {}, false},
                        {"objectnav_agent", "all, clutter", {}, true}};
  sitenav::sim::NavmeshCache navmeshes;
  std::printf("%-16s %-26s %9s %12s %9s %11s %10s %9s %9s %13s\n", "profile", "cameras", "step ms", "step cpu ms",
              "p90 ms", "physics ms", "render ms", "target ms", "x target", "x target cpu");
  for (const Case& c : cases) {
    sitenav::sim::SessionConfig config;
    config.session_id = std::string("bench_") + c.profile;
    config.world = world;
    config.profile = *sitenav::sim::FindRobotProfile(c.profile);
    config.seed = 1;
    config.render_threads = render_threads;
    config.clutter.enabled = c.clutter;
    config.clutter.layout_seed = 1;
    auto session = sitenav::sim::SimSession::Create(std::move(config), &navmeshes);
    if (!session.ok()) {
      std::fprintf(stderr, "sim_step_bench: %s\n", std::string(session.status().message()).c_str());
      return 1;
    }
    Walk walk;
    if (!RandomWalk(**session, c.cameras, steps, &walk)) return 1;
    const double median = Median(walk.step_ms);
    std::printf("%-16s %-26s %9.2f %12.2f %9.2f %11.3f %10.2f %9.0f %9.2f %13.2f\n", c.profile, c.label, median,
                Median(walk.step_cpu_ms), Percentile90(walk.step_ms), Median(walk.physics_ms),
                Median(walk.render_ms), kTargetMs, kTargetMs / median, kTargetMs / Median(walk.step_cpu_ms));
  }
  std::printf("%d steps of one action + one render per case (seeded random walk along the ground-floor corridor, "
              "re-placed when stuck); %d render thread(s); medians. x target = 10 ms / median step (>= 1 meets "
              "it), x target cpu the same of the CPU time (the 1-core figure on a busy machine). step cpu ms is the calling thread's CPU time\n", steps, render_threads);
  return 0;
}
