#include "services/mode_decision/brake_and_wait.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace sitenav::trigger {

BrakeAndWaitMachine::BrakeAndWaitMachine(double start_time_s) : entered_at_s_(start_time_s) {
  entries_[Slot(v1::TRIGGER_STATE_DRIVING)] = 1;
}

int BrakeAndWaitMachine::Slot(v1::TriggerState state) {
  switch (state) {
    case v1::TRIGGER_STATE_DRIVING: return 0;
    case v1::TRIGGER_STATE_BRAKING: return 1;
    case v1::TRIGGER_STATE_AWAITING_VERDICT: return 2;
    case v1::TRIGGER_STATE_REPLANNING: return 3;
    default: return -1;
  }
}

bool BrakeAndWaitMachine::Allowed(v1::TriggerState from, v1::TriggerState to) {
  switch (from) {
    case v1::TRIGGER_STATE_DRIVING: return to == v1::TRIGGER_STATE_BRAKING;
    case v1::TRIGGER_STATE_BRAKING: return to == v1::TRIGGER_STATE_AWAITING_VERDICT;
    case v1::TRIGGER_STATE_AWAITING_VERDICT:
      return to == v1::TRIGGER_STATE_REPLANNING || to == v1::TRIGGER_STATE_DRIVING;
    case v1::TRIGGER_STATE_REPLANNING: return to == v1::TRIGGER_STATE_DRIVING;
    default: return false;
  }
}

absl::Status BrakeAndWaitMachine::Enter(v1::TriggerState next, double time_s) {
  if (!Allowed(state_, next)) {
    return absl::FailedPreconditionError(absl::StrCat("no transition ", v1::TriggerState_Name(state_), " -> ",
                                                      v1::TriggerState_Name(next)));
  }
  const double at = std::max(time_s, entered_at_s_);
  closed_s_[Slot(state_)] += at - entered_at_s_;
  state_ = next;
  entered_at_s_ = at;
  ++entries_[Slot(next)];
  return absl::OkStatus();
}

std::vector<StateTime> BrakeAndWaitMachine::Durations(double now_s) const {
  std::vector<StateTime> out;
  for (v1::TriggerState state : {v1::TRIGGER_STATE_DRIVING, v1::TRIGGER_STATE_BRAKING, v1::TRIGGER_STATE_AWAITING_VERDICT,
                                 v1::TRIGGER_STATE_REPLANNING}) {
    const int slot = Slot(state);
    double duration = closed_s_[slot];
    if (state == state_) duration += std::max(0.0, now_s - entered_at_s_);
    out.push_back({state, duration, entries_[slot]});
  }
  return out;
}

}  // namespace sitenav::trigger
