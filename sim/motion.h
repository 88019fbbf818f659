// Discrete robot actions (seeds 000-003) executed as continuous motion with collision in a World.
//
//   SITENAV_ASSIGN_OR_RETURN(MotionModel motion, MotionModel::Create(world.get(), *FindRobotProfile("quadruped")));
//   SITENAV_ASSIGN_OR_RETURN(RobotState state, motion.Place({.position = {2, 7.5, 0}, .yaw_rad = 0}));
//   ActionOutcome out = motion.Step(Action::kMoveForward, &state);   // out.collided, state.position ...
//
// The body is an upright cylinder of the profile's radius and height. On the ground, MOVE_FORWARD moves
// it in sub-steps of at most MotionOptions::max_substep_m, each
//   1. a horizontal convex sweep of the body lifted by max_step_height_m (what is lower is stepped over),
//      stopping at contact or, with allow_sliding, sliding along what it touched (habitat-sim's "allow
//      sliding" behaviour);
//   2. ground following: a thin disc of the body's radius swept down finds the highest ground under the
//      footprint within max_step_height_m above or below, and the body origin steps up or down to it
//      (a vertical sweep checks the head room). Going by the footprint lets the front feet take the
//      next stair as they reach it: a body whose radius exceeds the tread (0.28 m against the sample
//      building's 0.252 m) would otherwise wedge against the riser after next. So on stairs the origin rides on the highest step under the body, up to two
//      risers above the tread under the centre. A ray under the centre follows the ground there: where
//      it drops or rises by more than max_step_height_m from one sub-step to the next (a ledge), or is
//      steeper than max_slope_rad, the robot stops before the sub-step, reported as a collision.
// Turns rotate in place (a cylinder sweeps nothing). In AIR mode (land-air robot) the whole body is swept:
// forward at constant height, ASCEND / DESCEND vertically; TAKE_OFF climbs to the flight altitude or
// below the ceiling; LAND descends onto the ground below the centre. Passable bodies never block a
// robot whose profile passes soft obstacles and are reported as pushed through; for other robots they
// are as rigid as the rest.
//
// Time: every executed action lasts its nominal duration (MotionTiming in the profile), blocked or not,
// as a robot pushing against a wall still spends it; energy is power times time per mode (seed 002:
// 87.7 J/s on land, 504.3 J/s in the air) plus the profile's energy per mode switch.
//
// A MotionModel is immutable; Step is thread-safe for distinct states (the World must not change
// meanwhile). The same world, profile, start state and actions give bit-identical states.
#ifndef SITENAV_SIM_MOTION_H_
#define SITENAV_SIM_MOTION_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "sim/robot_profile.h"
#include "sim/world.h"

namespace sitenav::sim {

// Pose of the body frame: origin on the ground below the body centre (on land) or at the bottom of the
// body (in the air), x forward; yaw counter-clockwise from world +X.
struct Pose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
};

// The robot's state and counters since it was placed (sitenav.v1.RobotState, without odometry noise).
struct RobotState {
  Pose pose;
  LocomotionMode mode = LocomotionMode::kLand;
  double altitude_m = 0.0;  // body bottom above the ground below it; 0 on land
  bool collided = false;    // the last action was blocked or deflected
  uint32_t step_count = 0;  // actions executed
  uint32_t collision_count = 0;
  double distance_m = 0.0;  // path length of the body origin
  double climbed_m = 0.0;   // total rise of the body origin (stairs, steps, flight)
  double sim_time_s = 0.0;
  double land_time_s = 0.0;
  double air_time_s = 0.0;
  double land_distance_m = 0.0;  // the part of distance_m moved on land
  double air_distance_m = 0.0;   // the part moved in the air (take-off and landing included)
  uint32_t mode_switches = 0;
  double land_energy_j = 0.0;
  double air_energy_j = 0.0;
  double switch_energy_j = 0.0;

  double energy_j() const { return land_energy_j + air_energy_j + switch_energy_j; }
};

struct MotionOptions {
  // Slide along walls instead of stopping at them (habitat-sim's default).
  bool allow_sliding = true;
  // Longest sub-step of a forward move; shorter than any step tread (0.28 m in the sample building) so
  // each sub-step meets at most one riser.
  double max_substep_m = 0.05;
  // Gap kept to what the body touches, so the next sweep does not start in contact.
  double skin_m = 0.005;
  // Sliding iterations per sub-step (a corner needs two).
  int max_slides = 3;
};

// The result of one action (sitenav.v1.ActionResult).
struct ActionOutcome {
  Action action = Action::kUnspecified;
  bool executed = false;
  std::string refusal_reason;  // why not executed
  bool collided = false;
  double moved_m = 0.0;        // path length of this action
  double turned_rad = 0.0;     // counter-clockwise
  uint32_t opened_instance_id = 0;
  std::vector<uint32_t> pushed_through;  // instances of passable bodies the body went through, in order
  double duration_s = 0.0;
};

// OK when `pose` is a place the robot can be in `mode`: finite, the body overlapping no blocking
// geometry and not inside a closed solid, and on land with ground under the footprint within the step
// height of pose.z and under the centre (at most three step heights lower, for stairs). Else
// INVALID_ARGUMENT saying what is wrong and which instance is in the way.
absl::Status ValidatePose(const World& world, const RobotProfile& body, const Pose& pose,
                          LocomotionMode mode = LocomotionMode::kLand);

class MotionModel {
 public:
  // `world` must outlive the model. INVALID_ARGUMENT for a profile ValidateRobotProfile rejects or bad
  // options.
  static absl::StatusOr<MotionModel> Create(const World* world, RobotProfile profile, MotionOptions options = {});

  // The state of the robot placed at `pose` (validated with ValidatePose; on land its height is snapped
  // to the ground under the centre), counters zero.
  absl::StatusOr<RobotState> Place(const Pose& pose, LocomotionMode mode = LocomotionMode::kLand) const;

  // Executes `action` from `*state` and updates it. Actions the profile does not allow, or that do not
  // apply in the current mode (LAND on the ground, TAKE_OFF in the air), are refused: executed false,
  // state unchanged. OPEN acts on openable doors and containers, which this world does not model yet:
  // it executes (and takes its time) with opened_instance_id 0, as when nothing is in reach.
  ActionOutcome Step(Action action, RobotState* state) const;

  const RobotProfile& profile() const { return profile_; }
  const MotionOptions& options() const { return options_; }

 private:
  MotionModel(const World* world, RobotProfile profile, MotionOptions options);

  HitFilter Blocking() const;
  // How many sub-steps a forward move takes, and the displacement of each.
  std::pair<int, Eigen::Vector3d> Substeps(double yaw_rad) const;
  void MoveForwardOnLand(RobotState* state, ActionOutcome* out) const;
  void MoveForwardInAir(RobotState* state, ActionOutcome* out) const;
  // Moves the whole body by `dz`, stopping at contact; returns the signed height moved.
  double MoveVertically(double dz, RobotState* state, ActionOutcome* out) const;
  void Land(RobotState* state, ActionOutcome* out) const;
  // Horizontal sweep of `body` from `center` by `motion`, sliding when allowed; returns the displacement
  // and sets *hit when something was touched.
  Eigen::Vector3d SlideSweep(const Cylinder& body, const Eigen::Vector3d& center, const Eigen::Vector3d& motion,
                             bool* hit) const;
  void RecordPushedThrough(const Cylinder& body, const Eigen::Vector3d& center, ActionOutcome* out) const;
  // Height of the body bottom above the ground below `origin`.
  double AltitudeAt(const Eigen::Vector3d& origin) const;

  const World* world_;
  RobotProfile profile_;
  MotionOptions options_;
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_MOTION_H_
