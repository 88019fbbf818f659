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
      if (task == v1::TASK_KIND_LAND_AIR_POINT_GOAL) return std::make_unique<LandAirPolicy>(agent);
      return std::make_unique<ExpertPolicy>(agent.expert());
    case v1::AGENT_KIND_VLM:
      if (task == v1::TASK_KIND_INSPECTION_ROUTE) return std::make_unique<VlmPolicy>(agent.vlm());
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
