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
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_RUNNER_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_RUNNER_H_

#include <atomic>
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

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_RUNNER_H_
