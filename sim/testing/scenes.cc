#include "sim/testing/scenes.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/file.h"
#include "common/status.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "services/bim_ingest/step_reader.h"
#include "services/bim_ingest/world_mesh.h"

namespace sitenav::sim::testing {

WorldMesh EmptyMesh() {
  WorldMesh mesh;
  mesh.classes = {{kFloor, "floor", 0}, {kWall, "wall", 'W'}, {kStair, "stair", 0}};
  return mesh;
}

WorldMesh FloorMesh() {
  WorldMesh mesh = EmptyMesh();
  AddBlock(&mesh, {-10, -10, -0.2f}, {10, 10, 0}, kFloor);
  return mesh;
}

absl::StatusOr<BuildingWorld> LoadBuildingWorld(const std::string& ifc_path) {
  SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(ifc_path));
  SITENAV_ASSIGN_OR_RETURN(bim::StepFile step, bim::StepFile::Parse(std::move(bytes)));
  BuildingWorld world;
  SITENAV_ASSIGN_OR_RETURN(world.model, bim::ReadBuildingModel(step));
  world.graph = bim::BuildSceneGraph(world.model);
  world.mesh = bim::BuildWorldMesh(world.model, world.graph);
  return world;
}

void AppendBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint16_t class_id, uint32_t instance_id,
               WorldMesh* mesh) {
  const int base = static_cast<int>(mesh->vertices.size());
  for (int k = 0; k < 8; ++k) {
    mesh->vertices.emplace_back(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
  }
  // Corner k has x = bit 0, y = bit 1, z = bit 2; each face as two counter-clockwise triangles seen from outside.
  static constexpr int kFaces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : kFaces) {
    mesh->triangles.emplace_back(base + q[0], base + q[1], base + q[2]);
    mesh->triangles.emplace_back(base + q[0], base + q[2], base + q[3]);
    for (int k = 0; k < 2; ++k) {
      mesh->triangle_class.push_back(class_id);
      mesh->triangle_instance.push_back(instance_id);
    }
  }
  if (std::none_of(mesh->classes.begin(), mesh->classes.end(), [&](const MeshClass& c) { return c.id == class_id; })) {
    mesh->classes.push_back({class_id, absl::StrCat("class_", class_id), 0});
  }
  if (instance_id > mesh->instances.size()) {
    MeshInstance instance;
    instance.class_id = class_id;
    mesh->instances.resize(instance_id, instance);
  }
}

uint32_t AddBlock(WorldMesh* mesh, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint16_t class_id) {
  const auto instance = static_cast<uint32_t>(mesh->instances.size() + 1);
  AppendBox(lo, hi, class_id, instance, mesh);
  return instance;
}

void AddClutterBoxes(const BuildingWorld& world, int boxes, uint32_t seed, uint16_t class_id, WorldMesh* mesh) {
  std::vector<const bim::Space*> spaces;
  for (const bim::Space& space : world.model.spaces) {
    if (space.solid.has_geometry && !space.solid.footprint.empty()) spaces.push_back(&space);
  }
  if (spaces.empty()) return;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int placed = 0, attempts = 0; placed < boxes && attempts < 100 * boxes; ++attempts) {
    const bim::Space& space = *spaces[rng() % spaces.size()];
    const auto [x_lo, x_hi] = space.solid.footprint.Extent(Eigen::Vector2d::UnitX());
    const auto [y_lo, y_hi] = space.solid.footprint.Extent(Eigen::Vector2d::UnitY());
    const Eigen::Vector2d p(x_lo + unit(rng) * (x_hi - x_lo), y_lo + unit(rng) * (y_hi - y_lo));
    if (!space.solid.footprint.Contains(p)) continue;
    const Eigen::Vector3f size(0.1 + 0.5 * unit(rng), 0.1 + 0.5 * unit(rng), 0.1 + 0.5 * unit(rng));
    const Eigen::Vector3f lo(p.x(), p.y(), space.solid.z_min_m);
    AddBlock(mesh, lo, lo + size, class_id);
    ++placed;
  }
}

std::vector<Eigen::Isometry3d> CorridorViews(const BuildingWorld& world, int count, double height_m) {
  // The longest straight hallway (one that fills most of its bounding rectangle in some direction, not
  // an L), and that direction.
  int best_space = -1;
  double best_length = 0;
  Eigen::Vector2d axis = Eigen::Vector2d::UnitX();
  for (size_t s = 0; s < world.model.spaces.size(); ++s) {
    if (world.graph.space_kinds[s] != bim::SpaceKind::kHallway) continue;
    const bim::Footprint& footprint = world.model.spaces[s].solid.footprint;
    for (int degrees = 0; degrees < 180; degrees += 5) {
      const double a = degrees * 3.14159265358979323846 / 180;
      const Eigen::Vector2d u(std::cos(a), std::sin(a));
      const auto [lo, hi] = footprint.Extent(u);
      const auto [side_lo, side_hi] = footprint.Extent(Eigen::Vector2d(-u.y(), u.x()));
      if (footprint.Area() >= 0.8 * (hi - lo) * (side_hi - side_lo) && hi - lo > best_length) {
        best_length = hi - lo;
        best_space = static_cast<int>(s);
        axis = u;
      }
    }
  }
  std::vector<Eigen::Isometry3d> views;
  if (best_space < 0) return views;
  const bim::Footprint& footprint = world.model.spaces[best_space].solid.footprint;
  const Eigen::Vector3d centre = world.graph.nodes[best_space].centre;
  const auto [lo, hi] = footprint.Extent(axis);
  const double mid = axis.dot(centre.head<2>());
  const Eigen::Vector2d across(-axis.y(), axis.x());
  // How far `p` can move along `d` inside the footprint, in steps of 5 cm up to 20 m.
  auto reach = [&](const Eigen::Vector2d& p, const Eigen::Vector2d& d) {
    double s = 0;
    while (s < 20 && footprint.Contains(p + (s + 0.05) * d)) s += 0.05;
    return s;
  };
  // From one end towards the other: positions over the first 60 % of the hallway, midway across it,
  // looking along +axis.
  for (int i = 0; i < count; ++i) {
    const double along = lo + 0.5 + (0.6 * (hi - lo) - 0.5) * (count == 1 ? 0.5 : double(i) / (count - 1));
    Eigen::Vector2d xy = centre.head<2>() + (along - mid) * axis;
    if (!footprint.Contains(xy)) xy = centre.head<2>();
    xy += 0.5 * (reach(xy, across) - reach(xy, -across)) * across;
    views.push_back(CameraPose(xy, centre.z(), std::atan2(axis.y(), axis.x()), Eigen::Vector3d(0, 0, height_m), 0, 0));
  }
  return views;
}

namespace {

cv::Vec3b IdColour(uint32_t id) {
  if (id == 0) return {0, 0, 0};
  const uint32_t h = id * 2654435761u;
  return {static_cast<uint8_t>(64 + (h >> 8) % 192), static_cast<uint8_t>(64 + (h >> 16) % 192),
          static_cast<uint8_t>(64 + (h >> 24) % 192)};
}

}  // namespace

absl::Status WriteRenderPngs(const RenderTargets& targets, const std::string& dir, const std::string& stem) {
  const int h = targets.height_px, w = targets.width_px;
  cv::Mat rgb(h, w, CV_8UC3), depth(h, w, CV_16UC1), cls(h, w, CV_8UC3), inst(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      rgb.at<cv::Vec3b>(y, x) = {targets.rgb[3 * i + 2], targets.rgb[3 * i + 1], targets.rgb[3 * i]};  // BGR
      depth.at<uint16_t>(y, x) = static_cast<uint16_t>(std::min(65535.0f, targets.depth_m[i] * 1000.0f + 0.5f));
      const std::array<uint8_t, 3> c = ClassColour(targets.class_id[i]);
      cls.at<cv::Vec3b>(y, x) = targets.class_id[i] == 0 ? cv::Vec3b(0, 0, 0) : cv::Vec3b(c[2], c[1], c[0]);
      inst.at<cv::Vec3b>(y, x) = IdColour(targets.instance_id[i]);
    }
  }
  for (const auto& [name, mat] : {std::pair<const char*, const cv::Mat*>{"rgb", &rgb}, {"depth", &depth},
                                  {"class", &cls}, {"instance", &inst}}) {
    const std::string path = absl::StrCat(dir, "/", stem, "_", name, ".png");
    if (!cv::imwrite(path, *mat)) return absl::InternalError(absl::StrCat("cannot write ", path));
  }
  return absl::OkStatus();
}

}  // namespace sitenav::sim::testing
