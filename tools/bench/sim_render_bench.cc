// The simulator's CPU renderer (sim/renderer.h): frames per second of one render giving RGB, depth,
// semantic class and instance ids, on the sample building from poses along its longest corridor, at
// 640x480 and 1280x720 (the targets of issue 4: 200 and 80 fps on one core) and 512x512 (habitat-sim's
// published figure), with 1 and 2 threads, on the building alone and with ~44k triangles of clutter
// boxes (~50k triangles in all). Medians of --runs runs, each rendering every pose --frames times.
//
//   build/bin/sim_render_bench [--runs=N] [--frames=N] [--write_png=DIR]
//
// --write_png writes each pose's 640x480 images (rgb, depth in mm, class, instance) to DIR.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "sim/renderer.h"
#include "sim/testing/scenes.h"

namespace {

using sitenav::WorldMesh;
using sitenav::sim::CpuRasterizer;
using sitenav::sim::PinholeCamera;
using sitenav::sim::RenderTargets;

// habitat-sim's published throughput: RGB + depth, 512x512, one process, on a GPU.
constexpr double kHabitatFps = 423.0;
// Clutter boxes (12 triangles each) added to the ~5.7k triangles of the sample building.
constexpr int kClutterBoxes = 3700;
constexpr uint16_t kClutterClass = 40;

// CPU time of the process (all threads), seconds.
double CpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 7;
  int frames = 10;
  std::string png_dir;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) {
      runs = std::max(1, std::atoi(argv[i] + 7));
    } else if (std::strncmp(argv[i], "--frames=", 9) == 0) {
      frames = std::max(1, std::atoi(argv[i] + 9));
    } else if (std::strncmp(argv[i], "--write_png=", 12) == 0) {
      png_dir = argv[i] + 12;
    } else {
      std::fprintf(stderr, "usage: %s [--runs=N] [--frames=N] [--write_png=DIR]\n", argv[0]);
      return 2;
    }
  }
  auto world = sitenav::sim::testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
  if (!world.ok()) {
    std::fprintf(stderr, "sim_render_bench: %s\n", std::string(world.status().message()).c_str());
    return 1;
  }
  const std::vector<Eigen::Isometry3d> poses = sitenav::sim::testing::CorridorViews(*world, 5, 1.0);
  if (poses.empty()) {
    std::fprintf(stderr, "sim_render_bench: the sample building has no hallway\n");
    return 1;
  }
  WorldMesh cluttered = world->mesh;
  sitenav::sim::testing::AddClutterBoxes(*world, kClutterBoxes, /*seed=*/1, kClutterClass, &cluttered);

  struct Size {
    int w, h;
    double target_fps;  // 0: no target
  };
  const Size sizes[] = {{640, 480, 200.0}, {1280, 720, 80.0}, {512, 512, 0.0}};
  std::printf("%-18s %9s %10s %7s %10s %8s %9s %13s %10s %9s\n", "mesh", "triangles", "resolution", "threads",
              "median fps", "best fps", "ms/frame", "cpu ms/frame", "target fps", "x target");
  for (const auto& [name, mesh] : {std::pair<const char*, const WorldMesh*>{"sample building", &world->mesh},
                                   {"+ clutter boxes", &cluttered}}) {
    for (const int threads : {1, 2}) {
      sitenav::sim::RasterizerOptions options;
      options.threads = threads;
      CpuRasterizer renderer(*mesh, options);
      for (const Size& size : sizes) {
        PinholeCamera camera;
        camera.width_px = size.w;
        camera.height_px = size.h;
        camera.hfov_rad = 90 * 3.14159265358979323846 / 180;
        RenderTargets out;
        if (threads == 1 && size.w == 640 && !png_dir.empty()) {
          for (size_t p = 0; p < poses.size(); ++p) {
            camera.world_from_camera = poses[p];
            renderer.Render(camera, &out);
            const std::string stem = std::string(mesh == &cluttered ? "clutter" : "building") + "_pose" + std::to_string(p);
            if (absl::Status s = sitenav::sim::testing::WriteRenderPngs(out, png_dir, stem); !s.ok()) {
              std::fprintf(stderr, "sim_render_bench: %s\n", std::string(s.message()).c_str());
              return 1;
            }
          }
        }
        std::vector<double> fps, cpu_ms;
        for (int r = 0; r < runs; ++r) {
          const double cpu_start = CpuSeconds();
          const auto start = std::chrono::steady_clock::now();
          for (int f = 0; f < frames; ++f) {
            for (const Eigen::Isometry3d& pose : poses) {
              camera.world_from_camera = pose;
              renderer.Render(camera, &out);
            }
          }
          const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          fps.push_back(frames * poses.size() / s);
          cpu_ms.push_back((CpuSeconds() - cpu_start) * 1000 / (frames * poses.size()));
        }
        const double median = Median(fps);
        char target[32] = "-", ratio[32] = "-";
        if (size.target_fps > 0) {
          std::snprintf(target, sizeof(target), "%.0f", size.target_fps);
          std::snprintf(ratio, sizeof(ratio), "%.2f", median / size.target_fps);
        }
        std::printf("%-18s %9zu %5dx%-4d %7d %10.0f %8.0f %9.2f %13.2f %10s %9s\n", name, mesh->triangle_count(),
                    size.w, size.h, threads, median, *std::max_element(fps.begin(), fps.end()), 1000.0 / median,
                    Median(cpu_ms), target, ratio);
      }
    }
  }
  std::printf("reference: habitat-sim %.0f fps (RGB + depth, 512x512, one process, GPU); here RGB + depth + class +"
              " instance, CPU\n", kHabitatFps);
  std::printf("%zu poses along the longest corridor, camera 1.0 m high, HFOV 90 deg; medians of %d runs x %d frames"
              " per pose\n", poses.size(), runs, frames);
  std::printf("fps and ms/frame (of the median) are wall clock, x target from the median; cpu ms/frame is the"
              " process's CPU time per frame (all threads). On a busy machine the best run is closer to what free"
              " cores give\n");
  return 0;
}
