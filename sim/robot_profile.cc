#include "sim/robot_profile.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"

namespace sitenav::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double Deg(double degrees) { return degrees * kPi / 180.0; }

const std::vector<Action> kWalkActions = {Action::kMoveForward, Action::kTurnLeft, Action::kTurnRight, Action::kStop};

// Seed 000 (table 1): the inspection quadruped of the VLN case study.
RobotProfile Quadruped() {
  RobotProfile p;
  p.name = "quadruped";
  p.kind = RobotKind::kQuadruped;
  p.description = "Legged inspection robot that climbs stairs (seed 000)";
  p.body_radius_m = 0.28;
  p.body_height_m = 0.55;
  p.mass_kg = 15.0;             // not in the seed: a Unitree Go2-class robot of this size
  p.max_step_height_m = 0.20;   // above the sample building's 0.18 m risers (building codes: <= 0.19 m)
  p.max_slope_rad = Deg(30);    // not in the seed: what commercial quadrupeds are rated for
  p.cameras.push_back({.name = "front",
                       .mount_position = {0, 0, 1.0},
                       .mount_yaw_rad = 0,
                       .pitch_down_rad = 0,
                       .width_px = 1280,
                       .height_px = 720,
                       .hfov_rad = Deg(90),
                       .min_depth_m = 0,
                       .max_depth_m = 0,
                       .modalities = {Modality::kRgb},
                       .recording_only = false});
  // The seed's "rear-facing (global perspective)" view shows the robot in its surroundings: a chase
  // camera 1 m behind the body centre looking forward over it, 36 deg down (its HFOV is table 1's 90).
  p.cameras.push_back({.name = "back",
                       .mount_position = {-1.0, 0, 1.6},
                       .mount_yaw_rad = 0,
                       .pitch_down_rad = Deg(36),
                       .width_px = 640,
                       .height_px = 480,
                       .hfov_rad = Deg(90),
                       .min_depth_m = 0,
                       .max_depth_m = 0,
                       .modalities = {Modality::kRgb},
                       .recording_only = true});
  p.action_space = {.allowed_actions = kWalkActions, .forward_step_m = 0.3, .turn_angle_rad = Deg(15)};
  p.default_max_steps = 500;  // not in the seed: seed 001's budget
  p.default_success_distance_m = 1.0;
  p.passes_soft_obstacles = true;  // legs push a curtain aside (seed 002's soft obstacles)
  p.timing = {.ground_speed_mps = 0.5, .turn_rate_radps = 1.0};
  return p;
}

// Seed 001: the habitat-lab ObjectNav agent (its challenge configuration: 0.88 m tall, 0.18 m radius,
// RGB-D at the top of the body, depth 0.5-5 m).
RobotProfile ObjectNavAgent() {
  RobotProfile p;
  p.name = "objectnav_agent";
  p.kind = RobotKind::kWheeled;
  p.description = "Cylinder-shaped ObjectNav agent with a differential-drive base (seed 001)";
  p.body_radius_m = 0.18;
  p.body_height_m = 0.88;             // not in the seed: habitat-lab's agent height
  p.mass_kg = 0;                      // not modelled
  p.max_step_height_m = 0.2;          // not in the seed: habitat-sim's navmesh agent_max_climb
  p.max_slope_rad = Deg(45);          // habitat-sim's navmesh agent_max_slope
  p.cameras.push_back({.name = "rgbd",
                       .mount_position = {0, 0, 0.88},
                       .mount_yaw_rad = 0,
                       .pitch_down_rad = 0,
                       .width_px = 640,
                       .height_px = 480,
                       .hfov_rad = Deg(79),
                       .min_depth_m = 0.5,
                       .max_depth_m = 5.0,
                       .modalities = {Modality::kRgb, Modality::kDepth, Modality::kSemantic, Modality::kInstance},
                       .recording_only = false});
  p.action_space = {.allowed_actions = kWalkActions, .forward_step_m = 0.25, .turn_angle_rad = Deg(30)};
  p.default_max_steps = 500;
  p.default_success_distance_m = 1.0;
  p.timing = {.ground_speed_mps = 0.5, .turn_rate_radps = 1.0};
  return p;
}

// Seed 003: the interactive-object-navigation (ION) mobile manipulator, a differential-drive base with
// an arm and a magic OPEN.
RobotProfile MobileManipulator() {
  RobotProfile p;
  p.name = "mobile_manipulator";
  p.kind = RobotKind::kMobileManipulator;
  p.description = "Differential-drive base with an arm that opens doors and containers (seed 003)";
  p.body_radius_m = 0.27;     // not in the seed: iGibson's Fetch base
  p.body_height_m = 1.1;      // not in the seed: Fetch with its head lowered
  p.mass_kg = 0;              // not modelled
  // The seed's obstacles are 0.1-0.8 m high and must block, so the base only rolls over thresholds.
  p.max_step_height_m = 0.05;
  p.max_slope_rad = Deg(15);  // not in the seed: a wheeled base on ramps
  p.cameras.push_back({.name = "rgbd",
                       .mount_position = {0, 0, 1.05},  // not in the seed: a head camera
                       .mount_yaw_rad = 0,
                       .pitch_down_rad = 0,
                       .width_px = 512,
                       .height_px = 512,
                       .hfov_rad = Deg(90),
                       .min_depth_m = 0,
                       .max_depth_m = 5.0,
                       .modalities = {Modality::kRgb, Modality::kDepth, Modality::kSemantic, Modality::kInstance},
                       .recording_only = false});
  p.action_space = {.allowed_actions = {Action::kMoveForward, Action::kTurnLeft, Action::kTurnRight, Action::kStop,
                                        Action::kOpen},
                    .forward_step_m = 0.075,
                    .turn_angle_rad = Deg(35),
                    .open_reach_m = 1.0};  // not in the seed: base radius plus the arm's reach
  p.default_max_steps = 500;
  p.default_success_distance_m = 1.0;
  p.timing = {.ground_speed_mps = 0.3, .turn_rate_radps = 1.0};
  return p;
}

// Seed 002: the land-air bimodal robot (3.4 kg carbon frame, D435i RGB-D, table II powers).
RobotProfile LandAir() {
  RobotProfile p;
  p.name = "land_air";
  p.kind = RobotKind::kLandAir;
  p.description = "Land-air bimodal robot that drives and flies (seed 002)";
  p.body_radius_m = 0.3;        // not in the seed: rotor span of a 3.4 kg quadrotor
  p.body_height_m = 0.3;        // not in the seed
  p.mass_kg = 3.4;
  p.max_step_height_m = 0.05;   // not in the seed: small wheels; higher obstacles are flown over
  p.max_slope_rad = Deg(20);    // not in the seed
  p.cameras.push_back({.name = "rgbd",
                       .mount_position = {0.15, 0, 0.2},
                       .mount_yaw_rad = 0,
                       .pitch_down_rad = 0,
                       .width_px = 640,
                       .height_px = 480,
                       .hfov_rad = Deg(87),  // D435i depth field of view
                       .min_depth_m = 0.3,   // D435i minimum range
                       .max_depth_m = 10.0,  // D435i rated maximum
                       .modalities = {Modality::kRgb, Modality::kDepth, Modality::kSemantic, Modality::kInstance},
                       .recording_only = false});
  p.action_space = {.allowed_actions = {Action::kMoveForward, Action::kTurnLeft, Action::kTurnRight, Action::kStop,
                                        Action::kTakeOff, Action::kLand, Action::kAscend, Action::kDescend},
                    .forward_step_m = 0.25,     // not in the seed: habitat's default step
                    .turn_angle_rad = Deg(30),  // not in the seed: habitat's default turn
                    .flight_altitude_m = 1.5,   // not in the seed: clears seed 001's clutter, under a 2.1 m door
                    .vertical_step_m = 0.25};
  p.energy = {.land_power_w = 87.7, .air_power_w = 504.3, .battery_capacity_wh = 98.1, .mode_switch_energy_j = 0};
  p.default_max_steps = 500;
  p.default_success_distance_m = 1.0;
  p.passes_soft_obstacles = true;  // seed 002: drives through curtains judged traversable
  p.timing = {.ground_speed_mps = 0.5, .air_speed_mps = 1.0, .vertical_speed_mps = 0.5, .turn_rate_radps = 1.0};
  return p;
}

bool Finite(double v) { return std::isfinite(v); }

absl::Status Bad(const std::string& field, double value, std::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", value, " ", std::string(what)));
}

absl::Status ValidateCamera(const CameraSpec& c, const std::string& where) {
  if (c.name.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ".name is empty"));
  if (!c.mount_position.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ".mount_position is not finite"));
  }
  if (!Finite(c.mount_yaw_rad)) return Bad(where + ".mount_yaw_rad", c.mount_yaw_rad, "is not finite");
  if (!(std::abs(c.pitch_down_rad) <= kPi / 2)) {
    return Bad(where + ".pitch_down_rad", c.pitch_down_rad, "is not in [-pi/2, pi/2]");
  }
  if (c.width_px == 0 || c.height_px == 0) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": image size ", c.width_px, "x", c.height_px, " is empty"));
  }
  if (!(c.hfov_rad > 0 && c.hfov_rad < kPi)) return Bad(where + ".hfov_rad", c.hfov_rad, "is not in (0, pi)");
  if (!(c.min_depth_m >= 0) || !Finite(c.min_depth_m)) return Bad(where + ".min_depth_m", c.min_depth_m, "is not >= 0");
  if (!(c.max_depth_m == 0 || (Finite(c.max_depth_m) && c.max_depth_m > c.min_depth_m))) {
    return Bad(where + ".max_depth_m", c.max_depth_m, "is neither 0 (unlimited) nor above min_depth_m");
  }
  if (c.modalities.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ".modalities is empty"));
  for (Modality m : c.modalities) {
    if (m == Modality::kUnspecified || static_cast<int>(m) > static_cast<int>(Modality::kInstance)) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ".modalities: ", static_cast<int>(m), " is not a modality"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateActionSpace(const ActionSpace& a) {
  if (a.allowed_actions.empty()) return absl::InvalidArgumentError("action_space.allowed_actions is empty");
  for (Action action : a.allowed_actions) {
    if (action == Action::kUnspecified || static_cast<int>(action) > static_cast<int>(Action::kDescend)) {
      return absl::InvalidArgumentError(
          absl::StrCat("action_space.allowed_actions: ", static_cast<int>(action), " is not an action"));
    }
  }
  auto positive = [](double v) { return Finite(v) && v > 0; };
  if (a.Allows(Action::kMoveForward) && !positive(a.forward_step_m)) {
    return Bad("action_space.forward_step_m", a.forward_step_m, "is not positive");
  }
  if ((a.Allows(Action::kTurnLeft) || a.Allows(Action::kTurnRight)) &&
      !(positive(a.turn_angle_rad) && a.turn_angle_rad <= kPi)) {
    return Bad("action_space.turn_angle_rad", a.turn_angle_rad, "is not in (0, pi]");
  }
  if (a.Allows(Action::kOpen) && !positive(a.open_reach_m)) {
    return Bad("action_space.open_reach_m", a.open_reach_m, "is not positive");
  }
  if (a.Allows(Action::kTakeOff) && !positive(a.flight_altitude_m)) {
    return Bad("action_space.flight_altitude_m", a.flight_altitude_m, "is not positive");
  }
  if ((a.Allows(Action::kAscend) || a.Allows(Action::kDescend)) && !positive(a.vertical_step_m)) {
    return Bad("action_space.vertical_step_m", a.vertical_step_m, "is not positive");
  }
  const bool flies = a.Allows(Action::kTakeOff);
  for (Action air_only : {Action::kLand, Action::kAscend, Action::kDescend}) {
    if (a.Allows(air_only) && !flies) {
      return absl::InvalidArgumentError(
          absl::StrCat("action_space.allowed_actions: ", std::string(ActionName(air_only)), " without TAKE_OFF"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::string_view ActionName(Action action) {
  switch (action) {
    case Action::kUnspecified: return "UNSPECIFIED";
    case Action::kMoveForward: return "MOVE_FORWARD";
    case Action::kTurnLeft: return "TURN_LEFT";
    case Action::kTurnRight: return "TURN_RIGHT";
    case Action::kStop: return "STOP";
    case Action::kOpen: return "OPEN";
    case Action::kTakeOff: return "TAKE_OFF";
    case Action::kLand: return "LAND";
    case Action::kAscend: return "ASCEND";
    case Action::kDescend: return "DESCEND";
  }
  return "UNKNOWN";
}

bool ActionSpace::Allows(Action action) const {
  return std::find(allowed_actions.begin(), allowed_actions.end(), action) != allowed_actions.end();
}

const std::vector<RobotProfile>& RobotProfiles() {
  static const auto* profiles =
      new std::vector<RobotProfile>{Quadruped(), ObjectNavAgent(), MobileManipulator(), LandAir()};
  return *profiles;
}

const RobotProfile* FindRobotProfile(std::string_view name) {
  for (const RobotProfile& p : RobotProfiles()) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

absl::Status ValidateRobotProfile(const RobotProfile& p) {
  if (p.name.empty()) return absl::InvalidArgumentError("name is empty");
  if (!(Finite(p.body_radius_m) && p.body_radius_m > 0)) {
    return Bad("body_radius_m", p.body_radius_m, "is not positive");
  }
  if (!(Finite(p.body_height_m) && p.body_height_m > 0)) {
    return Bad("body_height_m", p.body_height_m, "is not positive");
  }
  if (!(Finite(p.mass_kg) && p.mass_kg >= 0)) return Bad("mass_kg", p.mass_kg, "is not >= 0");
  // The body is swept lifted by the step height, so some body must remain above it.
  if (!(p.max_step_height_m >= 0 && p.max_step_height_m < p.body_height_m)) {
    return Bad("max_step_height_m", p.max_step_height_m, "is not in [0, body_height_m)");
  }
  if (!(p.max_slope_rad >= 0 && p.max_slope_rad < kPi / 2)) {
    return Bad("max_slope_rad", p.max_slope_rad, "is not in [0, pi/2)");
  }
  std::set<std::string> names;
  for (size_t i = 0; i < p.cameras.size(); ++i) {
    const std::string where = absl::StrCat("cameras[", i, "]");
    if (absl::Status s = ValidateCamera(p.cameras[i], where); !s.ok()) return s;
    if (!names.insert(p.cameras[i].name).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, ".name: \"", p.cameras[i].name, "\" is used twice"));
    }
  }
  if (absl::Status s = ValidateActionSpace(p.action_space); !s.ok()) return s;
  const EnergyModel& e = p.energy;
  for (auto [field, v] : {std::pair<const char*, double>{"energy.land_power_w", e.land_power_w},
                          {"energy.air_power_w", e.air_power_w},
                          {"energy.battery_capacity_wh", e.battery_capacity_wh},
                          {"energy.mode_switch_energy_j", e.mode_switch_energy_j},
                          {"default_success_distance_m", p.default_success_distance_m}}) {
    if (!(Finite(v) && v >= 0)) return Bad(field, v, "is not >= 0");
  }
  const MotionTiming& t = p.timing;
  for (auto [field, v] : {std::pair<const char*, double>{"timing.ground_speed_mps", t.ground_speed_mps},
                          {"timing.air_speed_mps", t.air_speed_mps},
                          {"timing.vertical_speed_mps", t.vertical_speed_mps},
                          {"timing.turn_rate_radps", t.turn_rate_radps},
                          {"timing.open_duration_s", t.open_duration_s}}) {
    if (!(Finite(v) && v > 0)) return Bad(field, v, "is not positive");
  }
  return absl::OkStatus();
}

}  // namespace sitenav::sim
