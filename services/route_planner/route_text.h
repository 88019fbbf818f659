// A chosen route as text (seed 000 section 2.2): a global path description and the ordered first-person
// sub-tasks S = {s_1 ... s_M}, each with its local goal (a space or door code and a metric point) and the
// snippets of the scene-specific navigation instruction set it needs (seed 000 section 2.3: turn until
// the doorway, hallway or stair is centred ahead before crossing, entering or climbing it).
//
//   RouteTextInput input{instruction, route, floor_plans, long_names, v1::METHOD_PREFERENCE_UNSPECIFIED, ""};
//   SITENAV_ASSIGN_OR_RETURN(v1::DescribeRouteResponse text, DescribeRoute(input, vlm.get()));  // vlm may be null
//
// Templates (the default): one sub-task per leg, consecutive stair legs merged into one climb; the goal is
// the space the sub-task enters (its centre on the route's polyline) with a 1 m radius. The VLM's text
// (VlmService.WriteRouteText) is used when a model wrote it and it passes ValidateSubTasks; otherwise the
// templates are used and the fallback is reported. Either way the planner fills in the sub-tasks' doors,
// goal points and instruction snippets from the route.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_TEXT_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_TEXT_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/route_planner/route_vlm.h"
#include "sitenav/v1/planner.pb.h"

namespace sitenav::planner {

// Distance to a sub-task's goal point at which it counts as reached, in metres (seeds 001 and 004:
// success within 1 m).
inline constexpr double kSubTaskGoalRadiusM = 1.0;

// The instruction set for the situations `route` contains (doorway, hallway, stairs_up, stairs_down,
// landing_turn), one snippet per key, in that order.
std::vector<v1::SceneInstruction> SceneInstructionSet(const v1::Route& route);

// Checks a route's structure: node and leg codes agree, waypoints fit. INVALID_ARGUMENT naming `field`.
absl::Status ValidateRoute(const v1::Route& route, const std::string& field);

// Checks sub-tasks against `route`: each names at least one route node, only route nodes, and a goal on
// the route (node or door); their nodes follow the route's order; the last ends at the target; codes
// in the texts (R/H/S/D/W/C followed by digits) are the route's nodes, doors or landmarks.
// INVALID_ARGUMENT naming the sub-task otherwise.
absl::Status ValidateSubTasks(const v1::Route& route, const std::vector<v1::SubTask>& subtasks);

struct RouteTextInput {
  std::string instruction;
  v1::Route route;
  // Floor plans of the storeys the route crosses, lowest first (may be empty).
  std::vector<v1::Image> floor_plans;
  // Long names of spaces by code ("R230" -> "Lecture Hall"), for the templates; may be empty.
  std::map<std::string, std::string> long_names;
  v1::MethodPreference preference = v1::METHOD_PREFERENCE_UNSPECIFIED;
  std::string vlm_backend;
};

// The templates' text for the route.
v1::DescribeRouteResponse TemplateRouteText(const RouteTextInput& input);

// The route's text by the VLM (`vlm` non-null and wanted) or the templates. INVALID_ARGUMENT for a
// malformed route.
absl::StatusOr<v1::DescribeRouteResponse> DescribeRoute(const RouteTextInput& input, RouteVlm* vlm);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_TEXT_H_
