// The first stage of an inspection episode (seed 000 section 2.2): candidate routes through the scene
// graph, the choice of one, and its global description and first-person sub-tasks, all from the planner
// service. The result fills EpisodeContext::route_plan() and is announced as a route_planned event.
//
//   SITENAV_RETURN_IF_ERROR(PlanInspectionRoute(episode));   // in a policy's Start
//   if (episode.no_route()) return absl::OkStatus();          // FAILURE_MODE_NO_ROUTE, nothing to drive
//   const v1::RoutePlan& plan = *episode.route_plan();
//
// K = agent.route_planning.candidate_count (unset = 5). The VLM chooses and writes when the planner has one
// and agent.route_planning.deterministic is false; otherwise the planner's scorer and templates do.
// A failing planner call is the episode's error (EpisodeContext::CallFailed).
#ifndef SITENAV_SERVICES_ORCHESTRATOR_ROUTE_STAGE_H_
#define SITENAV_SERVICES_ORCHESTRATOR_ROUTE_STAGE_H_

#include "absl/status/status.h"
#include "services/orchestrator/episode_context.h"

namespace sitenav::orchestrator {

// Needs the planner stub and the episode's start and target codes (set by the runner).
absl::Status PlanInspectionRoute(EpisodeContext& episode);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_ROUTE_STAGE_H_
