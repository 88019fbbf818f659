#include "sim/robot_profile.h"

#include <cmath>
#include <functional>
#include <utility>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sitenav::sim {
namespace {

using ::testing::HasSubstr;

double Deg(double d) { return d * M_PI / 180; }

TEST(RobotProfileTest, BuiltInProfilesAreValidAndFoundByName) {
  ASSERT_EQ(RobotProfiles().size(), 4u);
  for (const RobotProfile& p : RobotProfiles()) {
    EXPECT_TRUE(ValidateRobotProfile(p).ok()) << p.name << ": " << ValidateRobotProfile(p);
    EXPECT_EQ(FindRobotProfile(p.name), &p);
  }
  EXPECT_EQ(FindRobotProfile("hexapod"), nullptr);
}

// The seeds' parameters (ARCHITECTURE.md "Parameters from the seeds").
TEST(RobotProfileTest, SeedParameters) {
  const RobotProfile& q = *FindRobotProfile("quadruped");
  EXPECT_EQ(q.kind, RobotKind::kQuadruped);
  EXPECT_DOUBLE_EQ(q.body_radius_m, 0.28);
  EXPECT_DOUBLE_EQ(q.body_height_m, 0.55);
  EXPECT_DOUBLE_EQ(q.action_space.forward_step_m, 0.3);
  EXPECT_NEAR(q.action_space.turn_angle_rad, Deg(15), 1e-12);
  EXPECT_GE(q.max_step_height_m, 0.18);  // the sample building's risers
  ASSERT_EQ(q.cameras.size(), 2u);
  EXPECT_EQ(q.cameras[0].width_px, 1280u);
  EXPECT_EQ(q.cameras[0].height_px, 720u);
  EXPECT_NEAR(q.cameras[0].hfov_rad, Deg(90), 1e-12);
  EXPECT_DOUBLE_EQ(q.cameras[0].mount_position.z(), 1.0);
  EXPECT_FALSE(q.cameras[0].recording_only);
  EXPECT_EQ(q.cameras[1].width_px, 640u);
  EXPECT_NEAR(q.cameras[1].pitch_down_rad, Deg(36), 1e-12);
  EXPECT_DOUBLE_EQ(q.cameras[1].mount_position.z(), 1.6);
  EXPECT_TRUE(q.cameras[1].recording_only);

  const RobotProfile& o = *FindRobotProfile("objectnav_agent");
  EXPECT_DOUBLE_EQ(o.body_radius_m, 0.18);
  EXPECT_DOUBLE_EQ(o.action_space.forward_step_m, 0.25);
  EXPECT_NEAR(o.action_space.turn_angle_rad, Deg(30), 1e-12);
  EXPECT_EQ(o.default_max_steps, 500u);
  EXPECT_DOUBLE_EQ(o.default_success_distance_m, 1.0);
  ASSERT_EQ(o.cameras.size(), 1u);
  EXPECT_EQ(o.cameras[0].width_px, 640u);
  EXPECT_NEAR(o.cameras[0].hfov_rad, Deg(79), 1e-12);
  EXPECT_DOUBLE_EQ(o.cameras[0].mount_position.z(), 0.88);

  const RobotProfile& m = *FindRobotProfile("mobile_manipulator");
  EXPECT_DOUBLE_EQ(m.action_space.forward_step_m, 0.075);
  EXPECT_NEAR(m.action_space.turn_angle_rad, Deg(35), 1e-12);
  EXPECT_TRUE(m.action_space.Allows(Action::kOpen));
  EXPECT_EQ(m.cameras[0].width_px, 512u);
  EXPECT_EQ(m.cameras[0].height_px, 512u);
  EXPECT_DOUBLE_EQ(m.cameras[0].max_depth_m, 5.0);
  EXPECT_LT(m.max_step_height_m, 0.1);  // seed 003's 0.1-0.8 m obstacles block

  const RobotProfile& l = *FindRobotProfile("land_air");
  EXPECT_EQ(l.kind, RobotKind::kLandAir);
  EXPECT_DOUBLE_EQ(l.mass_kg, 3.4);
  EXPECT_DOUBLE_EQ(l.energy.land_power_w, 87.7);
  EXPECT_DOUBLE_EQ(l.energy.air_power_w, 504.3);
  EXPECT_DOUBLE_EQ(l.energy.battery_capacity_wh, 98.1);
  for (Action a : {Action::kTakeOff, Action::kLand, Action::kAscend, Action::kDescend}) {
    EXPECT_TRUE(l.action_space.Allows(a)) << ActionName(a);
    EXPECT_FALSE(q.action_space.Allows(a)) << ActionName(a);
  }
}

TEST(RobotProfileTest, ActionNumbersMatchTheProto) {
  // sitenav.v1.Action: the service casts between the two.
  EXPECT_EQ(static_cast<int>(Action::kMoveForward), 1);
  EXPECT_EQ(static_cast<int>(Action::kOpen), 5);
  EXPECT_EQ(static_cast<int>(Action::kDescend), 9);
  EXPECT_EQ(ActionName(Action::kTakeOff), "TAKE_OFF");
}

TEST(RobotProfileTest, ValidationNamesTheBadField) {
  const std::pair<const char*, std::function<void(RobotProfile&)>> cases[] = {
      {"name", [](RobotProfile& p) { p.name.clear(); }},
      {"body_radius_m", [](RobotProfile& p) { p.body_radius_m = 0; }},
      {"body_radius_m", [](RobotProfile& p) { p.body_radius_m = std::nan(""); }},
      {"body_height_m", [](RobotProfile& p) { p.body_height_m = -1; }},
      {"max_step_height_m", [](RobotProfile& p) { p.max_step_height_m = p.body_height_m; }},
      {"max_slope_rad", [](RobotProfile& p) { p.max_slope_rad = 2; }},
      {"cameras[0]: image size", [](RobotProfile& p) { p.cameras[0].width_px = 0; }},
      {"cameras[1].hfov_rad", [](RobotProfile& p) { p.cameras[1].hfov_rad = 3.5; }},
      {"cameras[0].hfov_rad", [](RobotProfile& p) { p.cameras[0].hfov_rad = std::nan(""); }},
      {"cameras[0].mount_position", [](RobotProfile& p) { p.cameras[0].mount_position.x() = INFINITY; }},
      {"cameras[0].max_depth_m", [](RobotProfile& p) { p.cameras[0].max_depth_m = -1; }},
      {"cameras[1].name", [](RobotProfile& p) { p.cameras[1].name = p.cameras[0].name; }},
      {"cameras[0].modalities", [](RobotProfile& p) { p.cameras[0].modalities.clear(); }},
      {"forward_step_m", [](RobotProfile& p) { p.action_space.forward_step_m = 0; }},
      {"turn_angle_rad", [](RobotProfile& p) { p.action_space.turn_angle_rad = 4; }},
      {"LAND without TAKE_OFF", [](RobotProfile& p) { p.action_space.allowed_actions.push_back(Action::kLand); }},
      {"energy.air_power_w", [](RobotProfile& p) { p.energy.air_power_w = -5; }},
      {"timing.ground_speed_mps", [](RobotProfile& p) { p.timing.ground_speed_mps = 0; }},
  };
  for (const auto& [field, edit] : cases) {
    RobotProfile p = *FindRobotProfile("quadruped");
    edit(p);
    const absl::Status status = ValidateRobotProfile(p);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_THAT(status.message(), HasSubstr(field));
  }
  RobotProfile flyer = *FindRobotProfile("land_air");
  flyer.action_space.flight_altitude_m = 0;
  EXPECT_THAT(ValidateRobotProfile(flyer).message(), HasSubstr("flight_altitude_m"));
}

}  // namespace
}  // namespace sitenav::sim
