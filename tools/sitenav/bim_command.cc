// sitenav bim ingest FILE --out DIR: ingests an IFC file with the BIM library (no service needed) and
// writes what it found.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/flags/flag.h"
#include "services/bim_ingest/building_json.h"
#include "services/bim_ingest/floor_plan.h"
#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"
#include "services/bim_ingest/step_reader.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, out, "",
          "bim ingest: folder to write building.json, scene_graph.json and floor_<storey>.png into");

namespace sitenav::cli {
namespace {

bool WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) {
    std::fprintf(stderr, "sitenav bim: cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

int Ingest(const std::string& path) {
  const auto start = std::chrono::steady_clock::now();
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "sitenav bim ingest: cannot read %s\n", path.c_str());
    return 1;
  }
  std::stringstream bytes;
  bytes << in.rdbuf();
  auto step = bim::StepFile::Parse(bytes.str());
  if (!step.ok()) {
    std::fprintf(stderr, "sitenav bim ingest: %s: %s\n", path.c_str(), std::string(step.status().message()).c_str());
    return 1;
  }
  auto model = bim::ReadBuildingModel(*step);
  if (!model.ok()) {
    std::fprintf(stderr, "sitenav bim ingest: %s: %s\n", path.c_str(), std::string(model.status().message()).c_str());
    return 1;
  }
  bim::SceneGraph graph = bim::BuildSceneGraph(*model);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const std::string out_dir = absl::GetFlag(FLAGS_out);
  if (!out_dir.empty()) {
    std::error_code error;
    std::filesystem::create_directories(out_dir, error);
    if (error) {
      std::fprintf(stderr, "sitenav bim ingest: cannot create %s: %s\n", out_dir.c_str(), error.message().c_str());
      return 1;
    }
    if (!WriteFile(std::filesystem::path(out_dir) / "building.json", bim::BuildingJson(*model, graph)) ||
        !WriteFile(std::filesystem::path(out_dir) / "scene_graph.json", bim::SceneGraphJson(*model, graph))) {
      return 1;
    }
    for (int storey = 0; storey < static_cast<int>(model->storeys.size()); ++storey) {
      auto plan = bim::RenderFloorPlan(*model, graph, storey);
      if (!plan.ok()) {
        std::printf("floor plan   storey %d skipped: %s\n", storey, std::string(plan.status().message()).c_str());
        continue;
      }
      const std::string name = "floor_" + std::to_string(storey) + ".png";
      if (!WriteFile(std::filesystem::path(out_dir) / name, plan->png)) return 1;
      std::printf("floor plan   %s: %dx%d px, %.3f m/px, origin (%.2f, %.2f) m\n", name.c_str(), plan->width_px,
                  plan->height_px, plan->metres_per_pixel, plan->origin_m.x(), plan->origin_m.y());
    }
  }

  int kinds[3] = {0, 0, 0};
  for (bim::SpaceKind kind : graph.space_kinds) ++kinds[static_cast<int>(kind)];
  int interior = 0, exits = 0, unassigned = 0, passages = 0, by_geometry = 0;
  for (const bim::DoorConnection& c : graph.connections) {
    if (c.is_virtual) {
      ++passages;
    } else if (c.space_b < 0) {
      ++(c.to_outside ? exits : unassigned);
    } else {
      ++interior;
    }
    by_geometry += c.source == bim::ConnectionSource::kGeometry ? 1 : 0;
  }
  size_t flights = 0;
  for (const bim::Stair& stair : model->stairs) flights += stair.flights.size();
  std::printf("%s: %s, length unit %g m, read in %.0f ms\n", path.c_str(), model->schema.c_str(), model->length_unit_m,
              seconds * 1000);
  std::printf("storeys      %zu\n", model->storeys.size());
  std::printf("spaces       %zu (rooms %d, hallways %d, staircases %d)\n", model->spaces.size(), kinds[0], kinds[1],
              kinds[2]);
  std::printf("doors        %zu\n", model->doors.size());
  std::printf("connections  %d between spaces, %d exits, %d to areas in no space, %d open passages (%d found by geometry)\n",
              interior, exits, unassigned, passages, by_geometry);
  std::printf("windows      %zu\ncolumns      %zu\n", model->windows.size(), model->columns.size());
  std::printf("stairs       %zu (%zu flights), %zu storey links\n", model->stairs.size(), flights,
              graph.stair_connections.size());
  std::printf("warnings     %zu\n", model->warnings.size() + graph.warnings.size());
  if (!out_dir.empty()) std::printf("wrote        %s/building.json, %s/scene_graph.json\n", out_dir.c_str(), out_dir.c_str());
  return 0;
}

}  // namespace

int RunBim(const std::vector<std::string>& args) {
  if (args.size() == 2 && args[0] == "ingest") return Ingest(args[1]);
  std::fprintf(stderr, "usage: sitenav bim ingest FILE.ifc [--out=DIR]\n");
  return 2;
}

}  // namespace sitenav::cli
