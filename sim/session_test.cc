#include "sim/session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <random>
#include <thread>
#include <tuple>

#include "common/file.h"
#include "gtest/gtest.h"
#include "services/bim_ingest/ingest.h"
#include "sim/clutter.h"
#include "sim/testing/scenes.h"

namespace sitenav::sim {
namespace {

std::shared_ptr<const LoadedWorld> SampleWorld() {
  static const std::shared_ptr<const LoadedWorld> world = [] {
    v1::IngestOptions options;
    options.set_skip_floor_plans(true);
    auto building = bim::IngestIfc(*ReadFile(SITENAV_SAMPLE_BUILDING), "sample_building.ifc", options);
    EXPECT_TRUE(building.ok()) << building.status();
    auto loaded = std::make_shared<LoadedWorld>();
    loaded->world_id = building->world_mesh.sha256_hex();
    loaded->building_id = building->building.building_id();
    loaded->mesh = *DecodeGlb(building->world_glb);
    loaded->spaces = SpacesFromBuilding(building->building);
    return std::shared_ptr<const LoadedWorld>(loaded);
  }();
  return world;
}

NavmeshCache& Navmeshes() {
  static NavmeshCache* cache = new NavmeshCache;
  return *cache;
}

std::unique_ptr<SimSession> MustCreate(const std::string& id, const std::string& profile = "quadruped",
                                       double noise = 0.0, uint64_t seed = 7) {
  SessionConfig config;
  config.session_id = id;
  config.world = SampleWorld();
  config.profile = *FindRobotProfile(profile);
  config.seed = seed;
  config.odometry_position_noise_m = noise;
  config.odometry_yaw_noise_rad = noise;
  config.video_buffer_frames = 3;
  auto session = SimSession::Create(std::move(config), &Navmeshes());
  EXPECT_TRUE(session.ok()) << session.status();
  return session.ok() ? *std::move(session) : nullptr;
}

// A corridor pose of the sample building: the ground-floor corridor runs along y = 7.5 (ARCHITECTURE of
// tools/gen_sample_building.py), facing east.
PlaceRequest Corridor() {
  PlaceRequest request;
  request.pose = Pose{{6.0, 7.5, 0.0}, 0.0};
  return request;
}

// Following the navmesh's path through a door (the privileged expert's way, with discrete turns) never
// leaves the robot stuck: where the navmesh leads, the body goes. The doors are where benchmark episodes
// got stuck: D203 (x 8, second storey) and D306 (x 20, third storey), entered diagonally both ways.
TEST(SimSessionTest, NavmeshPathsThroughDoorsAreWalkable) {
  struct Door {
    Eigen::Vector3d centre;
    Eigen::Vector2d normal;
  };
  const Door doors[] = {{{8, 9, 3.6}, {0, -1}}, {{20, 9, 7.2}, {0, 1}}};
  for (const char* profile : {"quadruped", "land_air"}) {
    auto session = MustCreate(std::string("door-") + profile, profile);
    ASSERT_TRUE(session);
    for (const Door& door : doors) {
      for (double side : {1.0, -1.0}) {
        const Eigen::Vector2d n = side * door.normal, along(-n.y(), n.x());
        const Eigen::Vector2d from = door.centre.head<2>() - 1.5 * n + 0.6 * along;
        const Eigen::Vector2d to = door.centre.head<2>() + 1.5 * n - 0.6 * along;
        SCOPED_TRACE(::testing::Message() << profile << " from " << from.transpose() << " to " << to.transpose());
        const double z = door.centre.z();
        auto path = session->navmesh().ShortestPath({from.x(), from.y(), z}, {to.x(), to.y(), z});
        ASSERT_TRUE(path.ok() && path->reachable());
        PlaceRequest start;
        start.pose = Pose{path->points.front(), std::atan2(n.y(), n.x())};
        start.snap_to_navmesh = true;
        auto placed = session->Place(start);
        ASSERT_TRUE(placed.ok()) << placed.status();
        const double half_turn = 0.5 * FindRobotProfile(profile)->action_space.turn_angle_rad;
        size_t next = 1;
        Pose pose = placed->robot.pose;
        for (int i = 0; i < 120 && next < path->points.size(); ++i) {
          const Eigen::Vector2d to_corner = path->points[next].head<2>() - pose.position.head<2>();
          if (to_corner.norm() < 0.2) {
            ++next;
            continue;
          }
          const double error = std::remainder(std::atan2(to_corner.y(), to_corner.x()) - pose.yaw_rad, 2 * M_PI);
          const Action action =
              std::abs(error) > half_turn ? (error > 0 ? Action::kTurnLeft : Action::kTurnRight) : Action::kMoveForward;
          auto step = session->Step({action}, {});
          ASSERT_TRUE(step.ok()) << step.status();
          if (action == Action::kMoveForward) {
            ASSERT_GT(step->results[0].moved_m, 0.01) << "stuck at " << pose.position.transpose();
          }
          pose = step->state.robot.pose;
        }
        EXPECT_EQ(next, path->points.size()) << "ended at " << pose.position.transpose();
        EXPECT_NEAR(pose.position.z(), z, 0.02);
      }
    }
  }
}

// The navmesh keeps every robot's whole body clear: a path it gives is one the body fits through.
TEST(NavmeshConfigForTest, TheNavmeshAgentIsNoSmallerThanTheBodyAndClimbsNoHigher) {
  for (const RobotProfile& profile : RobotProfiles()) {
    SCOPED_TRACE(profile.name);
    const NavmeshConfig config = NavmeshConfigFor(profile);
    EXPECT_GE(config.agent_radius_m, profile.body_radius_m);  // the body is a cylinder: half-width = radius
    EXPECT_GE(config.agent_height_m, profile.body_height_m);
    EXPECT_LE(config.max_climb_m, profile.max_step_height_m);
    if (profile.max_slope_rad > 0) {
      EXPECT_LE(config.max_slope_rad, profile.max_slope_rad);
    }
  }
}

TEST(SimSessionTest, PlacesStepsAndRendersDeterministically) {
  auto a = MustCreate("a");
  auto b = MustCreate("b");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(&a->navmesh(), &b->navmesh()) << "sessions on one world and body share a navmesh";
  StepOptions options;
  EXPECT_EQ(a->Step({Action::kMoveForward}, options).status().code(), absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(a->Place(Corridor()).ok());
  ASSERT_TRUE(b->Place(Corridor()).ok());
  const std::vector<Action> actions = {Action::kMoveForward, Action::kMoveForward, Action::kTurnLeft,
                                       Action::kMoveForward, Action::kTurnRight, Action::kMoveForward};
  auto sa = a->Step(actions, options);
  auto sb = b->Step(actions, options);
  ASSERT_TRUE(sa.ok() && sb.ok());
  ASSERT_EQ(sa->results.size(), actions.size());
  EXPECT_EQ(sa->state.robot.step_count, actions.size());
  EXPECT_EQ(sa->state.robot.pose.position, sb->state.robot.pose.position);
  EXPECT_EQ(sa->state.robot.pose.yaw_rad, sb->state.robot.pose.yaw_rad);
  EXPECT_GT(sa->state.robot.distance_m, 1.0);
  EXPECT_EQ(sa->state.storey, 0);
  // Exact odometry without noise.
  EXPECT_LT((sa->state.odometry.position - sa->state.robot.pose.position).norm(), 1e-9);

  auto ra = a->Render({}, std::nullopt);
  auto rb = b->Render({}, std::nullopt);
  ASSERT_TRUE(ra.ok() && rb.ok()) << ra.status();
  ASSERT_EQ(ra->size(), FindRobotProfile("quadruped")->cameras.size());
  const RenderTargets& front = (*ra)[0].images;
  EXPECT_EQ(front.width_px, 1280);
  EXPECT_EQ(front.height_px, 720);
  EXPECT_EQ(front.rgb, (*rb)[0].images.rgb);
  EXPECT_EQ(front.depth_m, (*rb)[0].images.depth_m);
  int seen = 0;
  for (float d : front.depth_m) seen += d > 0 ? 1 : 0;
  EXPECT_GT(seen, front.width_px * front.height_px / 2) << "a corridor fills the view";
  EXPECT_FALSE(VisibleInstances(front).empty());
  EXPECT_EQ(a->Render({"no such camera"}, std::nullopt).status().code(), absl::StatusCode::kNotFound);

  // Step counts guard against a repeated request.
  options.expected_step_count = 3;
  EXPECT_EQ(a->Step({Action::kMoveForward}, options).status().code(), absl::StatusCode::kFailedPrecondition);
  options.expected_step_count = static_cast<uint32_t>(actions.size());
  EXPECT_TRUE(a->Step({Action::kMoveForward}, options).ok());
  // STOP ends motion until the next placement.
  auto stopped = a->Step({Action::kStop, Action::kMoveForward}, {});
  ASSERT_TRUE(stopped.ok());
  EXPECT_TRUE(stopped->results[0].executed);
  EXPECT_FALSE(stopped->results[1].executed);
  EXPECT_FALSE(stopped->results[1].refusal_reason.empty());
  ASSERT_TRUE(a->Place(Corridor()).ok());
  EXPECT_TRUE(a->Step({Action::kMoveForward}, {})->results[0].executed);
}

TEST(SimSessionTest, BadPlacementsAreRefused) {
  auto session = MustCreate("bad");
  ASSERT_TRUE(session);
  PlaceRequest nan;
  nan.pose = Pose{{std::nan(""), 7.5, 0}, 0};
  EXPECT_EQ(session->Place(nan).status().code(), absl::StatusCode::kInvalidArgument);
  PlaceRequest in_wall;  // the south exterior wall: y in [0, 0.3]
  in_wall.pose = Pose{{6.0, 0.15, 0}, 0};
  EXPECT_EQ(session->Place(in_wall).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(session->Place(PlaceRequest()).status().code(), absl::StatusCode::kInvalidArgument);
  // Seeded random placements are navigable and repeatable.
  PlaceRequest random;
  random.random_seed = 42;
  auto first = session->Place(random);
  ASSERT_TRUE(first.ok()) << first.status();
  auto second = session->Place(random);
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(first->robot.pose.position, second->robot.pose.position);
  random.random_seed = 43;
  EXPECT_NE(session->Place(random)->robot.pose.position, first->robot.pose.position);
}

TEST(SimSessionTest, OdometryNoiseIsSeededAndVideoIsBounded) {
  auto noisy = MustCreate("noisy", "quadruped", 0.05, 1);
  auto twin = MustCreate("twin", "quadruped", 0.05, 1);
  auto other = MustCreate("other", "quadruped", 0.05, 2);
  ASSERT_TRUE(noisy && twin && other);
  for (SimSession* s : {noisy.get(), twin.get(), other.get()}) ASSERT_TRUE(s->Place(Corridor()).ok());
  const std::vector<Action> walk(8, Action::kMoveForward);
  auto a = noisy->Step(walk, {});
  auto b = twin->Step(walk, {});
  auto c = other->Step(walk, {});
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->state.robot.pose.position, c->state.robot.pose.position) << "noise touches odometry only";
  EXPECT_EQ(a->state.odometry.position, b->state.odometry.position);
  EXPECT_NE(a->state.odometry.position, c->state.odometry.position);
  EXPECT_GT((a->state.odometry.position - a->state.robot.pose.position).norm(), 1e-6);

  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(noisy->Step({Action::kTurnLeft}, {}).ok());
    ASSERT_TRUE(noisy->Render({"front"}, std::nullopt, /*record=*/true).ok());
  }
  auto video = noisy->VideoBuffer("front", 0);
  ASSERT_TRUE(video.ok()) << video.status();
  ASSERT_EQ(video->size(), 3u) << "bounded by video_buffer_frames";
  EXPECT_EQ((*video)[0].first + 2, (*video)[2].first) << "oldest first, by step";
  EXPECT_EQ(noisy->VideoBuffer("front", 1)->size(), 1u);
  EXPECT_EQ(noisy->VideoBuffer("nope", 0).status().code(), absl::StatusCode::kNotFound);
}

TEST(SimSessionTest, RegistryIsBoundedAndSessionsRunInParallel) {
  SessionRegistry registry(2);
  ASSERT_TRUE(registry.Add(MustCreate("one")).ok());
  EXPECT_EQ(registry.Add(MustCreate("one")).code(), absl::StatusCode::kAlreadyExists);
  ASSERT_TRUE(registry.Add(MustCreate("two")).ok());
  EXPECT_EQ(registry.Add(MustCreate("three")).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(registry.Get("three").status().code(), absl::StatusCode::kNotFound);

  // Two sessions stepped from two threads end where one thread takes them.
  auto one = *registry.Get("one");
  auto two = *registry.Get("two");
  ASSERT_TRUE(one->Place(Corridor()).ok());
  ASSERT_TRUE(two->Place(Corridor()).ok());
  const std::vector<Action> walk = {Action::kMoveForward, Action::kTurnLeft, Action::kMoveForward};
  std::thread t1([&] { for (int i = 0; i < 5; ++i) ASSERT_TRUE(one->Step(walk, {}).ok()); });
  std::thread t2([&] { for (int i = 0; i < 5; ++i) ASSERT_TRUE(two->Step(walk, {}).ok()); });
  t1.join();
  t2.join();
  EXPECT_EQ(one->state().robot.pose.position, two->state().robot.pose.position);
  EXPECT_TRUE(registry.Remove("one"));
  EXPECT_FALSE(registry.Remove("one"));
  EXPECT_EQ(registry.size(), 1u);
  EXPECT_FALSE(IsSessionId(""));
  EXPECT_FALSE(IsSessionId("a/b"));
  EXPECT_FALSE(IsSessionId(std::string(129, 'a')));
  EXPECT_TRUE(IsSessionId("episode-12_b.3"));
}

TEST(SimSessionTest, TheStateNamesTheSpaceTheRobotIsIn) {
  auto session = MustCreate("spaces");
  ASSERT_TRUE(session);
  auto corridor = session->Place(Corridor());
  ASSERT_TRUE(corridor.ok()) << corridor.status();
  ASSERT_FALSE(corridor->space_code.empty());
  EXPECT_EQ(corridor->space_code[0], 'H') << corridor->space_code;
  EXPECT_EQ(corridor->space_code[1], '1') << "a ground-floor code";
  PlaceRequest classroom;  // the ground-floor classroom spans x 0..12, y 0..6
  classroom.pose = Pose{{6.0, 3.0, 0.0}, 0.0};
  auto room = session->Place(classroom);
  ASSERT_TRUE(room.ok()) << room.status();
  ASSERT_FALSE(room->space_code.empty());
  EXPECT_EQ(room->space_code[0], 'R');
  EXPECT_NE(room->space_code, corridor->space_code);
}

TEST(ClutterAreasTest, TheBuildingsSpacesGiveTheSeedsFunctionalAreas) {
  const std::vector<FunctionalArea> areas = AreasFromSpaces(SampleWorld()->spaces);
  std::map<std::string, AreaKind> kind_of;
  for (const SpaceArea& space : SampleWorld()->spaces) {
    for (const FunctionalArea& area : areas) {
      if (area.name == space.code) kind_of[space.long_name] = area.kind;
    }
  }
  EXPECT_EQ(kind_of.at("Corridor West"), AreaKind::kCorridor);
  EXPECT_EQ(kind_of.at("Toilets"), AreaKind::kRestroom);
  EXPECT_EQ(kind_of.at("MEP Room"), AreaKind::kMepRoom);
  EXPECT_EQ(kind_of.at("B\xC3\xBC" "ro"), AreaKind::kTemporaryOffice);
  EXPECT_EQ(kind_of.at("Classroom"), AreaKind::kOther);
  EXPECT_EQ(kind_of.count("Stair West"), 0u) << "no clutter on stairs";
}

TEST(VisibleInstancesTest, CountsPixelsBoxesAndNearestDepth) {
  RenderTargets images;
  images.width_px = 4;
  images.height_px = 3;
  images.instance_id = {0, 5, 5, 0, 0, 5, 9, 9, 0, 0, 0, 9};
  images.class_id = {0, 2, 2, 0, 0, 2, 7, 7, 0, 0, 0, 7};
  images.depth_m = {0, 3, 2.5f, 0, 0, 2.8f, 1, 1.2f, 0, 0, 0, 0.9f};
  std::vector<VisibleInstance> seen = VisibleInstances(images);
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].instance_id, 5u);
  EXPECT_EQ(seen[0].pixel_count, 3u);
  EXPECT_EQ(seen[0].x_min, 1);
  EXPECT_EQ(seen[0].x_max, 3);
  EXPECT_EQ(seen[0].y_max, 2);
  EXPECT_FLOAT_EQ(seen[0].min_depth_m, 2.5f);
  EXPECT_EQ(seen[1].class_id, 7);
  EXPECT_EQ(seen[1].pixel_count, 3u);
  EXPECT_FLOAT_EQ(seen[1].min_depth_m, 0.9f);
  EXPECT_EQ(seen[1].y_min, 1);
  EXPECT_EQ(seen[1].y_max, 3);
}

// The run-wise scan against a per-pixel reference on random images: runs of ids of random lengths,
// holes, pixels without depth, ids seen again in later rows.
TEST(VisibleInstancesTest, MatchesPerPixelReferenceOnRandomImages) {
  std::mt19937 rng(17);
  for (int trial = 0; trial < 50; ++trial) {
    RenderTargets images;
    images.width_px = 1 + static_cast<int>(rng() % 61);
    images.height_px = 1 + static_cast<int>(rng() % 29);
    const size_t n = static_cast<size_t>(images.width_px) * images.height_px;
    uint32_t id = 0;
    for (size_t i = 0; i < n; ++i) {
      if (rng() % 5 == 0) id = rng() % 3 == 0 ? 0 : 1 + rng() % 12;
      images.instance_id.push_back(id);
      images.class_id.push_back(static_cast<uint16_t>(id == 0 ? 0 : 100 + id + rng() % 2));
      images.depth_m.push_back(rng() % 4 == 0 ? 0.0f : 0.5f + static_cast<float>(rng() % 1000) / 100.0f);
    }
    std::map<uint32_t, VisibleInstance> expected;
    for (int y = 0; y < images.height_px; ++y) {
      for (int x = 0; x < images.width_px; ++x) {
        const size_t i = static_cast<size_t>(y) * images.width_px + x;
        if (images.instance_id[i] == 0) continue;
        VisibleInstance& v = expected[images.instance_id[i]];
        if (v.pixel_count == 0) v = {images.instance_id[i], images.class_id[i], 0, x, y, x + 1, y + 1, 0.0f};
        ++v.pixel_count;
        v.x_min = std::min(v.x_min, x);
        v.y_min = std::min(v.y_min, y);
        v.x_max = std::max(v.x_max, x + 1);
        v.y_max = std::max(v.y_max, y + 1);
        const float d = images.depth_m[i];
        if (d > 0 && (v.min_depth_m == 0 || d < v.min_depth_m)) v.min_depth_m = d;
      }
    }
    const std::vector<VisibleInstance> seen = VisibleInstances(images);
    ASSERT_EQ(seen.size(), expected.size()) << "trial " << trial;
    size_t k = 0;
    for (const auto& [id, e] : expected) {
      const VisibleInstance& v = seen[k++];
      EXPECT_EQ(v.instance_id, id) << "trial " << trial;
      EXPECT_EQ(v.class_id, e.class_id) << "trial " << trial << " id " << id;
      EXPECT_EQ(v.pixel_count, e.pixel_count) << "trial " << trial << " id " << id;
      EXPECT_EQ(std::tie(v.x_min, v.y_min, v.x_max, v.y_max), std::tie(e.x_min, e.y_min, e.x_max, e.y_max))
          << "trial " << trial << " id " << id;
      EXPECT_EQ(v.min_depth_m, e.min_depth_m) << "trial " << trial << " id " << id;
    }
  }
}

// ---- Construction-site content (sim/clutter.h): rigid look-alikes block, soft sheets let the robot
// through, semantic ids show the placed object, OPEN swings a door leaf and opens a container.

ObjectPlacement Placement(std::string category, Pose pose, double scale = 1.0, bool soft = false, bool openable = false,
                          std::vector<std::string> contents = {}) {
  return {std::move(category), pose, scale, soft, openable, std::move(contents)};
}

std::unique_ptr<SimSession> MustCreateWithObjects(const std::string& profile, std::vector<ObjectPlacement> placements) {
  SessionConfig config;
  config.session_id = "content";
  config.world = SampleWorld();
  config.profile = *FindRobotProfile(profile);
  config.placements = std::move(placements);
  auto session = SimSession::Create(std::move(config), &Navmeshes());
  EXPECT_TRUE(session.ok()) << session.status();
  return session.ok() ? *std::move(session) : nullptr;
}

// The ground-floor corridor runs along y = 7.5 (y 6..9, x 0..20); the robot faces +x at x = 6.
constexpr double kCorridorY = 7.5;

// A tarp across the corridor at x = 7.5: 2.7 m of its 2.8 m free width.
ObjectPlacement TarpAcross(bool soft) { return Placement("tarp", {{7.5, kCorridorY, 0}, M_PI / 2}, 0.9, soft); }

TEST(ContentSessionTest, RigidLookAlikeBlocksWhereTheSoftTarpLetsTheQuadrupedThrough) {
  ASSERT_TRUE(FindRobotProfile("quadruped")->passes_soft_obstacles);
  for (bool soft : {false, true}) {
    SCOPED_TRACE(soft ? "soft tarp" : "rigid look-alike");
    auto session = MustCreateWithObjects("quadruped", {TarpAcross(soft)});
    ASSERT_TRUE(session);
    ASSERT_EQ(session->objects().size(), 1u);
    const uint32_t tarp = session->objects()[0].instance_id;
    EXPECT_EQ(session->objects()[0].soft, soft);
    PlaceRequest place;
    place.pose = Pose{{6.0, kCorridorY, 0}, 0};
    ASSERT_TRUE(session->Place(place).ok());
    auto step = session->Step(std::vector<Action>(8, Action::kMoveForward), {});
    ASSERT_TRUE(step.ok()) << step.status();
    bool collided = false, pushed = false;
    for (const ActionOutcome& r : step->results) {
      collided |= r.collided;
      pushed |= std::find(r.pushed_through.begin(), r.pushed_through.end(), tarp) != r.pushed_through.end();
    }
    const double x = step->state.robot.pose.position.x();
    // The navmesh goes around the rigid one (through the classroom), straight through the soft one.
    auto around = session->navmesh().GeodesicDistance({6.0, kCorridorY, 0}, {{9.0, kCorridorY, 0}});
    ASSERT_TRUE(around.ok());
    if (soft) {
      EXPECT_FALSE(collided);
      EXPECT_TRUE(pushed);
      EXPECT_GT(x, 8.0);
      EXPECT_LT(around->distance_m, 3.2);
    } else {
      EXPECT_TRUE(collided);
      EXPECT_FALSE(pushed);
      EXPECT_LT(x, 7.5 - 0.28 + 0.01);
      EXPECT_GT(around->distance_m, 5.0);
    }
  }
}

TEST(ContentSessionTest, SemanticIdsShowThePlacedObject) {
  auto session = MustCreateWithObjects("quadruped", {Placement("fire extinguisher", {{8.5, kCorridorY, 0}, 0})});
  ASSERT_TRUE(session);
  const PlacedObject& extinguisher = session->objects()[0];
  const uint16_t class_id = FindObjectCategory("fire extinguisher")->class_id;
  EXPECT_EQ(extinguisher.class_id, class_id);
  EXPECT_TRUE(std::any_of(session->classes().begin(), session->classes().end(),
                          [&](const MeshClass& c) { return c.id == class_id && c.name == "fire extinguisher"; }));
  auto frames = session->Render({"front"}, Pose{{6.0, kCorridorY, 0}, 0});
  ASSERT_TRUE(frames.ok()) << frames.status();
  const CameraRender& front = (*frames)[0];
  const RenderTargets& images = front.images;
  // The pixel where the extinguisher's middle projects sees the extinguisher ...
  const Eigen::Vector3d middle = front.world_from_camera.inverse() * (extinguisher.pose.position + Eigen::Vector3d(0, 0, 0.3));
  const double f = 0.5 * images.width_px / std::tan(0.5 * front.camera->hfov_rad);
  const int u = static_cast<int>(images.width_px / 2.0 + f * middle.x() / middle.z());
  const int v = static_cast<int>(images.height_px / 2.0 + f * middle.y() / middle.z());
  const size_t at = static_cast<size_t>(v) * images.width_px + u;
  EXPECT_EQ(images.instance_id[at], extinguisher.instance_id);
  EXPECT_EQ(images.class_id[at], class_id);
  EXPECT_NEAR(images.depth_m[at], middle.z() - 0.1, 0.05) << "its near side";
  // ... and all of its pixels carry its class.
  int pixels = 0;
  for (size_t i = 0; i < images.instance_id.size(); ++i) {
    if (images.instance_id[i] != extinguisher.instance_id) continue;
    ++pixels;
    EXPECT_EQ(images.class_id[i], class_id);
  }
  EXPECT_GT(pixels, 1000);
}

TEST(ContentSessionTest, OpenSwingsADoorPanelAndResetClosesIt) {
  // The door between the corridor and the laboratory at (8, 9), from the BIM model.
  auto building = testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
  ASSERT_TRUE(building.ok()) << building.status();
  const bim::Opening* door = nullptr;
  for (const bim::Opening& d : building->model.doors) {
    if ((d.position.head<2>() - Eigen::Vector2d(8, 9)).norm() < 0.3 && std::abs(d.position.z()) < 0.1) door = &d;
  }
  ASSERT_NE(door, nullptr);
  ASSERT_GE(door->width_m, 0.9);
  // The leaf's x along the wall, its y through it.
  const double yaw = std::atan2(door->normal.y(), door->normal.x()) - M_PI / 2;
  auto session = MustCreateWithObjects("mobile_manipulator", {Placement("door panel", {door->position, yaw}, 1.0, false, true)});
  ASSERT_TRUE(session);
  const uint32_t panel = session->objects()[0].instance_id;
  const uint16_t panel_class = FindObjectCategory("door panel")->class_id;

  // In front of it in the corridor, facing it.
  PlaceRequest place;
  place.pose = Pose{{8.0, 8.2, 0}, M_PI / 2};
  place.reset_world = true;
  ASSERT_TRUE(session->Place(place).ok());
  auto closed = session->Render({}, std::nullopt);
  ASSERT_TRUE(closed.ok());
  const RenderTargets& before = (*closed)[0].images;
  const size_t centre = static_cast<size_t>(before.height_px / 2) * before.width_px + before.width_px / 2;
  EXPECT_EQ(before.instance_id[centre], panel);
  EXPECT_EQ(before.class_id[centre], panel_class);

  // Shut, it blocks.
  auto blocked = session->Step(std::vector<Action>(12, Action::kMoveForward), {});
  ASSERT_TRUE(blocked.ok());
  EXPECT_LT(blocked->state.robot.pose.position.y(), 9.0 - 0.27);
  ASSERT_TRUE(session->Place(place).ok());

  const auto start = std::chrono::steady_clock::now();
  auto opened = session->Step({Action::kOpen}, {});
  const double open_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(opened.ok());
  EXPECT_EQ(opened->results[0].opened_instance_id, panel);
  EXPECT_EQ(opened->state.object_interactions, 1u);
  EXPECT_EQ(session->OpenObjects(), std::vector<bool>{true});
  std::cout << "OPEN with a renderer rebuild: " << open_ms << " ms\n";
  auto open_render = session->Render({}, std::nullopt);
  ASSERT_TRUE(open_render.ok());
  const RenderTargets& after = (*open_render)[0].images;
  EXPECT_NE(after.rgb, before.rgb);
  EXPECT_NE(after.instance_id[centre], panel) << "the laboratory behind the door";
  EXPECT_TRUE(after.depth_m[centre] == 0 || after.depth_m[centre] > before.depth_m[centre] + 1.0)
      << "farther, or beyond the camera's range";
  // Nothing more to open; the robot walks through.
  EXPECT_EQ(session->Step({Action::kOpen}, {})->results[0].opened_instance_id, 0u);
  auto through = session->Step(std::vector<Action>(24, Action::kMoveForward), {});
  ASSERT_TRUE(through.ok());
  EXPECT_GT(through->state.robot.pose.position.y(), 9.3);

  // A reset closes it: the same image as before.
  ASSERT_TRUE(session->Place(place).ok());
  auto reset = session->Render({}, std::nullopt);
  ASSERT_TRUE(reset.ok());
  EXPECT_EQ((*reset)[0].images.rgb, before.rgb);
  EXPECT_EQ(session->OpenObjects(), std::vector<bool>{false});
  EXPECT_EQ(session->state().object_interactions, 0u);
}

TEST(ContentSessionTest, OpeningACabinetShowsWhatIsInside) {
  // A cabinet against the corridor's south wall (y 6.1), its door facing north.
  auto session = MustCreateWithObjects("mobile_manipulator",
                            {Placement("cabinet", {{9.0, 6.35, 0}, 0}, 1.0, false, true, {"fire extinguisher"})});
  ASSERT_TRUE(session);
  ASSERT_EQ(session->objects().size(), 2u);
  const uint32_t item = session->objects()[1].instance_id;
  EXPECT_EQ(session->objects()[1].container_id, session->objects()[0].instance_id);
  PlaceRequest place;
  place.pose = Pose{{9.3, 7.5, 0}, -M_PI / 2};
  ASSERT_TRUE(session->Place(place).ok());
  auto visible = [&] {
    auto frames = session->Render({}, std::nullopt);
    EXPECT_TRUE(frames.ok());
    for (const VisibleInstance& v : VisibleInstances((*frames)[0].images)) {
      if (v.instance_id == item) return true;
    }
    return false;
  };
  EXPECT_FALSE(visible()) << "hidden in the closed cabinet";
  auto opened = session->Step({Action::kOpen}, {});
  ASSERT_TRUE(opened.ok());
  EXPECT_EQ(opened->results[0].opened_instance_id, session->objects()[0].instance_id);
  EXPECT_TRUE(visible());
}

TEST(ContentSessionTest, GeneratedClutterIsPerSeedAndSharesItsNavmesh) {
  auto make = [](uint64_t seed, const std::string& id) {
    SessionConfig config;
    config.session_id = id;
    config.world = SampleWorld();
    config.profile = *FindRobotProfile("quadruped");
    config.clutter.enabled = true;
    config.clutter.layout_seed = seed;
    config.clutter.soft_obstacle_count = 2;
    auto session = SimSession::Create(std::move(config), &Navmeshes());
    EXPECT_TRUE(session.ok()) << session.status();
    return *std::move(session);
  };
  auto a = make(1, "a");
  auto b = make(1, "b");
  auto c = make(2, "c");
  ASSERT_GT(a->objects().size(), 20u);
  EXPECT_EQ(&a->navmesh(), &b->navmesh()) << "same layout, same body";
  EXPECT_NE(&a->navmesh(), &c->navmesh());
  EXPECT_EQ(a->objects()[0].pose.position, b->objects()[0].pose.position);
  EXPECT_NE(a->objects()[0].pose.position, c->objects()[0].pose.position);
  EXPECT_EQ(a->objects()[0].instance_id, SampleWorld()->mesh.instances.size() + 1);
  // Less navigable floor than the empty building.
  auto empty = SimSession::Create([] {
    SessionConfig config;
    config.session_id = "empty";
    config.world = SampleWorld();
    config.profile = *FindRobotProfile("quadruped");
    return config;
  }(), &Navmeshes());
  ASSERT_TRUE(empty.ok());
  EXPECT_LT(a->navmesh().Info().navigable_area_m2, (*empty)->navmesh().Info().navigable_area_m2 - 10);
}

}  // namespace
}  // namespace sitenav::sim
