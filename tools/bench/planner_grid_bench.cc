// Grid planners on the sample building (issue 6 target: grid A* and Hybrid-A* across a floor at 5 cm
// cells under 50 ms median), printed next to Nav2's published figure for Smac Hybrid-A* (2-20 ms on
// 147k-cell maps). The ground floor is rasterised from the world mesh the BIM library builds: walls,
// windows, columns and stairs between 0.05 m and 1.0 m above the floor are lethal, the floor's own
// triangles free, the rest unknown; then inflated for the quadruped (radius 0.28 m, seed 000).
//
//   build/bin/planner_grid_bench [--runs=N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "common/file.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/bim_ingest/ingest.h"
#include "services/bim_ingest/world_mesh.h"
#include "services/route_planner/grid_astar.h"
#include "services/route_planner/hybrid_astar.h"

namespace {

using Clock = std::chrono::steady_clock;
using sitenav::planner::CostMap;
using sitenav::planner::GridPath;
using sitenav::planner::Pose2;

constexpr double kCellM = 0.05;
constexpr double kTargetMs = 50.0;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The occupancy of the storey at `floor_z` (costs 0 free, 254 lethal, 255 unknown).
CostMap RasteriseFloor(const sitenav::WorldMesh& mesh, double floor_z) {
  using namespace sitenav::bim;
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  auto on_floor = [&](size_t t) {
    if (mesh.triangle_class[t] != kMeshClassFloor) return false;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(mesh.vertices[mesh.triangles[t][k]].z() - floor_z) > 0.1) return false;
    }
    return true;
  };
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    if (!on_floor(t)) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3f& v = mesh.vertices[mesh.triangles[t][k]];
      lo = lo.cwiseMin(v.head<2>().cast<double>());
      hi = hi.cwiseMax(v.head<2>().cast<double>());
    }
  }
  sitenav::planner::GridFrame frame;
  frame.resolution_m = kCellM;
  frame.top_left = {lo.x(), hi.y()};
  frame.width = static_cast<int>(std::ceil((hi.x() - lo.x()) / kCellM));
  frame.height = static_cast<int>(std::ceil((hi.y() - lo.y()) / kCellM));
  cv::Mat grid(frame.height, frame.width, CV_8UC1, cv::Scalar(255));
  auto polygon = [&](size_t t) {
    std::vector<cv::Point> pts;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d g = frame.WorldToGrid(mesh.vertices[mesh.triangles[t][k]].head<2>().cast<double>());
      pts.emplace_back(static_cast<int>(std::floor(g.x())), static_cast<int>(std::floor(g.y())));
    }
    return pts;
  };
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    if (on_floor(t)) cv::fillConvexPoly(grid, polygon(t), cv::Scalar(0));
  }
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    const uint16_t c = mesh.triangle_class[t];
    if (c != kMeshClassWall && c != kMeshClassWindow && c != kMeshClassColumn && c != kMeshClassStair) continue;
    float zmin = 1e9f, zmax = -1e9f;
    for (int k = 0; k < 3; ++k) {
      zmin = std::min(zmin, mesh.vertices[mesh.triangles[t][k]].z());
      zmax = std::max(zmax, mesh.vertices[mesh.triangles[t][k]].z());
    }
    if (zmax < floor_z + 0.05 || zmin > floor_z + 1.0) continue;
    const std::vector<cv::Point> pts = polygon(t);
    cv::fillConvexPoly(grid, pts, cv::Scalar(254));
    cv::polylines(grid, pts, true, cv::Scalar(254));  // vertical faces project to lines
  }
  return CostMap(frame, std::vector<uint8_t>(grid.datastart, grid.dataend));
}

struct Timing {
  double median_ms = 0;
  GridPath path;
};

Timing Time(int runs, const std::function<GridPath()>& plan) {
  std::vector<double> ms;
  Timing out;
  for (int r = 0; r < runs; ++r) {
    const auto start = Clock::now();
    out.path = plan();
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  out.median_ms = Median(ms);
  return out;
}

void Print(const char* name, const Timing& t) {
  std::printf("  %-34s %8.2f ms median  (%s, %.1f m, %llu expansions)  %.2fx of the %.0f ms target\n", name,
              t.median_ms, sitenav::planner::PlanStatusName(t.path.status), t.path.length_m,
              static_cast<unsigned long long>(t.path.expanded_nodes), t.median_ms / kTargetMs, kTargetMs);
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 11;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) runs = std::max(1, std::atoi(argv[i] + 7));
  }
  auto bytes = sitenav::ReadFile(SITENAV_SAMPLE_BUILDING);
  if (!bytes.ok()) return std::fprintf(stderr, "%s\n", bytes.status().ToString().c_str()), 1;
  auto ifc = sitenav::bim::ReadIfc(std::move(*bytes));
  if (!ifc.ok()) return std::fprintf(stderr, "%s\n", ifc.status().ToString().c_str()), 1;
  const sitenav::WorldMesh mesh = sitenav::bim::BuildWorldMesh(ifc->model, ifc->graph);
  const double floor_z = ifc->model.storeys.front().elevation_m;

  const auto raster_start = Clock::now();
  const CostMap occupancy = RasteriseFloor(mesh, floor_z);
  sitenav::planner::InflationOptions inflation;
  inflation.inscribed_radius_m = 0.28;
  const CostMap costs = sitenav::planner::Inflate(occupancy, inflation);
  const double inflate_ms = std::chrono::duration<double, std::milli>(Clock::now() - raster_start).count();
  size_t free_cells = 0;
  for (uint8_t c : costs.costs()) free_cells += c < sitenav::planner::kInscribedCost;
  std::printf("sample building, ground floor at z = %.2f m: %d x %d cells of %.2f m = %zu cells (%zu free after "
              "inflating by 0.28 m); raster + inflation %.1f ms\n",
              floor_z, costs.width(), costs.height(), kCellM, costs.frame().cell_count(), free_cells, inflate_ms);

  // Endpoints across the floor: the two ends of the longest shortest path (two Dijkstra sweeps).
  const sitenav::planner::StepCostGrid steps = sitenav::planner::StepCosts(costs, {});
  int seed = 0;
  while (seed < static_cast<int>(steps.per_m.size()) && !std::isfinite(steps.per_m[seed])) ++seed;
  auto farthest = [&](int from) {
    const std::vector<float> d = sitenav::planner::CostToGoField(steps, from);
    int best = from;
    for (size_t i = 0; i < d.size(); ++i) {
      if (std::isfinite(d[i]) && d[i] > d[best]) best = static_cast<int>(i);
    }
    return best;
  };
  const int a = farthest(farthest(seed)), b = farthest(a);
  auto pose = [&](int index, double yaw) {
    const Eigen::Vector2d p = costs.frame().CellCentre(index % costs.width(), index / costs.width());
    return Pose2{p.x(), p.y(), yaw};
  };
  const Pose2 start = pose(a, 0.0), goal = pose(b, 0.0);
  std::printf("across the floor: (%.2f, %.2f) -> (%.2f, %.2f), straight-line %.1f m; medians of %d runs:\n", start.x,
              start.y, goal.x, goal.y, (goal.xy() - start.xy()).norm(), runs);

  sitenav::planner::SearchControl control;
  control.time_budget_s = 10;
  Print("grid A* (8-connected)", Time(runs, [&] {
          return sitenav::planner::PlanGridAStar(costs, start, goal, {}, control);
        }));
  sitenav::planner::HybridAStarOptions dubins;  // r = 0.4 m, 72 headings
  Print("Hybrid-A*, Dubins, r 0.4 m", Time(runs, [&] {
          return sitenav::planner::PlanHybridAStar(costs, start, goal, dubins, control);
        }));
  sitenav::planner::HybridAStarOptions reeds_shepp = dubins;
  reeds_shepp.allow_reverse = true;
  Print("Hybrid-A*, Reeds-Shepp, r 0.4 m", Time(runs, [&] {
          return sitenav::planner::PlanHybridAStar(costs, start, goal, reeds_shepp, control);
        }));

  // Random pairs on the same floor (both reachable from each other), one run each.
  const std::vector<float> reach = sitenav::planner::CostToGoField(steps, a);
  std::vector<int> reachable;
  for (size_t i = 0; i < reach.size(); ++i) {
    if (std::isfinite(reach[i])) reachable.push_back(static_cast<int>(i));
  }
  std::mt19937 rng(6);
  std::vector<double> astar_ms, hybrid_ms;
  int hybrid_ok = 0;
  std::string failures;
  const int pairs = 20;
  for (int i = 0; i < pairs; ++i) {
    const Pose2 s = pose(reachable[rng() % reachable.size()], 0.0), g = pose(reachable[rng() % reachable.size()], 0.0);
    astar_ms.push_back(Time(1, [&] { return sitenav::planner::PlanGridAStar(costs, s, g, {}, control); }).median_ms);
    const Timing h = Time(1, [&] { return sitenav::planner::PlanHybridAStar(costs, s, g, dubins, control); });
    hybrid_ms.push_back(h.median_ms);
    hybrid_ok += h.path.status == sitenav::planner::PlanStatus::kSucceeded;
    if (h.path.status != sitenav::planner::PlanStatus::kSucceeded) {
      failures += std::string(" ") + sitenav::planner::PlanStatusName(h.path.status);
    }
  }
  std::printf("%d random reachable pairs on the floor: grid A* %.2f ms median, Hybrid-A* (Dubins) %.2f ms median "
              "(%d succeeded;%s)\n",
              pairs, Median(astar_ms), Median(hybrid_ms), hybrid_ok, failures.empty() ? " none failed" : failures.c_str());
  std::printf("Nav2 published: Smac Hybrid-A* 2-20 ms on 147k-cell maps; target here %.0f ms median on %zu cells\n",
              kTargetMs, costs.frame().cell_count());
  return 0;
}
