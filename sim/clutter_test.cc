#include "sim/clutter.h"

#include <chrono>
#include <cmath>
#include <iostream>
#include <set>

#include "Eigen/Geometry"
#include "gtest/gtest.h"
#include "sim/testing/scenes.h"

namespace sitenav::sim {
namespace {

struct Sample {
  testing::BuildingWorld building;
  std::unique_ptr<World> world;
};

const Sample& SampleBuilding() {
  static const Sample* sample = [] {
    auto* s = new Sample;
    auto building = testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
    EXPECT_TRUE(building.ok()) << building.status();
    s->building = *std::move(building);
    s->world = *World::Create(s->building.mesh);
    return s;
  }();
  return *sample;
}

ObjectPlacement Placement(std::string category, Pose pose, double scale = 1.0, bool soft = false, bool openable = false,
                          std::vector<std::string> contents = {}) {
  return {std::move(category), pose, scale, soft, openable, std::move(contents)};
}

uint32_t FirstId() { return static_cast<uint32_t>(SampleBuilding().building.mesh.instances.size() + 1); }

LayoutInput SampleInput() {
  const World& world = *SampleBuilding().world;
  return {AreasFromMesh(world.mesh()), DoorwaysFromMesh(world), {}};
}

ClutterConfig Config(uint64_t seed) {
  ClutterConfig config;
  config.enabled = true;
  config.layout_seed = seed;
  config.soft_obstacle_count = 3;
  config.rigid_lookalike_count = 3;
  config.openable_container_count = 2;
  return config;
}

// Points spread over a box: its corners, edge midpoints and centre, pulled in by `inset` metres.
std::vector<Eigen::Vector3d> PointsOf(const BoxSpec& b, double inset) {
  std::vector<Eigen::Vector3d> points;
  const Eigen::Vector3d h = (b.half_extents.array() - inset).max(0.0).matrix();
  for (int i = -1; i <= 1; ++i) {
    for (int j = -1; j <= 1; ++j) {
      for (int k = -1; k <= 1; ++k) {
        points.push_back(b.center + Eigen::AngleAxisd(b.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                        Eigen::Vector3d(i * h.x(), j * h.y(), k * h.z()));
      }
    }
  }
  return points;
}

bool Inside(const BoxSpec& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = Eigen::AngleAxisd(-b.yaw_rad, Eigen::Vector3d::UnitZ()) * (p - b.center);
  return (local.cwiseAbs() - b.half_extents).maxCoeff() < 0;
}

TEST(ObjectCatalogueTest, HasSeed001sCategoriesAndTheSoftAndOpenableOnes) {
  std::set<std::string> names;
  int seed_001 = 0;
  for (size_t i = 0; i < ObjectCatalogue().size(); ++i) {
    const ObjectCategory& c = ObjectCatalogue()[i];
    EXPECT_TRUE(names.insert(c.name).second) << c.name;
    EXPECT_EQ(c.class_id, kFirstObjectClassId + i);
    seed_001 += c.in_seed_001 ? 1 : 0;
    ASSERT_FALSE(c.boxes.empty()) << c.name;
    // The shape fills its default size: within it, and reaching its top.
    double top = 0;
    for (const BoxSpec& b : c.boxes) {
      for (const Eigen::Vector3d& p : PointsOf(b, 0)) {
        EXPECT_LE(std::abs(p.x()), 0.5 * c.size_m.x() + 1e-9) << c.name;
        EXPECT_LE(std::abs(p.y()), 0.5 * c.size_m.y() + 1e-9) << c.name;
        EXPECT_GE(p.z(), -1e-9) << c.name;
        top = std::max(top, p.z());
      }
    }
    EXPECT_NEAR(top, c.size_m.z(), 1e-9) << c.name;
  }
  EXPECT_EQ(seed_001, 26);
  for (const char* name : {"electrical box", "fire extinguisher", "toilet", "office table", "chair", "filing cabinet",
                           "ladder", "bricks pile", "rebar", "oil barrel", "concrete mixer", "handling cart"}) {
    ASSERT_NE(FindObjectCategory(name), nullptr) << name;
    EXPECT_TRUE(FindObjectCategory(name)->in_seed_001) << name;
  }
  EXPECT_EQ(FindObjectCategory("curtain")->role, ObjectRole::kSheet);
  EXPECT_EQ(FindObjectCategory("door panel")->role, ObjectRole::kDoorPanel);
  EXPECT_EQ(FindObjectCategory("cabinet")->role, ObjectRole::kContainer);
  EXPECT_EQ(FindObjectCategory("unicorn"), nullptr);
}

TEST(ClutterConfigTest, RefusesUnknownCategoriesAndBadNumbers) {
  ClutterConfig config = Config(1);
  EXPECT_TRUE(ValidateClutterConfig(config).ok());
  config.categories = {"ladder", "unicorn"};
  absl::Status status = ValidateClutterConfig(config);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("categories[1]"), std::string::npos) << status;
  EXPECT_NE(status.message().find("unicorn"), std::string::npos) << status;
  config = Config(1);
  config.density_per_m2 = 0;
  EXPECT_EQ(ValidateClutterConfig(config).code(), absl::StatusCode::kInvalidArgument);
  config = Config(1);
  config.rigid_lookalike_count = kMaxSpecialObjects + 1;
  EXPECT_EQ(ValidateClutterConfig(config).code(), absl::StatusCode::kInvalidArgument);
}

TEST(DoorwaysFromMeshTest, FindsTheBuildingsDoorsAndNoWindows) {
  const Sample& s = SampleBuilding();
  const std::vector<KeepClearDisc> discs = DoorwaysFromMesh(*s.world);
  auto near = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return (a.head<2>() - b.head<2>()).norm() < 0.5 && std::abs(a.z() - b.z()) < 0.3;
  };
  int doors = 0;
  for (const bim::Opening& door : s.building.model.doors) {
    ++doors;
    EXPECT_TRUE(std::any_of(discs.begin(), discs.end(), [&](const KeepClearDisc& d) { return near(d.center, door.position); }))
        << door.id.name << " at " << door.position.transpose();
  }
  EXPECT_EQ(doors, 55);
  for (const KeepClearDisc& d : discs) {
    EXPECT_TRUE(std::any_of(s.building.model.doors.begin(), s.building.model.doors.end(),
                            [&](const bim::Opening& door) { return near(d.center, door.position); }))
        << "not a door: " << d.center.transpose();
  }
}

TEST(GenerateLayoutTest, IsDeterministicPerSeedAndVariesWithIt) {
  const World& world = *SampleBuilding().world;
  const LayoutInput input = SampleInput();
  const auto start = std::chrono::steady_clock::now();
  const std::vector<PlacedObject> a = GenerateLayout(world, input, Config(1), FirstId());
  std::cout << "sample building: " << input.areas.size() << " floor areas, " << input.keep_clear.size()
            << " doorways; layout of " << a.size() << " objects in "
            << std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() << " ms\n";
  const std::vector<PlacedObject> b = GenerateLayout(world, input, Config(1), FirstId());
  const std::vector<PlacedObject> other = GenerateLayout(world, input, Config(2), FirstId());
  ASSERT_GT(a.size(), 20u);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].category, b[i].category);
    EXPECT_EQ(a[i].pose.position, b[i].pose.position);
    EXPECT_EQ(a[i].pose.yaw_rad, b[i].pose.yaw_rad);
  }
  // Scene B: the same areas, other places.
  int moved = 0;
  for (size_t i = 0; i < std::min(a.size(), other.size()); ++i) moved += a[i].pose.position != other[i].pose.position;
  EXPECT_GT(moved, static_cast<int>(a.size()) / 2);
}

TEST(GenerateLayoutTest, PlacesOnFreeFloorOffWallsObjectsAndDoorways) {
  const World& world = *SampleBuilding().world;
  const LayoutInput input = SampleInput();
  const std::vector<PlacedObject> objects = GenerateLayout(world, input, Config(3), FirstId());
  ASSERT_GT(objects.size(), 20u);
  int soft = 0, lookalikes = 0, containers = 0, contents = 0;
  std::set<std::string> categories;
  for (size_t i = 0; i < objects.size(); ++i) {
    const PlacedObject& o = objects[i];
    EXPECT_EQ(o.instance_id, FirstId() + i) << "consecutive ids";
    categories.insert(o.category);
    const ObjectCategory& c = *FindObjectCategory(o.category);
    if (c.role == ObjectRole::kSheet) (o.soft ? soft : lookalikes)++;
    if (c.role == ObjectRole::kContainer && o.openable) {
      ++containers;
      ASSERT_EQ(o.contents.size(), 1u);
      const PlacedObject& item = objects[o.contents[0] - FirstId()];
      EXPECT_EQ(item.container_id, o.instance_id);
    }
    if (o.container_id != 0) {
      ++contents;
      continue;  // inside its container, off the floor
    }
    // On the floor: the floor under the base is at the base's height.
    std::optional<WorldHit> floor = world.CastRay(o.pose.position + Eigen::Vector3d(0, 0, 0.3),
                                                  o.pose.position - Eigen::Vector3d(0, 0, 0.5));
    ASSERT_TRUE(floor.has_value()) << o.category;
    EXPECT_NEAR(floor->point.z(), o.pose.position.z(), 0.02) << o.category;
    for (const BoxSpec& b : o.boxes) {
      // Touches no wall: no point of the box inside a solid, no mesh surface across its edges.
      for (const Eigen::Vector3d& p : PointsOf(b, 0.005)) {
        EXPECT_FALSE(world.InsideSolid(p, 5.0)) << o.category << " at " << p.transpose();
      }
      const std::vector<Eigen::Vector3d> corners = PointsOf(b, 0.005);
      for (size_t p = 0; p < corners.size(); ++p) {
        for (size_t q = p + 1; q < corners.size(); ++q) {
          std::optional<WorldHit> hit = world.CastRay(corners[p], corners[q]);
          EXPECT_FALSE(hit.has_value()) << o.category << " crosses instance " << (hit ? hit->instance_id : 0);
        }
      }
      // Off the other objects.
      for (const PlacedObject& other : objects) {
        if (other.instance_id == o.instance_id || other.container_id == o.instance_id) continue;
        for (const BoxSpec& ob : other.boxes) {
          for (const Eigen::Vector3d& p : PointsOf(b, 0.005)) {
            EXPECT_FALSE(Inside(ob, p)) << o.category << " in " << other.category;
          }
        }
      }
      // Off the doorways.
      for (const KeepClearDisc& d : input.keep_clear) {
        for (const Eigen::Vector3d& p : PointsOf(b, 0)) {
          if (std::abs(p.z() - d.center.z()) < 1.0) {
            EXPECT_GE((p - d.center).head<2>().norm(), d.radius_m - 1e-6) << o.category << " in a doorway";
          }
        }
      }
    }
  }
  EXPECT_EQ(soft, 3);
  EXPECT_EQ(lookalikes, 3);
  EXPECT_EQ(containers, 2);
  EXPECT_EQ(contents, 2);
  EXPECT_GT(categories.size(), 12u) << "kind 'other' areas take all categories";
}

TEST(GenerateLayoutTest, AreaKindsChooseTheCategories) {
  const World& world = *SampleBuilding().world;
  // The ground floor's toilets (space 112: x 12..20, y 0..6) as a restroom.
  LayoutInput input;
  input.areas = {{"112", AreaKind::kRestroom, {{12, 0}, {20, 0}, {20, 6}, {12, 6}}, 0.0}};
  ClutterConfig config = Config(5);
  config.soft_obstacle_count = config.rigid_lookalike_count = config.openable_container_count = 0;
  config.density_per_m2 = 0.2;
  const std::vector<PlacedObject> objects = GenerateLayout(world, input, config, FirstId());
  ASSERT_GT(objects.size(), 3u);
  for (const PlacedObject& o : objects) {
    EXPECT_TRUE(o.category == "toilet" || o.category == "sink") << o.category;
    EXPECT_EQ(o.area, "112");
    EXPECT_EQ(o.storey, 0);
  }
  // An explicit object already there keeps the generated ones away.
  auto placed = PlaceObjects(world, {Placement("bricks pile", {{16, 3, 0}, 0}, 3.0)}, FirstId());
  ASSERT_TRUE(placed.ok()) << placed.status();
  input.existing = *placed;
  for (const PlacedObject& o : GenerateLayout(world, input, config, FirstId() + 1)) {
    for (const BoxSpec& b : o.boxes) {
      for (const Eigen::Vector3d& p : PointsOf(b, 0)) EXPECT_FALSE(Inside((*placed)[0].boxes[0], p)) << o.category;
    }
  }
}

TEST(PlaceObjectsTest, PlacesContentsAndRefusesWhatCannotBe) {
  const World& world = *SampleBuilding().world;
  const ObjectPlacement cabinet = Placement("cabinet", {{6, 7.5, 0}, 0.3}, 1.0, false, true, {"fire extinguisher"});
  auto placed = PlaceObjects(world, {cabinet}, FirstId());
  ASSERT_TRUE(placed.ok()) << placed.status();
  ASSERT_EQ(placed->size(), 2u);
  const PlacedObject& box = (*placed)[0];
  const PlacedObject& item = (*placed)[1];
  EXPECT_TRUE(box.openable);
  EXPECT_EQ(box.contents, std::vector<uint32_t>{item.instance_id});
  EXPECT_EQ(item.container_id, box.instance_id);
  EXPECT_EQ(item.category, "fire extinguisher");
  EXPECT_EQ(box.storey, 0);
  // The item is inside the carcass: within the cabinet's outline, above its bottom.
  const BoxSpec outline{box.pose.position + Eigen::Vector3d(0, 0, 0.9), {0.4, 0.225, 0.9}, box.pose.yaw_rad};
  for (const BoxSpec& b : item.boxes) {
    for (const Eigen::Vector3d& p : PointsOf(b, 0)) EXPECT_TRUE(Inside(outline, p)) << p.transpose();
  }

  auto refused = [&](ObjectPlacement p, const char* field) {
    absl::StatusOr<std::vector<PlacedObject>> r = PlaceObjects(world, {cabinet, p}, FirstId());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(field), std::string::npos) << r.status();
  };
  refused(Placement("unicorn", {}), "placements[1].category");
  refused(Placement("chair", {}, 1.0, /*soft=*/true), "placements[1].soft");
  refused(Placement("chair", {}, 1.0, false, /*openable=*/true), "placements[1].openable");
  refused(Placement("chair", {}, 1.0, false, false, {"ladder"}), "placements[1].contents");
  refused(Placement("cabinet", {}, 1.0, false, true, {"unicorn"}), "placements[1].contents[0]");
  refused(Placement("chair", {{std::nan(""), 0, 0}, 0}), "placements[1].pose");
  refused(Placement("chair", {}, 0.0), "placements[1].scale");
}

TEST(OpenedBoxesTest, DoorLeafSwingsAboutItsHingeAwayFromTheOpener) {
  const World& world = *SampleBuilding().world;
  // A leaf across x = 0..0.88 at y = 0 (yaw 0, base at its middle), hinge at x = 0.
  auto placed = PlaceObjects(world, {Placement("door panel", {{0.44, 0, 0}, 0}, 1.0, false, true)}, FirstId());
  ASSERT_TRUE(placed.ok());
  const PlacedObject& door = (*placed)[0];
  for (double side : {1.0, -1.0}) {
    const std::vector<BoxSpec> open = OpenedBoxes(door, {0.44, side});
    ASSERT_EQ(open.size(), 1u);
    // Now along y from the hinge, on the far side of the opener.
    EXPECT_NEAR(open[0].center.x(), 0.0, 1e-9);
    EXPECT_NEAR(open[0].center.y(), -side * 0.44, 1e-9);
    EXPECT_NEAR(std::abs(std::sin(open[0].yaw_rad)), 1.0, 1e-9);
    EXPECT_EQ(open[0].half_extents, door.boxes[0].half_extents);
  }
  // What does not open stays as it is.
  auto chair = PlaceObjects(world, {Placement("chair", {{6, 7.5, 0}, 0})}, FirstId());
  EXPECT_EQ(OpenedBoxes((*chair)[0], {6, 6}).size(), (*chair)[0].boxes.size());
  EXPECT_EQ(OpenedBoxes((*chair)[0], {6, 6})[0].center, (*chair)[0].boxes[0].center);

  // OPEN's reach: in front within the reach, not behind, not beyond.
  std::vector<bool> open = {false};
  EXPECT_EQ(OpenableInReach(*placed, open, {{0.44, -0.6, 0}, M_PI / 2}, 1.0), 0);
  EXPECT_EQ(OpenableInReach(*placed, open, {{0.44, -0.6, 0}, -M_PI / 2}, 1.0), -1) << "behind the robot";
  EXPECT_EQ(OpenableInReach(*placed, open, {{0.44, -1.5, 0}, M_PI / 2}, 1.0), -1) << "out of reach";
  EXPECT_EQ(OpenableInReach(*placed, open, {{0.44, -0.6, 3.6}, M_PI / 2}, 1.0), -1) << "another storey";
  open[0] = true;
  EXPECT_EQ(OpenableInReach(*placed, open, {{0.44, -0.6, 0}, M_PI / 2}, 1.0), -1) << "already open";
}

}  // namespace
}  // namespace sitenav::sim
