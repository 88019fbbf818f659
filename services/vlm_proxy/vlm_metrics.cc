#include "services/vlm_proxy/vlm_metrics.h"

#include "absl/strings/ascii.h"
#include "absl/strings/strip.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace sitenav::vlm {
namespace {

constexpr v1::VlmTask kTasks[] = {v1::VLM_TASK_SELECT_ROUTE,           v1::VLM_TASK_WRITE_ROUTE_TEXT,
                                  v1::VLM_TASK_DECIDE_ACTIONS,         v1::VLM_TASK_ASSESS_TRAVERSABILITY,
                                  v1::VLM_TASK_SCORE_RELEVANCE,        v1::VLM_TASK_DETECT_TARGET};

// From the baseline's microseconds to a cloud model's tens of seconds (the papers: about 3 s).
const prometheus::Histogram::BucketBoundaries& CallBuckets() {
  static const prometheus::Histogram::BucketBoundaries kBuckets = {0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25,
                                                                   0.5,   1,     2.5,  5,     10,   30,  60, 120};
  return kBuckets;
}

// A proto enum value as a label: VLM_OUTCOME_FALLBACK -> "fallback" (the prefix dropped, lower case).
std::string EnumLabel(const std::string& name, std::string_view prefix) {
  return absl::AsciiStrToLower(absl::StripPrefix(name, std::string(prefix)));
}

std::string OutcomeLabel(v1::VlmOutcome outcome) { return EnumLabel(v1::VlmOutcome_Name(outcome), "VLM_OUTCOME_"); }

// "none" when the call was no fallback; else parse_error, timeout ... (tasks.h FallbackCauseName).
std::string ReasonLabel(v1::FallbackReason reason) {
  return reason == v1::FALLBACK_REASON_UNSPECIFIED ? "none"
                                                   : EnumLabel(v1::FallbackReason_Name(reason), "FALLBACK_REASON_");
}

}  // namespace

std::string TaskLabel(v1::VlmTask task) { return EnumLabel(v1::VlmTask_Name(task), "VLM_TASK_"); }

VlmMetrics::VlmMetrics(prometheus::Registry& registry)
    : call_seconds_(prometheus::BuildHistogram()
                        .Name("sitenav_vlm_call_seconds")
                        .Help("Wall time of a VLM task call (retries and the repair re-ask included), by task and backend")
                        .Register(registry)),
      calls_(prometheus::BuildCounter()
                 .Name("sitenav_vlm_calls_total")
                 .Help("VLM task calls by outcome (ok, repaired, fallback) and fallback reason (none when not a fallback)")
                 .Register(registry)),
      tokens_(prometheus::BuildCounter()
                  .Name("sitenav_vlm_tokens_total")
                  .Help("Tokens the backends reported, direction in (prompt) or out (completion)")
                  .Register(registry)),
      retries_(prometheus::BuildCounter()
                   .Name("sitenav_vlm_retries_total")
                   .Help("HTTP retries of VLM calls (429, 5xx, transport errors)")
                   .Register(registry)),
      parse_failures_(prometheus::BuildCounter()
                          .Name("sitenav_vlm_parse_failures_total")
                          .Help("Model replies rejected, by reason (parse_error, schema_invalid, invalid_choice, "
                                "validation_failed)")
                          .Register(registry)),
      breaker_(prometheus::BuildGauge()
                   .Name("sitenav_vlm_breaker_state")
                   .Help("Circuit breaker of a backend after its last call: 0 closed, 1 half-open, 2 open")
                   .Register(registry)),
      in_flight_(prometheus::BuildGauge()
                     .Name("sitenav_vlm_in_flight")
                     .Help("VLM task calls being answered, by backend")
                     .Register(registry)),
      cache_hits_(prometheus::BuildCounter()
                      .Name("sitenav_vlm_cache_hits_total")
                      .Help("VLM task calls answered from the response cache")
                      .Register(registry)
                      .Add({})),
      cache_misses_(prometheus::BuildCounter()
                        .Name("sitenav_vlm_cache_misses_total")
                        .Help("VLM task calls that looked in the response cache and asked the model")
                        .Register(registry)
                        .Add({})),
      cache_entries_(prometheus::BuildGauge()
                         .Name("sitenav_vlm_cache_entries")
                         .Help("Answers held by the response cache")
                         .Register(registry)
                         .Add({})),
      cache_bytes_(prometheus::BuildGauge()
                       .Name("sitenav_vlm_cache_bytes")
                       .Help("Bytes held by the response cache")
                       .Register(registry)
                       .Add({})),
      replay_misses_(prometheus::BuildCounter()
                         .Name("sitenav_vlm_replay_misses_total")
                         .Help("Requests the replay backend's trace holds no recorded call for")
                         .Register(registry)),
      trace_write_errors_(prometheus::BuildCounter()
                              .Name("sitenav_vlm_trace_write_errors_total")
                              .Help("Call trace lines that could not be written to the trace file")
                              .Register(registry)
                              .Add({})) {}

void VlmMetrics::AddBackend(const std::string& backend) {
  for (v1::VlmTask task : kTasks) {
    const std::string t = TaskLabel(task);
    call_seconds_.Add({{"task", t}, {"backend", backend}}, CallBuckets());
    calls_.Add({{"task", t}, {"backend", backend}, {"outcome", "ok"}, {"reason", "none"}});
    tokens_.Add({{"task", t}, {"backend", backend}, {"direction", "in"}});
    tokens_.Add({{"task", t}, {"backend", backend}, {"direction", "out"}});
    parse_failures_.Add({{"task", t}, {"reason", "parse_error"}});
  }
  retries_.Add({{"backend", backend}});
  breaker_.Add({{"backend", backend}});
  in_flight_.Add({{"backend", backend}});
  replay_misses_.Add({{"backend", backend}});
}

void VlmMetrics::RecordCall(v1::VlmTask task, const std::string& backend, const v1::VlmCallInfo& info,
                            const TaskCall& call) {
  const std::string t = TaskLabel(task);
  call_seconds_.Add({{"task", t}, {"backend", backend}}, CallBuckets()).Observe(info.latency_s());
  calls_
      .Add({{"task", t},
            {"backend", backend},
            {"outcome", OutcomeLabel(info.outcome())},
            {"reason", ReasonLabel(info.fallback_reason())}})
      .Increment();
  if (info.tokens().prompt_tokens() > 0) {
    tokens_.Add({{"task", t}, {"backend", backend}, {"direction", "in"}}).Increment(info.tokens().prompt_tokens());
  }
  if (info.tokens().completion_tokens() > 0) {
    tokens_.Add({{"task", t}, {"backend", backend}, {"direction", "out"}}).Increment(info.tokens().completion_tokens());
  }
  if (call.retries > 0) retries_.Add({{"backend", backend}}).Increment(call.retries);
  for (FallbackCause cause : call.rejections) {
    parse_failures_.Add({{"task", t}, {"reason", std::string(FallbackCauseName(cause))}}).Increment();
  }
  if (call.cache == CacheUse::kHit) cache_hits_.Increment();
  if (call.cache == CacheUse::kMiss) cache_misses_.Increment();
}

void VlmMetrics::SetInFlight(const std::string& backend, uint32_t in_flight) {
  in_flight_.Add({{"backend", backend}}).Set(in_flight);
}

void VlmMetrics::SetBreaker(const std::string& backend, BreakerState state) {
  const double value = state == BreakerState::kClosed ? 0 : state == BreakerState::kHalfOpen ? 1 : 2;
  breaker_.Add({{"backend", backend}}).Set(value);
}

void VlmMetrics::SetCache(const ResponseCacheStats& stats) {
  cache_entries_.Set(static_cast<double>(stats.entries));
  cache_bytes_.Set(static_cast<double>(stats.bytes));
}

void VlmMetrics::RecordReplayMiss(const std::string& backend) { replay_misses_.Add({{"backend", backend}}).Increment(); }

void VlmMetrics::RecordTraceWriteErrors(uint64_t total) {
  const double delta = static_cast<double>(total) - trace_write_errors_.Value();
  if (delta > 0) trace_write_errors_.Increment(delta);
}

}  // namespace sitenav::vlm
