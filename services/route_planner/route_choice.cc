#include "services/route_planner/route_choice.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sitenav::planner {
namespace {

double Saliency(const v1::Landmark& landmark, const RouteScoreWeights& w) {
  v1::ElementCategory category = landmark.element().category();
  const std::string& code = landmark.element().code();
  if (category == v1::ELEMENT_CATEGORY_UNSPECIFIED && !code.empty()) {
    category = code[0] == 'S' ? v1::ELEMENT_CATEGORY_STAIRCASE
               : code[0] == 'C' ? v1::ELEMENT_CATEGORY_COLUMN
               : code[0] == 'W' ? v1::ELEMENT_CATEGORY_WINDOW
                                : v1::ELEMENT_CATEGORY_UNSPECIFIED;
  }
  switch (category) {
    case v1::ELEMENT_CATEGORY_STAIRCASE: return w.staircase_saliency;
    case v1::ELEMENT_CATEGORY_COLUMN: return w.column_saliency;
    case v1::ELEMENT_CATEGORY_WINDOW: return w.window_saliency;
    default: return 0.0;
  }
}

std::string Explain(const std::vector<v1::Route>& candidates, const std::vector<v1::RouteScore>& scores, size_t best) {
  const v1::RouteScore& s = scores[best];
  std::string text = absl::StrFormat(
      "%s has the lowest score %.2f of %d candidates (length %.2f, floor changes %.2f, turns %.2f, "
      "landmarks %.2f; lower is better)",
      candidates[best].route_id(), s.total(), static_cast<int>(candidates.size()), s.length_term(), s.floor_change_term(),
      s.turn_term(), s.landmark_term());
  if (candidates.size() > 1) {
    size_t next = best == 0 ? 1 : 0;
    for (size_t i = 0; i < scores.size(); ++i) {
      if (i != best && scores[i].total() < scores[next].total()) next = i;
    }
    absl::StrAppend(&text, absl::StrFormat("; next %s at %.2f", candidates[next].route_id(), scores[next].total()));
  }
  return text;
}

}  // namespace

std::vector<v1::RouteScore> ScoreRoutes(const std::vector<v1::Route>& candidates, const RouteScoreWeights& w) {
  std::vector<v1::RouteScore> scores;
  for (size_t i = 0; i < candidates.size(); ++i) {
    const v1::Route& route = candidates[i];
    double saliency = 0.0;
    for (const v1::Landmark& landmark : route.landmarks()) saliency += Saliency(landmark, w);
    v1::RouteScore score;
    score.set_candidate_index(static_cast<uint32_t>(i));
    score.set_length_term(w.per_metre * route.length_m());
    score.set_floor_change_term(w.per_floor_change * route.floor_changes());
    score.set_turn_term(w.per_turn * route.turn_count());
    score.set_landmark_term(-w.per_saliency * std::min(saliency, w.max_saliency));
    score.set_total(score.length_term() + score.floor_change_term() + score.turn_term() + score.landmark_term());
    scores.push_back(score);
  }
  return scores;
}

size_t BestScore(const std::vector<v1::RouteScore>& scores) {
  size_t best = 0;
  for (size_t i = 1; i < scores.size(); ++i) {
    if (scores[i].total() < scores[best].total()) best = i;
  }
  return best;
}

absl::StatusOr<v1::ChooseRouteResponse> ChooseRoute(const RouteChoiceInput& input, RouteVlm* vlm) {
  if (input.candidates.empty()) return absl::InvalidArgumentError("candidates: at least one is required");
  v1::ChooseRouteResponse response;
  const std::vector<v1::RouteScore> scores = ScoreRoutes(input.candidates);
  for (const v1::RouteScore& s : scores) *response.add_scores() = s;
  const size_t scored = BestScore(scores);
  auto deterministic = [&](v1::FallbackReason reason, const std::string& detail) {
    response.set_chosen_index(static_cast<uint32_t>(scored));
    *response.mutable_route() = input.candidates[scored];
    response.set_method(v1::GENERATION_METHOD_DETERMINISTIC);
    response.set_reason(Explain(input.candidates, scores, scored));
    response.set_fallback_reason(reason);
    response.set_fallback_detail(detail);
    return response;
  };
  if (input.preference == v1::METHOD_PREFERENCE_DETERMINISTIC) return deterministic(v1::FALLBACK_REASON_UNSPECIFIED, "");
  if (vlm == nullptr) {
    return deterministic(v1::FALLBACK_REASON_NOT_CONFIGURED, "no VLM is configured for the planner (--plan_with_vlm)");
  }

  v1::SelectRouteRequest request;
  request.set_instruction(input.instruction);
  for (const v1::Image& plan : input.floor_plans) *request.add_floor_plans() = plan;
  for (const v1::Route& route : input.candidates) *request.add_candidates() = route;
  request.mutable_options()->set_backend(input.vlm_backend);
  absl::StatusOr<v1::SelectRouteResponse> answer = vlm->SelectRoute(request);
  if (!answer.ok()) return deterministic(FallbackForStatus(answer.status()), answer.status().ToString());
  *response.mutable_vlm_call() = answer->call();
  const v1::VlmCallInfo& call = answer->call();
  if (call.backend_kind() == v1::VLM_BACKEND_KIND_BASELINE) {
    return deterministic(v1::FALLBACK_REASON_NOT_CONFIGURED,
                         "the VLM proxy answered with its built-in baseline (no model), which keeps the planner's order");
  }
  if (call.outcome() == v1::VLM_OUTCOME_FALLBACK) {
    const v1::FallbackReason reason =
        call.fallback_reason() == v1::FALLBACK_REASON_UNSPECIFIED ? v1::FALLBACK_REASON_BACKEND_ERROR : call.fallback_reason();
    return deterministic(reason, call.detail().empty() ? "the VLM proxy fell back" : call.detail());
  }
  if (answer->chosen_index() >= input.candidates.size()) {
    return deterministic(v1::FALLBACK_REASON_INVALID_CHOICE, absl::StrCat("VLM chose candidate ", answer->chosen_index(),
                                                                          " of ", input.candidates.size()));
  }
  response.set_chosen_index(answer->chosen_index());
  *response.mutable_route() = input.candidates[answer->chosen_index()];
  response.set_method(v1::GENERATION_METHOD_VLM);
  response.set_reason(answer->reason().empty() ? "the VLM gave no reason" : answer->reason());
  response.set_fallback_reason(v1::FALLBACK_REASON_UNSPECIFIED);
  return response;
}

}  // namespace sitenav::planner
