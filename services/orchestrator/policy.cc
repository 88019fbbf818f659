#include "services/orchestrator/policy.h"

#include "absl/strings/str_cat.h"
#include "services/orchestrator/expert_policy.h"
#include "services/orchestrator/land_air_policy.h"
#include "services/orchestrator/object_search_policy.h"
#include "services/orchestrator/vlm_policy.h"

namespace sitenav::orchestrator {

absl::StatusOr<std::unique_ptr<Policy>> MakePolicy(const v1::AgentSpec& agent, v1::TaskKind task) {
  switch (agent.kind()) {
    case v1::AGENT_KIND_EXPERT:
      // Privileged: the navmesh path, and on land-air the simulator's soft flags instead of the VLM.
      if (task == v1::TASK_KIND_LAND_AIR_POINT_GOAL) {
        return std::make_unique<LandAirPolicy>(agent, TraversabilitySource::kGroundTruth);
      }
      return std::make_unique<ExpertPolicy>(agent.expert());
    case v1::AGENT_KIND_VLM:
      switch (task) {
        case v1::TASK_KIND_INSPECTION_ROUTE:
          return std::make_unique<VlmPolicy>(agent.vlm());
        case v1::TASK_KIND_LAND_AIR_POINT_GOAL:
          return std::make_unique<LandAirPolicy>(agent, TraversabilitySource::kVlm);
        case v1::TASK_KIND_OBJECT_NAV:
        case v1::TASK_KIND_INTERACTIVE_OBJECT_NAV:
          return MakeObjectSearchPolicy(agent, task);
        default:
          break;
      }
      break;
    case v1::AGENT_KIND_FRONTIER:
    case v1::AGENT_KIND_VALUE_MAP:
      return MakeObjectSearchPolicy(agent, task);
    default:
      break;
  }
  return absl::InvalidArgumentError(absl::StrCat("agent.kind: ", v1::AgentKind_Name(agent.kind()),
                                                 " does not run ", v1::TaskKind_Name(task), " episodes"));
}

}  // namespace sitenav::orchestrator
