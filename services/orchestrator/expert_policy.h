// The expert agent (seed 004): STOP inside the goal radius, else the PD rule (expert_agent.h) along the
// navmesh shortest path to the nearest goal, re-planned at every step. Privileged: it reads the
// simulator's navmesh, for upper bounds and datasets.
// A forward step the body cannot take is recovered from by CollisionRecovery (expert_agent.h).
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EXPERT_POLICY_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EXPERT_POLICY_H_

#include "services/orchestrator/expert_agent.h"
#include "services/orchestrator/policy.h"

namespace sitenav::orchestrator {

class ExpertPolicy final : public Policy {
 public:
  explicit ExpertPolicy(const v1::ExpertConfig& config);
  absl::StatusOr<std::vector<v1::Action>> Next(EpisodeContext& episode) override;

 private:
  ExpertParams params_;
  CollisionRecovery recovery_;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EXPERT_POLICY_H_
