#include "sim/profile_proto.h"

#include "absl/strings/str_cat.h"
#include "common/geometry_proto.h"
#include "common/status.h"

namespace sitenav::sim {

v1::RobotProfile ProfileToProto(const RobotProfile& profile) {
  v1::RobotProfile out;
  out.set_name(profile.name);
  out.set_kind(static_cast<v1::RobotKind>(profile.kind));
  out.set_description(profile.description);
  out.set_body_radius_m(profile.body_radius_m);
  out.set_body_height_m(profile.body_height_m);
  out.set_mass_kg(profile.mass_kg);
  out.set_max_step_height_m(profile.max_step_height_m);
  out.set_max_slope_rad(profile.max_slope_rad);
  for (const CameraSpec& camera : profile.cameras) {
    v1::CameraSpec* c = out.add_cameras();
    c->set_name(camera.name);
    ToProto(camera.mount_position, c->mutable_mount_position());
    c->set_mount_yaw_rad(camera.mount_yaw_rad);
    c->set_pitch_down_rad(camera.pitch_down_rad);
    c->set_width_px(camera.width_px);
    c->set_height_px(camera.height_px);
    c->set_hfov_rad(camera.hfov_rad);
    c->set_min_depth_m(camera.min_depth_m);
    c->set_max_depth_m(camera.max_depth_m);
    for (Modality m : camera.modalities) c->add_modalities(static_cast<v1::Modality>(m));
    c->set_recording_only(camera.recording_only);
  }
  v1::ActionSpace* actions = out.mutable_action_space();
  for (Action a : profile.action_space.allowed_actions) actions->add_allowed_actions(static_cast<v1::Action>(a));
  actions->set_forward_step_m(profile.action_space.forward_step_m);
  actions->set_turn_angle_rad(profile.action_space.turn_angle_rad);
  actions->set_open_reach_m(profile.action_space.open_reach_m);
  actions->set_flight_altitude_m(profile.action_space.flight_altitude_m);
  actions->set_vertical_step_m(profile.action_space.vertical_step_m);
  v1::EnergyModel* energy = out.mutable_energy();
  energy->set_land_power_w(profile.energy.land_power_w);
  energy->set_air_power_w(profile.energy.air_power_w);
  energy->set_battery_capacity_wh(profile.energy.battery_capacity_wh);
  energy->set_mode_switch_energy_j(profile.energy.mode_switch_energy_j);
  out.set_default_max_steps(profile.default_max_steps);
  out.set_default_success_distance_m(profile.default_success_distance_m);
  return out;
}

absl::StatusOr<RobotProfile> ProfileFromProto(const v1::RobotProfile& proto) {
  RobotProfile out;
  // Simulator-only fields: as the built-in robot of that kind has them.
  for (const RobotProfile& builtin : RobotProfiles()) {
    if (static_cast<int>(builtin.kind) == static_cast<int>(proto.kind())) {
      out.timing = builtin.timing;
      out.passes_soft_obstacles = builtin.passes_soft_obstacles;
      break;
    }
  }
  if (!v1::RobotKind_IsValid(proto.kind()) || proto.kind() == v1::ROBOT_KIND_UNSPECIFIED) {
    return absl::InvalidArgumentError(absl::StrCat("robot_profile.kind: ", proto.kind(), " is not a robot kind"));
  }
  out.name = proto.name();
  out.kind = static_cast<RobotKind>(proto.kind());
  out.description = proto.description();
  out.body_radius_m = proto.body_radius_m();
  out.body_height_m = proto.body_height_m();
  out.mass_kg = proto.mass_kg();
  out.max_step_height_m = proto.max_step_height_m();
  out.max_slope_rad = proto.max_slope_rad();
  for (int i = 0; i < proto.cameras_size(); ++i) {
    const v1::CameraSpec& c = proto.cameras(i);
    CameraSpec camera;
    camera.name = c.name();
    camera.mount_position = FromProto(c.mount_position());
    camera.mount_yaw_rad = c.mount_yaw_rad();
    camera.pitch_down_rad = c.pitch_down_rad();
    camera.width_px = c.width_px();
    camera.height_px = c.height_px();
    camera.hfov_rad = c.hfov_rad();
    camera.min_depth_m = c.min_depth_m();
    camera.max_depth_m = c.max_depth_m();
    for (int m : c.modalities()) {
      if (m <= v1::MODALITY_UNSPECIFIED || m > v1::MODALITY_INSTANCE) {
        return absl::InvalidArgumentError(absl::StrCat("robot_profile.cameras[", i, "].modalities: ", m,
                                                       " is not a modality"));
      }
      camera.modalities.push_back(static_cast<Modality>(m));
    }
    camera.recording_only = c.recording_only();
    out.cameras.push_back(std::move(camera));
  }
  const v1::ActionSpace& actions = proto.action_space();
  for (int a : actions.allowed_actions()) {
    if (a <= v1::ACTION_UNSPECIFIED || a > v1::ACTION_DESCEND) {
      return absl::InvalidArgumentError(absl::StrCat("robot_profile.action_space.allowed_actions: ", a,
                                                     " is not an action"));
    }
    out.action_space.allowed_actions.push_back(static_cast<Action>(a));
  }
  out.action_space.forward_step_m = actions.forward_step_m();
  out.action_space.turn_angle_rad = actions.turn_angle_rad();
  out.action_space.open_reach_m = actions.open_reach_m();
  out.action_space.flight_altitude_m = actions.flight_altitude_m();
  out.action_space.vertical_step_m = actions.vertical_step_m();
  out.energy.land_power_w = proto.energy().land_power_w();
  out.energy.air_power_w = proto.energy().air_power_w();
  out.energy.battery_capacity_wh = proto.energy().battery_capacity_wh();
  out.energy.mode_switch_energy_j = proto.energy().mode_switch_energy_j();
  out.default_max_steps = proto.default_max_steps();
  out.default_success_distance_m = proto.default_success_distance_m();
  SITENAV_RETURN_IF_ERROR(Annotate(ValidateRobotProfile(out), "robot_profile"));
  return out;
}

}  // namespace sitenav::sim
