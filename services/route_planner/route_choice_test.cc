// Route selection: the deterministic scorer's terms by hand, and who chooses when the VLM answers well,
// picks a candidate that does not exist, falls back, is unreachable, or is only the proxy's baseline.
#include "services/route_planner/route_choice.h"

#include "gtest/gtest.h"
#include "services/route_planner/scripted_route_vlm.h"

namespace sitenav::planner {
namespace {

v1::Route MakeRoute(const std::string& id, double length, uint32_t floors, uint32_t turns,
                    const std::vector<std::string>& landmark_codes) {
  v1::Route route;
  route.set_route_id(id);
  route.set_length_m(length);
  route.set_floor_changes(floors);
  route.set_turn_count(turns);
  for (const std::string& code : landmark_codes) {
    v1::Landmark* l = route.add_landmarks();
    l->mutable_element()->set_code(code);
    l->mutable_element()->set_category(code[0] == 'S'   ? v1::ELEMENT_CATEGORY_STAIRCASE
                                       : code[0] == 'C' ? v1::ELEMENT_CATEGORY_COLUMN
                                                        : v1::ELEMENT_CATEGORY_WINDOW);
  }
  route.set_text(id + " text");
  return route;
}

RouteChoiceInput Input() {
  RouteChoiceInput input;
  input.instruction = "inspect R230 starting from H101";
  // route-1 is shorter but turns six times; route-2 is 5 m longer and straight.
  input.candidates = {MakeRoute("route-1", 40, 1, 6, {"S107"}), MakeRoute("route-2", 45, 1, 0, {"S106"})};
  return input;
}

v1::SelectRouteResponse Answer(uint32_t index, v1::VlmCallInfo call) {
  v1::SelectRouteResponse answer;
  answer.set_chosen_index(index);
  answer.set_reason("scripted reason");
  *answer.mutable_call() = call;
  return answer;
}

TEST(RouteScoreTest, TermsAsDocumented) {
  // 50 m, 1 floor, 2 turns, staircase + 2 columns + window: saliency 1 + 0.5 + 0.5 + 0.25 = 2.25.
  std::vector<v1::RouteScore> s = ScoreRoutes({MakeRoute("r", 50, 1, 2, {"S1", "C1", "C2", "W1"})});
  ASSERT_EQ(s.size(), 1u);
  EXPECT_DOUBLE_EQ(s[0].length_term(), 5.0);
  EXPECT_DOUBLE_EQ(s[0].floor_change_term(), 2.0);
  EXPECT_DOUBLE_EQ(s[0].turn_term(), 1.0);
  EXPECT_DOUBLE_EQ(s[0].landmark_term(), -0.225);
  EXPECT_DOUBLE_EQ(s[0].total(), 7.775);
  // Saliency is capped at 15 (-1.5).
  std::vector<std::string> many(40, "S1");
  EXPECT_DOUBLE_EQ(ScoreRoutes({MakeRoute("r", 0, 0, 0, many)})[0].landmark_term(), -1.5);
}

TEST(RouteChoiceTest, DeterministicScorerPrefersTheStraighterRoute) {
  auto chosen = ChooseRoute(Input(), nullptr);
  ASSERT_TRUE(chosen.ok());
  EXPECT_EQ(chosen->chosen_index(), 1u);
  EXPECT_EQ(chosen->route().route_id(), "route-2");
  EXPECT_EQ(chosen->method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(chosen->fallback_reason(), v1::FALLBACK_REASON_NOT_CONFIGURED);
  EXPECT_NE(chosen->reason().find("route-2"), std::string::npos) << chosen->reason();
  ASSERT_EQ(chosen->scores_size(), 2);
  EXPECT_DOUBLE_EQ(chosen->scores(0).total(), 4.0 + 2.0 + 3.0 - 0.1);
  EXPECT_DOUBLE_EQ(chosen->scores(1).total(), 4.5 + 2.0 + 0.0 - 0.1);
  EXPECT_EQ(ChooseRoute(RouteChoiceInput(), nullptr).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(RouteChoiceTest, TheVlmChoosesWhenItAnswersWell) {
  ScriptedRouteVlm vlm;
  vlm.select = [](const v1::SelectRouteRequest&) { return Answer(0, ModelCall(v1::VLM_OUTCOME_OK)); };
  RouteChoiceInput input = Input();
  input.floor_plans.resize(2);
  input.vlm_backend = "qwen";
  auto chosen = ChooseRoute(input, &vlm);
  ASSERT_TRUE(chosen.ok());
  EXPECT_EQ(chosen->chosen_index(), 0u) << "the VLM's choice, not the scorer's";
  EXPECT_EQ(chosen->method(), v1::GENERATION_METHOD_VLM);
  EXPECT_EQ(chosen->reason(), "scripted reason");
  EXPECT_EQ(chosen->fallback_reason(), v1::FALLBACK_REASON_UNSPECIFIED);
  EXPECT_EQ(chosen->vlm_call().backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
  ASSERT_EQ(vlm.select_requests.size(), 1u);
  EXPECT_EQ(vlm.select_requests[0].candidates_size(), 2);
  EXPECT_EQ(vlm.select_requests[0].candidates(1).text(), "route-2 text");
  EXPECT_EQ(vlm.select_requests[0].floor_plans_size(), 2);
  EXPECT_EQ(vlm.select_requests[0].options().backend(), "qwen");

  // Asked for the deterministic method, the VLM is not called.
  input.preference = v1::METHOD_PREFERENCE_DETERMINISTIC;
  auto det = ChooseRoute(input, &vlm);
  ASSERT_TRUE(det.ok());
  EXPECT_EQ(vlm.select_requests.size(), 1u);
  EXPECT_EQ(det->method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(det->fallback_reason(), v1::FALLBACK_REASON_UNSPECIFIED);
}

TEST(RouteChoiceTest, UnusableVlmAnswersFallBackToTheScorerAndSaySo) {
  struct Case {
    absl::StatusOr<v1::SelectRouteResponse> answer;
    v1::FallbackReason expected;
    std::string detail;
  };
  std::vector<Case> cases = {
      {Answer(7, ModelCall(v1::VLM_OUTCOME_OK)), v1::FALLBACK_REASON_INVALID_CHOICE, "VLM chose candidate 7 of 2"},
      {Answer(0, ModelCall(v1::VLM_OUTCOME_FALLBACK, v1::FALLBACK_REASON_INVALID_CHOICE)),
       v1::FALLBACK_REASON_INVALID_CHOICE, "scripted fallback"},
      {Answer(0, ModelCall(v1::VLM_OUTCOME_FALLBACK, v1::FALLBACK_REASON_PARSE_ERROR)), v1::FALLBACK_REASON_PARSE_ERROR,
       "scripted fallback"},
      {absl::UnavailableError("connection refused"), v1::FALLBACK_REASON_UNAVAILABLE, "connection refused"},
      {absl::DeadlineExceededError("deadline"), v1::FALLBACK_REASON_TIMEOUT, "deadline"},
  };
  v1::VlmCallInfo baseline;
  baseline.set_backend_kind(v1::VLM_BACKEND_KIND_BASELINE);
  baseline.set_outcome(v1::VLM_OUTCOME_OK);
  cases.push_back({Answer(0, baseline), v1::FALLBACK_REASON_NOT_CONFIGURED, "baseline"});
  for (const Case& c : cases) {
    ScriptedRouteVlm vlm;
    vlm.select = [&c](const v1::SelectRouteRequest&) { return c.answer; };
    auto chosen = ChooseRoute(Input(), &vlm);
    ASSERT_TRUE(chosen.ok());
    EXPECT_EQ(chosen->method(), v1::GENERATION_METHOD_DETERMINISTIC) << c.detail;
    EXPECT_EQ(chosen->chosen_index(), 1u) << "the scorer's choice";
    EXPECT_EQ(chosen->fallback_reason(), c.expected) << c.detail;
    EXPECT_NE(chosen->fallback_detail().find(c.detail), std::string::npos) << chosen->fallback_detail();
    EXPECT_EQ(chosen->has_vlm_call(), c.answer.ok());
  }
}

}  // namespace
}  // namespace sitenav::planner
