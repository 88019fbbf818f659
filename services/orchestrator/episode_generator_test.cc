// The generator against the real sitenav-bim and sitenav-sim binaries on the sample building: every
// generated episode meets its constraints (checked again through the simulator, with the curtain placed),
// the same seed gives the same set, and the set survives a round trip through the JSON file.
#include "services/orchestrator/episode_generator.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "Eigen/Core"
#include "absl/strings/match.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "google/protobuf/util/message_differencer.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "services/orchestrator/sample_building_testing.h"
#include "services/orchestrator/episode_set.h"

namespace sitenav::orchestrator {
namespace {

using google::protobuf::util::MessageDifferencer;

class EpisodeGeneratorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started = stack_->Start(SITENAV_SAMPLE_BUILDING, {.sim = true});
    ASSERT_TRUE(started.ok()) << started;
  }
  static void TearDownTestSuite() { delete stack_; }

  static GeneratorServices Services() {
    GeneratorServices s;
    s.sim = v1::SimService::NewStub(ChannelTo(stack_->sim()));
    s.bim = v1::BimService::NewStub(ChannelTo(stack_->bim()));
    return s;
  }

  static v1::EpisodeSetGeneratorConfig Config(uint64_t seed) {
    v1::EpisodeSetGeneratorConfig config;
    config.set_building_id(stack_->building_id());
    config.set_seed(seed);
    config.set_min_geodesic_distance_m(6.0);
    config.set_max_geodesic_distance_m(25.0);
    config.mutable_clutter()->set_enabled(true);
    config.mutable_clutter()->set_layout_seed(5);
    for (auto [task, count] : {std::pair{v1::TASK_KIND_LAND_AIR_POINT_GOAL, 4u}, {v1::TASK_KIND_OBJECT_NAV, 3u},
                               {v1::TASK_KIND_INSPECTION_ROUTE, 3u}}) {
      v1::TaskQuota* quota = config.add_quotas();
      quota->set_task(task);
      quota->set_count(count);
    }
    return config;
  }

  // The geodesic distance from `from` to the nearest of the episode's goals.
  static grpc::Status DistanceToGoals(v1::SimService::Stub& sim, const std::string& session, const v1::Point3& from,
                                      const v1::EpisodeSpec& e, v1::GetGeodesicDistanceResponse* response) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(20));
    v1::GetGeodesicDistanceRequest request;
    request.set_session_id(session);
    *request.mutable_start() = from;
    for (const v1::EpisodeGoal& g : e.goals()) *request.add_goals() = g.position();
    return sim.GetGeodesicDistance(&context, request, response);
  }

  // Geodesic distance and shortest path in a fresh session with the episode's own placements.
  static void Recheck(const v1::EpisodeSpec& e, int index) {
    SCOPED_TRACE(e.episode_id());
    auto sim = v1::SimService::NewStub(ChannelTo(stack_->sim()));
    const std::string session = "recheck-" + std::to_string(index);
    {
      grpc::ClientContext context;
      SetDeadline(context, absl::Seconds(120));
      v1::CreateSimSessionRequest request;
      request.set_session_id(session);
      request.mutable_world()->set_building_id(e.building_id());
      request.set_robot_profile_name(e.robot_profile());
      request.set_seed(e.seed());
      *request.mutable_clutter() = e.clutter();
      *request.mutable_placements() = e.placements();
      v1::CreateSimSessionResponse response;
      const grpc::Status status = sim->CreateSimSession(&context, request, &response);
      ASSERT_TRUE(status.ok()) << status.error_message();
    }
    v1::GetGeodesicDistanceResponse response;
    ASSERT_TRUE(DistanceToGoals(*sim, session, e.start_position(), e, &response).ok());
    ASSERT_TRUE(response.reachable());
    // The soft curtain does not lengthen the ground path: the robot pushes through it.
    EXPECT_NEAR(response.distance_m(), e.info().geodesic_distance_m(), 0.05);
    if (e.task() == v1::TASK_KIND_LAND_AIR_POINT_GOAL) {
      grpc::ClientContext path_context;
      SetDeadline(path_context, absl::Seconds(20));
      v1::GetShortestPathRequest path_request;
      path_request.set_session_id(session);
      *path_request.mutable_start() = e.start_position();
      *path_request.mutable_end() = e.goals(0).position();
      v1::GetShortestPathResponse path;
      ASSERT_TRUE(sim->GetShortestPath(&path_context, path_request, &path).ok());
      const Eigen::Vector2d curtain = FromProto(e.placements(0).pose().position()).head<2>();
      double nearest = 1e9;
      for (int i = 1; i < path.path().points_size(); ++i) {
        const Eigen::Vector2d a = FromProto(path.path().points(i - 1)).head<2>();
        const Eigen::Vector2d b = FromProto(path.path().points(i)).head<2>();
        const double t = std::clamp((curtain - a).dot(b - a) / std::max((b - a).squaredNorm(), 1e-12), 0.0, 1.0);
        nearest = std::min(nearest, (a + t * (b - a) - curtain).norm());
      }
      EXPECT_LT(nearest, 0.05) << "the curtain hangs across the shortest ground path";
      grpc::ClientContext list_context;
      SetDeadline(list_context, absl::Seconds(20));
      v1::ListObjectInstancesRequest list;
      list.set_session_id(session);
      list.add_categories("curtain");
      v1::ListObjectInstancesResponse instances;
      ASSERT_TRUE(sim->ListObjectInstances(&list_context, list, &instances).ok());
      bool soft_curtain = false;
      for (const v1::ObjectInstance& o : instances.instances()) {
        soft_curtain |= o.soft() && (FromProto(o.position()).head<2>() - curtain).norm() < 0.1;
      }
      EXPECT_TRUE(soft_curtain) << "the placed curtain is in the world, soft";
    }
    grpc::ClientContext delete_context;
    SetDeadline(delete_context, absl::Seconds(20));
    v1::DeleteSimSessionRequest del;
    del.set_session_id(session);
    v1::DeleteSimSessionResponse deleted;
    (void)sim->DeleteSimSession(&delete_context, del, &deleted);
  }

  static TestStack* stack_;
};

TestStack* EpisodeGeneratorTest::stack_ = nullptr;

TEST_F(EpisodeGeneratorTest, EveryEpisodeMeetsItsConstraintsAndTheSetIsDeterministic) {
  const v1::EpisodeSetGeneratorConfig config = Config(7);
  auto generated = GenerateEpisodeSet(Services(), "gen-a", config);
  ASSERT_TRUE(generated.ok()) << generated.status();
  const v1::EpisodeSet& set = generated->set;
  ASSERT_EQ(set.episodes_size(), 10);
  EXPECT_EQ(set.episode_count(), 10u);
  ASSERT_EQ(set.task_counts_size(), 3);
  EXPECT_EQ(set.task_counts(0).robot_profile(), "land_air");
  EXPECT_TRUE(ValidateEpisodeSet(set).ok()) << ValidateEpisodeSet(set);
  std::set<std::string> categories;
  for (int i = 0; i < set.episodes_size(); ++i) {
    const v1::EpisodeSpec& e = set.episodes(i);
    SCOPED_TRACE(e.episode_id());
    EXPECT_EQ(e.building_id(), stack_->building_id());
    ASSERT_FALSE(e.goals().empty());
    const double l = e.info().geodesic_distance_m();
    EXPECT_GE(l, 6.0);
    EXPECT_LE(l, 25.0);
    EXPECT_NEAR(FromProto(e.start_rotation()).norm(), 1.0, 1e-9);
    switch (e.task()) {
      case v1::TASK_KIND_LAND_AIR_POINT_GOAL: {
        EXPECT_GE(l / e.info().euclidean_distance_m(), 1.1);
        EXPECT_NEAR(e.start_position().z_m(), e.goals(0).position().z_m(), 0.3);
        ASSERT_EQ(e.placements_size(), 1);
        EXPECT_EQ(e.placements(0).category(), "curtain");
        EXPECT_TRUE(e.placements(0).soft());
        const Eigen::Vector3d c = FromProto(e.placements(0).pose().position());
        EXPECT_GE((c - FromProto(e.start_position())).head<2>().norm(), 1.0);
        EXPECT_GE((c - FromProto(e.goals(0).position())).head<2>().norm(), 1.0);
        break;
      }
      case v1::TASK_KIND_OBJECT_NAV:
        EXPECT_FALSE(e.object_category().empty());
        categories.insert(e.object_category());
        for (const v1::EpisodeGoal& g : e.goals()) EXPECT_EQ(g.object_category(), e.object_category());
        break;
      case v1::TASK_KIND_INSPECTION_ROUTE:
        EXPECT_NE(e.start_code(), e.target_code());
        EXPECT_EQ(e.instruction(), "inspect " + e.target_code() + " starting from " + e.start_code());
        EXPECT_EQ(e.goals(0).space_code(), e.target_code());
        break;
      default:
        ADD_FAILURE() << "unexpected task " << e.task();
    }
    Recheck(e, i);
  }
  EXPECT_EQ(categories.size(), 3u) << "ObjectNav goes round the categories";

  // Same seed, same set; another seed, another set.
  auto again = GenerateEpisodeSet(Services(), "gen-a", config);
  ASSERT_TRUE(again.ok()) << again.status();
  std::string diff;
  MessageDifferencer differ;
  differ.ReportDifferencesToString(&diff);
  EXPECT_TRUE(differ.Compare(set, again->set)) << diff;
  EXPECT_EQ(generated->rejected_samples, again->rejected_samples);
  auto other = GenerateEpisodeSet(Services(), "gen-a", Config(8));
  ASSERT_TRUE(other.ok()) << other.status();
  EXPECT_FALSE(MessageDifferencer::Equals(set.episodes(0), other->set.episodes(0)));

  // Round trip through the episode set file.
  auto json = SerializeEpisodeSet(set);
  ASSERT_TRUE(json.ok()) << json.status();
  auto back = ParseEpisodeSet(*json);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->episodes_size(), set.episodes_size());
  for (int i = 0; i < set.episodes_size(); ++i) {
    MessageDifferencer round_trip;
    std::string changed;
    round_trip.ReportDifferencesToString(&changed);
    EXPECT_TRUE(round_trip.Compare(set.episodes(i), back->episodes(i))) << set.episodes(i).episode_id() << ": " << changed;
  }
}

// ObjectNav goals are view points (habitat-lab's ObjectGoal.view_points) in the instance's own space:
// a robot standing next to an instance, in its room, is within the success distance of the nearest goal.
// With one navmesh point snapped per instance, objects against a wall (the sample building's sinks) had
// their goal on the far side of the wall, so stopping beside them failed (STOPPED_OUTSIDE_GOAL).
TEST_F(EpisodeGeneratorTest, ObjectNavGoalsAreViewPointsBesideTheObjectInItsSpace) {
  v1::EpisodeSetGeneratorConfig config;
  config.set_building_id(stack_->building_id());
  config.set_seed(3);
  config.mutable_clutter()->set_enabled(true);
  config.mutable_clutter()->set_layout_seed(5);
  v1::TaskQuota* quota = config.add_quotas();
  quota->set_task(v1::TASK_KIND_OBJECT_NAV);
  quota->set_count(12);
  auto generated = GenerateEpisodeSet(Services(), "gen-views", config);
  ASSERT_TRUE(generated.ok()) << generated.status();

  auto sim = v1::SimService::NewStub(ChannelTo(stack_->sim()));
  const std::string session = "views";
  double success_m = 0;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(120));
    v1::CreateSimSessionRequest request;
    request.set_session_id(session);
    request.mutable_world()->set_building_id(stack_->building_id());
    request.set_robot_profile_name(generated->set.episodes(0).robot_profile());
    request.set_seed(config.seed());
    *request.mutable_clutter() = config.clutter();
    v1::CreateSimSessionResponse response;
    const grpc::Status status = sim->CreateSimSession(&context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    success_m = response.session().profile().default_success_distance_m();
  }
  ASSERT_GT(success_m, 0);
  std::set<std::string> seen;
  int beside = 0;
  for (const v1::EpisodeSpec& e : generated->set.episodes()) {
    if (!seen.insert(e.object_category()).second) continue;
    SCOPED_TRACE(e.object_category());
    grpc::ClientContext list_context;
    SetDeadline(list_context, absl::Seconds(20));
    v1::ListObjectInstancesRequest list;
    list.set_session_id(session);
    list.add_categories(e.object_category());
    v1::ListObjectInstancesResponse instances;
    ASSERT_TRUE(sim->ListObjectInstances(&list_context, list, &instances).ok());
    auto gap = [](const v1::ObjectInstance& o, const v1::Point3& p) {
      const Eigen::Vector2d q(p.x_m(), p.y_m());
      return (q - q.cwiseMax(FromProto(o.bounds().min()).head<2>()).cwiseMin(FromProto(o.bounds().max()).head<2>())).norm();
    };
    // Every goal is a view point: within the success distance of an instance of the category.
    for (const v1::EpisodeGoal& g : e.goals()) {
      double nearest = 1e9;
      for (const v1::ObjectInstance& o : instances.instances()) nearest = std::min(nearest, gap(o, g.position()));
      EXPECT_LE(nearest, success_m + 1e-6);
    }
    for (const v1::ObjectInstance& o : instances.instances()) {
      if (o.space_code().empty()) continue;
      // The navigable point of the instance's space nearest it, if the robot can stand beside it.
      grpc::ClientContext sample_context;
      SetDeadline(sample_context, absl::Seconds(20));
      v1::SampleNavigablePointsRequest sample;
      sample.set_session_id(session);
      sample.set_count(400);
      sample.set_seed(11);
      sample.add_space_codes(o.space_code());
      v1::SampleNavigablePointsResponse points;
      if (!sim->SampleNavigablePoints(&sample_context, sample, &points).ok()) continue;
      const v1::Point3* stand = nullptr;
      for (const v1::SnappedPoint& p : points.points()) {
        if (!p.found() || p.point().z_m() > o.bounds().max().z_m() || p.point().z_m() < o.bounds().min().z_m() - 1.5) continue;
        if (gap(o, p.point()) <= 0.5 && (stand == nullptr || gap(o, p.point()) < gap(o, *stand))) stand = &p.point();
      }
      if (stand == nullptr) continue;
      v1::GetGeodesicDistanceResponse response;
      ASSERT_TRUE(DistanceToGoals(*sim, session, *stand, e, &response).ok());
      EXPECT_TRUE(response.reachable() && response.distance_m() < success_m)
          << "beside instance " << o.instance_id() << " in " << o.space_code() << " the nearest goal is "
          << response.distance_m() << " m away (" << std::count_if(e.goals().begin(), e.goals().end(), [&](const v1::EpisodeGoal& g) {
               return gap(o, g.position()) <= success_m; }) << " of " << e.goals_size() << " goals beside it; standing at "
          << stand->x_m() << ", " << stand->y_m() << ", " << stand->z_m() << " gap " << gap(o, *stand) << ")";
      ++beside;
    }
  }
  EXPECT_GE(seen.size(), 3u);
  EXPECT_GE(beside, 3) << "instances a robot can stand beside";
}

TEST_F(EpisodeGeneratorTest, ImpossibleBoundsFailNamingTheQuota) {
  v1::EpisodeSetGeneratorConfig config;
  config.set_building_id(stack_->building_id());
  config.set_min_geodesic_distance_m(500.0);
  config.set_max_geodesic_distance_m(600.0);
  v1::TaskQuota* quota = config.add_quotas();
  quota->set_task(v1::TASK_KIND_LAND_AIR_POINT_GOAL);
  quota->set_count(1);
  auto generated = GenerateEpisodeSet(Services(), "gen-b", config);
  ASSERT_FALSE(generated.ok());
  EXPECT_EQ(generated.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(absl::StrContains(generated.status().message(), "config.quotas[0]")) << generated.status();
}

}  // namespace
}  // namespace sitenav::orchestrator
