// The mapping service's depth integration (services/mapping/occupancy_map.h): ms per 640x480 depth frame
// for OctoMap's own OcTree::insertPointCloud (naive) and SiteNav's fast path, and their ratio, measured in
// the same run (issue 7 target: fast >= 10x naive and under 50 ms per frame on one core at 5 cm).
//
// Frames: the simulator's renderer (sim/renderer.h) on the sample building, ObjectNav camera (640x480,
// HFOV 79 deg, 0.88 m up), from --poses poses along the building's longest corridor, looking along it and
// turned +-60 deg; octomap_server's sensor model, max range 5 m. Each run integrates every frame in turn
// into a fresh map per method (the map grows as in an episode); a frame's time is the calling thread's
// CPU time (the one-core figure on a shared machine) and the wall clock. Medians over frames, then the
// median of --runs runs. The last column is the share of cells the two maps classify alike.
//
// --stride=3 maps every third pixel of every third row, as the object-search agent does at 5 cm.
//
//   build/bin/mapping_integrate_bench [--runs=N] [--poses=N] [--resolution=M] [--stride=N]   (defaults 5, 6, 0.05, 1)
#include <time.h>

#include <algorithm>
#include <chrono>
#include <tuple>
#include <utility>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "services/mapping/occupancy_map.h"
#include "services/mapping/testing/depth_frames.h"
#include "sim/testing/scenes.h"

namespace {

using sitenav::mapping::InsertionMethod;
using sitenav::mapping::OccupancyMap;
using sitenav::mapping::Scan;

constexpr double kTargetMs = 50.0;
constexpr double kTargetRatio = 10.0;

// CPU time of the calling thread and wall clock, in ms.
std::pair<double, double> Now() {
  timespec cpu;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu);
  const auto wall = std::chrono::steady_clock::now().time_since_epoch();
  return {cpu.tv_sec * 1e3 + 1e-6 * cpu.tv_nsec, std::chrono::duration<double, std::milli>(wall).count()};
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// Every `stride`-th pixel of each `stride`-th row, intrinsics scaled to match (the object-search agent's
// decimation, services/orchestrator/object_search_policy.cc).
sitenav::mapping::testing::DepthFrame Decimated(const sitenav::mapping::testing::DepthFrame& frame, int stride) {
  if (stride <= 1) return frame;
  sitenav::mapping::testing::DepthFrame out = frame;
  const int w = frame.intrinsics.width_px, h = frame.intrinsics.height_px;
  const int w2 = (w + stride - 1) / stride, h2 = (h + stride - 1) / stride;
  out.depth_m.assign(static_cast<size_t>(w2) * h2, 0.0f);
  for (int r = 0; r < h2; ++r) {
    for (int c = 0; c < w2; ++c) out.depth_m[static_cast<size_t>(r) * w2 + c] = frame.depth_m[size_t(r) * stride * w + c * stride];
  }
  out.intrinsics.width_px = w2;
  out.intrinsics.height_px = h2;
  out.intrinsics.fx_px /= stride;
  out.intrinsics.fy_px /= stride;
  out.intrinsics.cx_px /= stride;
  out.intrinsics.cy_px /= stride;
  return out;
}

struct Timing {
  std::vector<double> cpu_ms, wall_ms;
};

}  // namespace

int main(int argc, char** argv) {
  int runs = 5, poses = 6, stride = 1;
  double resolution = 0.05;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) {
      runs = std::max(1, std::atoi(argv[i] + 7));
    } else if (std::strncmp(argv[i], "--poses=", 8) == 0) {
      poses = std::max(1, std::atoi(argv[i] + 8));
    } else if (std::strncmp(argv[i], "--stride=", 9) == 0) {
      stride = std::clamp(std::atoi(argv[i] + 9), 1, 16);
    } else if (std::strncmp(argv[i], "--resolution=", 13) == 0) {
      resolution = std::clamp(std::atof(argv[i] + 13), 0.01, 1.0);
    } else {
      std::fprintf(stderr, "usage: %s [--runs=N] [--poses=N] [--resolution=M] [--stride=N]\n", argv[0]);
      return 2;
    }
  }
  auto world = sitenav::sim::testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
  if (!world.ok()) {
    std::fprintf(stderr, "mapping_integrate_bench: %s\n", std::string(world.status().message()).c_str());
    return 1;
  }
  // The corridor views, each also turned 60 degrees left and right (walls, doors and floor at all ranges).
  std::vector<Scan> scans;
  sitenav::mapping::DepthFilter filter;
  filter.max_range_m = 5.0;
  uint64_t points = 0;
  for (const Eigen::Isometry3d& view : sitenav::sim::testing::CorridorViews(*world, poses, 0.88)) {
    for (double turn : {0.0, 1.047, -1.047}) {
      Eigen::Isometry3d pose = view;
      pose.linear() = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()) * view.linear();
      scans.push_back(
          Decimated(sitenav::mapping::testing::RenderDepth(world->mesh, pose, 640, 480, 79.0 * M_PI / 180.0), stride)
              .ToScan(filter));
      points += scans.back().points.size();
    }
  }
  std::printf("%zu frames 640x480 of the sample building, every %d. pixel, %.0f points per frame on average, %.2f m "
              "voxels, max range %.1f m, %d runs\n",
              scans.size(), stride, static_cast<double>(points) / scans.size(), resolution, filter.max_range_m, runs);

  std::vector<double> naive_cpu, naive_wall, fast_cpu, fast_wall, agreement;
  for (int run = 0; run < runs; ++run) {
    OccupancyMap naive(resolution, {}), fast(resolution, {});
    Timing n, f;
    for (const Scan& scan : scans) {
      for (auto [map, timing, method] : {std::tuple{&naive, &n, InsertionMethod::kNaive},
                                         std::tuple{&fast, &f, InsertionMethod::kFast}}) {
        const auto [cpu0, wall0] = Now();
        map->Insert(scan, method, 0.0);
        const auto [cpu1, wall1] = Now();
        timing->cpu_ms.push_back(cpu1 - cpu0);
        timing->wall_ms.push_back(wall1 - wall0);
      }
    }
    naive_cpu.push_back(Median(n.cpu_ms));
    naive_wall.push_back(Median(n.wall_ms));
    fast_cpu.push_back(Median(f.cpu_ms));
    fast_wall.push_back(Median(f.wall_ms));
    agreement.push_back(sitenav::mapping::testing::CompareClassification(naive.tree(), fast.tree()).fraction());
    std::printf("run %d: naive %.1f ms (cpu %.1f), fast %.2f ms (cpu %.2f), ratio cpu %.1fx, agreement %.4f\n", run + 1,
                naive_wall.back(), naive_cpu.back(), fast_wall.back(), fast_cpu.back(),
                naive_cpu.back() / fast_cpu.back(), agreement.back());
  }
  const double nc = Median(naive_cpu), fc = Median(fast_cpu);
  std::printf("\n%-8s %12s %12s %10s %10s\n", "method", "ms/frame", "cpu ms", "target", "met");
  std::printf("%-8s %12.1f %12.1f %10s %10s\n", "naive", Median(naive_wall), nc, "-", "-");
  std::printf("%-8s %12.2f %12.2f %10.0f %10s\n", "fast", Median(fast_wall), fc, kTargetMs, fc < kTargetMs ? "yes" : "no");
  // The targets are for full frames: on decimated ones the naive path saves per ray, the fast path less
  // (its cost follows the free volume the rays cross).
  std::printf("ratio naive / fast (cpu): %.1fx (target >= %.0fx: %s); cells classified alike: %.4f\n", nc / fc,
              kTargetRatio, stride > 1 ? "full frames only" : nc / fc >= kTargetRatio ? "yes" : "no",
              Median(agreement));
  return 0;
}
