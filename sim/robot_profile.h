// Robot profiles of the simulator: body, cameras, discrete action space, energy model and limits, with
// the seeds' parameters for the four built-in robots (ARCHITECTURE.md "Parameters from the seeds").
// The structs mirror sitenav.v1.RobotProfile and its parts field for field, in the same units (metres,
// radians, watts); the service converts them to and from the protos. A few fields exist only here
// (the motion timing and whether soft obstacles are pushed through); they say so.
//
//   const RobotProfile* quadruped = FindRobotProfile("quadruped");
//   SITENAV_RETURN_IF_ERROR(ValidateRobotProfile(custom));   // a caller-given profile
//
// Plain data, thread-compatible; the built-in profiles are immutable and safe to share.
#ifndef SITENAV_SIM_ROBOT_PROFILE_H_
#define SITENAV_SIM_ROBOT_PROFILE_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"

namespace sitenav::sim {

// sitenav.v1.Action, same numbers.
enum class Action : int {
  kUnspecified = 0,
  kMoveForward = 1,  // ActionSpace::forward_step_m along the heading
  kTurnLeft = 2,     // counter-clockwise by ActionSpace::turn_angle_rad
  kTurnRight = 3,    // clockwise by ActionSpace::turn_angle_rad
  kStop = 4,
  kOpen = 5,         // nearest openable door or container within ActionSpace::open_reach_m
  kTakeOff = 6,      // land-air: LAND -> AIR, climb to ActionSpace::flight_altitude_m
  kLand = 7,         // land-air: descend to the ground below, AIR -> LAND
  kAscend = 8,       // land-air in AIR: up by ActionSpace::vertical_step_m
  kDescend = 9,      // land-air in AIR: down by ActionSpace::vertical_step_m, never below the ground
};

// "MOVE_FORWARD", "TURN_LEFT" ... (the proto names without the ACTION_ prefix).
std::string_view ActionName(Action action);

// sitenav.v1.LocomotionMode.
enum class LocomotionMode : int { kUnspecified = 0, kLand = 1, kAir = 2 };

// sitenav.v1.RobotKind.
enum class RobotKind : int { kUnspecified = 0, kQuadruped = 1, kWheeled = 2, kMobileManipulator = 3, kLandAir = 4 };

// sitenav.v1.Modality.
enum class Modality : int { kUnspecified = 0, kRgb = 1, kDepth = 2, kSemantic = 3, kInstance = 4 };

// sitenav.v1.CameraSpec: a camera on the body. Body frame: origin on the ground below the body centre,
// x forward, y left, z up. The image follows OpenCV (x right, y down, z along the optical axis).
struct CameraSpec {
  std::string name;                                         // unique within the profile: "front", "back"
  Eigen::Vector3d mount_position = Eigen::Vector3d::Zero();  // optical centre in the body frame, metres
  double mount_yaw_rad = 0.0;   // optical axis from the body's x axis, counter-clockwise (pi: rear-facing)
  double pitch_down_rad = 0.0;  // downward tilt of the optical axis; positive looks down
  uint32_t width_px = 0;
  uint32_t height_px = 0;
  double hfov_rad = 0.0;        // horizontal field of view, in (0, pi)
  double min_depth_m = 0.0;     // depth returns nearer than this are dropped
  double max_depth_m = 0.0;     // depth returns farther than this are dropped; 0 = unlimited
  std::vector<Modality> modalities;
  bool recording_only = false;  // records the experiment, never feeds the agent (seed 000 back camera)
};

// sitenav.v1.ActionSpace.
struct ActionSpace {
  std::vector<Action> allowed_actions;  // others are refused
  double forward_step_m = 0.0;
  double turn_angle_rad = 0.0;
  double open_reach_m = 0.0;       // from the body centre; robots with OPEN only
  double flight_altitude_m = 0.0;  // above the ground, reached by TAKE_OFF; land-air only
  double vertical_step_m = 0.0;    // one ASCEND / DESCEND; land-air only

  bool Allows(Action action) const;
};

// sitenav.v1.EnergyModel (seed 002 table II); all zero for robots without energy accounting.
struct EnergyModel {
  double land_power_w = 0.0;          // J/s drawn in LAND mode
  double air_power_w = 0.0;           // J/s drawn in AIR mode
  double battery_capacity_wh = 0.0;
  double mode_switch_energy_j = 0.0;  // extra per take-off or landing
};

// How long actions take (simulator only, not in the proto): an action lasts its nominal length over its
// speed, e.g. one forward step forward_step_m / ground_speed_mps, whether or not it was blocked. Sim time
// and the per-mode energy follow from it.
struct MotionTiming {
  double ground_speed_mps = 0.5;
  double air_speed_mps = 1.0;
  double vertical_speed_mps = 0.5;  // take-off, ascend, descend, land
  double turn_rate_radps = 1.0;
  double open_duration_s = 2.0;     // one OPEN attempt
};

// sitenav.v1.RobotProfile.
struct RobotProfile {
  std::string name;  // "quadruped", "objectnav_agent", "mobile_manipulator", "land_air"
  RobotKind kind = RobotKind::kUnspecified;
  std::string description;
  double body_radius_m = 0.0;  // collision cylinder
  double body_height_m = 0.0;
  double mass_kg = 0.0;
  double max_step_height_m = 0.0;  // highest step climbed (and deepest drop taken) on the ground
  double max_slope_rad = 0.0;      // steepest ground climbed
  std::vector<CameraSpec> cameras;
  ActionSpace action_space;
  EnergyModel energy;
  uint32_t default_max_steps = 0;
  double default_success_distance_m = 0.0;

  // Simulator only: the robot pushes through soft obstacles (curtains, tarps; seed 002) instead of being
  // stopped by them. Rigid obstacles always block.
  bool passes_soft_obstacles = false;
  MotionTiming timing;
};

// The built-in profiles, in the order above.
const std::vector<RobotProfile>& RobotProfiles();

// The built-in profile called `name`; nullptr when there is none.
const RobotProfile* FindRobotProfile(std::string_view name);

// OK when `profile` can be simulated; else INVALID_ARGUMENT naming the first bad field
// ("cameras[1].hfov_rad: 3.5 is not in (0, pi)").
absl::Status ValidateRobotProfile(const RobotProfile& profile);

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_ROBOT_PROFILE_H_
