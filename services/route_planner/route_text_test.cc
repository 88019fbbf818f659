// Route text on routes planned in the sample building: template sub-tasks follow the route's order,
// carry its doors, goal points and the instruction snippets their legs need; the validation rejects
// sub-tasks that leave the route; VLM text is used only when it passes.
#include "services/route_planner/route_text.h"

#include <map>

#include "gtest/gtest.h"
#include "services/route_planner/sample_scene_graph.h"
#include "services/route_planner/scene_routes.h"
#include "services/route_planner/scripted_route_vlm.h"

namespace sitenav::planner {
namespace {

const SceneRouteGraph& Sample() { return SampleRouteGraph(); }

std::vector<v1::Route> Routes(const std::string& from, const std::string& to) {
  RouteQuery query;
  query.start_code = from;
  query.target_code = to;
  auto plan = Sample().Plan(query);
  EXPECT_TRUE(plan.ok()) << plan.status();
  return plan->candidates;
}

RouteTextInput Input(const v1::Route& route) {
  RouteTextInput input;
  input.instruction = "inspect " + route.node_codes(route.node_codes_size() - 1);
  input.route = route;
  for (const v1::SceneNode& node : Sample().proto().nodes()) input.long_names[node.place().code()] = node.place().long_name();
  return input;
}

std::set<std::string> Keys(const google::protobuf::RepeatedPtrField<v1::SceneInstruction>& set) {
  std::set<std::string> keys;
  for (const v1::SceneInstruction& s : set) keys.insert(s.key());
  return keys;
}

TEST(RouteTextTest, TemplateSubTasksFollowTheRouteInOrder) {
  int routes = 0;
  for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
           {"R110", "R316"}, {"R316", "R110"}, {"H101", "H205"}, {"R230", "R216"}, {"S106", "R314"}}) {
    for (const v1::Route& route : Routes(from, to)) {
      SCOPED_TRACE(route.text());
      v1::DescribeRouteResponse text = TemplateRouteText(Input(route));
      std::vector<v1::SubTask> subtasks(text.subtasks().begin(), text.subtasks().end());
      ASSERT_TRUE(ValidateSubTasks(route, subtasks).ok()) << ValidateSubTasks(route, subtasks);
      // Chained, the sub-tasks' nodes are the route's nodes; their doors the route's doors.
      std::vector<std::string> nodes = {route.node_codes(0)}, doors, route_doors;
      for (const v1::RouteLeg& leg : route.legs()) {
        if (!leg.door_code().empty()) route_doors.push_back(leg.door_code());
      }
      for (size_t j = 0; j < subtasks.size(); ++j) {
        const v1::SubTask& s = subtasks[j];
        EXPECT_EQ(s.index(), j);
        EXPECT_EQ(s.node_codes(0), nodes.back()) << "sub-task " << j << " starts where the one before ended";
        nodes.insert(nodes.end(), s.node_codes().begin() + 1, s.node_codes().end());
        doors.insert(doors.end(), s.door_codes().begin(), s.door_codes().end());
        EXPECT_EQ(s.goal_code(), s.node_codes(s.node_codes_size() - 1));
        EXPECT_NE(s.text().find(s.goal_code()), std::string::npos) << s.text();
        EXPECT_EQ(s.goal_radius_m(), kSubTaskGoalRadiusM);
        // The goal point is the goal space's centre.
        const v1::Point3& centre = Sample().FindNode(s.goal_code())->position();
        EXPECT_DOUBLE_EQ(s.goal_point().x_m(), centre.x_m());
        EXPECT_DOUBLE_EQ(s.goal_point().z_m(), centre.z_m());
        const std::set<std::string> keys = Keys(s.instructions());
        const bool stairs = s.goal_code()[0] == 'S' && s.node_codes(0)[0] == 'S';
        if (stairs) {
          EXPECT_TRUE(keys.count("landing_turn"));
          EXPECT_TRUE(keys.count("stairs_up") || keys.count("stairs_down"));
        } else {
          EXPECT_TRUE(keys.count("doorway")) << s.text();
        }
        EXPECT_EQ(keys.count("hallway") > 0, s.goal_code()[0] == 'H') << s.text();
      }
      EXPECT_EQ(nodes, std::vector<std::string>(route.node_codes().begin(), route.node_codes().end()));
      EXPECT_EQ(doors, route_doors);
      EXPECT_NE(subtasks.back().text().find("goal"), std::string::npos);
      EXPECT_NE(text.global_description().find(route.node_codes(0)), std::string::npos);
      ++routes;
    }
  }
  EXPECT_EQ(routes, 25);

  // Two storeys up: the stair legs are one sub-task that climbs both, with the stairs-up snippets.
  v1::Route up = Routes("R110", "R316")[0];
  v1::DescribeRouteResponse text = TemplateRouteText(Input(up));
  int climbs = 0;
  for (const v1::SubTask& s : text.subtasks()) {
    if (s.text().find("climb 2 floors") != std::string::npos) {
      ++climbs;
      EXPECT_EQ(s.node_codes_size(), 3);
    }
  }
  EXPECT_EQ(climbs, 1);
  EXPECT_TRUE(Keys(text.subtasks(0).instructions()).count("doorway"));
  std::set<std::string> set_up = [&] {
    std::set<std::string> k;
    for (const auto& s : SceneInstructionSet(up)) k.insert(s.key());
    return k;
  }();
  EXPECT_TRUE(set_up.count("stairs_up"));
  EXPECT_FALSE(set_up.count("stairs_down"));
  std::set<std::string> set_down;
  for (const auto& s : SceneInstructionSet(Routes("R316", "R110")[0])) set_down.insert(s.key());
  EXPECT_TRUE(set_down.count("stairs_down"));
  EXPECT_FALSE(set_down.count("stairs_up"));
}

TEST(RouteTextTest, ValidationRejectsSubTasksThatLeaveTheRoute) {
  const v1::Route route = Routes("H101", "H205")[0];
  v1::DescribeRouteResponse text = TemplateRouteText(Input(route));
  const std::vector<v1::SubTask> good(text.subtasks().begin(), text.subtasks().end());
  ASSERT_GE(good.size(), 3u);
  auto broken = [&](const std::function<void(std::vector<v1::SubTask>&)>& edit) {
    std::vector<v1::SubTask> s = good;
    edit(s);
    return ValidateSubTasks(route, s);
  };
  EXPECT_NE(broken([](auto& s) { s[1].set_node_codes(1, "R999"); }).message().find("subtasks[1].node_codes[1]"),
            std::string::npos);
  EXPECT_NE(broken([](auto& s) { std::swap(s[0], s[1]); }).message().find("subtasks[1]"), std::string::npos);
  EXPECT_NE(broken([](auto& s) { s.pop_back(); }).message().find("not at the target"), std::string::npos);
  EXPECT_NE(broken([](auto& s) { s[0].set_text("Walk to H999 first."); }).message().find("'H999'"), std::string::npos);
  EXPECT_NE(broken([](auto& s) { s[0].set_goal_code("D999"); }).message().find("goal_code"), std::string::npos);
  EXPECT_FALSE(ValidateSubTasks(route, {}).ok());
  // A door of the route is a valid local goal.
  EXPECT_TRUE(broken([&](auto& s) { s[0].set_goal_code(route.legs(0).door_code()); }).ok());

  v1::Route looped = route;
  looped.set_node_codes(2, route.node_codes(0));
  EXPECT_NE(ValidateRoute(looped, "route").message().find("repeats"), std::string::npos);
  v1::Route short_legs = route;
  short_legs.mutable_legs()->RemoveLast();
  EXPECT_NE(ValidateRoute(short_legs, "route").message().find("route.legs"), std::string::npos);
}

TEST(RouteTextTest, VlmTextIsUsedOnlyWhenValid) {
  const v1::Route route = Routes("H101", "H205")[0];
  const std::string target = route.node_codes(route.node_codes_size() - 1);
  ScriptedRouteVlm vlm;
  vlm.write = [&](const v1::WriteRouteTextRequest&) {
    v1::WriteRouteTextResponse answer;
    answer.set_global_description("Up the east stairs to the east corridor.");
    v1::SubTask* a = answer.add_subtasks();
    a->set_text("Walk to the stairs of " + route.node_codes(2) + ".");
    a->set_goal_code(route.node_codes(2));
    for (int i = 0; i <= 2; ++i) a->add_node_codes(route.node_codes(i));
    v1::SubTask* b = answer.add_subtasks();
    b->set_text("Climb and walk into " + target + ".");
    b->set_goal_code(target);
    for (int i = 2; i < route.node_codes_size(); ++i) b->add_node_codes(route.node_codes(i));
    *answer.mutable_call() = ModelCall(v1::VLM_OUTCOME_OK);
    return answer;
  };
  auto text = DescribeRoute(Input(route), &vlm);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_EQ(text->method(), v1::GENERATION_METHOD_VLM);
  EXPECT_EQ(text->global_description(), "Up the east stairs to the east corridor.");
  ASSERT_EQ(text->subtasks_size(), 2);
  // The planner fills in the doors, points and snippets of the VLM's sub-tasks.
  EXPECT_EQ(text->subtasks(0).door_codes_size(), 2);
  EXPECT_DOUBLE_EQ(text->subtasks(1).goal_point().x_m(), Sample().FindNode(target)->position().x_m());
  EXPECT_TRUE(Keys(text->subtasks(1).instructions()).count("stairs_up"));
  ASSERT_EQ(vlm.write_requests.size(), 1u);
  EXPECT_TRUE(Keys(vlm.write_requests[0].instruction_set()).count("stairs_up"));

  // A sub-task through a room not on the route: templates, VALIDATION_FAILED naming it.
  vlm.write = [&](const v1::WriteRouteTextRequest&) {
    v1::WriteRouteTextResponse answer;
    answer.set_global_description("Through the library.");
    v1::SubTask* a = answer.add_subtasks();
    a->set_text("Cross R130 to " + target + ".");
    a->set_goal_code(target);
    a->add_node_codes(route.node_codes(0));
    a->add_node_codes("R130");
    a->add_node_codes(target);
    *answer.mutable_call() = ModelCall(v1::VLM_OUTCOME_OK);
    return answer;
  };
  auto fallback = DescribeRoute(Input(route), &vlm);
  ASSERT_TRUE(fallback.ok());
  EXPECT_EQ(fallback->method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(fallback->fallback_reason(), v1::FALLBACK_REASON_VALIDATION_FAILED);
  EXPECT_NE(fallback->fallback_detail().find("R130"), std::string::npos) << fallback->fallback_detail();
  EXPECT_GE(fallback->subtasks_size(), 3);
  EXPECT_TRUE(fallback->has_vlm_call());

  // No VLM, or the deterministic method asked for.
  auto none = DescribeRoute(Input(route), nullptr);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->fallback_reason(), v1::FALLBACK_REASON_NOT_CONFIGURED);
  RouteTextInput det = Input(route);
  det.preference = v1::METHOD_PREFERENCE_DETERMINISTIC;
  const size_t asked = vlm.write_requests.size();
  auto templates = DescribeRoute(det, &vlm);
  ASSERT_TRUE(templates.ok());
  EXPECT_EQ(vlm.write_requests.size(), asked);
  EXPECT_EQ(templates->fallback_reason(), v1::FALLBACK_REASON_UNSPECIFIED);
}

}  // namespace
}  // namespace sitenav::planner
