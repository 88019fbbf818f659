// The simulator's navmesh on the sample building, medians of --runs: build time for the quadruped at
// the default cell size and at 0.1 m, and the latency of each query between seeded navigable points.
//
//   build/bin/sim_navmesh_bench [--runs=N]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <vector>

#include "sim/navmesh.h"
#include "sim/testing/scenes.h"

namespace {

using Clock = std::chrono::steady_clock;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Median microseconds of `query` over `n` calls (argument: the call's index).
double MedianUs(int n, const std::function<void(int)>& query) {
  std::vector<double> us;
  for (int i = 0; i < n; ++i) {
    const auto start = Clock::now();
    query(i);
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
  }
  return Median(us);
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) runs = std::max(1, std::atoi(argv[i] + 7));
  }
  auto building = sitenav::sim::testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
  if (!building.ok()) return std::fprintf(stderr, "%s\n", building.status().ToString().c_str()), 1;
  const sitenav::WorldMesh& mesh = building->mesh;
  std::printf("sample building: %zu triangles, quadruped (radius 0.28 m, height 0.55 m, climb 0.2 m)\n",
              mesh.triangle_count());

  std::unique_ptr<sitenav::sim::Navmesh> navmesh;
  for (double cell : {sitenav::sim::NavmeshConfig().cell_size_m, 0.1}) {
    sitenav::sim::NavmeshConfig config;
    config.cell_size_m = cell;
    std::vector<double> seconds;
    for (int r = 0; r < runs; ++r) {
      auto built = sitenav::sim::Navmesh::Build(mesh, config);
      if (!built.ok()) return std::fprintf(stderr, "%s\n", built.status().ToString().c_str()), 1;
      seconds.push_back((*built)->Info().build_time_s);
      if (cell == sitenav::sim::NavmeshConfig().cell_size_m) navmesh = std::move(*built);
    }
    std::printf("build, cell %.2f m: %.0f ms median of %d\n", cell, Median(seconds) * 1e3, runs);
  }
  const sitenav::sim::NavmeshInfo& info = navmesh->Info();
  std::printf("navmesh: %d polygons, %zu islands, %.0f m2 (largest island %.0f m2)\n", info.polygon_count,
              info.islands.size(), info.navigable_area_m2, info.islands[0].area_m2);

  const int n = 500;
  sitenav::sim::SampleFilter on_main_island;
  on_main_island.island = 0;
  auto points = navmesh->SampleNavigablePoints(n + 5, 1, on_main_island);
  if (!points.ok()) return std::fprintf(stderr, "%s\n", points.status().ToString().c_str()), 1;
  std::vector<Eigen::Vector3d> lifted;  // at body height, as a robot's pose gives them
  for (const sitenav::sim::SnappedPoint& p : *points) lifted.push_back(p.point + Eigen::Vector3d::UnitZ() * 0.3);
  auto at = [&](int i) -> const Eigen::Vector3d& { return lifted[i]; };
  std::printf("query medians over %d seeded pairs on the main island:\n", n);
  std::printf("  Snap                       %7.1f us\n", MedianUs(n, [&](int i) { (void)navmesh->Snap(at(i)); }));
  std::printf("  GeodesicDistance, 1 goal   %7.1f us\n",
              MedianUs(n, [&](int i) { (void)navmesh->GeodesicDistance(at(i), {at(i + 1)}); }));
  std::printf("  GeodesicDistance, 5 goals  %7.1f us\n", MedianUs(n, [&](int i) {
                (void)navmesh->GeodesicDistance(at(i), {at(i + 1), at(i + 2), at(i + 3), at(i + 4), at(i + 5)});
              }));
  std::printf("  ShortestPath               %7.1f us\n",
              MedianUs(n, [&](int i) { (void)navmesh->ShortestPath(at(i), at(i + 1)); }));
  std::printf("  SampleNavigablePoints(1)   %7.1f us\n",
              MedianUs(n, [&](int i) { (void)navmesh->SampleNavigablePoints(1, i); }));
  return 0;
}
