#include "tools/sitenav/plan_grid_command.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/file.h"
#include "common/status.h"
#include "services/route_planner/cost_map.h"
#include "services/route_planner/grid_proto.h"

ABSL_FLAG(std::string, grid, "", "plan grid: occupancy PNG (dark occupied, light free, grey unknown)");
ABSL_FLAG(double, resolution, 0.05, "plan grid: metres per pixel of --grid");
ABSL_FLAG(std::string, origin, "0,0", "plan grid: world x,y of the PNG's bottom-left corner, in metres");
ABSL_FLAG(std::string, planner, "astar", "plan grid: astar or hybrid");
ABSL_FLAG(std::string, motion, "dubins", "plan grid --planner=hybrid: dubins (forward) or reeds_shepp (reverse too)");
ABSL_FLAG(double, robot_radius, 0.28, "plan grid: robot radius inflating the grid, in metres");
ABSL_FLAG(double, turning_radius, 0.4, "plan grid --planner=hybrid: minimum turning radius, in metres");
ABSL_FLAG(bool, smooth, false, "plan grid: smooth the path");
ABSL_FLAG(double, grid_timeout_s, 1.0, "plan grid: time budget of the search, in seconds");
ABSL_DECLARE_FLAG(std::string, from);
ABSL_DECLARE_FLAG(std::string, to);
ABSL_DECLARE_FLAG(std::string, out);

namespace sitenav::cli {
namespace {

// "x,y" or "x,y,yaw_deg" of `flag`.
absl::StatusOr<v1::Pose2> ParsePose(const std::string& text, const char* flag, bool yaw_allowed) {
  std::vector<double> v;
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    double x = 0;
    if (!absl::SimpleAtod(part, &x) || !std::isfinite(x)) {
      return absl::InvalidArgumentError(absl::StrCat("--", flag, ": '", std::string(part), "' is not a number"));
    }
    v.push_back(x);
  }
  if (v.size() != 2 && !(yaw_allowed && v.size() == 3)) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": expected x,y", yaw_allowed ? "[,yaw_deg]" : ""));
  }
  v1::Pose2 pose;
  pose.set_x_m(v[0]);
  pose.set_y_m(v[1]);
  if (v.size() == 3) pose.set_yaw_rad(v[2] * M_PI / 180.0);
  return pose;
}

std::string PathText(const v1::PlanGridPathResponse& response, bool json) {
  std::string text;
  if (!json) {
    text = "x_m,y_m,yaw_rad\n";
    for (const v1::Pose2& p : response.poses()) absl::StrAppend(&text, p.x_m(), ",", p.y_m(), ",", p.yaw_rad(), "\n");
    return text;
  }
  absl::StrAppend(&text, "{\"reason\": \"", v1::PathPlanReason_Name(response.reason()), "\", \"length_m\": ",
                  response.length_m(), ", \"is_partial\": ", response.is_partial() ? "true" : "false",
                  ", \"planning_time_s\": ", response.planning_time_s(), ", \"poses\": [");
  for (int i = 0; i < response.poses_size(); ++i) {
    const v1::Pose2& p = response.poses(i);
    absl::StrAppend(&text, i ? ", " : "", "{\"x_m\": ", p.x_m(), ", \"y_m\": ", p.y_m(), ", \"yaw_rad\": ", p.yaw_rad(),
                    "}");
  }
  absl::StrAppend(&text, "]}\n");
  return text;
}

absl::StatusOr<bool> PlanGrid() {
  const std::string path = absl::GetFlag(FLAGS_grid);
  if (path.empty()) return absl::InvalidArgumentError("--grid: required (an occupancy PNG)");
  SITENAV_ASSIGN_OR_RETURN(std::string png, ReadFile(path));
  SITENAV_ASSIGN_OR_RETURN(v1::Pose2 origin, ParsePose(absl::GetFlag(FLAGS_origin), "origin", false));
  planner::GridFrame frame;
  frame.resolution_m = absl::GetFlag(FLAGS_resolution);
  SITENAV_ASSIGN_OR_RETURN(planner::CostMap occupancy, planner::ReadOccupancyPng(png, frame));
  v1::PlanGridPathRequest request;
  planner::ToProto(occupancy, request.mutable_grid());
  request.mutable_grid()->mutable_geometry()->mutable_top_left()->set_x_m(origin.x_m());
  request.mutable_grid()->mutable_geometry()->mutable_top_left()->set_y_m(origin.y_m() +
                                                                           occupancy.height() * frame.resolution_m);
  SITENAV_ASSIGN_OR_RETURN(*request.mutable_start(), ParsePose(absl::GetFlag(FLAGS_from), "from", true));
  SITENAV_ASSIGN_OR_RETURN(*request.mutable_goal(), ParsePose(absl::GetFlag(FLAGS_to), "to", true));
  const std::string planner = absl::GetFlag(FLAGS_planner);
  if (planner != "astar" && planner != "hybrid") return absl::InvalidArgumentError("--planner: astar or hybrid");
  request.set_planner(planner == "hybrid" ? v1::GRID_PLANNER_HYBRID_ASTAR : v1::GRID_PLANNER_ASTAR);
  const std::string motion = absl::GetFlag(FLAGS_motion);
  if (motion != "dubins" && motion != "reeds_shepp") {
    return absl::InvalidArgumentError("--motion: dubins or reeds_shepp");
  }
  request.mutable_hybrid()->set_motion_model(motion == "dubins" ? v1::MOTION_MODEL_DUBINS : v1::MOTION_MODEL_REEDS_SHEPP);
  request.mutable_hybrid()->set_min_turning_radius_m(absl::GetFlag(FLAGS_turning_radius));
  const std::string to = absl::GetFlag(FLAGS_to);
  if (std::count(to.begin(), to.end(), ',') == 2) request.set_goal_yaw_tolerance_rad(0.1);  // arrive facing it
  request.mutable_inflation()->set_inscribed_radius_m(absl::GetFlag(FLAGS_robot_radius));
  request.set_smooth(absl::GetFlag(FLAGS_smooth));
  request.set_timeout_s(absl::GetFlag(FLAGS_grid_timeout_s));
  v1::PlanGridPathResponse response;
  SITENAV_RETURN_IF_ERROR(FromGrpcStatus(planner::PlanGridPath(request, &response)));
  std::printf("grid       %d x %d cells of %.3f m\n", occupancy.width(), occupancy.height(), frame.resolution_m);
  std::printf("reason     %s%s\n", v1::PathPlanReason_Name(response.reason()).c_str(),
              response.is_partial() ? " (partial path)" : "");
  std::printf("length     %.3f m, %d poses\n", response.length_m(), response.poses_size());
  std::printf("time       %.2f ms, %llu expansions\n", response.planning_time_s() * 1e3,
              static_cast<unsigned long long>(response.expanded_nodes()));
  std::printf("message    %s\n", response.message().c_str());
  const std::string out = absl::GetFlag(FLAGS_out);
  if (!out.empty()) {
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(out, PathText(response, absl::EndsWith(out, ".json"))));
    std::printf("wrote      %s\n", out.c_str());
  }
  return response.reason() == v1::PATH_PLAN_REASON_SUCCEEDED;
}

}  // namespace

int RunPlanGrid(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::fprintf(stderr, "sitenav plan grid: unexpected argument '%s' (everything is a --flag)\n", args[0].c_str());
    return 2;
  }
  absl::StatusOr<bool> found = PlanGrid();
  if (!found.ok()) {
    std::fprintf(stderr, "sitenav plan grid: %s\n", found.status().ToString().c_str());
    return 1;
  }
  return *found ? 0 : 1;
}

}  // namespace sitenav::cli
