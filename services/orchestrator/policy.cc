#include "services/orchestrator/policy.h"

#include "absl/strings/str_cat.h"
#include "services/orchestrator/expert_policy.h"

namespace sitenav::orchestrator {

absl::StatusOr<std::unique_ptr<Policy>> MakePolicy(const v1::AgentSpec& agent, v1::TaskKind task) {
  switch (agent.kind()) {
    case v1::AGENT_KIND_EXPERT:
      return std::make_unique<ExpertPolicy>(agent.expert());
    default:
      break;
  }
  return absl::InvalidArgumentError(absl::StrCat("agent.kind: ", v1::AgentKind_Name(agent.kind()),
                                                 " does not run ", v1::TaskKind_Name(task), " episodes"));
}

}  // namespace sitenav::orchestrator
