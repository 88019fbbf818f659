#include "sim/motion.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sitenav::sim {
namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
// Half height of the disc swept down to find the ground under the footprint.
constexpr double kGroundProbeHalfHeightM = 0.02;
// The centre ray's height replaces the disc's (exact on flat ground) when the two agree within this.
constexpr double kSameGroundM = 0.01;
// What the ground probe meets counts as ground only when its normal is within ~84 degrees of up: the face
// of a wall the disc slides down along is not ground. (A wall tilted by a degree once read as ground at
// the top of the probe, and a robot beside a door jamb rose by its step height and could not step down.)
constexpr double kGroundMinCosine = 0.1;

const Vector3d kUp = Vector3d::UnitZ();

// The body above the step height: what the horizontal sweeps move (what is lower is stepped over).
Cylinder LandBody(const RobotProfile& p) {
  return {p.body_radius_m, 0.5 * (p.body_height_m - p.max_step_height_m)};
}
Vector3d LandCenter(const RobotProfile& p, const Vector3d& origin) {
  return origin + (p.max_step_height_m + LandBody(p).half_height_m) * kUp;
}
Cylinder AirBody(const RobotProfile& p) { return {p.body_radius_m, 0.5 * p.body_height_m}; }
Vector3d AirCenter(const RobotProfile& p, const Vector3d& origin) { return origin + 0.5 * p.body_height_m * kUp; }

HitFilter BlockingFor(const RobotProfile& p) {
  return p.passes_soft_obstacles ? HitFilter::kBlocking : HitFilter::kAll;
}

struct Ground {
  double height = 0.0;         // the highest ground under the footprint: where the body origin goes
  double centre_height = 0.0;  // the ground under the centre
  enum Problem { kNone, kMissing, kNoCentreSupport, kSteep } problem = kNone;
};

// The ground for a body origin at (xy, z), see "ground following" in motion.h; the ground under the
// centre is looked for down to `centre_floor`.
Ground FindGround(const World& world, const RobotProfile& p, const Vector3d& origin, double centre_floor) {
  const double s = p.max_step_height_m;
  const Cylinder probe{p.body_radius_m, kGroundProbeHalfHeightM};
  const Vector3d top = origin + (s + probe.half_height_m) * kUp;
  const std::optional<WorldHit> disc =
      world.SweepCylinder(probe, top, top - 2 * s * kUp, BlockingFor(p), kGroundMinCosine);
  Ground ground;
  if (!disc) {
    ground.problem = Ground::kMissing;
    return ground;
  }
  ground.height = origin.z() + s - disc->fraction * 2 * s;
  const std::optional<WorldHit> centre =
      world.CastRay(Vector3d(origin.x(), origin.y(), ground.height + 1e-3),
                    Vector3d(origin.x(), origin.y(), std::min(centre_floor, ground.height) - 1e-3), BlockingFor(p));
  if (!centre) {
    ground.problem = Ground::kNoCentreSupport;
    return ground;
  }
  ground.centre_height = centre->point.z();
  if (centre->normal.z() < std::cos(p.max_slope_rad)) {
    ground.problem = Ground::kSteep;
  } else if (std::abs(ground.centre_height - ground.height) < kSameGroundM) {
    ground.height = ground.centre_height;
  }
  return ground;
}

std::string Describe(const World& world, const WorldHit& hit) {
  const WorldMesh& mesh = world.mesh();
  std::string what = hit.body == kStaticMeshBody ? "mesh" : absl::StrCat("box ", hit.body);
  for (const MeshClass& c : mesh.classes) {
    if (c.id == hit.class_id) absl::StrAppend(&what, " ", c.name);
  }
  if (hit.instance_id > 0) {
    absl::StrAppend(&what, " instance ", hit.instance_id);
    if (hit.body == kStaticMeshBody && hit.instance_id <= mesh.instances.size() &&
        !mesh.instances[hit.instance_id - 1].code.empty()) {
      absl::StrAppend(&what, " (", mesh.instances[hit.instance_id - 1].code, ")");
    }
  }
  return what;
}

std::string Format(const Vector3d& p) { return absl::StrFormat("(%.3f, %.3f, %.3f)", p.x(), p.y(), p.z()); }

}  // namespace

absl::Status ValidatePose(const World& world, const RobotProfile& body, const Pose& pose, LocomotionMode mode) {
  if (!pose.position.allFinite() || !std::isfinite(pose.yaw_rad)) {
    return absl::InvalidArgumentError(
        absl::StrCat("pose ", Format(pose.position), " yaw ", pose.yaw_rad, " is not finite"));
  }
  if (mode != LocomotionMode::kLand && mode != LocomotionMode::kAir) {
    return absl::InvalidArgumentError("locomotion mode is neither LAND nor AIR");
  }
  const auto [lo, hi] = world.Bounds();
  const Vector3d slack = Vector3d::Constant(body.body_radius_m + body.body_height_m);
  if ((pose.position.array() < (lo - slack).array()).any() || (pose.position.array() > (hi + slack).array()).any()) {
    return absl::InvalidArgumentError(absl::StrCat("pose ", Format(pose.position), " is outside the world, bounds ",
                                                   Format(lo), " to ", Format(hi)));
  }
  const bool land = mode == LocomotionMode::kLand;
  const Cylinder cylinder = land ? LandBody(body) : AirBody(body);
  const Vector3d center = land ? LandCenter(body, pose.position) : AirCenter(body, pose.position);
  const std::vector<WorldHit> overlaps = world.Overlaps(cylinder, center, BlockingFor(body));
  if (!overlaps.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("the body at ", Format(pose.position), " overlaps ",
                                                   Describe(world, overlaps.front())));
  }
  if (world.InsideSolid(center)) {
    return absl::InvalidArgumentError(absl::StrCat("pose ", Format(pose.position), " is inside a closed solid"));
  }
  if (land) {
    // On stairs whose tread is shorter than the body radius the centre may be two risers below.
    const Ground ground =
        FindGround(world, body, pose.position, pose.position.z() - 3 * body.max_step_height_m);
    if (ground.problem == Ground::kMissing || ground.problem == Ground::kNoCentreSupport) {
      return absl::InvalidArgumentError(absl::StrCat("no ground under ", Format(pose.position), " within ",
                                                     body.max_step_height_m, " m (max_step_height_m)"));
    }
    if (ground.problem == Ground::kSteep) {
      return absl::InvalidArgumentError(
          absl::StrCat("the ground under ", Format(pose.position), " is steeper than max_slope_rad"));
    }
  }
  return absl::OkStatus();
}

MotionModel::MotionModel(const World* world, RobotProfile profile, MotionOptions options)
    : world_(world), profile_(std::move(profile)), options_(options) {}

absl::StatusOr<MotionModel> MotionModel::Create(const World* world, RobotProfile profile, MotionOptions options) {
  if (world == nullptr) return absl::InvalidArgumentError("no world");
  if (absl::Status s = ValidateRobotProfile(profile); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("robot profile \"", profile.name, "\": ", s.message()));
  }
  if (!(options.max_substep_m > 0) || !(options.skin_m >= 0) || options.max_slides < 0) {
    return absl::InvalidArgumentError("motion options: max_substep_m must be positive, skin_m and max_slides >= 0");
  }
  return MotionModel(world, std::move(profile), options);
}

HitFilter MotionModel::Blocking() const { return BlockingFor(profile_); }

absl::StatusOr<RobotState> MotionModel::Place(const Pose& pose, LocomotionMode mode) const {
  if (mode == LocomotionMode::kAir && !profile_.action_space.Allows(Action::kTakeOff)) {
    return absl::InvalidArgumentError(absl::StrCat("robot \"", profile_.name, "\" does not fly"));
  }
  if (absl::Status s = ValidatePose(*world_, profile_, pose, mode); !s.ok()) return s;
  RobotState state;
  state.pose = pose;
  state.pose.yaw_rad = std::remainder(pose.yaw_rad, 2 * kPi);
  state.mode = mode;
  if (mode == LocomotionMode::kLand) {
    state.pose.position.z() =
        FindGround(*world_, profile_, pose.position, pose.position.z() - 3 * profile_.max_step_height_m).height;
  } else {
    state.altitude_m = AltitudeAt(pose.position);
  }
  return state;
}

Vector3d MotionModel::SlideSweep(const Cylinder& body, const Vector3d& center, const Vector3d& motion,
                                 bool* hit) const {
  Vector3d moved = Vector3d::Zero();
  Vector3d rest = motion;
  for (int slide = 0; slide <= options_.max_slides && rest.norm() > 1e-9; ++slide) {
    const std::optional<WorldHit> contact =
        world_->SweepCylinder(body, center + moved, center + moved + rest, Blocking());
    if (!contact) {
      moved += rest;
      break;
    }
    *hit = true;
    const double length = rest.norm();
    const Vector3d direction = rest / length;
    // Stop short so the gap across the contact normal is skin_m.
    const double cosine = std::max(0.1, -direction.dot(contact->normal));
    const double travel = std::max(0.0, contact->fraction * length - options_.skin_m / cosine);
    moved += travel * direction;
    if (!options_.allow_sliding) break;
    Vector3d wall(contact->normal.x(), contact->normal.y(), 0);
    if (wall.norm() < 1e-6) break;  // hit from above or below: nothing to slide along
    wall.normalize();
    rest = (length - travel) * direction;
    rest -= rest.dot(wall) * wall;
  }
  return moved;
}

void MotionModel::RecordPushedThrough(const Cylinder& body, const Vector3d& center, ActionOutcome* out) const {
  if (!profile_.passes_soft_obstacles) return;
  for (const WorldHit& hit : world_->Overlaps(body, center, HitFilter::kPassable)) {
    std::vector<uint32_t>& pushed = out->pushed_through;
    if (std::find(pushed.begin(), pushed.end(), hit.instance_id) == pushed.end()) pushed.push_back(hit.instance_id);
  }
}

double MotionModel::AltitudeAt(const Vector3d& origin) const {
  const double floor = world_->Bounds().first.z() - 1.0;
  const std::optional<WorldHit> ground = world_->CastRay(origin, Vector3d(origin.x(), origin.y(), floor), Blocking());
  return origin.z() - (ground ? ground->point.z() : floor + 1.0);
}

std::pair<int, Vector3d> MotionModel::Substeps(double yaw_rad) const {
  const double step = profile_.action_space.forward_step_m;
  const int count = static_cast<int>(std::ceil(step / options_.max_substep_m - 1e-9));
  return {count, (step / count) * Vector3d(std::cos(yaw_rad), std::sin(yaw_rad), 0)};
}

void MotionModel::MoveForwardOnLand(RobotState* state, ActionOutcome* out) const {
  const auto [substeps, substep] = Substeps(state->pose.yaw_rad);
  const Cylinder body = LandBody(profile_);
  Vector3d origin = state->pose.position;
  // The ground under the centre: a ledge is where it drops by more than a step from one sub-step to the
  // next (sub-steps are shorter than any tread).
  double centre_ground =
      FindGround(*world_, profile_, origin, origin.z() - 3 * profile_.max_step_height_m).centre_height;
  for (int i = 0; i < substeps; ++i) {
    bool hit = false;
    Vector3d next = origin + SlideSweep(body, LandCenter(profile_, origin), substep, &hit);
    out->collided = out->collided || hit;
    if ((next - origin).norm() < 1e-9) break;
    const Ground ground = FindGround(*world_, profile_, next, centre_ground - profile_.max_step_height_m);
    if (ground.problem != Ground::kNone || ground.centre_height > centre_ground + profile_.max_step_height_m) {
      out->collided = true;
      break;
    }
    // Step up or down at the new place; what the head or the rim meets stops the robot.
    const Vector3d lifted(next.x(), next.y(), ground.height);
    if (world_->SweepCylinder(body, LandCenter(profile_, next), LandCenter(profile_, lifted), Blocking())) {
      out->collided = true;
      break;
    }
    next = lifted;
    centre_ground = ground.centre_height;
    out->moved_m += (next - origin).norm();
    state->climbed_m += std::max(0.0, next.z() - origin.z());
    origin = next;
    RecordPushedThrough(body, LandCenter(profile_, origin), out);
    if (hit && !options_.allow_sliding) break;
  }
  state->pose.position = origin;
}

void MotionModel::MoveForwardInAir(RobotState* state, ActionOutcome* out) const {
  const auto [substeps, substep] = Substeps(state->pose.yaw_rad);
  const Cylinder body = AirBody(profile_);
  Vector3d origin = state->pose.position;
  for (int i = 0; i < substeps; ++i) {
    bool hit = false;
    const Vector3d moved = SlideSweep(body, AirCenter(profile_, origin), substep, &hit);
    out->collided = out->collided || hit;
    if (moved.norm() < 1e-9) break;
    origin += moved;
    out->moved_m += moved.norm();
    RecordPushedThrough(body, AirCenter(profile_, origin), out);
    if (hit && !options_.allow_sliding) break;
  }
  state->pose.position = origin;
  state->altitude_m = AltitudeAt(origin);
}

double MotionModel::MoveVertically(double dz, RobotState* state, ActionOutcome* out) const {
  const Cylinder body = AirBody(profile_);
  const Vector3d from = AirCenter(profile_, state->pose.position);
  double moved = dz;
  if (const std::optional<WorldHit> contact = world_->SweepCylinder(body, from, from + dz * kUp, Blocking())) {
    out->collided = true;
    moved = std::copysign(std::max(0.0, contact->fraction * std::abs(dz) - options_.skin_m), dz);
  }
  state->pose.position.z() += moved;
  out->moved_m += std::abs(moved);
  state->climbed_m += std::max(0.0, moved);
  state->altitude_m = AltitudeAt(state->pose.position);
  RecordPushedThrough(body, AirCenter(profile_, state->pose.position), out);
  return moved;
}

void MotionModel::Land(RobotState* state, ActionOutcome* out) const {
  const Vector3d origin = state->pose.position;
  const double floor = world_->Bounds().first.z() - 1.0;
  const std::optional<WorldHit> below = world_->CastRay(origin, Vector3d(origin.x(), origin.y(), floor), Blocking());
  if (!below) {
    out->refusal_reason = "no ground below to land on";
    return;
  }
  out->executed = true;
  // Down to the ground under the centre unless the rim sets down on something higher first.
  const double descent = MoveVertically(below->point.z() - origin.z(), state, out);
  const Ground ground =
      FindGround(*world_, profile_, state->pose.position, state->pose.position.z() - profile_.max_step_height_m);
  if (ground.problem != Ground::kNone) {
    out->collided = true;  // stays in the air, resting on what it met
  } else {
    out->collided = false;
    state->pose.position.z() = ground.height;
    state->mode = LocomotionMode::kLand;
    state->altitude_m = 0;
    ++state->mode_switches;
    state->switch_energy_j += profile_.energy.mode_switch_energy_j;
  }
  out->duration_s = std::abs(descent) / profile_.timing.vertical_speed_mps;
}

ActionOutcome MotionModel::Step(Action action, RobotState* state) const {
  ActionOutcome out;
  out.action = action;
  if (!profile_.action_space.Allows(action)) {
    out.refusal_reason =
        absl::StrCat(std::string(ActionName(action)), " is not in the action space of \"", profile_.name, "\"");
    return out;
  }
  const LocomotionMode mode = state->mode;
  if (mode != LocomotionMode::kLand && mode != LocomotionMode::kAir) {
    out.refusal_reason = "the robot has no locomotion mode (not placed)";
    return out;
  }
  const bool air = mode == LocomotionMode::kAir;
  const MotionTiming& timing = profile_.timing;
  const ActionSpace& space = profile_.action_space;
  out.executed = true;
  switch (action) {
    case Action::kMoveForward:
      if (air) {
        MoveForwardInAir(state, &out);
      } else {
        MoveForwardOnLand(state, &out);
      }
      out.duration_s = space.forward_step_m / (air ? timing.air_speed_mps : timing.ground_speed_mps);
      break;
    case Action::kTurnLeft:
    case Action::kTurnRight:
      out.turned_rad = action == Action::kTurnLeft ? space.turn_angle_rad : -space.turn_angle_rad;
      state->pose.yaw_rad = std::remainder(state->pose.yaw_rad + out.turned_rad, 2 * kPi);
      out.duration_s = space.turn_angle_rad / timing.turn_rate_radps;
      break;
    case Action::kStop:
      break;
    case Action::kOpen:
      // No openable doors or containers in this world yet: nothing is in reach.
      out.duration_s = timing.open_duration_s;
      break;
    case Action::kTakeOff:
      if (air) {
        out.executed = false;
        out.refusal_reason = "TAKE_OFF in AIR mode";
        break;
      }
      state->mode = LocomotionMode::kAir;
      ++state->mode_switches;
      state->switch_energy_j += profile_.energy.mode_switch_energy_j;
      MoveVertically(space.flight_altitude_m, state, &out);
      out.duration_s = space.flight_altitude_m / timing.vertical_speed_mps;
      break;
    case Action::kLand:
    case Action::kAscend:
    case Action::kDescend:
      if (!air) {
        out.executed = false;
        out.refusal_reason = absl::StrCat(std::string(ActionName(action)), " in LAND mode");
        break;
      }
      if (action == Action::kLand) {
        out.executed = false;  // Land decides
        Land(state, &out);
      } else {
        const double dz = action == Action::kAscend ? space.vertical_step_m : -space.vertical_step_m;
        MoveVertically(dz, state, &out);
        out.duration_s = space.vertical_step_m / timing.vertical_speed_mps;
      }
      break;
    case Action::kUnspecified:
      out.executed = false;
      out.refusal_reason = "UNSPECIFIED is not an action";
      break;
  }
  if (!out.executed) return out;
  // Time counts in the mode the action ran in: a take-off flies, a landing flies until touchdown.
  const bool flew = air || action == Action::kTakeOff;
  state->sim_time_s += out.duration_s;
  (flew ? state->air_time_s : state->land_time_s) += out.duration_s;
  (flew ? state->air_energy_j : state->land_energy_j) +=
      out.duration_s * (flew ? profile_.energy.air_power_w : profile_.energy.land_power_w);
  state->distance_m += out.moved_m;
  (flew ? state->air_distance_m : state->land_distance_m) += out.moved_m;
  state->collided = out.collided;
  ++state->step_count;
  if (out.collided) ++state->collision_count;
  return out;
}

}  // namespace sitenav::sim
