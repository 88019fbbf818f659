// Runs one navigation episode against the services (ARCHITECTURE.md "One navigation episode"):
//
//   Downstream services = Downstream::Connect(options);
//   EpisodeRunner runner(services, "ep-1", spec, agent, run_options, [](const v1::EpisodeEvent& e) {...});
//   v1::EpisodeResult result = runner.Run();   // never throws; outages come back as result.error
//
// Places come from the BIM service (codes -> space centres snapped to the navmesh), instructions from the
// planner, the world and the robot from a simulator session named after the episode; the agent acts
// (its Policy, policy.h) until STOP, the step budget or the wall-time limit; metrics are computed from the simulator's geodesic
// distances as habitat-lab does. The session is closed at the end whatever happened. Every call has a
// deadline; a failing call ends the episode with EpisodeError naming the service and the status.
// With RunOptions.record_dataset and a recording folder, the frame each action was taken from (the first
// RGB and depth camera, rendered before the action) and the action are written there as the episode runs,
// in seed 004's layout (dataset_export.h). Land-air episodes get the trigger's energy account and braked
// time in their metrics beside the simulator's.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_RUNNER_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_RUNNER_H_

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "services/orchestrator/episode_context.h"

namespace sitenav::orchestrator {

class EpisodeRunner {
 public:
  using EventSink = EpisodeContext::EventSink;

  // `cancelled` (may be null) is polled between steps; `sink` receives events without sequence numbers
  // (the caller numbers them).
  EpisodeRunner(Downstream services, std::string episode_id, v1::EpisodeSpec spec, v1::AgentSpec agent,
                v1::RunOptions options, EventSink sink, const std::atomic<bool>* cancelled = nullptr);
  ~EpisodeRunner();
  EpisodeRunner(const EpisodeRunner&) = delete;
  EpisodeRunner& operator=(const EpisodeRunner&) = delete;

  // Where Run() writes the recording of a record_dataset episode (created when the first frame comes);
  // without it nothing is recorded. Call before Run().
  void SetRecordingFolder(std::filesystem::path folder);
  // Frames (= actions) recorded by Run(); 0 when nothing was recorded.
  uint64_t recorded_frames() const;

  // Runs the episode to its end. CANCELLED episodes come back with error.reason unset and
  // result.metrics partial; the caller sets the state from `outcome()`.
  v1::EpisodeResult Run();

  // The state the episode ended in (COMPLETED, FAILED or CANCELLED), valid after Run().
  v1::EpisodeState outcome() const { return outcome_; }

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
  v1::EpisodeState outcome_ = v1::EPISODE_STATE_UNSPECIFIED;
};

// Land-air: the trigger session's energy account, the time it held the robot braked or waiting
// (BRAKING, AWAITING_VERDICT and REPLANNING) and its time per state, into `metrics`.
void AddTriggerAccount(const v1::TriggerSession& session, v1::EpisodeMetrics* metrics);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_RUNNER_H_
