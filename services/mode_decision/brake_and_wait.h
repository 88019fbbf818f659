// The bimodal controller's brake-and-wait state machine (seed 002 section IV-E): tracking a trajectory
// (DRIVING), braking to a stop when the trigger asks the VLM (BRAKING), standing still until the verdict
// (AWAITING_VERDICT), waiting for the replanned trajectory after a traversable verdict (REPLANNING), and
// back to DRIVING. A "fly" verdict goes from AWAITING_VERDICT straight back to DRIVING: the planned flight
// is executed as it was.
//
//   BrakeAndWaitMachine machine(/*start_time_s=*/0.0);
//   SITENAV_RETURN_IF_ERROR(machine.Enter(v1::TRIGGER_STATE_BRAKING, 4.0));
//   std::vector<StateTime> times = machine.Durations(/*now_s=*/7.3);
//
// Times are episode times in seconds; a transition earlier than the previous one is taken as happening at
// the previous one (time never runs backwards). Not thread-safe: the session serialises its calls.
#ifndef SITENAV_SERVICES_MODE_DECISION_BRAKE_AND_WAIT_H_
#define SITENAV_SERVICES_MODE_DECISION_BRAKE_AND_WAIT_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "sitenav/v1/trigger.pb.h"

namespace sitenav::trigger {

// Time spent in one state.
struct StateTime {
  v1::TriggerState state = v1::TRIGGER_STATE_UNSPECIFIED;
  double duration_s = 0.0;
  uint32_t entries = 0;
};

class BrakeAndWaitMachine {
 public:
  // Starts in DRIVING at `start_time_s`.
  explicit BrakeAndWaitMachine(double start_time_s);

  v1::TriggerState state() const { return state_; }
  // Episode time of the last transition.
  double entered_at_s() const { return entered_at_s_; }

  // Whether `from` -> `to` is a transition of the machine.
  static bool Allowed(v1::TriggerState from, v1::TriggerState to);
  // Moves to `next` at `time_s`. FAILED_PRECONDITION naming both states for a transition the machine does
  // not have (the state is unchanged then).
  absl::Status Enter(v1::TriggerState next, double time_s);

  // The four states in cycle order with their total time up to `now_s` (the current state's open
  // interval included) and entry counts.
  std::vector<StateTime> Durations(double now_s) const;

 private:
  static int Slot(v1::TriggerState state);

  v1::TriggerState state_ = v1::TRIGGER_STATE_DRIVING;
  double entered_at_s_ = 0.0;
  std::array<double, 4> closed_s_{};  // finished intervals per state
  std::array<uint32_t, 4> entries_{};
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_BRAKE_AND_WAIT_H_
