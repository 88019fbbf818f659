#include "sim/navmesh.h"

#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <thread>

#include "Eigen/Geometry"
#include "gtest/gtest.h"
#include "services/bim_ingest/ifc_model.h"
#include "sim/testing/scenes.h"

namespace sitenav::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

SampleFilter OnIsland(int island) {
  SampleFilter filter;
  filter.island = island;
  return filter;
}

// Synthetic worlds: the simulator tests' blocks (sim/testing/scenes.h) and ramps.
class SceneBuilder {
 public:
  void Box(const Vector3d& lo, const Vector3d& hi, uint16_t class_id) {
    sim::testing::AddBlock(&mesh_, lo.cast<float>(), hi.cast<float>(), class_id);
  }

  // A floor slab with its top at z.
  void Floor(double x0, double y0, double x1, double y1, double z) {
    Box({x0, y0, z - 0.2}, {x1, y1, z}, sim::testing::kFloor);
  }

  // A one-sided quad a-b-c-d, counter-clockwise seen from above.
  void Ramp(const Vector3d& a, const Vector3d& b, const Vector3d& c, const Vector3d& d) {
    const int base = static_cast<int>(mesh_.vertices.size());
    for (const Vector3d& v : {a, b, c, d}) mesh_.vertices.push_back(v.cast<float>());
    mesh_.triangles.emplace_back(base, base + 1, base + 2);
    mesh_.triangles.emplace_back(base, base + 2, base + 3);
    mesh_.triangle_class.insert(mesh_.triangle_class.end(), 2, sim::testing::kFloor);
    mesh_.triangle_instance.insert(mesh_.triangle_instance.end(), 2, 0);
  }

  const WorldMesh& mesh() const { return mesh_; }

 private:
  WorldMesh mesh_ = sim::testing::EmptyMesh();
};

std::unique_ptr<Navmesh> BuildOrDie(const WorldMesh& mesh, const NavmeshConfig& config = {}) {
  auto navmesh = Navmesh::Build(mesh, config);
  EXPECT_TRUE(navmesh.ok()) << navmesh.status();
  return navmesh.ok() ? std::move(*navmesh) : nullptr;
}

double Geodesic(const Navmesh& navmesh, const Vector3d& a, const Vector3d& b) {
  auto nearest = navmesh.GeodesicDistance(a, {b});
  EXPECT_TRUE(nearest.ok()) << nearest.status();
  return nearest.ok() ? nearest->distance_m : kNaN;
}

// Shortest path from `a` around a disc of radius r at c, ending in direction +x at (c.x + r, c.y): the
// tangent from `a` and the arc to that point (a lies below-left of c).
double TangentAndArc(const Vector2d& a, const Vector2d& c, double r) {
  const Vector2d d = a - c;
  const double tangent_angle = std::atan2(d.y(), d.x()) + std::acos(r / d.norm());
  return std::sqrt(d.squaredNorm() - r * r) + r * -tangent_angle;
}

// A 10 x 10 m floor split by a 0.2 m thick wall along y = 0 with a 1.2 m gap at x in [2, 3.2].
WorldMesh WallWithGap() {
  SceneBuilder scene;
  scene.Floor(-5, -5, 5, 5, 0);
  scene.Box({-5, -0.1, 0}, {2, 0.1, 2.5}, sim::testing::kWall);
  scene.Box({3.2, -0.1, 0}, {5, 0.1, 2.5}, sim::testing::kWall);
  return scene.mesh();
}

TEST(NavmeshTest, WallWithGapGivesTheAnalyticDetour) {
  NavmeshConfig config;
  auto navmesh = BuildOrDie(WallWithGap(), config);
  ASSERT_NE(navmesh, nullptr);
  EXPECT_EQ(navmesh->Info().islands.size(), 1u);

  // Straight through the middle of the gap: the Euclidean distance.
  EXPECT_NEAR(Geodesic(*navmesh, {2.6, -3, 0}, {2.6, 3, 0}), 6.0, 0.01);

  // From behind the wall's end: around the jamb at x = 2, kept at the robot's radius (rounded up to
  // whole cells) from it: tangent, arc, the jamb's thickness, arc, tangent.
  const Vector3d a(1.2, -3, 0), b(1.2, 3, 0);
  const double r = std::ceil(config.agent_radius_m / config.cell_size_m) * config.cell_size_m;
  const double analytic = 2 * TangentAndArc({1.2, -3}, {2, -0.1}, r) + 0.2;
  auto path = navmesh->ShortestPath(a, b);
  ASSERT_TRUE(path.ok()) << path.status();
  ASSERT_TRUE(path->reachable());
  std::cout << "wall with a gap: path " << path->length_m << " m, analytic " << analytic << " m, straight "
            << (b - a).norm() << " m\n";
  EXPECT_GT(path->length_m, (b - a).norm() + 0.3);
  EXPECT_NEAR(path->length_m, analytic, 0.04);
  // It passes through the gap, clear of both jambs.
  bool crossed = false;
  for (size_t i = 1; i < path->points.size(); ++i) {
    const Vector3d& p = path->points[i - 1];
    const Vector3d& q = path->points[i];
    if ((p.y() < 0) == (q.y() < 0)) continue;
    const double x = p.x() + (q.x() - p.x()) * (0 - p.y()) / (q.y() - p.y());
    EXPECT_GT(x, 2 + config.agent_radius_m - 0.02);
    EXPECT_LT(x, 3.2 - config.agent_radius_m + 0.02);
    crossed = true;
  }
  EXPECT_TRUE(crossed);
  // From the start to the end, on the navmesh: up to a cell height above the floor.
  EXPECT_NEAR((path->points.front() - a).head<2>().norm(), 0, 1e-3);
  EXPECT_NEAR((path->points.back() - b).head<2>().norm(), 0, 1e-3);
  EXPECT_NEAR(path->points.front().z(), 0, config.cell_height_m + 1e-3);

  // Closed gap: the two halves are islands of their own.
  NavmeshConfig wide = config;
  wide.agent_radius_m = 0.7;
  auto blocked = BuildOrDie(WallWithGap(), wide);
  ASSERT_NE(blocked, nullptr);
  EXPECT_EQ(blocked->Info().islands.size(), 2u);
  EXPECT_EQ(Geodesic(*blocked, {2.6, -3, 0}, {2.6, 3, 0}), kInf);
}

TEST(NavmeshTest, DisconnectedFloorsAreIslandsAndUnreachable) {
  SceneBuilder scene;
  scene.Floor(0, 0, 4, 4, 0);
  scene.Floor(6, 0, 12, 4, 0);  // larger: island 0
  auto navmesh = BuildOrDie(scene.mesh());
  ASSERT_NE(navmesh, nullptr);
  const NavmeshInfo& info = navmesh->Info();
  ASSERT_EQ(info.islands.size(), 2u);
  // Each floor less a border of the radius (the ledge filter and erosion may take one more cell).
  const double r = 0.3;
  EXPECT_NEAR(info.islands[0].area_m2, (6 - 2 * r) * (4 - 2 * r), 1.0);
  EXPECT_NEAR(info.islands[1].area_m2, (4 - 2 * r) * (4 - 2 * r), 0.8);
  EXPECT_NEAR(info.navigable_area_m2, info.islands[0].area_m2 + info.islands[1].area_m2, 1e-9);
  EXPECT_GT(info.islands[0].min.x(), 6);
  EXPECT_LT(info.islands[1].max.x(), 4);
  EXPECT_EQ(info.islands[0].polygon_count + info.islands[1].polygon_count, info.polygon_count);

  const Vector3d left(2, 2, 0), right(9, 2, 0);
  EXPECT_EQ(*navmesh->IslandOf(left), 1);
  EXPECT_EQ(*navmesh->IslandOf(right), 0);
  EXPECT_EQ(*navmesh->IslandOf({5, 2, 0}, 0.5), -1);  // between the floors: off the mesh
  EXPECT_EQ(Geodesic(*navmesh, left, right), kInf);
  auto path = navmesh->ShortestPath(left, right);
  ASSERT_TRUE(path.ok());
  EXPECT_FALSE(path->reachable());
  EXPECT_EQ(path->length_m, kInf);

  // Several goals: the unreachable one is skipped, the nearest reachable one counts.
  auto nearest = navmesh->GeodesicDistance(left, {right, {3.5, 2, 0}, {1, 2, 0}, {5, 2, 0}});
  ASSERT_TRUE(nearest.ok()) << nearest.status();
  EXPECT_EQ(nearest->goal_index, 2);
  EXPECT_NEAR(nearest->distance_m, 1.0, 1e-3);
  nearest = navmesh->GeodesicDistance(left, {right, {5, 2, 0}});
  ASSERT_TRUE(nearest.ok());
  EXPECT_EQ(nearest->goal_index, -1);
  EXPECT_EQ(nearest->distance_m, kInf);
  // An off-mesh start reaches nothing.
  EXPECT_EQ(Geodesic(*navmesh, {5, 2, 0}, left), kInf);

  // Snapping: down from body height, not beyond the search distance.
  auto snapped = navmesh->Snap({2, 2, 0.4});
  ASSERT_TRUE(snapped.ok());
  ASSERT_TRUE(snapped->found);
  EXPECT_NEAR(snapped->point.z(), 0, 0.03);
  EXPECT_NEAR(snapped->distance_m, 0.4, 0.03);
  EXPECT_EQ(snapped->island, 1);
  snapped = navmesh->Snap({2, 2, 0.4}, 0.2);
  ASSERT_TRUE(snapped.ok());
  EXPECT_FALSE(snapped->found);
  EXPECT_EQ(snapped->island, -1);
}

// A lower floor, 10 risers of 0.18 m up a 2 m wide flight along +x, and an upper floor at 1.8 m.
WorldMesh TwoLevelsWithStairs() {
  SceneBuilder scene;
  scene.Floor(0, 0, 4, 4, 0);
  for (int k = 0; k < 9; ++k) {
    scene.Box({4 + 0.28 * k, 1, 0}, {4 + 0.28 * (k + 1), 3, 0.18 * (k + 1)}, sim::testing::kStair);
  }
  scene.Box({4 + 0.28 * 9, 0, 0}, {10, 4, 1.8}, sim::testing::kFloor);
  return scene.mesh();
}

TEST(NavmeshTest, StairsConnectLevelsUpToTheMaxClimb) {
  const Vector3d lower(1, 2, 0), upper(8.5, 2, 1.8);
  auto navmesh = BuildOrDie(TwoLevelsWithStairs());
  ASSERT_NE(navmesh, nullptr);
  EXPECT_EQ(navmesh->Info().islands.size(), 1u);
  auto path = navmesh->ShortestPath(lower, upper);
  ASSERT_TRUE(path.ok()) << path.status();
  ASSERT_TRUE(path->reachable());
  EXPECT_NEAR(path->points.back().z(), 1.8, 0.05);
  // Straight along the flight: about the 3D distance, never less.
  EXPECT_GE(path->length_m, (upper - lower).norm() - 1e-3);
  EXPECT_LT(path->length_m, (upper - lower).norm() + 0.3);

  NavmeshConfig low_step;
  low_step.max_climb_m = 0.05;
  auto low = BuildOrDie(TwoLevelsWithStairs(), low_step);
  ASSERT_NE(low, nullptr);
  EXPECT_EQ(low->Info().islands.size(), 2u);  // the treads alone are too small to stand on
  EXPECT_EQ(Geodesic(*low, lower, upper), kInf);
  EXPECT_NE(*low->IslandOf(lower), *low->IslandOf(upper));
}

TEST(NavmeshTest, RampsUpToTheMaxSlope) {
  // A 25 degree ramp from the lower floor to a 1.4 m high upper floor.
  const double h = 1.4, run = h / std::tan(25 * kPi / 180);
  SceneBuilder scene;
  scene.Floor(0, 0, 4, 4, 0);
  scene.Ramp({4, 0, 0}, {4 + run, 0, h}, {4 + run, 4, h}, {4, 4, 0});
  scene.Box({4 + run, 0, 0}, {8 + run, 4, h}, sim::testing::kFloor);
  const Vector3d lower(1, 2, 0), upper(6 + run, 2, h);
  auto steep_ok = BuildOrDie(scene.mesh());  // 40 degrees
  ASSERT_NE(steep_ok, nullptr);
  EXPECT_NEAR(Geodesic(*steep_ok, lower, upper), (upper - lower).norm(), 0.1);
  NavmeshConfig flat;
  flat.max_slope_rad = 20 * kPi / 180;
  auto flat_only = BuildOrDie(scene.mesh(), flat);
  ASSERT_NE(flat_only, nullptr);
  EXPECT_EQ(Geodesic(*flat_only, lower, upper), kInf);
}

TEST(NavmeshTest, RejectsNonFiniteInputsNamingThem) {
  auto navmesh = BuildOrDie(WallWithGap());
  ASSERT_NE(navmesh, nullptr);
  const Vector3d ok(2.6, -3, 0), nan(kNaN, 0, 0), inf(0, kInf, 0);
  auto expect_invalid = [](const absl::Status& status, const std::string& name) {
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
    EXPECT_NE(status.message().find(name), std::string::npos) << status;
  };
  expect_invalid(navmesh->Snap(nan).status(), "point");
  expect_invalid(navmesh->Snap(ok, kNaN).status(), "max_distance_m");
  expect_invalid(navmesh->Snap(ok, 0).status(), "max_distance_m");
  expect_invalid(navmesh->IslandOf(inf).status(), "point");
  expect_invalid(navmesh->GeodesicDistance(nan, {ok}).status(), "from");
  expect_invalid(navmesh->GeodesicDistance(ok, {ok, inf}).status(), "goals[1]");
  expect_invalid(navmesh->GeodesicDistance(ok, {}).status(), "goals");
  expect_invalid(navmesh->GeodesicDistance(ok, {ok}, -1).status(), "max_snap_distance_m");
  expect_invalid(navmesh->ShortestPath(ok, nan).status(), "to");
  expect_invalid(navmesh->SampleNavigablePoints(-1, 0).status(), "count");
  expect_invalid(navmesh->SampleNavigablePoints(1, 0, OnIsland(5)).status(), "island");
  SampleFilter nan_range;
  nan_range.z_min_m = kNaN;
  expect_invalid(navmesh->SampleNavigablePoints(1, 0, nan_range).status(), "z range");

  NavmeshConfig config;
  config.agent_radius_m = kNaN;
  expect_invalid(Navmesh::Build(WallWithGap(), config).status(), "agent_radius_m");
  config = {};
  config.max_slope_rad = kPi / 2;
  expect_invalid(Navmesh::Build(WallWithGap(), config).status(), "max_slope_rad");
  WorldMesh broken = WallWithGap();
  broken.vertices[3].x() = std::numeric_limits<float>::quiet_NaN();
  expect_invalid(Navmesh::Build(broken, {}).status(), "vertex 3");
  broken = WallWithGap();
  broken.triangles[1][2] = static_cast<int>(broken.vertices.size());
  expect_invalid(Navmesh::Build(broken, {}).status(), "triangle 1");

  // Nothing walkable: walls only.
  SceneBuilder walls;
  walls.Box({0, 0, 0}, {4, 0.2, 2.5}, sim::testing::kWall);
  auto none = Navmesh::Build(walls.mesh(), {});
  EXPECT_EQ(none.status().code(), absl::StatusCode::kFailedPrecondition) << none.status();
  EXPECT_EQ(Navmesh::Build(WorldMesh{}, {}).status().code(), absl::StatusCode::kFailedPrecondition);
  // Two floors 3 km apart: more voxels than a build should take.
  SceneBuilder far_apart;
  far_apart.Floor(0, 0, 4, 4, 0);
  far_apart.Floor(3000, 3000, 3004, 3004, 0);
  auto huge = Navmesh::Build(far_apart.mesh(), {});
  EXPECT_EQ(huge.status().code(), absl::StatusCode::kFailedPrecondition) << huge.status();
  EXPECT_NE(huge.status().message().find("cell_size_m"), std::string::npos) << huge.status();
}

TEST(NavmeshTest, NonWalkableClassesAreNotFloors) {
  // A wide 1 m high wall on the floor: its top is flat and large enough to stand on, and the floor under
  // it has 1 m of clearance inside the hollow box, but walls are not floors.
  SceneBuilder scene;
  scene.Floor(0, 0, 6, 6, 0);
  scene.Box({1, 1, 0}, {5, 3, 1}, sim::testing::kWall);
  auto navmesh = BuildOrDie(scene.mesh());
  ASSERT_NE(navmesh, nullptr);
  EXPECT_EQ(navmesh->Info().islands.size(), 1u);
  EXPECT_EQ(*navmesh->IslandOf({3, 2, 1}, 0.3), -1);
  NavmeshConfig all_walkable;
  all_walkable.non_walkable_classes.clear();
  auto on_top = BuildOrDie(scene.mesh(), all_walkable);
  ASSERT_NE(on_top, nullptr);
  EXPECT_GE(on_top->Info().islands.size(), 2u);
  EXPECT_GE(*on_top->IslandOf({3, 2, 1}, 0.3), 0);
  EXPECT_NE(*on_top->IslandOf({3, 2, 1}, 0.3), *on_top->IslandOf({3, 5, 0}));
}

// The sample building: 3 storeys 3.6 m apart, two half-turn stairwells (Stair West, Stair East).
struct SampleBuilding {
  bim::BuildingModel model;
  WorldMesh mesh;
  std::unique_ptr<Navmesh> navmesh;  // the quadruped's
};

const SampleBuilding& Sample() {
  static const SampleBuilding* sample = [] {
    auto* s = new SampleBuilding;
    auto loaded = sim::testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
    EXPECT_TRUE(loaded.ok()) << loaded.status();
    if (!loaded.ok()) return s;
    s->model = std::move(loaded->model);
    s->mesh = std::move(loaded->mesh);
    s->navmesh = BuildOrDie(s->mesh);
    if (s->navmesh == nullptr) return s;
    const NavmeshInfo& info = s->navmesh->Info();
    std::cout << "sample building: " << s->mesh.triangle_count() << " triangles -> " << info.polygon_count
              << " polygons, " << info.islands.size() << " islands, " << info.navigable_area_m2 << " m2, built in "
              << info.build_time_s * 1e3 << " ms\n";
    for (const NavmeshIsland& island : info.islands) {
      std::cout << "  island " << island.id << ": " << island.area_m2 << " m2, " << island.polygon_count
                << " polygons, z " << island.min.z() << " .. " << island.max.z() << "\n";
    }
    return s;
  }();
  return *sample;
}

const bim::Space* SpaceNamed(const std::string& long_name, int storey) {
  for (const bim::Space& space : Sample().model.spaces) {
    if (space.id.long_name == long_name && space.storey == storey) return &space;
  }
  return nullptr;
}

bool InStairwell(const Vector3d& p) {
  for (const bim::Space& space : Sample().model.spaces) {
    if (space.id.long_name.rfind("Stair", 0) == 0 && space.solid.footprint.Contains(p.head<2>())) return true;
  }
  return false;
}

TEST(NavmeshSampleBuildingTest, BuildsFastWithTheStoreysConnected) {
  const SampleBuilding& b = Sample();
  ASSERT_NE(b.navmesh, nullptr);
  const NavmeshInfo& info = b.navmesh->Info();
  EXPECT_LT(info.build_time_s, 5.0);  // ~0.8 s on one core; a wrong voxel size takes far longer
  ASSERT_FALSE(info.islands.empty());
  // The three storeys (930 m2 each less walls, stairwell voids and the radius) form the largest island.
  EXPECT_GT(info.islands[0].area_m2, 3 * 600.0);
  EXPECT_LT(info.islands[0].area_m2, 3 * 930.0);
  EXPECT_NEAR(info.islands[0].min.z(), 0, 0.05);
  EXPECT_NEAR(info.islands[0].max.z(), 7.2, 0.05);
  for (const Vector3d& p : {Vector3d(25, 4.5, 0), Vector3d(10, 7.5, 3.6), Vector3d(10, 7.5, 7.2)}) {
    EXPECT_EQ(*b.navmesh->IslandOf(p), 0) << p.transpose();
  }
}

TEST(NavmeshSampleBuildingTest, UpstairsOnlyThroughTheStairwells) {
  const SampleBuilding& b = Sample();
  ASSERT_NE(b.navmesh, nullptr);
  const Vector3d lobby(25, 4.5, 0), corridor_above(10, 7.5, 3.6);
  auto path = b.navmesh->ShortestPath(lobby, corridor_above);
  ASSERT_TRUE(path.ok()) << path.status();
  ASSERT_TRUE(path->reachable());
  const double straight = (corridor_above - lobby).norm();
  std::cout << "lobby -> first floor: " << path->length_m << " m along " << path->points.size()
            << " corners, straight " << straight << " m\n";
  EXPECT_GT(path->length_m, straight + 5);
  // Every point of the path between two storeys' floors lies in a stairwell: sampled every 10 cm.
  int between = 0;
  for (size_t i = 1; i < path->points.size(); ++i) {
    const Vector3d& p = path->points[i - 1];
    const Vector3d& q = path->points[i];
    const int steps = std::max(1, static_cast<int>((q - p).norm() / 0.1));
    for (int k = 0; k <= steps; ++k) {
      const Vector3d x = p + (q - p) * (double(k) / steps);
      if (x.z() < 0.1 || x.z() > 3.5) continue;
      ++between;
      EXPECT_TRUE(InStairwell(x)) << "path point " << x.transpose() << " climbs outside the stairwells";
    }
  }
  EXPECT_GT(between, 10);
  EXPECT_NEAR(Geodesic(*b.navmesh, lobby, corridor_above), path->length_m, 1e-6);

  // A robot that climbs 5 cm stays on the ground floor.
  NavmeshConfig low_step;
  low_step.max_climb_m = 0.05;
  auto low = BuildOrDie(b.mesh, low_step);
  ASSERT_NE(low, nullptr);
  EXPECT_EQ(Geodesic(*low, lobby, corridor_above), kInf);
  EXPECT_LT(Geodesic(*low, lobby, {10, 7.5, 0}), kInf);
}

TEST(NavmeshSampleBuildingTest, RoomToCorridorThroughADoor) {
  const SampleBuilding& b = Sample();
  ASSERT_NE(b.navmesh, nullptr);
  // The laboratory (y 9..15) and the west corridor (y 6..9) share the wall y = 9; its doors are at x = 8
  // and 18. The straight line at x = 13 meets the wall.
  const bim::Space* lab = SpaceNamed("Laboratory", 0);
  const bim::Space* corridor = SpaceNamed("Corridor West", 0);
  ASSERT_NE(lab, nullptr);
  ASSERT_NE(corridor, nullptr);
  const Vector3d from(13, 12, 0), to(13, 7.5, 0);
  ASSERT_TRUE(lab->solid.footprint.Contains(from.head<2>()));
  ASSERT_TRUE(corridor->solid.footprint.Contains(to.head<2>()));
  auto path = b.navmesh->ShortestPath(from, to);
  ASSERT_TRUE(path.ok()) << path.status();
  ASSERT_TRUE(path->reachable());
  EXPECT_GT(path->length_m, (to - from).norm() + 2);
  int crossings = 0;
  for (size_t i = 1; i < path->points.size(); ++i) {
    const Vector3d& p = path->points[i - 1];
    const Vector3d& q = path->points[i];
    if ((p.y() < 9) == (q.y() < 9)) continue;
    ++crossings;
    const Vector2d at(p.x() + (q.x() - p.x()) * (9 - p.y()) / (q.y() - p.y()), 9);
    const bim::Opening* door = nullptr;
    for (const bim::Opening& d : b.model.doors) {
      if (d.storey != 0) continue;
      const Vector2d c = d.position.head<2>();
      const Vector2d along(-d.normal.y(), d.normal.x());
      if (std::abs((at - c).dot(d.normal)) < 0.2 && std::abs((at - c).dot(along)) <= d.width_m / 2) door = &d;
    }
    EXPECT_NE(door, nullptr) << "the path crosses the wall y = 9 at x = " << at.x() << ", not in a door";
  }
  EXPECT_EQ(crossings, 1);
}

TEST(NavmeshSampleBuildingTest, GeodesicIsAtLeastEuclideanAndMultiGoalIsTheMinimum) {
  const SampleBuilding& b = Sample();
  ASSERT_NE(b.navmesh, nullptr);
  auto points = b.navmesh->SampleNavigablePoints(41, 7, OnIsland(0));
  ASSERT_TRUE(points.ok()) << points.status();
  int longer = 0;
  for (size_t i = 0; i + 1 < points->size(); ++i) {
    const Vector3d& a = (*points)[i].point;
    const Vector3d& c = (*points)[i + 1].point;
    const double geodesic = Geodesic(*b.navmesh, a, c);
    ASSERT_LT(geodesic, kInf) << a.transpose() << " -> " << c.transpose();
    EXPECT_GE(geodesic, (c - a).norm() - 1e-3);
    longer += geodesic > (c - a).norm() * 1.05;
  }
  EXPECT_GT(longer, 10);  // walls make most paths longer than the straight line
  // Several goals: the minimum over the goals one at a time.
  const Vector3d from = (*points)[0].point;
  std::vector<Vector3d> goals;
  double best = kInf;
  int best_index = -1;
  for (int i = 1; i < 8; ++i) {
    goals.push_back((*points)[i].point);
    const double d = Geodesic(*b.navmesh, from, goals.back());
    if (d < best) best = d, best_index = i - 1;
  }
  auto nearest = b.navmesh->GeodesicDistance(from, goals);
  ASSERT_TRUE(nearest.ok()) << nearest.status();
  EXPECT_EQ(nearest->goal_index, best_index);
  EXPECT_NEAR(nearest->distance_m, best, 1e-6);
}

TEST(NavmeshSampleBuildingTest, SamplingIsSeededAndFiltered) {
  const SampleBuilding& b = Sample();
  ASSERT_NE(b.navmesh, nullptr);
  auto first = b.navmesh->SampleNavigablePoints(50, 42);
  auto again = b.navmesh->SampleNavigablePoints(50, 42);
  auto other = b.navmesh->SampleNavigablePoints(50, 43);
  ASSERT_TRUE(first.ok() && again.ok() && other.ok());
  ASSERT_EQ(first->size(), 50u);
  int same_as_other = 0;
  for (size_t i = 0; i < first->size(); ++i) {
    EXPECT_EQ((*first)[i].point, (*again)[i].point);
    same_as_other += (*first)[i].point == (*other)[i].point;
    // On the navmesh: snapping moves it by nothing.
    auto snapped = b.navmesh->Snap((*first)[i].point, 0.1);
    ASSERT_TRUE(snapped.ok());
    EXPECT_TRUE(snapped->found);
    EXPECT_LT(snapped->distance_m, 0.02);
    EXPECT_EQ(snapped->island, (*first)[i].island);
  }
  EXPECT_EQ(same_as_other, 0);

  // The first floor only, in the east stairwell's storey-2 space.
  SampleFilter filter;
  filter.z_min_m = 3.5;
  filter.z_max_m = 3.7;
  auto storey = b.navmesh->SampleNavigablePoints(30, 1, filter);
  ASSERT_TRUE(storey.ok()) << storey.status();
  for (const SnappedPoint& p : *storey) EXPECT_NEAR(p.point.z(), 3.6, 0.1);
  const bim::Space* stair = SpaceNamed("Stair East", 1);
  ASSERT_NE(stair, nullptr);
  const Vector2d along(1, 0);
  const Vector2d across(0, 1);
  filter.xy_min = {stair->solid.footprint.Extent(along).first, stair->solid.footprint.Extent(across).first};
  filter.xy_max = {stair->solid.footprint.Extent(along).second, stair->solid.footprint.Extent(across).second};
  filter.accept = [stair](const Vector3d& p) { return stair->solid.footprint.Contains(p.head<2>()); };
  auto in_space = b.navmesh->SampleNavigablePoints(10, 1, filter);
  ASSERT_TRUE(in_space.ok()) << in_space.status();
  for (const SnappedPoint& p : *in_space) EXPECT_TRUE(stair->solid.footprint.Contains(p.point.head<2>()));

  filter = {};
  filter.z_min_m = 20;  // above the roof
  EXPECT_EQ(b.navmesh->SampleNavigablePoints(1, 1, filter).status().code(), absl::StatusCode::kNotFound);
}

TEST(NavmeshSampleBuildingTest, ConcurrentQueriesMatchSerialOnes) {
  const SampleBuilding& b = Sample();
  ASSERT_NE(b.navmesh, nullptr);
  auto points = b.navmesh->SampleNavigablePoints(64, 3, OnIsland(0));
  ASSERT_TRUE(points.ok());
  std::vector<double> serial(points->size() - 1), parallel(points->size() - 1);
  for (size_t i = 0; i < serial.size(); ++i) serial[i] = Geodesic(*b.navmesh, (*points)[i].point, (*points)[i + 1].point);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (size_t i = t; i < parallel.size(); i += 4) {
        parallel[i] = b.navmesh->GeodesicDistance((*points)[i].point, {(*points)[i + 1].point})->distance_m;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(serial, parallel);
}

}  // namespace
}  // namespace sitenav::sim
