#include "services/orchestrator/route_stage.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "common/status.h"

namespace sitenav::orchestrator {
namespace {

constexpr uint32_t kDefaultCandidates = 5;

std::string InstructionOf(const EpisodeContext& episode) {
  if (!episode.spec().instruction().empty()) return episode.spec().instruction();
  return absl::StrCat("inspect ", episode.target_code(), " starting from ", episode.start_code());
}

}  // namespace

absl::Status PlanInspectionRoute(EpisodeContext& episode) {
  const Downstream& services = episode.services();
  if (!services.planner) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, "route planning needs the planner service");
  }
  if (episode.start_code().empty() || episode.target_code().empty()) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                          "spec.start_code: route planning needs start and target codes");
  }
  const v1::RoutePlanningConfig& config = episode.agent().route_planning();
  const v1::MethodPreference preference =
      config.deterministic() ? v1::METHOD_PREFERENCE_DETERMINISTIC : v1::METHOD_PREFERENCE_UNSPECIFIED;
  const std::string instruction = InstructionOf(episode);
  v1::RoutePlan* plan = episode.route_plan();

  v1::PlanRoutesResponse planned;
  {
    v1::PlanRoutesRequest request;
    request.set_building_id(episode.spec().building_id());
    request.set_start_code(episode.start_code());
    request.set_target_code(episode.target_code());
    request.set_k(config.has_candidate_count() ? config.candidate_count() : kDefaultCandidates);
    SITENAV_RETURN_IF_ERROR(episode.Call("planner", "PlanRoutes", *services.planner,
                                         &v1::PlannerService::StubInterface::PlanRoutes, request, &planned,
                                         services.call_timeout));
  }
  if (planned.outcome() == v1::ROUTE_PLAN_OUTCOME_NO_ROUTE || planned.candidates().empty()) {
    episode.EndWithoutRoute(absl::StrCat("planner: ", planned.message().empty() ? "no route" : planned.message()));
    return absl::OkStatus();
  }
  *plan->mutable_candidates() = planned.candidates();

  v1::ChooseRouteResponse chosen;
  {
    v1::ChooseRouteRequest request;
    request.set_building_id(episode.spec().building_id());
    request.set_instruction(instruction);
    *request.mutable_candidates() = planned.candidates();
    request.set_preference(preference);
    request.set_vlm_backend(episode.agent().vlm().backend());
    SITENAV_RETURN_IF_ERROR(episode.Call("planner", "ChooseRoute", *services.planner,
                                         &v1::PlannerService::StubInterface::ChooseRoute, request, &chosen,
                                         services.vlm_timeout));
  }
  if (chosen.chosen_index() >= static_cast<uint32_t>(planned.candidates_size())) {
    return episode.Failed(v1::EPISODE_ERROR_REASON_DOWNSTREAM_ERROR,
                          absl::StrCat("planner ChooseRoute: chose candidate ", chosen.chosen_index(), " of ",
                                       planned.candidates_size()));
  }
  plan->set_chosen_index(chosen.chosen_index());
  plan->set_selection_method(chosen.method());
  plan->set_selection_reason(chosen.reason());

  v1::DescribeRouteResponse described;
  {
    v1::DescribeRouteRequest request;
    request.set_building_id(episode.spec().building_id());
    request.set_instruction(instruction);
    *request.mutable_route() = planned.candidates(static_cast<int>(chosen.chosen_index()));
    request.set_preference(preference);
    request.set_vlm_backend(episode.agent().vlm().backend());
    SITENAV_RETURN_IF_ERROR(episode.Call("planner", "DescribeRoute", *services.planner,
                                         &v1::PlannerService::StubInterface::DescribeRoute, request, &described,
                                         services.vlm_timeout));
  }
  plan->set_global_description(described.global_description());
  *plan->mutable_subtasks() = described.subtasks();
  plan->set_text_method(described.method());
  episode.SetSubtaskProgress(0, static_cast<uint32_t>(described.subtasks_size()));

  v1::EpisodeEvent event;
  *event.mutable_route_planned() = *plan;
  episode.Emit(std::move(event));
  return absl::OkStatus();
}

}  // namespace sitenav::orchestrator
