// Choosing p_opt from the candidate set P_cand (seed 000 section 2.2): by the VLM, with the floor plans as
// the visual prompt and each candidate's text, when one is configured and wanted; otherwise, or when the
// VLM's answer cannot be used, by the deterministic scorer. The answer always says who chose and why.
//
//   RouteChoiceInput input{instruction, candidates, floor_plans, v1::METHOD_PREFERENCE_UNSPECIFIED, ""};
//   SITENAV_ASSIGN_OR_RETURN(v1::ChooseRouteResponse chosen, ChooseRoute(input, vlm.get()));  // vlm may be null
//
// The deterministic scorer (lower total is better; ties go to the earlier, cheaper candidate):
//   length_term       = length_m / 10                  one point per 10 m
//   floor_change_term = 2 * floor_changes              a storey costs as much as 20 m of corridor
//   turn_term         = 0.5 * turn_count               a turn sharper than 45 degrees is worth 5 m
//   landmark_term     = -0.1 * min(saliency, 15)       saliency: staircase 1, column 0.5, window 0.25
// Landmark saliency stands for the seed's "saliency of visual landmarks": distinct landmarks help the
// robot localise on texture-less construction sites, so a route past them may be slightly longer.
//
// The VLM's answer is used only when the proxy answered (OK status), with a model (not its built-in
// baseline, which keeps the planner's order), without falling back, and with an index of an existing
// candidate; otherwise the scorer chooses and fallback_reason / fallback_detail say why
// (e.g. INVALID_CHOICE "VLM chose candidate 7 of 5").
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_CHOICE_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_CHOICE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "services/route_planner/route_vlm.h"
#include "sitenav/v1/planner.pb.h"

namespace sitenav::planner {

struct RouteScoreWeights {
  double per_metre = 0.1;
  double per_floor_change = 2.0;
  double per_turn = 0.5;
  double per_saliency = 0.1;
  double max_saliency = 15.0;
  double staircase_saliency = 1.0;
  double column_saliency = 0.5;
  double window_saliency = 0.25;
};

// The scorer's terms for every candidate, in input order.
std::vector<v1::RouteScore> ScoreRoutes(const std::vector<v1::Route>& candidates, const RouteScoreWeights& weights = {});

// Index of the lowest total (the first on ties).
size_t BestScore(const std::vector<v1::RouteScore>& scores);

struct RouteChoiceInput {
  std::string instruction;
  std::vector<v1::Route> candidates;  // at least one
  // Floor plans of the storeys the candidates cross, lowest first (may be empty).
  std::vector<v1::Image> floor_plans;
  v1::MethodPreference preference = v1::METHOD_PREFERENCE_UNSPECIFIED;
  std::string vlm_backend;
};

// Chooses a candidate. `vlm` null means no VLM is configured. INVALID_ARGUMENT without candidates.
absl::StatusOr<v1::ChooseRouteResponse> ChooseRoute(const RouteChoiceInput& input, RouteVlm* vlm);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_CHOICE_H_
