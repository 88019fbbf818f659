// The simulator's CPU renderer (sim/renderer.h): frames per second of one render giving RGB, depth,
// semantic class and instance ids, on the sample building from poses along its longest corridor, at
// 640x480 and 1280x720 (the targets of issue 4: 200 and 80 fps on one core) and 512x512 (habitat-sim's
// published figure), with 1 and 2 threads, on the building alone, with the clutter a session generates
// (SessionConfig.clutter enabled, layout seed 1, default density: sim/clutter.h), and as a stress case
// with ~44k triangles of synthetic boxes. Medians of --runs runs, each rendering every pose --frames
// times; CPU time per frame is the process's (all threads), the figure to hold against the 1-core
// targets.
//
//   build/bin/sim_render_bench [--runs=N] [--frames=N] [--write_png=DIR] [--mesh=building|clutter|boxes]
//
// --mesh keeps the rows of one mesh (A/B comparisons on a noisy machine).
// --write_png writes each pose's 640x480 images (rgb, depth in mm, class, instance) to DIR. The last
// column is a hash of every pose's images: the same for 1 and 2 threads, and unchanged by an
// optimisation that keeps the output bit-identical.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "common/status.h"
#include "sim/clutter.h"
#include "sim/renderer.h"
#include "sim/testing/scenes.h"
#include "sim/world.h"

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

// FNV-1a over the bytes of a render's images.
uint64_t Fingerprint(const RenderTargets& t, uint64_t h) {
  auto add = [&h](const void* data, size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 0x100000001b3ULL;
  };
  add(t.rgb.data(), t.rgb.size());
  add(t.depth_m.data(), t.depth_m.size() * sizeof(float));
  add(t.class_id.data(), t.class_id.size() * sizeof(uint16_t));
  add(t.instance_id.data(), t.instance_id.size() * sizeof(uint32_t));
  return h;
}

// The render mesh of a session on `mesh` with generated clutter (as SimSession::Create builds it: the
// layout on the mesh's floor areas, doorways kept clear, the objects appended).
absl::StatusOr<WorldMesh> WithSessionClutter(const WorldMesh& mesh, uint64_t layout_seed) {
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<sitenav::sim::World> world, sitenav::sim::World::Create(mesh));
  sitenav::sim::ClutterConfig config;
  config.enabled = true;
  config.layout_seed = layout_seed;
  sitenav::sim::LayoutInput input;
  input.areas = sitenav::sim::AreasFromMesh(mesh);
  input.keep_clear = sitenav::sim::DoorwaysFromMesh(*world);
  const std::vector<sitenav::sim::PlacedObject> objects =
      sitenav::sim::GenerateLayout(*world, input, config, static_cast<uint32_t>(mesh.instances.size() + 1));
  WorldMesh out = mesh;
  sitenav::sim::AppendObjects(objects, &out);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 7;
  int frames = 10;
  std::string png_dir;
  std::string only_mesh;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) {
      runs = std::max(1, std::atoi(argv[i] + 7));
    } else if (std::strncmp(argv[i], "--frames=", 9) == 0) {
      frames = std::max(1, std::atoi(argv[i] + 9));
    } else if (std::strncmp(argv[i], "--mesh=", 7) == 0) {
      only_mesh = argv[i] + 7;
    } else if (std::strncmp(argv[i], "--write_png=", 12) == 0) {
      png_dir = argv[i] + 12;
    } else {
      std::fprintf(stderr, "usage: %s [--runs=N] [--frames=N] [--write_png=DIR] [--mesh=building|clutter|boxes]\n", argv[0]);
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
  absl::StatusOr<WorldMesh> cluttered = WithSessionClutter(world->mesh, /*layout_seed=*/1);
  if (!cluttered.ok()) {
    std::fprintf(stderr, "sim_render_bench: %s\n", std::string(cluttered.status().message()).c_str());
    return 1;
  }
  WorldMesh boxes = world->mesh;
  sitenav::sim::testing::AddClutterBoxes(*world, kClutterBoxes, /*seed=*/1, kClutterClass, &boxes);

  struct Size {
    int w, h;
    double target_fps;  // 0: no target
  };
  const Size sizes[] = {{640, 480, 200.0}, {1280, 720, 80.0}, {512, 512, 0.0}};
  std::printf("%-18s %9s %10s %7s %10s %8s %9s %13s %10s %12s %9s\n", "mesh", "triangles", "resolution", "threads",
              "median fps", "best fps", "ms/frame", "cpu ms/frame", "target fps", "x target cpu", "images");
  for (const auto& [name, mesh] : {std::pair<const char*, const WorldMesh*>{"sample building", &world->mesh},
                                   {"+ session clutter", &*cluttered},
                                   {"+ 3700 boxes", &boxes}}) {
    if (!only_mesh.empty() && std::string(name).find(only_mesh) == std::string::npos &&
        !(only_mesh == "building" && mesh == &world->mesh)) {
      continue;
    }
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
            const std::string stem = std::string(mesh == &world->mesh ? "building" : mesh == &boxes ? "boxes" : "clutter") + "_pose" + std::to_string(p);
            if (absl::Status s = sitenav::sim::testing::WriteRenderPngs(out, png_dir, stem); !s.ok()) {
              std::fprintf(stderr, "sim_render_bench: %s\n", std::string(s.message()).c_str());
              return 1;
            }
          }
        }
        uint64_t fingerprint = 0xcbf29ce484222325ULL;
        for (const Eigen::Isometry3d& pose : poses) {
          camera.world_from_camera = pose;
          renderer.Render(camera, &out);
          fingerprint = Fingerprint(out, fingerprint);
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
        const double cpu = Median(cpu_ms);
        // Against the 1-core targets: fps that the CPU time per frame allows on one core.
        char target[32] = "-", ratio[32] = "-";
        if (size.target_fps > 0) {
          std::snprintf(target, sizeof(target), "%.0f", size.target_fps);
          std::snprintf(ratio, sizeof(ratio), "%.2f", 1000.0 / cpu / size.target_fps);
        }
        std::printf("%-18s %9zu %5dx%-4d %7d %10.0f %8.0f %9.2f %13.2f %10s %12s  %08x\n", name, mesh->triangle_count(),
                    size.w, size.h, threads, median, *std::max_element(fps.begin(), fps.end()), 1000.0 / median,
                    cpu, target, ratio, static_cast<uint32_t>(fingerprint ^ (fingerprint >> 32)));
      }
    }
  }
  std::printf("reference: habitat-sim %.0f fps (RGB + depth, 512x512, one process, GPU); here RGB + depth + class +"
              " instance, CPU\n", kHabitatFps);
  std::printf("%zu poses along the longest corridor, camera 1.0 m high, HFOV 90 deg; medians of %d runs x %d frames"
              " per pose\n", poses.size(), runs, frames);
  std::printf("fps and ms/frame (of the median) are wall clock, x target from the median; cpu ms/frame is the"
              " process's CPU time per frame (all threads). On a busy machine the best run is closer to what free"
              " cores give. x target cpu = (1000 / cpu ms/frame) / target fps: >= 1 meets the 1-core target\n");
  return 0;
}
