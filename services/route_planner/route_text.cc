#include "services/route_planner/route_text.h"

#include <cctype>
#include <cmath>
#include <map>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/geometry_proto.h"
#include "common/status.h"

namespace sitenav::planner {
namespace {

constexpr double kStraightRad = 30.0 * M_PI / 180.0;
constexpr double kAroundRad = 150.0 * M_PI / 180.0;

const char* KindWord(const std::string& code) {
  switch (code.empty() ? ' ' : code[0]) {
    case 'R': return "room";
    case 'H': return "hallway";
    case 'S': return "staircase";
    default: return "space";
  }
}

std::string Place(const std::string& code, const std::map<std::string, std::string>& names) {
  auto it = names.find(code);
  std::string text = absl::StrCat(KindWord(code), " ", code);
  if (it != names.end() && !it->second.empty()) absl::StrAppend(&text, " (", it->second, ")");
  return text;
}

bool IsStair(const v1::RouteLeg& leg) { return leg.access() == v1::ACCESS_TYPE_STAIR; }

std::string Floors(int n) { return n == 1 ? "one floor" : absl::StrCat(n, " floors"); }

// Situation snippets (seed 000 section 2.3, "Scene-specific Navigation Settings": align the centre of
// the target structure straight ahead before traversing doorways, entering hallways, or climbing stairs).
v1::SceneInstruction Doorway(const v1::RouteLeg* leg) {
  v1::SceneInstruction s;
  s.set_key("doorway");
  std::string which = leg == nullptr ? "a doorway" : absl::StrCat("doorway ", leg->door_code());
  if (leg != nullptr && leg->passage_width_m() > 0) absl::StrAppend(&which, absl::StrFormat(" (%.2f m wide)", leg->passage_width_m()));
  s.set_text(absl::StrCat("Before crossing ", which,
                          ", turn in place until its centre is straight ahead, then walk through without stopping in "
                          "the opening."));
  return s;
}

v1::SceneInstruction Hallway(const std::string* code) {
  v1::SceneInstruction s;
  s.set_key("hallway");
  s.set_text(absl::StrCat("On entering ", code == nullptr ? "a hallway" : absl::StrCat("hallway ", *code),
                          ", turn to face along it and keep to its middle; look for the next door or the stairs on "
                          "either side."));
  return s;
}

v1::SceneInstruction Stairs(bool up, const std::string* code) {
  v1::SceneInstruction s;
  s.set_key(up ? "stairs_up" : "stairs_down");
  s.set_text(absl::StrCat("Before the first step", code == nullptr ? "" : absl::StrCat(" in staircase ", *code),
                          ", turn until the flight is centred straight ahead, then ", up ? "climb" : "descend",
                          " facing ", up ? "up" : "down", " the stairs, one step at a time."));
  return s;
}

v1::SceneInstruction LandingTurn() {
  v1::SceneInstruction s;
  s.set_key("landing_turn");
  s.set_text("At a landing between flights, stop and turn in place until the next flight is centred ahead before "
             "going on.");
  return s;
}

// The snippets legs [first, last] need, one per key.
std::vector<v1::SceneInstruction> InstructionsFor(const v1::Route& route, int first, int last, bool specific) {
  std::vector<v1::SceneInstruction> out;
  std::set<std::string> keys;
  auto add = [&](v1::SceneInstruction s) {
    if (keys.insert(s.key()).second) out.push_back(std::move(s));
  };
  for (int i = first; i <= last; ++i) {
    const v1::RouteLeg& leg = route.legs(i);
    if (IsStair(leg)) {
      add(Stairs(leg.floor_delta() > 0, specific ? &leg.from_code() : nullptr));
      add(LandingTurn());
    } else {
      add(Doorway(specific ? &leg : nullptr));
    }
    if (!leg.to_code().empty() && leg.to_code()[0] == 'H') add(Hallway(specific ? &leg.to_code() : nullptr));
  }
  // The set's order: doorway, hallway, stairs_up, stairs_down, landing_turn.
  static const std::vector<std::string> kOrder = {"doorway", "hallway", "stairs_up", "stairs_down", "landing_turn"};
  std::vector<v1::SceneInstruction> sorted;
  for (const std::string& key : kOrder) {
    for (const v1::SceneInstruction& s : out) {
      if (s.key() == key) sorted.push_back(s);
    }
  }
  return sorted;
}

std::string TurnPhrase(double turn, bool first) {
  if (first) return "Turn until";
  if (std::abs(turn) < kStraightRad) return "Keep straight ahead until";
  if (std::abs(turn) > kAroundRad) return "Turn around until";
  return turn > 0 ? "Turn left until" : "Turn right until";
}

// Node index -> its centre, door of leg i -> its point, from the polyline centre, door, centre, ...
struct RoutePoints {
  explicit RoutePoints(const v1::Route& route) {
    const auto& p = route.waypoints().points();
    if (p.size() != 1 + 2 * route.legs_size()) return;
    for (int i = 0; i < route.node_codes_size(); ++i) point[route.node_codes(i)] = p[2 * i];
    for (int i = 0; i < route.legs_size(); ++i) {
      if (!route.legs(i).door_code().empty()) point[route.legs(i).door_code()] = p[2 * i + 1];
    }
  }
  std::map<std::string, v1::Point3> point;
};

// Fills doors, goal point, radius and instructions of sub-tasks whose node codes are set, from the route.
void CompleteSubTasks(const v1::Route& route, std::vector<v1::SubTask>& subtasks) {
  std::map<std::string, int> index;
  for (int i = 0; i < route.node_codes_size(); ++i) index[route.node_codes(i)] = i;
  const RoutePoints points(route);
  int previous_end = -1;
  for (size_t j = 0; j < subtasks.size(); ++j) {
    v1::SubTask& s = subtasks[j];
    s.set_index(static_cast<uint32_t>(j));
    const int first = index[s.node_codes(0)];
    const int end = index[s.node_codes(s.node_codes_size() - 1)];
    const int from = previous_end < 0 ? first : std::min(first, previous_end);
    s.clear_door_codes();
    for (int i = from; i < end; ++i) {
      if (!route.legs(i).door_code().empty()) s.add_door_codes(route.legs(i).door_code());
    }
    s.clear_instructions();
    if (end > from) {
      for (v1::SceneInstruction& in : InstructionsFor(route, from, end - 1, true)) *s.add_instructions() = std::move(in);
    }
    auto goal = points.point.find(s.goal_code());
    if (goal != points.point.end()) *s.mutable_goal_point() = goal->second;
    s.set_goal_radius_m(kSubTaskGoalRadiusM);
    previous_end = end;
  }
}

// Upper-case codes (a letter of R H S D W C, then digits) in `text`.
std::vector<std::string> CodesIn(const std::string& text) {
  std::vector<std::string> codes;
  for (size_t i = 0; i < text.size(); ++i) {
    const bool boundary = i == 0 || !std::isalnum(static_cast<unsigned char>(text[i - 1]));
    if (!boundary || std::string("RHSDWC").find(text[i]) == std::string::npos) continue;
    size_t j = i + 1;
    while (j < text.size() && std::isdigit(static_cast<unsigned char>(text[j]))) ++j;
    if (j == i + 1 || (j < text.size() && std::isalnum(static_cast<unsigned char>(text[j])))) continue;
    codes.push_back(text.substr(i, j - i));
    i = j;
  }
  return codes;
}

}  // namespace

std::vector<v1::SceneInstruction> SceneInstructionSet(const v1::Route& route) {
  if (route.legs_size() == 0) return {};
  return InstructionsFor(route, 0, route.legs_size() - 1, false);
}

absl::Status ValidateRoute(const v1::Route& route, const std::string& field) {
  if (route.node_codes_size() == 0) return absl::InvalidArgumentError(absl::StrCat(field, ".node_codes: empty"));
  std::set<std::string> seen;
  for (int i = 0; i < route.node_codes_size(); ++i) {
    if (route.node_codes(i).empty()) return absl::InvalidArgumentError(absl::StrCat(field, ".node_codes[", i, "]: empty"));
    if (!seen.insert(route.node_codes(i)).second) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".node_codes[", i, "]: '", route.node_codes(i),
                                                     "' repeats (routes are loopless)"));
    }
  }
  if (route.legs_size() != route.node_codes_size() - 1) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".legs: ", route.legs_size(), " legs for ", route.node_codes_size(),
                                                   " nodes (one fewer expected)"));
  }
  for (int i = 0; i < route.legs_size(); ++i) {
    const v1::RouteLeg& leg = route.legs(i);
    if (leg.from_code() != route.node_codes(i) || leg.to_code() != route.node_codes(i + 1)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".legs[", i, "]: joins ", leg.from_code(), " -> ", leg.to_code(),
                                                     ", not ", route.node_codes(i), " -> ", route.node_codes(i + 1)));
    }
    if (!std::isfinite(leg.length_m()) || leg.length_m() < 0 || !std::isfinite(leg.turn_rad()) ||
        !std::isfinite(leg.passage_width_m())) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".legs[", i, "]: lengths, widths and turns must be finite"));
    }
  }
  const int points = route.waypoints().points_size();
  if (points != 0 && points != 1 + 2 * route.legs_size()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".waypoints: ", points, " points; expected none or ",
                                                   1 + 2 * route.legs_size(), " (centre, door, centre, ...)"));
  }
  for (int i = 0; i < points; ++i) {
    SITENAV_RETURN_IF_ERROR(ValidatePoint(route.waypoints().points(i), absl::StrCat(field, ".waypoints.points[", i, "]")));
  }
  if (!std::isfinite(route.length_m()) || !std::isfinite(route.cost_m())) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": length_m and cost_m must be finite"));
  }
  return absl::OkStatus();
}

absl::Status ValidateSubTasks(const v1::Route& route, const std::vector<v1::SubTask>& subtasks) {
  if (subtasks.empty()) return absl::InvalidArgumentError("subtasks: none");
  std::map<std::string, int> index;
  for (int i = 0; i < route.node_codes_size(); ++i) index[route.node_codes(i)] = i;
  std::map<std::string, int> door_leg;
  for (int i = 0; i < route.legs_size(); ++i) {
    if (!route.legs(i).door_code().empty()) door_leg[route.legs(i).door_code()] = i;
  }
  std::set<std::string> known;
  for (const auto& [code, i] : index) known.insert(code);
  for (const auto& [code, i] : door_leg) known.insert(code);
  for (const v1::Landmark& l : route.landmarks()) known.insert(l.element().code());

  int previous_end = 0;
  for (size_t j = 0; j < subtasks.size(); ++j) {
    const v1::SubTask& s = subtasks[j];
    const std::string field = absl::StrCat("subtasks[", j, "]");
    if (s.node_codes_size() == 0) return absl::InvalidArgumentError(absl::StrCat(field, ".node_codes: names no route node"));
    int last = -1;
    for (int k = 0; k < s.node_codes_size(); ++k) {
      auto it = index.find(s.node_codes(k));
      if (it == index.end()) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".node_codes[", k, "]: '", s.node_codes(k), "' is not a node of the route"));
      }
      if (it->second <= last) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".node_codes[", k, "]: '", s.node_codes(k), "' comes before the node it follows on the route"));
      }
      last = it->second;
    }
    const int first = index[s.node_codes(0)];
    if (first < previous_end) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": starts at ", s.node_codes(0),
                                                     ", behind where the sub-task before it ended (",
                                                     route.node_codes(previous_end), ")"));
    }
    if (auto node = index.find(s.goal_code()); node != index.end()) {
      if (node->second < first) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".goal_code: '", s.goal_code(), "' lies behind the sub-task"));
      }
    } else if (door_leg.count(s.goal_code()) == 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".goal_code: '", s.goal_code(), "' is not on the route"));
    }
    for (const std::string& code : CodesIn(s.text())) {
      if (known.count(code) == 0) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".text: names '", code, "', which is not on the route"));
      }
    }
    previous_end = last;
  }
  if (previous_end != route.node_codes_size() - 1) {
    return absl::InvalidArgumentError(absl::StrCat("subtasks[", subtasks.size() - 1, "]: ends at ",
                                                   route.node_codes(previous_end), ", not at the target ",
                                                   route.node_codes(route.node_codes_size() - 1)));
  }
  return absl::OkStatus();
}

v1::DescribeRouteResponse TemplateRouteText(const RouteTextInput& input) {
  const v1::Route& route = input.route;
  const auto& names = input.long_names;
  v1::DescribeRouteResponse response;
  response.set_method(v1::GENERATION_METHOD_DETERMINISTIC);
  const std::string& start = route.node_codes(0);
  const std::string& target = route.node_codes(route.node_codes_size() - 1);
  std::vector<v1::SubTask> subtasks;
  if (route.legs_size() == 0) {
    v1::SubTask s;
    s.set_text(absl::StrCat("I am already in ", Place(start, names), ", the goal: stop here."));
    s.set_goal_code(start);
    s.add_node_codes(start);
    subtasks.push_back(s);
    response.set_global_description(absl::StrCat("The start and the goal are the same place, ", Place(start, names), "."));
  }

  for (int i = 0; i < route.legs_size();) {
    const v1::RouteLeg& leg = route.legs(i);
    v1::SubTask s;
    s.add_node_codes(leg.from_code());
    int last = i;
    std::string text;
    if (IsStair(leg)) {
      int floors = 0;
      while (last < route.legs_size() && IsStair(route.legs(last)) &&
             (route.legs(last).floor_delta() > 0) == (leg.floor_delta() > 0)) {
        floors += std::abs(route.legs(last).floor_delta());
        s.add_node_codes(route.legs(last).to_code());
        ++last;
      }
      --last;
      text = absl::StrCat(TurnPhrase(leg.turn_rad(), i == 0), " the stairs of staircase ", leg.from_code(),
                          " are centred ahead, then ", leg.floor_delta() > 0 ? "climb " : "go down ", Floors(floors),
                          " to ", Place(route.legs(last).to_code(), names), ".");
    } else {
      s.add_node_codes(leg.to_code());
      const bool passage = leg.access() == v1::ACCESS_TYPE_OPEN_PASSAGE;
      text = absl::StrCat(TurnPhrase(leg.turn_rad(), i == 0), passage ? " the open passage " : " door ", leg.door_code(),
                          " is centred ahead, then walk through it into ", Place(leg.to_code(), names), ".");
    }
    const std::string& reached = route.legs(last).to_code();
    if (last == route.legs_size() - 1) absl::StrAppend(&text, " This is the goal: stop at its centre.");
    s.set_text(text);
    s.set_goal_code(reached);
    subtasks.push_back(s);
    i = last + 1;
  }

  if (route.legs_size() > 0) {
    std::vector<std::string> through, doors, stairs;
    for (int i = 1; i + 1 < route.node_codes_size(); ++i) through.push_back(route.node_codes(i));
    int up = 0, down = 0;
    for (const v1::RouteLeg& leg : route.legs()) {
      if (!leg.door_code().empty()) doors.push_back(leg.door_code());
      (leg.floor_delta() > 0 ? up : down) += std::abs(leg.floor_delta());
      if (IsStair(leg) && (stairs.empty() || stairs.back() != leg.from_code())) stairs.push_back(leg.from_code());
    }
    std::string text = absl::StrFormat("From %s to %s, %.0f m", Place(start, names), Place(target, names), route.length_m());
    if (!through.empty()) absl::StrAppend(&text, " through ", absl::StrJoin(through, ", "));
    absl::StrAppend(&text, ".");
    if (up > 0) absl::StrAppend(&text, " I go up ", Floors(up), " by the stairs of ", stairs.front(), ".");
    if (down > 0) absl::StrAppend(&text, " I go down ", Floors(down), " by the stairs of ", stairs.front(), ".");
    if (!doors.empty()) absl::StrAppend(&text, " I cross ", doors.size() == 1 ? "doorway " : "doorways ", absl::StrJoin(doors, ", "), ".");
    std::vector<std::string> landmarks;
    for (const v1::Landmark& l : route.landmarks()) {
      if (l.element().code().empty() || l.element().code()[0] == 'S') continue;
      if (landmarks.size() == 6) break;
      landmarks.push_back(absl::StrCat(l.element().code()[0] == 'C' ? "column " : "window ", l.element().code()));
    }
    if (!landmarks.empty()) absl::StrAppend(&text, " Landmarks on the way: ", absl::StrJoin(landmarks, ", "), ".");
    response.set_global_description(text);
  }
  CompleteSubTasks(route, subtasks);
  for (v1::SubTask& s : subtasks) *response.add_subtasks() = std::move(s);
  return response;
}

absl::StatusOr<v1::DescribeRouteResponse> DescribeRoute(const RouteTextInput& input, RouteVlm* vlm) {
  SITENAV_RETURN_IF_ERROR(ValidateRoute(input.route, "route"));
  auto templates = [&](v1::FallbackReason reason, const std::string& detail) -> absl::StatusOr<v1::DescribeRouteResponse> {
    v1::DescribeRouteResponse response = TemplateRouteText(input);
    std::vector<v1::SubTask> subtasks(response.subtasks().begin(), response.subtasks().end());
    if (absl::Status valid = ValidateSubTasks(input.route, subtasks); !valid.ok()) {
      return absl::InternalError(absl::StrCat("route text templates: ", valid.message()));
    }
    response.set_fallback_reason(reason);
    response.set_fallback_detail(detail);
    return response;
  };
  if (input.preference == v1::METHOD_PREFERENCE_DETERMINISTIC) return templates(v1::FALLBACK_REASON_UNSPECIFIED, "");
  if (vlm == nullptr) return templates(v1::FALLBACK_REASON_NOT_CONFIGURED, "no VLM is configured for the planner (--plan_with_vlm)");

  v1::WriteRouteTextRequest request;
  request.set_instruction(input.instruction);
  *request.mutable_route() = input.route;
  for (const v1::Image& plan : input.floor_plans) *request.add_floor_plans() = plan;
  for (v1::SceneInstruction& s : SceneInstructionSet(input.route)) *request.add_instruction_set() = std::move(s);
  request.mutable_options()->set_backend(input.vlm_backend);
  absl::StatusOr<v1::WriteRouteTextResponse> answer = vlm->WriteRouteText(request);
  if (!answer.ok()) return templates(FallbackForStatus(answer.status()), answer.status().ToString());
  auto with_call = [&answer](absl::StatusOr<v1::DescribeRouteResponse> response) {
    if (response.ok()) *response->mutable_vlm_call() = answer->call();
    return response;
  };
  const v1::VlmCallInfo& call = answer->call();
  if (call.backend_kind() == v1::VLM_BACKEND_KIND_BASELINE) {
    return with_call(templates(v1::FALLBACK_REASON_NOT_CONFIGURED,
                               "the VLM proxy answered with its built-in baseline (no model), which writes no sub-tasks"));
  }
  if (call.outcome() == v1::VLM_OUTCOME_FALLBACK) {
    const v1::FallbackReason reason =
        call.fallback_reason() == v1::FALLBACK_REASON_UNSPECIFIED ? v1::FALLBACK_REASON_BACKEND_ERROR : call.fallback_reason();
    return with_call(templates(reason, call.detail().empty() ? "the VLM proxy fell back" : call.detail()));
  }
  std::vector<v1::SubTask> subtasks(answer->subtasks().begin(), answer->subtasks().end());
  if (absl::Status valid = ValidateSubTasks(input.route, subtasks); !valid.ok() || answer->global_description().empty()) {
    return with_call(templates(v1::FALLBACK_REASON_VALIDATION_FAILED,
                               valid.ok() ? "global_description: empty" : std::string(valid.message())));
  }
  CompleteSubTasks(input.route, subtasks);
  v1::DescribeRouteResponse response;
  response.set_global_description(answer->global_description());
  for (v1::SubTask& s : subtasks) *response.add_subtasks() = std::move(s);
  response.set_method(v1::GENERATION_METHOD_VLM);
  *response.mutable_vlm_call() = call;
  return response;
}

}  // namespace sitenav::planner
