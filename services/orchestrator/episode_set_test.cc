// Episode set files: round trips (Z-up, Y-up, gzip), habitat's Y-up frame and quaternion order, a
// habitat ObjectNav file written from habitat-lab's documented format, and errors naming episode and field.
#include "services/orchestrator/episode_set.h"

#include <cmath>

#include "Eigen/Geometry"
#include "common/geometry_proto.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"

namespace sitenav::orchestrator {
namespace {

using google::protobuf::util::MessageDifferencer;

v1::Point3 P(double x, double y, double z) {
  v1::Point3 p;
  p.set_x_m(x);
  p.set_y_m(y);
  p.set_z_m(z);
  return p;
}

v1::Quaternion Yaw(double yaw_rad) {
  v1::Quaternion q;
  q.set_w(std::cos(yaw_rad / 2));
  q.set_z(std::sin(yaw_rad / 2));
  return q;
}

// One episode of every task, with every field the format carries.
v1::EpisodeSet FullSet() {
  v1::EpisodeSet set;
  set.set_episode_set_id("site-a");
  set.set_name("Site A");
  set.set_description("every field");
  v1::EpisodeSpec* inspect = set.add_episodes();
  inspect->set_episode_id("inspect-0");
  inspect->set_task(v1::TASK_KIND_INSPECTION_ROUTE);
  inspect->set_building_id("b1");
  inspect->set_robot_profile("quadruped");
  *inspect->mutable_start_position() = P(4.0, 7.5, 0.0);
  *inspect->mutable_start_rotation() = Yaw(0.7);
  v1::EpisodeGoal* g = inspect->add_goals();
  *g->mutable_position() = P(12.0, 3.0, 3.6);
  g->set_radius_m(1.5);
  g->set_space_code("R230");
  inspect->set_instruction("inspect R230 starting from H105");
  inspect->set_start_code("H105");
  inspect->set_target_code("R230");
  *inspect->mutable_reference_path()->add_points() = P(4.0, 7.5, 0.0);
  *inspect->mutable_reference_path()->add_points() = P(12.0, 3.0, 3.6);
  inspect->mutable_info()->set_geodesic_distance_m(17.25);
  inspect->mutable_info()->set_euclidean_distance_m(9.5);
  inspect->set_seed(42);
  inspect->set_max_steps(800);
  inspect->set_success_distance_m(1.0);

  v1::EpisodeSpec* object = set.add_episodes();
  object->set_episode_id("objectnav-0");
  object->set_task(v1::TASK_KIND_OBJECT_NAV);
  object->set_building_id("b1");
  *object->mutable_start_position() = P(1.0, 2.0, 0.0);
  *object->mutable_start_rotation() = Yaw(-2.0);
  object->set_object_category("fire extinguisher");
  v1::EpisodeGoal* og = object->add_goals();
  *og->mutable_position() = P(8.0, 1.0, 0.0);
  og->set_object_category("fire extinguisher");
  og->set_instance_id(17);
  object->mutable_clutter()->set_enabled(true);
  object->mutable_clutter()->set_layout_seed(3);
  object->mutable_clutter()->add_categories("oil barrel");
  object->mutable_clutter()->set_density_per_m2(0.08);
  object->mutable_clutter()->set_soft_obstacle_count(2);

  v1::EpisodeSpec* land_air = set.add_episodes();
  land_air->set_episode_id("landair-0");
  land_air->set_task(v1::TASK_KIND_LAND_AIR_POINT_GOAL);
  land_air->set_scene_id("worlds/site.glb");
  land_air->set_robot_profile("land_air");
  *land_air->mutable_start_position() = P(4.0, 7.5, 0.0);
  *land_air->add_goals()->mutable_position() = P(14.0, 7.5, 0.0);
  v1::ObjectPlacement* curtain = land_air->add_placements();
  curtain->set_category("curtain");
  *curtain->mutable_pose()->mutable_position() = P(9.0, 7.5, 0.0);
  *curtain->mutable_pose()->mutable_orientation() = Yaw(1.5707963267948966);
  curtain->set_scale(2.0);
  curtain->set_soft(true);
  return set;
}

void ExpectSameEpisodes(const v1::EpisodeSet& a, const v1::EpisodeSet& b, bool approximately) {
  ASSERT_EQ(a.episodes_size(), b.episodes_size());
  for (int i = 0; i < a.episodes_size(); ++i) {
    MessageDifferencer differ;
    std::string diff;
    differ.ReportDifferencesToString(&diff);
    if (approximately) differ.set_float_comparison(MessageDifferencer::APPROXIMATE);
    EXPECT_TRUE(differ.Compare(a.episodes(i), b.episodes(i))) << "episode " << i << ":\n" << diff;
  }
}

TEST(EpisodeSetTest, RoundTripKeepsEveryField) {
  const v1::EpisodeSet set = FullSet();
  auto json = SerializeEpisodeSet(set);
  ASSERT_TRUE(json.ok()) << json.status();
  auto back = ParseEpisodeSet(*json);
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSameEpisodes(set, *back, /*approximately=*/false);
  EXPECT_EQ(back->episode_set_id(), "site-a");
  EXPECT_EQ(back->name(), "Site A");
  EXPECT_EQ(back->episode_count(), 3u);
  EXPECT_EQ(back->task_counts_size(), 3);
  // Habitat's names and quaternion order are in the file.
  EXPECT_NE(json->find("\"start_rotation\""), std::string::npos);
  EXPECT_NE(json->find("\"instruction_text\": \"inspect R230 starting from H105\""), std::string::npos) << *json;
  EXPECT_NE(json->find("\"geodesic_distance\": 17.25"), std::string::npos);
}

TEST(EpisodeSetTest, YUpRoundTripAndGzip) {
  const v1::EpisodeSet set = FullSet();
  auto json = SerializeEpisodeSet(set, {.y_up = true, .gzip = true});
  ASSERT_TRUE(json.ok()) << json.status();
  ASSERT_GE(json->size(), 2u);
  EXPECT_EQ(static_cast<unsigned char>((*json)[0]), 0x1f) << "gzip magic";
  auto back = ParseEpisodeSet(*json, {.y_up = true, .default_building_id = ""});
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSameEpisodes(set, *back, /*approximately=*/true);
  // Read without the switch, the same file is Y-up: the goal at height 3.6 m has y = 3.6.
  auto raw = ParseEpisodeSet(*json);
  ASSERT_TRUE(raw.ok()) << raw.status();
  EXPECT_NEAR(raw->episodes(0).goals(0).position().y_m(), 3.6, 1e-12);
  EXPECT_NEAR(raw->episodes(0).goals(0).position().z_m(), -3.0, 1e-12);
}

// An ObjectNav file as habitat-lab writes it (ObjectNavDatasetV1: goals kept per "<scene>_<category>",
// view points with agent states, quaternions [x, y, z, w], Y up, the agent looking along -Z).
constexpr char kHabitatObjectNav[] = R"({
  "category_to_task_category_id": {"chair": 0},
  "goals_by_category": {
    "site.glb_chair": [
      {"position": [6.0, 0.45, -2.0], "radius": null, "object_id": 12, "object_name": "chair_12",
       "object_category": "chair",
       "view_points": [
         {"agent_state": {"position": [5.0, 0.0, -2.0], "rotation": [0.0, 0.0, 0.0, 1.0]}, "iou": 0.41},
         {"agent_state": {"position": [6.0, 0.0, -1.0], "rotation": [0.0, 0.0, 0.0, 1.0]}, "iou": 0.35}]}
    ]
  },
  "episodes": [
    {"episode_id": "0", "scene_id": "data/scene_datasets/site/site.glb",
     "start_position": [1.0, 0.0, -1.0], "start_rotation": [0.0, 0.7071067811865476, 0.0, 0.7071067811865476],
     "info": {"geodesic_distance": 4.3, "euclidean_distance": 4.1, "closest_goal_object_id": 12},
     "goals": [], "start_room": null, "shortest_paths": null, "object_category": "chair"}
  ]
})";

TEST(EpisodeSetTest, ImportsAHabitatObjectNavFileYUp) {
  auto set = ParseEpisodeSet(kHabitatObjectNav, {.y_up = true, .default_building_id = ""});
  ASSERT_TRUE(set.ok()) << set.status();
  ASSERT_EQ(set->episodes_size(), 1);
  const v1::EpisodeSpec& e = set->episodes(0);
  EXPECT_EQ(e.episode_id(), "0");
  EXPECT_EQ(e.task(), v1::TASK_KIND_OBJECT_NAV) << "implied by object_category";
  EXPECT_EQ(e.scene_id(), "data/scene_datasets/site/site.glb");
  EXPECT_EQ(e.object_category(), "chair");
  // (x, y, z) Y-up -> (x, -z, y) Z-up.
  EXPECT_NEAR(e.start_position().x_m(), 1.0, 1e-12);
  EXPECT_NEAR(e.start_position().y_m(), 1.0, 1e-12);
  EXPECT_NEAR(e.start_position().z_m(), 0.0, 1e-12);
  // Habitat's 90 degrees about +Y turns the agent from -Z (Z-up: +Y) to -X: it faces -X, up stays +Z.
  const Eigen::Quaterniond q = FromProto(e.start_rotation());
  EXPECT_TRUE((q * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d(-1, 0, 0), 1e-9)) << (q * Eigen::Vector3d::UnitX()).transpose();
  EXPECT_TRUE((q * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d(0, 0, 1), 1e-9));
  // One goal per view point, from goals_by_category.
  ASSERT_EQ(e.goals_size(), 2);
  EXPECT_NEAR(e.goals(0).position().x_m(), 5.0, 1e-12);
  EXPECT_NEAR(e.goals(0).position().y_m(), 2.0, 1e-12);
  EXPECT_NEAR(e.goals(1).position().y_m(), 1.0, 1e-12);
  EXPECT_EQ(e.goals(0).instance_id(), 12u);
  EXPECT_EQ(e.goals(0).object_category(), "chair");
  EXPECT_DOUBLE_EQ(e.info().geodesic_distance_m(), 4.3);
}

TEST(EpisodeSetTest, HabitatIdentityRotationFacesPlusY) {
  const char* text = R"({"task": "land_air_point_goal", "episodes": [{"episode_id": 7, "building_id": "b",
    "start_position": [0, 0, 0], "start_rotation": [0, 0, 0, 1], "goals": [{"position": [0, 0, -5], "radius": 0.5}]}]})";
  auto set = ParseEpisodeSet(text, {.y_up = true, .default_building_id = ""});
  ASSERT_TRUE(set.ok()) << set.status();
  const v1::EpisodeSpec& e = set->episodes(0);
  EXPECT_EQ(e.episode_id(), "7");
  EXPECT_EQ(e.task(), v1::TASK_KIND_LAND_AIR_POINT_GOAL) << "the file's default task";
  const Eigen::Quaterniond q = FromProto(e.start_rotation());
  EXPECT_TRUE((q * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d(0, 1, 0), 1e-9));
  // The goal 5 m ahead of habitat's agent is 5 m ahead of ours.
  EXPECT_NEAR(e.goals(0).position().y_m(), 5.0, 1e-12);
  EXPECT_DOUBLE_EQ(e.goals(0).radius_m(), 0.5);
}

TEST(EpisodeSetTest, ErrorsNameTheEpisodeAndField) {
  auto expect_error = [](const std::string& text, const std::string& where) {
    auto set = ParseEpisodeSet(text);
    ASSERT_FALSE(set.ok()) << text;
    EXPECT_EQ(set.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(set.status().message().find(where), std::string::npos) << set.status();
  };
  const std::string ok = R"({"episode_id": "a", "task": "object_nav", "building_id": "b", "start_position": [0, 0, 0], "object_category": "chair"})";
  expect_error(R"({"episodes": [)" + ok + R"(, {"episode_id": "b", "task": "object_nav", "building_id": "b",
    "start_position": [0, 0], "object_category": "chair"}]})", "episodes[1].start_position: expected an array of 3 numbers");
  expect_error(R"({"episodes": [)" + ok + "," + ok + "]}", "episodes[1].episode_id: 'a' is repeated");
  expect_error(R"({"episodes": [{"episode_id": "x", "building_id": "b", "start_position": [0, 0, 0],
    "goals": [{"position": [1, 0, 0]}]}]})", "episodes[0].task: missing");
  expect_error(R"({"episodes": [{"episode_id": "x", "task": "flying", "building_id": "b"}]})", "episodes[0].task: unknown task 'flying'");
  expect_error(R"({"episodes": [{"episode_id": "x", "task": "land_air_point_goal", "building_id": "b",
    "start_position": [0, 0, 0], "goals": []}]})", "episodes[0].goals: empty");
  expect_error(R"({"episodes": [{"episode_id": "x", "task": "land_air_point_goal", "building_id": "b",
    "start_position": [0, 0, 0], "goals": [{"position": [1, 0, 0], "radius": -1}]}]})", "episodes[0].goals[0].radius: is negative");
  expect_error(R"({"episodes": [{"episode_id": "x", "task": "land_air_point_goal", "start_position": [0, 0, 0],
    "goals": [{"position": [1, 0, 0]}]}]})", "episodes[0].building_id");
  expect_error("{\"episodes\": [", "not valid JSON");
  expect_error("[]", "episodes: expected an array");
  expect_error(std::string("\x1f\x8b garbage", 10), "corrupt gzip");
}

TEST(EpisodeSetTest, DefaultBuildingFillsEpisodesWithoutOne) {
  const char* text = R"({"episodes": [{"episode_id": "x", "task": "land_air_point_goal", "start_position": [0, 0, 0],
    "goals": [{"position": [1, 0, 0]}]}]})";
  auto set = ParseEpisodeSet(text, {.default_building_id = "b9"});
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_EQ(set->episodes(0).building_id(), "b9");
}

}  // namespace
}  // namespace sitenav::orchestrator
