#include "sim/world.h"

#include <cmath>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "sim/testing/scenes.h"

namespace sitenav::sim {
namespace {

using testing::AddBlock;
using testing::FloorMesh;
using testing::kFloor;
using testing::kWall;
using Eigen::Vector3d;

// A floor with a 0.2 m wall across it at x = 3 .. 3.2.
struct Room {
  std::unique_ptr<World> world;
  uint32_t floor = 1, wall = 0;
};

Room MakeRoom() {
  WorldMesh mesh = FloorMesh();
  Room room;
  room.wall = AddBlock(&mesh, {3, -5, 0}, {3.2f, 5, 2.5f}, kWall);
  auto world = World::Create(std::move(mesh));
  EXPECT_TRUE(world.ok()) << world.status();
  room.world = std::move(*world);
  return room;
}

TEST(WorldTest, CreateRejectsBadMeshes) {
  EXPECT_EQ(World::Create(WorldMesh()).status().code(), absl::StatusCode::kInvalidArgument);
  WorldMesh mesh = FloorMesh();
  mesh.triangles[3][1] = 99;
  EXPECT_THAT(World::Create(mesh).status().message(), ::testing::HasSubstr("triangle 3"));
  mesh = FloorMesh();
  mesh.vertices[0].x() = std::nanf("");
  EXPECT_EQ(World::Create(mesh).status().code(), absl::StatusCode::kInvalidArgument);
  mesh = FloorMesh();
  mesh.triangle_class.pop_back();
  EXPECT_EQ(World::Create(mesh).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WorldTest, RayHitsCarryTheTriangleClassAndInstance) {
  const Room room = MakeRoom();
  const auto floor = room.world->CastRay({1, 1, 1}, {1, 1, -1});
  ASSERT_TRUE(floor.has_value());
  EXPECT_NEAR(floor->point.z(), 0, 1e-6);
  EXPECT_NEAR(floor->fraction, 0.5, 1e-6);
  EXPECT_NEAR(floor->normal.z(), 1, 1e-6);
  EXPECT_EQ(floor->class_id, kFloor);
  EXPECT_EQ(floor->instance_id, room.floor);
  EXPECT_EQ(floor->body, kStaticMeshBody);
  const auto wall = room.world->CastRay({0, 0, 1}, {10, 0, 1});
  ASSERT_TRUE(wall.has_value());
  EXPECT_NEAR(wall->point.x(), 3, 1e-5);
  EXPECT_NEAR(wall->normal.x(), -1, 1e-6);  // facing the ray
  EXPECT_EQ(wall->class_id, kWall);
  EXPECT_EQ(wall->instance_id, room.wall);
  EXPECT_EQ(room.world->mesh().triangle_instance[wall->triangle], room.wall);
  EXPECT_FALSE(room.world->CastRay({0, 0, 1}, {2.9, 0, 1}).has_value());
}

TEST(WorldTest, CylinderSweepStopsAtTheWallAndIgnoresGrazingContacts) {
  const Room room = MakeRoom();
  const Cylinder body{0.3, 0.5};
  const auto hit = room.world->SweepCylinder(body, {0, 0, 1}, {4, 0, 1});
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(hit->fraction * 4, 3 - 0.3, 2e-3);  // centre stops one radius before the wall
  EXPECT_NEAR(hit->normal.x(), -1, 1e-3);
  EXPECT_EQ(hit->instance_id, room.wall);
  // Touching the wall, moving along it or away from it is free.
  EXPECT_FALSE(room.world->SweepCylinder(body, {2.699, 0, 1}, {2.699, 3, 1}).has_value());
  EXPECT_FALSE(room.world->SweepCylinder(body, {2.699, 0, 1}, {1, 0, 1}).has_value());
  // The floor under a body lowered onto it opposes the motion.
  const auto down = room.world->SweepCylinder(body, {0, 0, 1}, {0, 0, 0});
  ASSERT_TRUE(down.has_value());
  EXPECT_NEAR(1 - down->fraction, 0.5, 2e-3);
}

TEST(WorldTest, BoxesBlockOrArePassableAndCanMoveAndGo) {
  Room room = MakeRoom();
  auto rigid = room.world->AddBox({.center = {1.5, 0, 0.5}, .half_extents = {0.1, 1, 0.5}, .class_id = 20,
                                   .instance_id = 7});
  ASSERT_TRUE(rigid.ok()) << rigid.status();
  auto curtain = room.world->AddBox({.center = {0.5, 0, 1}, .half_extents = {0.01, 1, 1}, .class_id = 21,
                                     .instance_id = 8, .passable = true});
  ASSERT_TRUE(curtain.ok()) << curtain.status();
  auto hit = room.world->CastRay({0, 0, 0.5}, {10, 0, 0.5});
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->body, *rigid);
  EXPECT_EQ(hit->class_id, 20);
  EXPECT_EQ(hit->instance_id, 7u);
  EXPECT_NEAR(hit->point.x(), 1.4, 1e-5);
  auto soft = room.world->CastRay({0, 0, 0.5}, {10, 0, 0.5}, HitFilter::kPassable);
  ASSERT_TRUE(soft.has_value());
  EXPECT_EQ(soft->body, *curtain);
  EXPECT_TRUE(soft->passable);
  auto any = room.world->CastRay({0, 0, 0.5}, {10, 0, 0.5}, HitFilter::kAll);
  ASSERT_TRUE(any.has_value());
  EXPECT_EQ(any->body, *curtain);
  // A door panel swung 90 degrees out of the way.
  ASSERT_TRUE(room.world->MoveBox(*rigid, {1.5, 2, 0.5}, M_PI / 2).ok());
  hit = room.world->CastRay({0, 0, 0.5}, {10, 0, 0.5});
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->instance_id, room.wall);
  EXPECT_NEAR(room.world->Box(*rigid)->yaw_rad, M_PI / 2, 1e-12);
  EXPECT_GT(room.world->Bounds().second.z(), 2.49);
  ASSERT_TRUE(room.world->RemoveBox(*curtain).ok());
  EXPECT_FALSE(room.world->CastRay({0, 0, 0.5}, {10, 0, 0.5}, HitFilter::kPassable).has_value());
  EXPECT_EQ(room.world->RemoveBox(*curtain).code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(room.world->MoveBox(99, {0, 0, 0}, 0).code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(room.world->AddBox({.half_extents = {0, 1, 1}}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WorldTest, OverlapsAndInsideSolid) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {3, -5, 0}, {3.2f, 5, 2.5f}, kWall);
  const uint32_t pillar = AddBlock(&mesh, {-3, -3, 0}, {-1, -1, 2.5f}, kWall);
  auto world = World::Create(std::move(mesh));
  ASSERT_TRUE(world.ok());
  const Cylinder body{0.3, 0.4};
  EXPECT_TRUE((*world)->Overlaps(body, {0, 0, 0.5}).empty());
  EXPECT_TRUE((*world)->Overlaps(body, {2.7, 0, 0.5}).empty());  // touching
  const auto in_wall = (*world)->Overlaps(body, {3.0, 0, 0.5});
  ASSERT_EQ(in_wall.size(), 1u);
  EXPECT_EQ(in_wall[0].class_id, kWall);
  // Standing on the floor is not overlapping it; sinking into it is.
  EXPECT_TRUE((*world)->Overlaps(body, {0, 0, 0.4}).empty());
  EXPECT_EQ((*world)->Overlaps(body, {0, 0, 0.35}).size(), 1u);
  // A body inside the pillar touches none of its faces.
  EXPECT_TRUE((*world)->Overlaps(body, {-2, -2, 1}).empty());
  EXPECT_TRUE((*world)->InsideSolid({-2, -2, 1}));
  EXPECT_FALSE((*world)->InsideSolid({0, 0, 1}));
  EXPECT_FALSE((*world)->InsideSolid({-2, -2, 3}));
  ASSERT_TRUE((*world)->AddBox({.center = {5, 5, 0.5}, .half_extents = {0.5, 0.5, 0.5}}).ok());
  EXPECT_TRUE((*world)->InsideSolid({5.1, 5, 0.5}));
  EXPECT_EQ((*world)->Overlaps(body, {5.6, 5, 0.5}).size(), 1u);
  (void)pillar;
}

// Storey slabs come from BIM as large polygons with holes, triangulated into slivers tens of metres long
// (these six are the sample building's second-storey slab around its corridors).
TEST(WorldTest, DiscSweptDownLandsOnEveryPointOfLongSliverTriangles) {
  WorldMesh mesh = testing::EmptyMesh();
  const Eigen::Vector3f corners[][3] = {{{0.3f, 10.6f, 0}, {0, 0, 0}, {50, 0, 0}},
                                        {{0.3f, 10.6f, 0}, {50, 0, 0}, {3.9f, 10.6f, 0}},
                                        {{3.9f, 10.6f, 0}, {50, 0, 0}, {3.9f, 14.7f, 0}},
                                        {{3.9f, 14.7f, 0}, {50, 0, 0}, {35, 15, 0}},
                                        {{35, 15, 0}, {50, 0, 0}, {35, 27, 0}},
                                        {{35, 27, 0}, {50, 0, 0}, {45.6f, 23.1f, 0}}};
  for (const auto& triangle : corners) {
    const int first = static_cast<int>(mesh.vertices.size());
    for (const Eigen::Vector3f& corner : triangle) mesh.vertices.push_back(corner);
    mesh.triangles.emplace_back(first, first + 1, first + 2);
    mesh.triangle_class.push_back(kFloor);
    mesh.triangle_instance.push_back(1);
  }
  mesh.instances.resize(1);
  auto world = World::Create(mesh);
  ASSERT_TRUE(world.ok()) << world.status();
  const Cylinder disc{0.28, 0.02};  // the quadruped's ground probe (sim/motion.cc)
  int probes = 0, misses = 0;
  for (double x = 1.0; x < 45; x += 0.37) {
    for (double y = 0.5; y < 10; y += 0.23) {
      ++probes;
      const auto hit = (*world)->SweepCylinder(disc, {x, y, 0.22}, {x, y, -0.18});
      if (!hit || std::abs(hit->fraction - 0.5) > 1e-3) {
        ++misses;
        continue;
      }
      EXPECT_GT(hit->normal.z(), 0.99);  // GJK normals of the rounded rim wander by a few degrees
      EXPECT_EQ(hit->class_id, kFloor);
      EXPECT_EQ(hit->instance_id, 1u);
      EXPECT_GE(hit->triangle, 0);
      EXPECT_LT(hit->triangle, 6);  // a triangle of the mesh, whatever Bullet was given
    }
  }
  EXPECT_EQ(misses, 0) << "of " << probes << " probes";
  // Rays report the mesh's own triangle: the one under the point.
  const auto ray = (*world)->CastRay({43.5, 16.7, 1}, {43.5, 16.7, -1});
  ASSERT_TRUE(ray.has_value());
  EXPECT_EQ(ray->triangle, 5);
}

TEST(WorldTest, FloorHeightsAreTheLargeHorizontalFloorSurfaces) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {-10, -10, 2.8f}, {10, 10, 3.0f}, kFloor);  // next storey
  AddBlock(&mesh, {0, 0, 0}, {1, 1, 1.5f}, kFloor);           // a 1 m2 landing
  auto world = World::Create(std::move(mesh));
  ASSERT_TRUE(world.ok());
  const std::vector<double> heights = (*world)->FloorHeights();
  ASSERT_EQ(heights.size(), 2u);
  EXPECT_NEAR(heights[0], 0, 1e-6);
  EXPECT_NEAR(heights[1], 3, 1e-6);
  EXPECT_EQ((*world)->FloorHeights(0.5).size(), 3u);
}

}  // namespace
}  // namespace sitenav::sim
