// sitenav.v1.VlmService: the gRPC layer of the VLM proxy. It validates requests, converts protos and
// images (any encoding in, JPEG within the backend's size limit to the model), calls the typed tasks
// (tasks.h) on the backend the call names, and records every call (metrics, the ring of recent calls,
// the JSONL trace file); no prompt or parsing logic lives here.
//
//   VlmServiceImpl service(VlmServiceOptions::FromFlags(), &runtime.metrics());
//   runtime.AddService(&service);
//   runtime.Run([&] { return service.Open(); });   // loads the prompts and the trace, builds the backends
//
// Backends (backends.h), chosen per call by VlmCallOptions.backend (empty = the default):
//   "baseline"  always there: deterministic answers from the structured context (baseline.h).
//   "openai"    with --vlm_base_url: the endpoint (--vlm_model, --vlm_api_key_env, ...).
//   "replay"    with --vlm_replay_trace: the recorded answer of the same task and request content
//               (call_trace.h: DigestRequest), or NOT_FOUND naming the request's hash when the trace
//               has none (a replayed run that diverges from its recording stops; it is not answered).
//   The default is replay when configured, else openai, else baseline; PutVlmBackend adds or replaces
//   backends at run time and may change the default.
// The response cache answers openai calls whose content it has seen, when VlmCallOptions.cache says
// CACHE_POLICY_USE, or it is unspecified and the call's temperature is 0.
// Thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_
#define SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/vlm_proxy/backends.h"
#include "services/vlm_proxy/call_trace.h"
#include "services/vlm_proxy/response_cache.h"
#include "services/vlm_proxy/tasks.h"
#include "services/vlm_proxy/vlm_metrics.h"
#include "sitenav/v1/vlm.grpc.pb.h"

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav::vlm {

struct VlmServiceOptions {
  std::filesystem::path prompt_dir;
  // Empty: no "openai" backend.
  std::string base_url;
  std::string model;
  // Environment variable holding the API key (never logged); empty or unset = no key.
  std::string api_key_env;
  double temperature = kDefaultTemperature;  // seed 000
  uint32_t max_tokens = kDefaultMaxTokens;
  // Trace file the "replay" backend answers from; empty = no replay backend.
  std::filesystem::path replay_trace;
  // JSONL call trace appended to; empty = none (the ring of recent calls is always kept).
  std::filesystem::path trace_path;
  // Calls kept in memory for ListVlmCalls / GetVlmCall.
  size_t recent_calls = 500;
  // Response cache bounds; either 0 disables it.
  size_t cache_max_entries = 1024;
  size_t cache_max_bytes = size_t{64} << 20;
  // The service's data folder: PutVlmBackend's replay_trace_file is relative to it.
  std::filesystem::path data_dir;

  // --prompt_dir, --vlm_base_url, --vlm_model, --vlm_api_key_env, --vlm_temperature, --vlm_max_tokens,
  // --vlm_replay_trace, --vlm_trace_path, --vlm_recent_calls, --vlm_cache_max_entries, --vlm_cache_max_mb,
  // --data_dir.
  static VlmServiceOptions FromFlags();
};

class VlmServiceImpl final : public v1::VlmService::Service {
 public:
  // `metrics`, when not null, receives the sitenav_vlm_* series (vlm_metrics.h); it must outlive this.
  explicit VlmServiceImpl(VlmServiceOptions options, prometheus::Registry* metrics = nullptr);
  ~VlmServiceImpl() override;

  // Loads the prompt templates and the replay trace, opens the trace file and builds the backends (the
  // warm-up): errors name the template file, trace file or option that is wrong.
  absl::Status Open();

  grpc::Status SelectRoute(grpc::ServerContext*, const v1::SelectRouteRequest*, v1::SelectRouteResponse*) override;
  grpc::Status WriteRouteText(grpc::ServerContext*, const v1::WriteRouteTextRequest*,
                              v1::WriteRouteTextResponse*) override;
  grpc::Status DecideActions(grpc::ServerContext*, const v1::DecideActionsRequest*, v1::DecideActionsResponse*) override;
  grpc::Status AssessTraversability(grpc::ServerContext*, const v1::AssessTraversabilityRequest*,
                                    v1::AssessTraversabilityResponse*) override;
  grpc::Status ScoreRelevance(grpc::ServerContext*, const v1::ScoreRelevanceRequest*,
                              v1::ScoreRelevanceResponse*) override;
  grpc::Status DetectTarget(grpc::ServerContext*, const v1::DetectTargetRequest*, v1::DetectTargetResponse*) override;
  grpc::Status ListVlmCalls(grpc::ServerContext*, const v1::ListVlmCallsRequest*, v1::ListVlmCallsResponse*) override;
  grpc::Status GetVlmCall(grpc::ServerContext*, const v1::GetVlmCallRequest*, v1::GetVlmCallResponse*) override;
  grpc::Status ListPromptTemplates(grpc::ServerContext*, const v1::ListPromptTemplatesRequest*,
                                   v1::ListPromptTemplatesResponse*) override;
  grpc::Status ListVlmBackends(grpc::ServerContext*, const v1::ListVlmBackendsRequest*,
                               v1::ListVlmBackendsResponse*) override;
  grpc::Status PutVlmBackend(grpc::ServerContext*, const v1::PutVlmBackendRequest*, v1::PutVlmBackendResponse*) override;

 private:
  // The backend-specific part of a task RPC: converts the request, answers it (baseline or model) into
  // the response and returns the call's record. Replay never reaches it.
  // `options` may be completed (the hashes of images passed on unchanged, from `digest`).
  using Answer = std::function<absl::StatusOr<TaskCall>(const Backend&, TaskCallOptions& options,
                                                        const RequestDigest& digest)>;

  // The shared path of every task RPC: backend, options, replay or `answer`, call record, metrics, trace.
  template <typename Request, typename Response>
  grpc::Status Serve(v1::VlmTask task, const grpc::ServerContext* context, const Request& request, Response* response,
                     const Answer& answer);
  absl::StatusOr<TaskCallOptions> CallOptions(const v1::VlmCallOptions& options, const grpc::ServerContext* context,
                                              const Backend& backend);
  absl::Status AddBackend(std::shared_ptr<Backend> backend, bool make_default);
  std::string NewCallId();

  const VlmServiceOptions options_;
  std::unique_ptr<PromptLibrary> prompts_;
  BackendRegistry backends_;
  ResponseCache cache_;
  std::unique_ptr<CallLog> call_log_;
  std::unique_ptr<VlmMetrics> metrics_;
  std::atomic<bool> ready_{false};
  const uint32_t call_id_prefix_;
  std::atomic<uint64_t> call_counter_{0};
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_
