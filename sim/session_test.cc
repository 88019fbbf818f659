#include "sim/session.h"

#include <thread>

#include "common/file.h"
#include "gtest/gtest.h"
#include "services/bim_ingest/ingest.h"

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

}  // namespace
}  // namespace sitenav::sim
