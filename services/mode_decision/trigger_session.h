// Per-episode trigger sessions (seed 002 sections IV-B, IV-E and V; seed 000's control loop): the robot's
// locomotion mode, the brake-and-wait state machine, the OITT decision with the VLM's multi-frame
// consensus, the walking robot's VLM call gate, energy and time per mode, and the bounded registry of open
// sessions.
//
//   TriggerSessionRegistry sessions(/*max_sessions=*/64, &judge, RealClock());
//   SITENAV_ASSIGN_OR_RETURN(auto session, sessions.CreateOrGet("episode-17", config));
//   SITENAV_ASSIGN_OR_RETURN(v1::EvaluateTrajectoryResponse decision, session->EvaluateTrajectory(request));
//   if (decision.replan_required()) ... apply decision.map_update() to mapping, replan, evaluate again ...
//
// Policies (seed 002 table I ablation), for a session in LAND mode:
//   GEOMETRIC         never asks; a candidate with e_t = 1 is flown (every obstacle taken as rigid).
//   CONTINUOUS        asks at every evaluation (every planning step), braked while waiting.
//   EVENT_TRIGGERED   asks only when e_t = 1 (OITT).
// In AIR mode nothing is asked (OITT serves take-off decisions only). When the VLM is asked the robot
// brakes (OittConfig.braking_time_s), waits for the verdict (the VLM latency, measured on the Clock), and
//   - traversable (A = 0): stays on land, gets the map update (seed 002 eq. 4: free within d_clear of the
//     camera) and REPLANNING until the replanned trajectory is reported or evaluated;
//   - rigid (A = 1), or a VLM error, time-out or malformed answer: flies the candidate when it had an
//     event (the safe choice), else keeps the planned land trajectory; back to DRIVING.
// A candidate is evaluated in the mode last reported: report the take-off before evaluating the next one,
// or an event on land asks again.
//
// Time: episode seconds on the caller's clock, which is expected to include the braked time each decision
// returns (braked_time_s); the session's clock never runs backwards. Every interval is charged to the mode
// the robot was in; an interval over which the reported mode changed is a take-off or landing, flown on
// rotors, and charged as AIR. Braked time is charged at land power (the robot stands on the ground).
//
// Frames: O_seq is the newest OittConfig.frame_count frames the session holds, from ReportProgress and
// EvaluateTrajectory's recent_frames. Sessions are thread-safe; one decision at a time per session (a
// second one while a verdict is pending is FAILED_PRECONDITION), the session unlocked while the VLM works.
#ifndef SITENAV_SERVICES_MODE_DECISION_TRIGGER_SESSION_H_
#define SITENAV_SERVICES_MODE_DECISION_TRIGGER_SESSION_H_

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/mode_decision/brake_and_wait.h"
#include "services/mode_decision/energy_ledger.h"
#include "services/mode_decision/traversability_judge.h"
#include "services/mode_decision/vlm_query_gate.h"
#include "sitenav/v1/trigger.pb.h"

namespace sitenav::trigger {

// `config` with every default filled in (trigger.proto documents them; the energy model defaults to seed
// 002 table II when absent). INVALID_ARGUMENT naming the field for values outside their range.
absl::StatusOr<v1::TriggerConfig> EffectiveConfig(const v1::TriggerConfig& config);

// Whether `id` is a valid session id: 1-128 characters of [A-Za-z0-9._-].
bool IsTriggerSessionId(const std::string& id);

class TriggerSession {
 public:
  // `judge` and `clock` are not owned and must outlive the session. INVALID_ARGUMENT for a bad id or
  // config (EffectiveConfig).
  static absl::StatusOr<std::unique_ptr<TriggerSession>> Create(const std::string& id, const v1::TriggerConfig& config,
                                                                TraversabilityJudge* judge, Clock* clock);

  const std::string& id() const { return id_; }
  // The effective configuration.
  const v1::TriggerConfig& config() const { return config_; }

  // Mode, state, time per state, counters, energy account.
  v1::TriggerSession Snapshot() const;

  // OITT on one candidate (see the file comment). INVALID_ARGUMENT naming the field for an empty or
  // non-finite trajectory, a bad time, or missing frames or camera position when the VLM is to be asked;
  // FAILED_PRECONDITION while another decision awaits its verdict. VLM failures are not errors: they
  // come back as source VLM_FAILURE with the decision AIR. The VLM gets OittConfig.vlm_deadline_s, or
  // `caller_budget` when that is shorter (the caller's own deadline: an AIR answer in time beats none).
  absl::StatusOr<v1::EvaluateTrajectoryResponse> EvaluateTrajectory(
      const v1::EvaluateTrajectoryRequest& request, absl::Duration caller_budget = absl::InfiniteDuration());

  // The walking robot's gate (vlm_query_gate.h); a query counts as a VLM call. INVALID_ARGUMENT for a
  // distance that is negative or not finite.
  absl::StatusOr<v1::ShouldQueryVlmResponse> ShouldQueryVlm(const v1::ShouldQueryVlmRequest& request);

  // Accounting, mode, REPLANNING -> DRIVING, frames. A report whose step_index is not above the last
  // accepted one is ignored (and says so). INVALID_ARGUMENT naming the field for bad numbers or mode;
  // FAILED_PRECONDITION while a verdict is pending.
  absl::StatusOr<v1::ReportProgressResponse> ReportProgress(const v1::ReportProgressRequest& request);

 private:
  TriggerSession(std::string id, v1::TriggerConfig config, TraversabilityJudge* judge, Clock* clock);

  // What an evaluation needs from the VLM, prepared under the lock.
  struct PendingAsk;
  // Moves the session clock to `time_s` (never back), charging the interval to the current mode.
  void AdvanceLocked(double time_s);
  // Adds frames to O_seq, keeping the newest frame_count.
  void KeepFramesLocked(const google::protobuf::RepeatedPtrField<v1::Image>& frames);
  // Turns the judge's answer into the decision; runs under the lock.
  void FinishAskLocked(const PendingAsk& ask, const absl::StatusOr<v1::AssessTraversabilityResponse>& answer,
                       absl::Duration latency, v1::EvaluateTrajectoryResponse* out);
  v1::TriggerSession SnapshotLocked() const;

  const std::string id_;
  const v1::TriggerConfig config_;
  TraversabilityJudge* const judge_;
  Clock* const clock_;
  const absl::Time created_;

  mutable std::mutex mutex_;
  v1::LocomotionMode mode_;                 // guarded by mutex_
  double now_s_ = 0.0;                      // guarded by mutex_; episode time
  std::optional<uint32_t> last_step_;       // guarded by mutex_
  bool pending_ = false;                    // guarded by mutex_; a verdict is awaited
  BrakeAndWaitMachine machine_;             // guarded by mutex_
  EnergyLedger energy_;                     // guarded by mutex_
  VlmQueryGate gate_;                       // guarded by mutex_
  v1::TriggerCounters counters_;            // guarded by mutex_
  std::deque<v1::Image> frames_;            // guarded by mutex_; O_seq, oldest first
  uint64_t updates_issued_ = 0;             // guarded by mutex_
};

// The open sessions, at most `max_sessions` at once. Thread-safe.
class TriggerSessionRegistry {
 public:
  // `judge` and `clock` are handed to every session; not owned.
  TriggerSessionRegistry(size_t max_sessions, TraversabilityJudge* judge, Clock* clock)
      : max_sessions_(max_sessions), judge_(judge), clock_(clock) {}

  // Creates session `id`, or returns the existing one when its effective configuration equals
  // `config`'s (a retried create). INVALID_ARGUMENT for a bad id or config, ALREADY_EXISTS for the id
  // with another configuration, RESOURCE_EXHAUSTED when max_sessions are open.
  absl::StatusOr<std::shared_ptr<TriggerSession>> CreateOrGet(const std::string& id, const v1::TriggerConfig& config);
  // INVALID_ARGUMENT for an empty id, NOT_FOUND naming an unknown one.
  absl::StatusOr<std::shared_ptr<TriggerSession>> Get(const std::string& id) const;
  // The removed session, or null when there was none.
  std::shared_ptr<TriggerSession> Remove(const std::string& id);
  // Up to `limit` sessions (0 = all) with ids after `after_id` (empty = from the first), by id; `*more`
  // says whether sessions follow. Keyed on ids, so deleting sessions between pages skips none.
  std::vector<std::shared_ptr<TriggerSession>> Page(const std::string& after_id, size_t limit, bool* more) const;
  size_t size() const;

 private:
  const size_t max_sessions_;
  TraversabilityJudge* const judge_;
  Clock* const clock_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<TriggerSession>> sessions_;  // guarded by mutex_
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_TRIGGER_SESSION_H_
