// The object-search agents of seeds 001 and 003 on OBJECT_NAV and INTERACTIVE_OBJECT_NAV episodes:
//
//   AGENT_KIND_FRONTIER   greedy: the nearest frontier (seed 001's P1), no semantics;
//   AGENT_KIND_VALUE_MAP  the frontier with the highest value in the semantic value map (VLFM; seed 001
//                         P2/P3 by detector quality), and on interactive search VLION's integrated map,
//                         which also ranks the closed doors and containers seen as places to OPEN;
//   AGENT_KIND_VLM        the value-map agent with the VLM proxy as its detector (DETECTOR_KIND_VLM
//                         unless agent.detector.kind says otherwise) and for relevance.
//
// Both turn 360 degrees first (unless exploration.skip_initial_turn), keep one mapping session per
// episode (IntegrateDepth of every frame with its camera pose and intrinsics; deleted at the end), run the
// detector (detector.h, agent.detector: simulated or the VLM's DetectTarget) on every frame, and once it reports the target go to
// the detected instance (its box centre at its nearest depth) and STOP there. Relevance per frame comes
// from VlmService.ScoreRelevance when the VLM proxy has an image-text model, else from SemanticRelevance.
//
// Motion: waypoints (frontier midpoints, detected objects) are reached by following the navmesh shortest
// path with seed 004's PD rule. This stands in for the point-nav local planner of VLFM / seed 001 and is
// privileged about motion only: what to explore and when to stop come from the agent's own map, value map
// and detector, never from the goals. The simulator's ground truth is read for evaluation (target_seen,
// the FN / FP / NE failure mode) and, for interactive search, to tell which visible instances are
// openable (standing in for VLION's class-agnostic segmentation of closed objects).
//
//   auto policy = MakeObjectSearchPolicy(agent, v1::TASK_KIND_OBJECT_NAV);  // MakePolicy does this
#ifndef SITENAV_SERVICES_ORCHESTRATOR_OBJECT_SEARCH_POLICY_H_
#define SITENAV_SERVICES_ORCHESTRATOR_OBJECT_SEARCH_POLICY_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "services/orchestrator/policy.h"

namespace sitenav::orchestrator {

// The frontier or value-map policy of `agent` for an object-search `task`; INVALID_ARGUMENT naming the
// field for another agent kind or task, a bad detector config or a value source the agent cannot use.
absl::StatusOr<std::unique_ptr<Policy>> MakeObjectSearchPolicy(const v1::AgentSpec& agent, v1::TaskKind task);

// The relevance of a frame to `target` without an image-text model, in [0, 1], from the frame's
// semantic ground truth (its visible instances and pixel counts, out of `image_pixels`): 0.5 to 1 when
// any target pixel is in view, however small or far (what BLIP-2's similarity rewards), else at most 0.4
// growing with the share of site objects (`object_categories`) in view, a weak cue as construction sites
// have weak semantic regularities (seed 001).
double SemanticRelevance(const v1::FrameGroundTruth& frame, const std::string& target,
                         const std::vector<std::string>& object_categories, double image_pixels);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_OBJECT_SEARCH_POLICY_H_
