#include "services/mode_decision/vlm_query_gate.h"

#include <vector>

#include "gtest/gtest.h"

namespace sitenav::trigger {
namespace {

v1::VlmQueryPolicy Policy(uint32_t no_progress_steps, double min_progress_m = 0.1) {
  v1::VlmQueryPolicy p;
  p.set_at_subtask_start(true);
  p.set_when_actions_exhausted(true);
  p.set_after_collision(true);
  p.set_no_progress_steps(no_progress_steps);
  p.set_min_progress_m(min_progress_m);
  return p;
}

TEST(VlmQueryGateTest, ScriptedEpisodeAsksForTheRightReasons) {
  VlmQueryGate gate(Policy(3));
  struct Step {
    ControlStep in;
    v1::VlmQueryCause expected;
  };
  // L = 2 actions per answer; a 0.3 m step forward closes the distance, turns do not.
  const std::vector<Step> script = {
      {{true, 0, false, 6.0}, v1::VLM_QUERY_CAUSE_SUBTASK_START},
      {{false, 1, false, 5.7}, v1::VLM_QUERY_CAUSE_NOT_NEEDED},
      {{false, 0, false, 5.4}, v1::VLM_QUERY_CAUSE_ACTIONS_EXHAUSTED},
      {{false, 1, true, 5.4}, v1::VLM_QUERY_CAUSE_COLLISION},
      {{false, 1, false, 5.4}, v1::VLM_QUERY_CAUSE_NOT_NEEDED},  // no progress 1
      {{false, 1, false, 5.35}, v1::VLM_QUERY_CAUSE_NOT_NEEDED},  // 0.05 m is not progress: 2
      {{false, 1, false, 5.32}, v1::VLM_QUERY_CAUSE_NO_PROGRESS},  // 3 steps without progress
      {{false, 1, false, 5.25}, v1::VLM_QUERY_CAUSE_NOT_NEEDED},   // counting anew: 1
      {{false, 1, false, 5.2}, v1::VLM_QUERY_CAUSE_NOT_NEEDED},    // 5.32 - 5.2 >= 0.1: progress
      {{true, 0, true, 9.0}, v1::VLM_QUERY_CAUSE_SUBTASK_START},   // the most specific cause wins
  };
  int queries = 0;
  for (size_t i = 0; i < script.size(); ++i) {
    const QueryDecision d = gate.Decide(script[i].in);
    EXPECT_EQ(d.cause, script[i].expected) << "step " << i;
    EXPECT_EQ(d.query, script[i].expected != v1::VLM_QUERY_CAUSE_NOT_NEEDED) << "step " << i;
    queries += d.query;
  }
  EXPECT_EQ(queries, 5);
}

TEST(VlmQueryGateTest, SlowSteadyProgressCounts) {
  VlmQueryGate gate(Policy(2, 0.1));
  gate.Decide({true, 5, false, 3.0});
  // 0.06 m per step: below min_progress each, but 0.12 m after two steps from the reference.
  EXPECT_EQ(gate.Decide({false, 5, false, 2.94}).steps_without_progress, 1u);
  EXPECT_EQ(gate.Decide({false, 5, false, 2.88}).steps_without_progress, 0u);
  EXPECT_EQ(gate.Decide({false, 5, false, 2.82}).steps_without_progress, 1u);
  EXPECT_FALSE(gate.Decide({false, 5, false, 2.76}).query);
}

TEST(VlmQueryGateTest, EveryStepOverridesAndDisabledRulesStayQuiet) {
  v1::VlmQueryPolicy every = Policy(0);
  every.set_every_step(true);
  VlmQueryGate always(every);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(always.Decide({false, 3, false, 2.0}).cause, v1::VLM_QUERY_CAUSE_EVERY_STEP);

  v1::VlmQueryPolicy quiet = Policy(0);
  quiet.set_at_subtask_start(false);
  quiet.set_when_actions_exhausted(false);
  quiet.set_after_collision(false);
  VlmQueryGate never(quiet);
  EXPECT_FALSE(never.Decide({true, 0, true, 4.0}).query);
  for (int i = 0; i < 30; ++i) EXPECT_FALSE(never.Decide({false, 0, true, 4.0}).query);  // k = 0: never
}

}  // namespace
}  // namespace sitenav::trigger
