#include "sim/renderer.h"

#include <cmath>
#include <memory>

#include "gtest/gtest.h"
#include "services/bim_ingest/world_mesh.h"
#include "sim/testing/scenes.h"

namespace sitenav::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;
using testing::AppendBox;
using testing::BuildingWorld;
using testing::CorridorViews;
using testing::LoadBuildingWorld;

constexpr double kPi = 3.14159265358979323846;

// A camera looking along world +X from `position` (yaw about Z, pitch down), 64 x 48 px, 90 degrees.
PinholeCamera Camera(const Vector3d& position, double yaw = 0, double pitch_down = 0, int w = 64, int h = 48) {
  PinholeCamera camera;
  camera.width_px = w;
  camera.height_px = h;
  camera.hfov_rad = kPi / 2;
  camera.world_from_camera = CameraPose(position.head<2>(), position.z(), yaw, Vector3d::Zero(), 0, pitch_down);
  return camera;
}

// The unnormalised camera ray (z = 1) of pixel (u, v)'s centre.
Vector3d PixelRay(const PinholeCamera& camera, int u, int v) {
  const double f = camera.focal_px();
  return {(u + 0.5 - 0.5 * camera.width_px) / f, (v + 0.5 - 0.5 * camera.height_px) / f, 1.0};
}

// A quad in the plane x = `x` spanning y, z in [-half, half], as two triangles of one class and instance.
void AppendWallAtX(float x, float half, uint16_t class_id, uint32_t instance_id, WorldMesh* mesh) {
  AppendBox(Vector3f(x, -half, -half), Vector3f(x, half, half), class_id, instance_id, mesh);  // a flat box
}

RenderTargets Render(const WorldMesh& mesh, const PinholeCamera& camera, int threads = 1) {
  RasterizerOptions options;
  options.threads = threads;
  CpuRasterizer renderer(mesh, options);
  RenderTargets out;
  renderer.Render(camera, &out);
  return out;
}

size_t Index(const RenderTargets& t, int u, int v) { return static_cast<size_t>(v) * t.width_px + u; }

const BuildingWorld& SampleBuilding() {
  static const BuildingWorld* world = [] {
    auto loaded = LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
    EXPECT_TRUE(loaded.ok()) << loaded.status();
    return new BuildingWorld(loaded.ok() ? std::move(*loaded) : BuildingWorld{});
  }();
  return *world;
}

TEST(RendererTest, DepthOfAWallIsTheAnalyticZDepth) {
  WorldMesh mesh;
  AppendWallAtX(5.0f, 50.0f, 2, 1, &mesh);
  for (const double yaw : {0.0, 0.5, -0.3}) {
    SCOPED_TRACE(yaw);
    const PinholeCamera camera = Camera(Vector3d(0, 0, 0), yaw);
    const RenderTargets out = Render(mesh, camera);
    ASSERT_EQ(out.depth_m.size(), 64u * 48u);
    for (const auto& [u, v] : {std::pair{32, 24}, {31, 23}, {0, 0}, {63, 47}, {5, 40}, {60, 3}}) {
      const Vector3d ray = PixelRay(camera, u, v);
      const Vector3d world_dir = camera.world_from_camera.linear() * ray;
      const double z_depth = 5.0 / world_dir.x();  // ray has z = 1: its parameter is the z-depth
      EXPECT_NEAR(out.depth_m[Index(out, u, v)], z_depth, 0.01) << u << "," << v;
      if (yaw == 0.0 && u == 0) {
        EXPECT_GT(5.0 * ray.norm() - z_depth, 0.5);  // the corner's ray length is not what is reported
      }
    }
  }
}

TEST(RendererTest, ClosedRoomIsWatertightAndMeasured) {
  WorldMesh mesh;
  AppendBox(Vector3f(-2, -1.5, 0), Vector3f(3, 1.5, 2.5), 2, 1, &mesh);  // seen from inside
  const RenderTargets ahead = Render(mesh, Camera(Vector3d(0, 0, 1.2)));
  // 48 rows: the centre rows straddle the horizon; the wall at x = 3 is 3 m away.
  EXPECT_NEAR(ahead.depth_m[Index(ahead, 32, 24)], 3.0, 0.01);
  for (size_t i = 0; i < ahead.depth_m.size(); ++i) {
    ASSERT_GT(ahead.depth_m[i], 0.0f) << "pixel " << i << " sees through a shared edge";
  }
  const RenderTargets down = Render(mesh, Camera(Vector3d(0, 0, 1.2), 0, kPi / 2));
  EXPECT_NEAR(down.depth_m[Index(down, 32, 24)], 1.2, 0.01);
  const RenderTargets up = Render(mesh, Camera(Vector3d(0, 0, 1.2), 0, -kPi / 2));
  EXPECT_NEAR(up.depth_m[Index(up, 32, 24)], 1.3, 0.01);
}

TEST(RendererTest, ClassAndInstanceIdsAreThoseOfTheObjectInView) {
  WorldMesh mesh;
  AppendWallAtX(5.0f, 50.0f, 2, 1, &mesh);
  AppendBox(Vector3f(2, -0.25, -0.25), Vector3f(2.5, 0.25, 0.25), 7, 3, &mesh);
  const RenderTargets out = Render(mesh, Camera(Vector3d(0, 0, 0)));
  const size_t centre = Index(out, 32, 24);
  EXPECT_EQ(out.class_id[centre], 7);
  EXPECT_EQ(out.instance_id[centre], 3u);
  EXPECT_NEAR(out.depth_m[centre], 2.0, 0.01);
  // The box spans |u - 32| < 0.25 / 2 * 32 = 4 px; beyond it the wall.
  const size_t beside = Index(out, 40, 24);
  EXPECT_EQ(out.class_id[beside], 2);
  EXPECT_EQ(out.instance_id[beside], 1u);
  EXPECT_NEAR(out.depth_m[beside], 5.0, 0.01);
  // Colour follows the class.
  EXPECT_NE(std::vector<uint8_t>(out.rgb.begin() + 3 * centre, out.rgb.begin() + 3 * centre + 3),
            std::vector<uint8_t>(out.rgb.begin() + 3 * beside, out.rgb.begin() + 3 * beside + 3));
}

TEST(RendererTest, DepthRangeBlanksDepthButKeepsLabels) {
  WorldMesh mesh;
  AppendWallAtX(5.0f, 50.0f, 2, 1, &mesh);
  AppendBox(Vector3f(2, -0.25, -0.25), Vector3f(2.5, 0.25, 0.25), 7, 3, &mesh);
  PinholeCamera camera = Camera(Vector3d(0, 0, 0));
  camera.min_depth_m = 3.0;
  RenderTargets out = Render(mesh, camera);
  EXPECT_EQ(out.depth_m[Index(out, 32, 24)], 0.0f);  // box at 2 m: too near
  EXPECT_EQ(out.class_id[Index(out, 32, 24)], 7);
  EXPECT_NEAR(out.depth_m[Index(out, 40, 24)], 5.0, 0.01);
  camera.min_depth_m = 0;
  camera.max_depth_m = 4.0;
  out = Render(mesh, camera);
  EXPECT_NEAR(out.depth_m[Index(out, 32, 24)], 2.0, 0.01);
  EXPECT_EQ(out.depth_m[Index(out, 40, 24)], 0.0f);  // wall at 5 m: too far
  EXPECT_EQ(out.class_id[Index(out, 40, 24)], 2);
}

TEST(RendererTest, TrianglesCrossingTheCameraPlaneAreClipped) {
  // A floor 1 m below the camera reaching 50 m behind it, and one triangle with a corner behind the
  // camera and two in front.
  WorldMesh mesh;
  AppendBox(Vector3f(-50, -50, -1), Vector3f(50, 50, -1), 1, 1, &mesh);
  mesh.vertices.insert(mesh.vertices.end(), {Vector3f(-3, 0, 0.5), Vector3f(4, -1, 0.2), Vector3f(4, 1, 0.8)});
  const int base = static_cast<int>(mesh.vertices.size()) - 3;
  mesh.triangles.emplace_back(base, base + 1, base + 2);
  mesh.triangle_class.push_back(9);
  mesh.triangle_instance.push_back(2);
  const PinholeCamera camera = Camera(Vector3d(0, 0, 0));
  const RenderTargets out = Render(mesh, camera);
  for (int v = 0; v < 48; ++v) {
    for (int u = 0; u < 64; u += 3) {
      const size_t i = Index(out, u, v);
      const Vector3d ray = PixelRay(camera, u, v);
      if (out.class_id[i] == 9) continue;  // the crossing triangle, checked below
      if (v < 24) {
        EXPECT_EQ(out.class_id[i], 0) << u << "," << v;  // sky above the horizon: no garbage
        EXPECT_EQ(out.depth_m[i], 0.0f);
      } else if (1.0 / ray.y() < 45) {  // on the floor, not beyond its far edge
        EXPECT_EQ(out.class_id[i], 1) << u << "," << v;
        EXPECT_NEAR(out.depth_m[i], 1.0 / ray.y(), 0.01) << u << "," << v;
      }
    }
  }
  // The crossing triangle covers the centre column above the horizon, where the floor is not.
  int crossing = 0;
  for (int v = 0; v < 24; ++v) crossing += out.class_id[Index(out, 32, v)] == 9;
  EXPECT_GT(crossing, 2);
  EXPECT_EQ(out.instance_id[Index(out, 32, 10)], 2u);
}

TEST(RendererTest, RendersAreDeterministicForAnyThreadCount) {
  const BuildingWorld& world = SampleBuilding();
  const std::vector<Eigen::Isometry3d> views = CorridorViews(world, 3, 1.0);
  ASSERT_FALSE(views.empty());
  RasterizerOptions one, two, three;
  two.threads = 2;
  three.threads = 3;
  CpuRasterizer r1(world.mesh, one), r2(world.mesh, two), r3(world.mesh, three);
  for (const Eigen::Isometry3d& pose : views) {
    PinholeCamera camera;
    camera.width_px = 320;
    camera.height_px = 240;
    camera.world_from_camera = pose;
    RenderTargets a, b, c, d;
    r1.Render(camera, &a);
    r1.Render(camera, &b);
    r2.Render(camera, &c);
    r3.Render(camera, &d);
    for (const RenderTargets* other : {&b, &c, &d}) {
      EXPECT_EQ(a.rgb, other->rgb);
      EXPECT_EQ(a.depth_m, other->depth_m);  // bitwise for floats without NaN
      EXPECT_EQ(a.class_id, other->class_id);
      EXPECT_EQ(a.instance_id, other->instance_id);
    }
  }
}

TEST(RendererTest, SampleBuildingCorridorLooksLikeACorridor) {
  const BuildingWorld& world = SampleBuilding();
  const std::vector<Eigen::Isometry3d> views = CorridorViews(world, 1, 1.0);
  ASSERT_EQ(views.size(), 1u);
  PinholeCamera camera;
  camera.world_from_camera = views[0];
  const RenderTargets out = Render(world.mesh, camera);
  const auto [lo, hi] = world.mesh.Bounds();
  const float diagonal = (hi - lo).norm();
  size_t floor_low = 0, floor_high = 0, wall = 0, slab_high = 0, empty = 0;
  const size_t half = out.depth_m.size() / 2;
  for (size_t i = 0; i < out.depth_m.size(); ++i) {
    const uint16_t c = out.class_id[i];
    floor_low += c == bim::kMeshClassFloor && i >= half;
    floor_high += c == bim::kMeshClassFloor && i < half;
    wall += c == bim::kMeshClassWall;
    slab_high += c == bim::kMeshClassSlab && i < half;
    empty += c == 0;
    ASSERT_LE(out.depth_m[i], diagonal);
  }
  EXPECT_GT(floor_low, half / 5);   // the floor fills much of the lower half ...
  EXPECT_EQ(floor_high, 0u);        // ... and none of the upper (horizontal camera, 1 m high)
  EXPECT_GT(wall, half / 10);       // walls on both sides
  EXPECT_GT(slab_high, half / 10);  // the slab above as ceiling
  EXPECT_LT(empty, half / 50);      // indoors: almost nothing without a surface
  // The corridor runs ahead: the centre sees something several metres away.
  EXPECT_GT(out.depth_m[out.depth_m.size() / 2 + camera.width_px / 2], 4.0f);
}

TEST(RendererTest, CameraPoseFollowsBodyAndMount) {
  const Eigen::Isometry3d pose = CameraPose(Vector2d(1, 2), 0.5, kPi / 2, Vector3d(0.3, 0, 0.5), 0, 0);
  EXPECT_TRUE(pose.translation().isApprox(Vector3d(1, 2.3, 1.0), 1e-12));
  EXPECT_TRUE((pose.linear() * Vector3d::UnitZ()).isApprox(Vector3d::UnitY(), 1e-12));   // looks along body x
  EXPECT_TRUE((pose.linear() * Vector3d::UnitX()).isApprox(Vector3d::UnitX(), 1e-12));   // image right: body -y
  EXPECT_TRUE((pose.linear() * Vector3d::UnitY()).isApprox(-Vector3d::UnitZ(), 1e-12));  // image down
  const Eigen::Isometry3d left = CameraPose(Vector2d(0, 0), 0, 0, Vector3d::Zero(), kPi / 2, 0.3);
  const Vector3d axis = left.linear() * Vector3d::UnitZ();
  EXPECT_NEAR(axis.y(), std::cos(0.3), 1e-12);  // mount yaw turns to the left ...
  EXPECT_NEAR(axis.z(), -std::sin(0.3), 1e-12);  // ... and pitch tips down
}

TEST(RendererTest, CameraPitchedDownSeesTheFloorAtTheExpectedDistance) {
  WorldMesh mesh;
  AppendBox(Vector3f(-50, -50, 0), Vector3f(50, 50, 0), 1, 1, &mesh);
  const double pitch = 36 * kPi / 180;
  const PinholeCamera camera = Camera(Vector3d(0, 0, 1.0), 0.7, pitch);
  const RenderTargets out = Render(mesh, camera);
  // The optical axis meets the floor at 1 / sin(36 deg) = 1.701 m (on the axis, z-depth = range). The
  // image centre lies between pixels: average the four around it.
  const double centre = (out.depth_m[Index(out, 31, 23)] + out.depth_m[Index(out, 32, 23)] +
                         out.depth_m[Index(out, 31, 24)] + out.depth_m[Index(out, 32, 24)]) / 4;
  EXPECT_NEAR(centre, 1.0 / std::sin(pitch), 0.01);
  // Rows below the centre see nearer floor.
  EXPECT_LT(out.depth_m[Index(out, 32, 40)], out.depth_m[Index(out, 32, 10)]);
}

TEST(RendererTest, TextureModulatesBrightnessSubtly) {
  WorldMesh mesh;
  AppendWallAtX(3.0f, 50.0f, 2, 1, &mesh);
  const PinholeCamera camera = Camera(Vector3d(0, 0, 0), 0, 0, 128, 96);
  RasterizerOptions flat_options;
  flat_options.surface_texture = false;
  RenderTargets flat, textured;
  CpuRasterizer(mesh, flat_options).Render(camera, &flat);
  CpuRasterizer(mesh).Render(camera, &textured);
  int differing = 0;
  for (size_t i = 0; i < flat.rgb.size(); ++i) {
    ASSERT_EQ(flat.rgb[i], flat.rgb[i % 3]) << "a flat face is one colour";
    ASSERT_NEAR(textured.rgb[i], flat.rgb[i], 0.1 * flat.rgb[i] + 1);
    differing += textured.rgb[i] != flat.rgb[i];
  }
  EXPECT_GT(differing, static_cast<int>(flat.rgb.size() / 4));
}

TEST(RendererTest, InvalidCameraGivesEmptyImages) {
  WorldMesh mesh;
  AppendWallAtX(5.0f, 50.0f, 2, 1, &mesh);
  PinholeCamera camera = Camera(Vector3d(0, 0, 0));
  camera.hfov_rad = 0;
  const RenderTargets out = Render(mesh, camera);
  EXPECT_EQ(out.width_px, 0);
  EXPECT_TRUE(out.rgb.empty());
  EXPECT_TRUE(out.depth_m.empty());
}

}  // namespace
}  // namespace sitenav::sim
