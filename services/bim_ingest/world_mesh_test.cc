#include "services/bim_ingest/world_mesh.h"

#include <chrono>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

#include "Eigen/Geometry"
#include "gtest/gtest.h"
#include "services/bim_ingest/step_reader.h"

namespace sitenav::bim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

struct Loaded {
  BuildingModel model;
  SceneGraph graph;
  WorldMesh mesh;
  std::map<std::string, uint32_t> instance_of;  // IFC GlobalId -> instance id
};

// Each file is read and meshed once for all tests.
const Loaded& Load(const std::string& path) {
  static std::map<std::string, std::unique_ptr<Loaded>> cache;
  std::unique_ptr<Loaded>& loaded = cache[path];
  if (loaded != nullptr) return *loaded;
  loaded = std::make_unique<Loaded>();
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  auto step = StepFile::Parse(bytes.str());
  EXPECT_TRUE(step.ok()) << path << ": " << step.status();
  if (!step.ok()) return *loaded;
  auto model = ReadBuildingModel(*step);
  EXPECT_TRUE(model.ok()) << model.status();
  if (!model.ok()) return *loaded;
  loaded->model = std::move(*model);
  loaded->graph = BuildSceneGraph(loaded->model);
  const auto start = std::chrono::steady_clock::now();
  loaded->mesh = BuildWorldMesh(loaded->model, loaded->graph);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << path.substr(path.rfind('/') + 1) << ": " << loaded->mesh.triangle_count() << " triangles, "
            << loaded->mesh.vertices.size() << " vertices, built in " << ms << " ms\n";
  for (size_t i = 0; i < loaded->mesh.instances.size(); ++i) {
    loaded->instance_of[loaded->mesh.instances[i].global_id] = static_cast<uint32_t>(i + 1);
  }
  return *loaded;
}

std::vector<std::string> AllFiles() {
  std::vector<std::string> files = {SITENAV_SAMPLE_BUILDING};
  for (const char* name : {"AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"}) {
    files.push_back(std::string(SITENAV_IFC_DATA_DIR) + "/" + name);
  }
  return files;
}

Vector3d Corner(const WorldMesh& mesh, size_t t, int k) { return mesh.vertices[mesh.triangles[t][k]].cast<double>(); }

Vector3d Normal(const WorldMesh& mesh, size_t t) {
  return (Corner(mesh, t, 1) - Corner(mesh, t, 0)).cross(Corner(mesh, t, 2) - Corner(mesh, t, 0));
}

Vector3d Centroid(const WorldMesh& mesh, size_t t) {
  return (Corner(mesh, t, 0) + Corner(mesh, t, 1) + Corner(mesh, t, 2)) / 3;
}

// Moeller-Trumbore, restricted to the segment p..q.
bool SegmentHitsTriangle(const Vector3d& p, const Vector3d& q, const Vector3d& a, const Vector3d& b,
                         const Vector3d& c) {
  const Vector3d d = q - p, e1 = b - a, e2 = c - a;
  const Vector3d h = d.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-12) return false;
  const Vector3d s = p - a;
  const double u = s.dot(h) / det;
  if (u < 0 || u > 1) return false;
  const Vector3d qv = s.cross(e1);
  const double v = d.dot(qv) / det;
  if (v < 0 || u + v > 1) return false;
  const double t = e2.dot(qv) / det;
  return t >= 0 && t <= 1;
}

// Whether p..q crosses a triangle of `class_id` (of `instance` when it is not 0).
bool SegmentHits(const WorldMesh& mesh, const Vector3d& p, const Vector3d& q, uint16_t class_id,
                 uint32_t instance = 0) {
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    if (mesh.triangle_class[t] != class_id || (instance != 0 && mesh.triangle_instance[t] != instance)) continue;
    if (SegmentHitsTriangle(p, q, Corner(mesh, t, 0), Corner(mesh, t, 1), Corner(mesh, t, 2))) return true;
  }
  return false;
}

size_t CountClass(const WorldMesh& mesh, uint16_t class_id) {
  return std::count(mesh.triangle_class.begin(), mesh.triangle_class.end(), class_id);
}

TEST(WorldMeshTest, EveryBuildingMeshesAndRoundTripsThroughGlb) {
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    const Loaded& b = Load(path);
    const WorldMesh& mesh = b.mesh;
    ASSERT_GT(mesh.triangle_count(), 1000u);
    EXPECT_GT(CountClass(mesh, kMeshClassFloor), 0u);
    EXPECT_GT(CountClass(mesh, kMeshClassWall), 0u);
    EXPECT_EQ(CountClass(mesh, kMeshClassWindow) > 0, !b.model.windows.empty());
    EXPECT_EQ(CountClass(mesh, kMeshClassColumn) > 0, !b.model.columns.empty());
    EXPECT_EQ(CountClass(mesh, kMeshClassStair) > 0, !b.model.stairs.empty());
    // Every triangle names a class of the mesh and an instance of that class.
    for (size_t t = 0; t < mesh.triangle_count(); ++t) {
      const uint16_t c = mesh.triangle_class[t];
      ASSERT_TRUE(std::any_of(mesh.classes.begin(), mesh.classes.end(), [&](const MeshClass& k) { return k.id == c; }))
          << "triangle " << t << " class " << c;
      const uint32_t m = mesh.triangle_instance[t];
      ASSERT_TRUE(m >= 1 && m <= mesh.instances.size()) << "triangle " << t << " instance " << m;
      const uint32_t instance_class = mesh.instances[m - 1].class_id;
      // Slab instances own floor tops, space floors are floor throughout.
      EXPECT_TRUE(instance_class == c || (instance_class == kMeshClassSlab && c == kMeshClassFloor)) << t;
    }

    auto glb = EncodeGlb(mesh);
    ASSERT_TRUE(glb.ok()) << glb.status();
    std::cout << path.substr(path.rfind('/') + 1) << ": GLB " << glb->size() << " bytes\n";
    auto back = DecodeGlb(*glb);
    ASSERT_TRUE(back.ok()) << back.status();
    ASSERT_EQ(back->vertices.size(), mesh.vertices.size());
    EXPECT_EQ(back->triangles, mesh.triangles);
    EXPECT_EQ(back->triangle_class, mesh.triangle_class);
    EXPECT_EQ(back->triangle_instance, mesh.triangle_instance);
    for (size_t v = 0; v < mesh.vertices.size(); ++v) ASSERT_EQ(back->vertices[v], mesh.vertices[v]) << v;
    ASSERT_EQ(back->instances.size(), mesh.instances.size());
    for (size_t i = 0; i < mesh.instances.size(); ++i) {
      EXPECT_EQ(back->instances[i].code, mesh.instances[i].code);
      EXPECT_EQ(back->instances[i].global_id, mesh.instances[i].global_id);
      EXPECT_EQ(back->instances[i].name, mesh.instances[i].name);
      EXPECT_EQ(back->instances[i].storey, mesh.instances[i].storey);
      EXPECT_EQ(back->instances[i].class_id, mesh.instances[i].class_id);
    }
    EXPECT_EQ(back->classes.size(), mesh.classes.size());
  }
}

// Whether the plan point `p` at height z is inside the box of an opening of `wall` (with `margin`).
bool InAnOpening(const BuildingModel& model, int wall, const Vector2d& p, double z, double margin) {
  for (const auto* list : {&model.doors, &model.windows}) {
    for (const Opening& o : *list) {
      if (o.host_wall != wall) continue;
      const Vector2d t(-o.normal.y(), o.normal.x());
      if (std::abs((p - o.position.head<2>()).dot(t)) < o.width_m / 2 + margin && z > o.position.z() - margin &&
          z < o.position.z() + o.height_m + margin) {
        return true;
      }
    }
  }
  return false;
}

TEST(WorldMeshTest, DoorsLeaveAWalkableHoleInTheirWall) {
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    const Loaded& b = Load(path);
    int checked = 0, hosted = 0;
    for (const Opening& door : b.model.doors) {
      if (door.host_wall < 0 || !door.has_geometry || door.height_m < 1.2) continue;
      const Element& wall = b.model.walls[door.host_wall];
      if (!wall.solid.has_geometry) continue;
      ++hosted;
      const uint32_t wall_instance = b.instance_of.at(wall.id.global_id);
      const Vector2d n = door.normal.normalized(), t(-n.y(), n.x());
      const double z = door.position.z() + 1.0;
      const double reach = wall.thickness_m / 2 + 0.1;
      auto segment_at = [&](const Vector2d& c) {
        return std::make_pair(Vector3d(c.x() - n.x() * reach, c.y() - n.y() * reach, z),
                              Vector3d(c.x() + n.x() * reach, c.y() + n.y() * reach, z));
      };
      const auto [p, q] = segment_at(door.position.head<2>());
      EXPECT_FALSE(SegmentHits(b.mesh, p, q, kMeshClassWall)) << door.id.name << " line " << door.id.line;
      // The same segment beside the door, where the wall is solid.
      for (double s = door.width_m / 2 + 0.3; s < door.width_m / 2 + 3; s += 0.25) {
        bool found = false;
        for (double sign : {1.0, -1.0}) {
          const Vector2d c = door.position.head<2>() + t * (sign * s);
          if (!wall.solid.footprint.Contains(c) || InAnOpening(b.model, door.host_wall, c, z, 0.2) ||
              z > wall.solid.z_max_m - 0.1 || z < wall.solid.z_min_m + 0.1) {
            continue;
          }
          const auto [p2, q2] = segment_at(c);
          EXPECT_TRUE(SegmentHits(b.mesh, p2, q2, kMeshClassWall, wall_instance))
              << door.id.name << " line " << door.id.line << " at " << sign * s;
          found = true;
          break;
        }
        if (found) {
          ++checked;
          break;
        }
      }
    }
    std::cout << path.substr(path.rfind('/') + 1) << ": " << hosted << " hosted doors, " << checked
              << " with solid wall beside them\n";
    // Most doors have solid wall beside them to compare with (not those filling a wall end to end).
    EXPECT_GT(hosted, 0);
    EXPECT_GE(checked * 2, hosted) << checked << " of " << hosted;
  }
}

TEST(WorldMeshTest, HostedWindowsHaveAPaneInTheirOpening) {
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    const Loaded& b = Load(path);
    const WorldMesh& mesh = b.mesh;
    int hosted = 0;
    for (size_t w = 0; w < b.model.windows.size(); ++w) {
      const Opening& window = b.model.windows[w];
      if (window.host_wall < 0 || !window.has_geometry) continue;
      ++hosted;
      const Vector2d n = window.normal.normalized(), t(-n.y(), n.x());
      bool pane = false;
      for (size_t i = 0; i < mesh.triangle_count() && !pane; ++i) {
        if (mesh.triangle_class[i] != kMeshClassWindow) continue;
        const Vector3d c = Centroid(mesh, i);
        const Vector2d d = c.head<2>() - window.position.head<2>();
        pane = std::abs(d.dot(t)) <= window.width_m / 2 && std::abs(d.dot(n)) <= 0.05 &&
               c.z() >= window.position.z() && c.z() <= window.position.z() + window.height_m &&
               mesh.instances[mesh.triangle_instance[i] - 1].code == b.graph.window_codes[w];
      }
      EXPECT_TRUE(pane) << b.graph.window_codes[w];
    }
    std::cout << path.substr(path.rfind('/') + 1) << ": " << hosted << " hosted windows of " << b.model.windows.size()
              << "\n";
    EXPECT_GT(hosted, 0);
  }
}

TEST(WorldMeshTest, SampleStairStepsRiseToTheFlightTop) {
  const Loaded& b = Load(SITENAV_SAMPLE_BUILDING);
  const WorldMesh& mesh = b.mesh;
  ASSERT_EQ(b.model.stairs.size(), 4u);
  for (const Stair& stair : b.model.stairs) {
    ASSERT_EQ(stair.flights.size(), 2u);
    const uint32_t instance = b.instance_of.at(stair.id.global_id);
    EXPECT_EQ(mesh.instances[instance - 1].name, stair.id.name);
    for (const Element& flight : stair.flights) {
      SCOPED_TRACE(stair.id.name + " " + flight.id.name);
      EXPECT_EQ(flight.riser_count, 10);
      ASSERT_NEAR(flight.axis_x.norm(), 1, 1e-9);
      // The step tops, ordered along the walking direction (the flights' X axis, along their length).
      std::vector<std::pair<double, double>> tops;  // (distance along, height)
      for (size_t t = 0; t < mesh.triangle_count(); ++t) {
        if (mesh.triangle_instance[t] != instance) continue;
        const Vector3d normal = Normal(mesh, t).normalized();
        const Vector3d c = Centroid(mesh, t);
        if (normal.z() < 0.99 || !flight.solid.footprint.Contains(c.head<2>())) continue;
        tops.emplace_back(c.head<2>().dot(flight.axis_x), c.z());
      }
      ASSERT_GE(tops.size(), 10u);
      std::sort(tops.begin(), tops.end());
      for (size_t i = 1; i < tops.size(); ++i) {
        EXPECT_GE(tops[i].second, tops[i - 1].second - 1e-4) << "at " << tops[i].first;
      }
      EXPECT_NEAR(tops.front().second, flight.solid.z_min_m + 0.18, 0.01);
      EXPECT_NEAR(tops.back().second, flight.solid.z_max_m, 0.05);
    }
  }
}

// NumberOfRisers is read in both schemas (IFC2X3 NumberOfRiser; Renga writes '*' before it).
TEST(WorldMeshTest, SharedFlightsKeepTheirRiserCounts) {
  const std::map<std::string, std::map<uint64_t, int>> expected = {
      {"Duplex_A_20110907.ifc", {{8970, 16}, {32063, 16}}},
      {"House.ifc", {{15281, 3}, {15508, 3}, {15735, 3}, {17026, 19}, {17309, 4}}}};
  for (const auto& [name, risers] : expected) {
    const Loaded& b = Load(std::string(SITENAV_IFC_DATA_DIR) + "/" + name);
    std::map<uint64_t, int> read;
    for (const Stair& stair : b.model.stairs) {
      for (const Element& flight : stair.flights) read[flight.id.step_id] = flight.riser_count;
    }
    EXPECT_EQ(read, risers) << name;
  }
}

TEST(WorldMeshTest, BoundsContainAllSpaces) {
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    const Loaded& b = Load(path);
    const auto [lo, hi] = b.mesh.Bounds();
    for (const Space& space : b.model.spaces) {
      if (!space.solid.has_geometry) continue;
      for (const Polygon2& polygon : space.solid.footprint.polygons) {
        for (const Vector2d& v : polygon.outer) {
          EXPECT_TRUE(v.x() >= lo.x() - 1e-3 && v.y() >= lo.y() - 1e-3 && v.x() <= hi.x() + 1e-3 &&
                      v.y() <= hi.y() + 1e-3)
              << space.id.name << " " << v.transpose();
        }
      }
      EXPECT_GE(space.solid.z_min_m, lo.z() - 1e-3) << space.id.name;
      EXPECT_LE(space.solid.z_min_m, hi.z()) << space.id.name;
    }
  }
}

TEST(WorldMeshTest, ClosedPrismsHaveTheirVolumeAndFaceOutward) {
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    const Loaded& b = Load(path);
    const WorldMesh& mesh = b.mesh;
    int checked = 0;
    for (const auto* list : {&b.model.columns, &b.model.slabs}) {
      for (const Element& e : *list) {
        if (!e.solid.has_geometry) continue;
        const uint32_t instance = b.instance_of.at(e.id.global_id);
        // Divergence theorem: the signed volume of a closed, outward mesh is its volume.
        double volume = 0;
        const Vector2d centre = e.solid.footprint.Centroid();
        const Vector3d inside(centre.x(), centre.y(), (e.solid.z_min_m + e.solid.z_max_m) / 2);
        int outward = 0, faces = 0;
        for (size_t t = 0; t < mesh.triangle_count(); ++t) {
          if (mesh.triangle_instance[t] != instance) continue;
          volume += Corner(mesh, t, 0).dot(Corner(mesh, t, 1).cross(Corner(mesh, t, 2))) / 6;
          ++faces;
          outward += Normal(mesh, t).dot(Centroid(mesh, t) - inside) > 0 ? 1 : 0;
        }
        const double expected = e.solid.footprint.Area() * (e.solid.z_max_m - e.solid.z_min_m);
        EXPECT_NEAR(volume, expected, 0.01 * expected + 1e-4) << e.id.name << " line " << e.id.line;
        // Rectangular columns are convex: every face looks away from the middle.
        if (list == &b.model.columns && e.solid.footprint.polygons.size() == 1 &&
            e.solid.footprint.polygons[0].outer.size() == 4) {
          EXPECT_EQ(outward, faces) << e.id.name;
        }
        ++checked;
      }
    }
    std::cout << path.substr(path.rfind('/') + 1) << ": " << checked << " columns and slabs\n";
    EXPECT_GT(checked, 0);
  }
}

}  // namespace
}  // namespace sitenav::bim
