// Robot profiles between the simulator's structs (sim/robot_profile.h) and sitenav.v1.RobotProfile: what
// ListRobotProfiles answers and what CreateSimSession accepts as a custom robot.
//
//   v1::RobotProfile proto = ProfileToProto(*FindRobotProfile("quadruped"));
//   SITENAV_ASSIGN_OR_RETURN(RobotProfile custom, ProfileFromProto(request.robot_profile()));
//
// Enum values cross by number (the structs mirror the proto enums). ProfileFromProto validates: a profile it
// returns can be simulated.
#ifndef SITENAV_SIM_PROFILE_PROTO_H_
#define SITENAV_SIM_PROFILE_PROTO_H_

#include "absl/status/statusor.h"
#include "sim/robot_profile.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::sim {

v1::RobotProfile ProfileToProto(const RobotProfile& profile);

// INVALID_ARGUMENT naming the field ("robot_profile.cameras[0].hfov_rad: ...") for a profile that cannot
// be simulated or uses enum values this build does not know. Fields the proto lacks (motion timing, soft
// obstacles) come from the built-in profile of the same kind, else from the struct's defaults.
absl::StatusOr<RobotProfile> ProfileFromProto(const v1::RobotProfile& proto);

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_PROFILE_PROTO_H_
