// The VLM proxy's own Prometheus series, beside the gRPC server series the runtime records
// (common/metrics.h). Labels are bounded: task (the six task names), backend (configured names, at most
// BackendRegistry::kMaxBackends), outcome, reason; never episode ids or call ids.
//
//   sitenav_vlm_call_seconds{task,backend}                 histogram: wall time of a task call
//   sitenav_vlm_calls_total{task,backend,outcome,reason}   outcome ok|repaired|fallback; reason the
//                                                          fallback reason (FallbackCauseName) or none
//   sitenav_vlm_tokens_total{task,backend,direction}       direction in (prompt) | out (completion)
//   sitenav_vlm_retries_total{backend}                     HTTP retries (429, 5xx, transport errors)
//   sitenav_vlm_parse_failures_total{task,reason}          rejected replies: parse_error, schema_invalid,
//                                                          invalid_choice, validation_failed
//   sitenav_vlm_breaker_state{backend}                     0 closed, 1 half-open, 2 open (after its last call)
//   sitenav_vlm_in_flight{backend}                         calls being answered
//   sitenav_vlm_cache_hits_total, sitenav_vlm_cache_misses_total, sitenav_vlm_cache_entries,
//   sitenav_vlm_cache_bytes                                the response cache
//   sitenav_vlm_replay_misses_total{backend}               requests a replay trace does not hold
//   sitenav_vlm_trace_write_errors_total                   trace file lines that could not be written
//
//   VlmMetrics metrics(registry);
//   metrics.AddBackend("openai");   // pre-creates the series of every task
//   metrics.RecordCall(v1::VLM_TASK_DECIDE_ACTIONS, "openai", info, call);
// Thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_VLM_METRICS_H_
#define SITENAV_SERVICES_VLM_PROXY_VLM_METRICS_H_

#include <string>

#include "services/vlm_proxy/openai_client.h"
#include "services/vlm_proxy/response_cache.h"
#include "services/vlm_proxy/tasks.h"
#include "sitenav/v1/types.pb.h"

namespace prometheus {
class Counter;
class Gauge;
class Histogram;
class Registry;
template <typename T>
class Family;
}  // namespace prometheus

namespace sitenav::vlm {

// "decide_actions", ...: the task label (and template id) of a task; "unspecified" for none.
std::string TaskLabel(v1::VlmTask task);

class VlmMetrics {
 public:
  explicit VlmMetrics(prometheus::Registry& registry);

  // Pre-creates the per-task series of `backend` at zero, so dashboards see them before traffic.
  void AddBackend(const std::string& backend);
  // One finished call: its record (`info`: latency, tokens, outcome, reason) and what the task layer
  // knows beyond it (`call`: retries, rejected replies, cache use).
  void RecordCall(v1::VlmTask task, const std::string& backend, const v1::VlmCallInfo& info, const TaskCall& call);
  void SetInFlight(const std::string& backend, uint32_t in_flight);
  void SetBreaker(const std::string& backend, BreakerState state);
  void SetCache(const ResponseCacheStats& stats);
  void RecordReplayMiss(const std::string& backend);
  void RecordTraceWriteErrors(uint64_t total);

 private:
  prometheus::Family<prometheus::Histogram>& call_seconds_;
  prometheus::Family<prometheus::Counter>& calls_;
  prometheus::Family<prometheus::Counter>& tokens_;
  prometheus::Family<prometheus::Counter>& retries_;
  prometheus::Family<prometheus::Counter>& parse_failures_;
  prometheus::Family<prometheus::Gauge>& breaker_;
  prometheus::Family<prometheus::Gauge>& in_flight_;
  prometheus::Counter& cache_hits_;
  prometheus::Counter& cache_misses_;
  prometheus::Gauge& cache_entries_;
  prometheus::Gauge& cache_bytes_;
  prometheus::Family<prometheus::Counter>& replay_misses_;
  prometheus::Counter& trace_write_errors_;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_VLM_METRICS_H_
