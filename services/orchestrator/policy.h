// An agent's policy: what the robot does next. The runner sets the episode up (session, start, goals),
// calls Start once, then Next until the policy returns STOP, the step budget is spent or the episode
// ends otherwise; it executes the returned actions with EpisodeContext::Step unless the policy already
// stepped itself (it returns an empty list then).
#ifndef SITENAV_SERVICES_ORCHESTRATOR_POLICY_H_
#define SITENAV_SERVICES_ORCHESTRATOR_POLICY_H_

#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "services/orchestrator/episode_context.h"

namespace sitenav::orchestrator {

class Policy {
 public:
  virtual ~Policy() = default;
  // Before the first step (route planning, an initial turn ...).
  virtual absl::Status Start(EpisodeContext&) { return absl::OkStatus(); }
  // The next actions (at least one, or none when the policy stepped itself).
  virtual absl::StatusOr<std::vector<v1::Action>> Next(EpisodeContext& episode) = 0;
};

// The policy of `agent` for `task`; INVALID_ARGUMENT naming agent.kind when the pair is not supported.
//   expert     inspection and ObjectNav: the navmesh path (expert_policy.h); land-air: LandAirPolicy with
//              the simulator's ground truth of soft obstacles (no VLM);
//   vlm        inspection: VlmPolicy (seed 000); ObjectNav: the value-map search with the VLM detector and
//              relevance (object_search_policy.h); land-air: LandAirPolicy with the trigger's VLM verdict;
//   frontier, value_map   ObjectNav and interactive ObjectNav (object_search_policy.h).
absl::StatusOr<std::unique_ptr<Policy>> MakePolicy(const v1::AgentSpec& agent, v1::TaskKind task);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_POLICY_H_
