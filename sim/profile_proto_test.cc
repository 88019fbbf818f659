#include "sim/profile_proto.h"

#include <cmath>

#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"

namespace sitenav::sim {
namespace {

TEST(ProfileProtoTest, BuiltInProfilesRoundTrip) {
  ASSERT_EQ(RobotProfiles().size(), 4u);
  for (const RobotProfile& profile : RobotProfiles()) {
    SCOPED_TRACE(profile.name);
    const v1::RobotProfile proto = ProfileToProto(profile);
    auto back = ProfileFromProto(proto);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(ProfileToProto(*back), proto));
    EXPECT_EQ(back->timing.ground_speed_mps, profile.timing.ground_speed_mps);
    EXPECT_EQ(back->passes_soft_obstacles, profile.passes_soft_obstacles);
  }
  // The seeds' numbers reach the proto (seed 000 quadruped, seed 002 land-air robot).
  const v1::RobotProfile quadruped = ProfileToProto(*FindRobotProfile("quadruped"));
  EXPECT_DOUBLE_EQ(quadruped.body_radius_m(), 0.28);
  EXPECT_DOUBLE_EQ(quadruped.action_space().forward_step_m(), 0.3);
  EXPECT_NEAR(quadruped.action_space().turn_angle_rad(), 15 * M_PI / 180, 1e-12);
  ASSERT_GE(quadruped.cameras_size(), 1);
  EXPECT_EQ(quadruped.cameras(0).width_px(), 1280u);
  const v1::RobotProfile land_air = ProfileToProto(*FindRobotProfile("land_air"));
  EXPECT_DOUBLE_EQ(land_air.energy().land_power_w(), 87.7);
  EXPECT_DOUBLE_EQ(land_air.energy().air_power_w(), 504.3);
  EXPECT_EQ(land_air.kind(), v1::ROBOT_KIND_LAND_AIR);
}

TEST(ProfileProtoTest, BadCustomProfilesNameTheField) {
  const v1::RobotProfile good = ProfileToProto(*FindRobotProfile("objectnav_agent"));
  struct Case {
    const char* field;
    void (*spoil)(v1::RobotProfile*);
  };
  const Case cases[] = {
      {"kind", [](v1::RobotProfile* p) { p->set_kind(static_cast<v1::RobotKind>(99)); }},
      {"body_radius_m", [](v1::RobotProfile* p) { p->set_body_radius_m(-1); }},
      {"body_radius_m", [](v1::RobotProfile* p) { p->set_body_radius_m(std::nan("")); }},
      {"hfov_rad", [](v1::RobotProfile* p) { p->mutable_cameras(0)->set_hfov_rad(4); }},
      {"cameras[0]", [](v1::RobotProfile* p) { p->mutable_cameras(0)->set_width_px(0); }},
      {"modalities", [](v1::RobotProfile* p) { p->mutable_cameras(0)->add_modalities(static_cast<v1::Modality>(42)); }},
      {"allowed_actions", [](v1::RobotProfile* p) { p->mutable_action_space()->add_allowed_actions(static_cast<v1::Action>(77)); }},
  };
  for (const Case& c : cases) {
    v1::RobotProfile bad = good;
    c.spoil(&bad);
    auto result = ProfileFromProto(bad);
    ASSERT_FALSE(result.ok()) << c.field;
    EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(result.status().message().find(c.field), std::string::npos) << result.status();
    EXPECT_NE(result.status().message().find("robot_profile"), std::string::npos) << result.status();
  }
}

}  // namespace
}  // namespace sitenav::sim
