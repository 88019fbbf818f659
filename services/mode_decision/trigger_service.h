// sitenav.v1.TriggerService: the gRPC layer of the trigger and mode decision. It looks sessions up, calls
// the library (trigger_session.h: OITT, consensus, brake-and-wait, call gate, energy) and records metrics;
// no algorithm lives here.
//
//   auto vlm = NewChannel(PeerAddress("vlm"));   // --vlm_addr; every call carries OittConfig.vlm_deadline_s
//   TriggerServiceImpl service(TriggerServiceOptions::FromFlags(),
//                              std::make_unique<VlmTraversabilityJudge>(*vlm), &runtime.metrics());
//   runtime.AddService(&service);
//
// Sessions live in memory, at most --max_trigger_sessions at once (RESOURCE_EXHAUSTED beyond). An unreachable VLM
// proxy is not an error of this service: the decision is AIR with source VLM_FAILURE. Metrics:
//   sitenav_trigger_sessions                              open sessions
//   sitenav_trigger_decisions_total{source}               trajectory decisions by ModeDecisionSource
//   sitenav_trigger_verdicts_total{verdict}               VLM verdicts: land, air, fallback
//   sitenav_trigger_vlm_wait_seconds                      time braked waiting for a verdict (histogram)
//   sitenav_trigger_vlm_queries_total{cause}              walking-robot steps that ask the VLM, by cause
// Thread-safe.
#ifndef SITENAV_SERVICES_MODE_DECISION_TRIGGER_SERVICE_H_
#define SITENAV_SERVICES_MODE_DECISION_TRIGGER_SERVICE_H_

#include <memory>

#include "services/mode_decision/traversability_judge.h"
#include "sitenav/v1/trigger.grpc.pb.h"

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav::trigger {

class TriggerSessionRegistry;
struct TriggerMetrics;

struct TriggerServiceOptions {
  // Sessions open at once; more are refused with RESOURCE_EXHAUSTED.
  int max_sessions = 64;

  // --max_trigger_sessions.
  static TriggerServiceOptions FromFlags();
};

class TriggerServiceImpl final : public v1::TriggerService::Service {
 public:
  // `judge` asks the VLM proxy; `metrics` (may be null) receives the sitenav_trigger_* series; `clock`
  // (not owned) measures VLM latency and stamps creation times.
  TriggerServiceImpl(TriggerServiceOptions options, std::unique_ptr<TraversabilityJudge> judge,
                     prometheus::Registry* metrics, Clock* clock = RealClock());
  ~TriggerServiceImpl() override;

  grpc::Status CreateTriggerSession(grpc::ServerContext*, const v1::CreateTriggerSessionRequest*,
                                    v1::CreateTriggerSessionResponse*) override;
  grpc::Status DeleteTriggerSession(grpc::ServerContext*, const v1::DeleteTriggerSessionRequest*,
                                    v1::DeleteTriggerSessionResponse*) override;
  grpc::Status GetTriggerSession(grpc::ServerContext*, const v1::GetTriggerSessionRequest*,
                                 v1::GetTriggerSessionResponse*) override;
  grpc::Status ListTriggerSessions(grpc::ServerContext*, const v1::ListTriggerSessionsRequest*,
                                   v1::ListTriggerSessionsResponse*) override;
  grpc::Status EvaluateTrajectory(grpc::ServerContext*, const v1::EvaluateTrajectoryRequest*,
                                  v1::EvaluateTrajectoryResponse*) override;
  grpc::Status ShouldQueryVlm(grpc::ServerContext*, const v1::ShouldQueryVlmRequest*,
                              v1::ShouldQueryVlmResponse*) override;
  grpc::Status ReportProgress(grpc::ServerContext*, const v1::ReportProgressRequest*,
                              v1::ReportProgressResponse*) override;

 private:
  const TriggerServiceOptions options_;
  const std::unique_ptr<TraversabilityJudge> judge_;
  std::unique_ptr<TriggerSessionRegistry> sessions_;
  std::unique_ptr<TriggerMetrics> metrics_;
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_TRIGGER_SERVICE_H_
