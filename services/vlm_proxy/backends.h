// The VLM proxy's backends by name: `openai` endpoints (an OpenAiClient and the typed tasks over it),
// the built-in `baseline`, and `replay` of a recorded trace file, each with its live counters.
//
//   BackendBuildContext build{&prompts, data_dir, BackendSource::kRequest};
//   SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<Backend> backend, BuildBackend(request.config(), build));
//   SITENAV_RETURN_IF_ERROR(registry.Put(backend, /*make_default=*/true));
//   SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<Backend> serving, registry.Resolve(options.backend()));
//
// BuildBackend validates every field of a sitenav.v1.VlmBackendConfig and answers INVALID_ARGUMENT
// naming it ("config.max_retries: 40 is outside [0, 10]"). API keys are read once, by the client, and
// appear nowhere: not in the config kept here, not in errors or logs.
//
// A call holds a shared_ptr to its backend, so PutVlmBackend can replace a backend while calls to the
// old one finish. Thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_BACKENDS_H_
#define SITENAV_SERVICES_VLM_PROXY_BACKENDS_H_

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/vlm_proxy/call_trace.h"
#include "services/vlm_proxy/openai_client.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/tasks.h"
#include "sitenav/v1/vlm.pb.h"

namespace sitenav::vlm {

// Defaults of VlmBackendConfig's optional fields (vlm.proto).
inline constexpr double kDefaultTemperature = 0.7;  // seed 000
inline constexpr uint32_t kDefaultMaxTokens = 1024;
inline constexpr uint32_t kDefaultMaxImageSidePx = 1280;
inline constexpr uint32_t kDefaultJpegQuality = 85;

class Backend;

// Where a configuration comes from: the operator's flags may name any file; a PutVlmBackend request
// only files inside the service's data folder.
enum class BackendSource { kFlags, kRequest };

struct BackendBuildContext {
  // Must outlive the backends.
  const PromptLibrary* prompts = nullptr;
  // --data_dir of the service; replay_trace_file of a request is relative to it.
  std::filesystem::path data_dir;
  BackendSource source = BackendSource::kRequest;
};

// Validates `config` (INVALID_ARGUMENT naming config.<field>) and builds the backend: the OpenAI client
// (reading the key), the tasks, or the loaded replay trace.
absl::StatusOr<std::shared_ptr<Backend>> BuildBackendFromConfig(const v1::VlmBackendConfig& config,
                                                               const BackendBuildContext& context);

class Backend {
 public:
  // The configuration with every optional field at its effective value; no key.
  const v1::VlmBackendConfig& config() const { return config_; }
  const std::string& name() const { return config_.name(); }
  v1::VlmBackendKind kind() const { return config_.kind(); }
  // OPENAI: the typed tasks over the endpoint; null for the other kinds.
  const VlmTasks* tasks() const { return tasks_.get(); }
  // REPLAY: the loaded trace; null for the other kinds.
  ReplayTrace* replay() const { return replay_.get(); }
  BreakerState breaker() const;

  // Calls being answered: CallStarted() and CallFinished() bracket every call, failed ones included.
  void CallStarted() { ++in_flight_; }
  void CallFinished() { --in_flight_; }
  uint32_t in_flight() const { return in_flight_.load(); }
  // Counts a call that produced an answer (fallbacks included), from its record.
  void CountCall(const v1::VlmCallInfo& info);
  // ListVlmBackends' view.
  v1::VlmBackend Status(bool is_default) const;

 private:
  friend absl::StatusOr<std::shared_ptr<Backend>> BuildBackendFromConfig(const v1::VlmBackendConfig&,
                                                                        const BackendBuildContext&);
  Backend() = default;

  v1::VlmBackendConfig config_;
  bool api_key_present_ = false;
  std::unique_ptr<OpenAiClient> client_;
  std::unique_ptr<VlmTasks> tasks_;
  std::unique_ptr<ReplayTrace> replay_;
  std::atomic<uint32_t> in_flight_{0};
  std::atomic<uint64_t> calls_total_{0};
  std::atomic<uint64_t> fallbacks_total_{0};
  mutable std::mutex mutex_;
  std::string last_error_;    // guarded by mutex_
  double last_latency_s_ = 0;  // guarded by mutex_
};

class BackendRegistry {
 public:
  // Most backends kept (the backend name is a metric label).
  static constexpr size_t kMaxBackends = 16;

  // Stores `backend` under its name, replacing one of the same name; the first one stored, or any with
  // `make_default`, becomes the default. RESOURCE_EXHAUSTED beyond kMaxBackends.
  absl::Status Put(std::shared_ptr<Backend> backend, bool make_default);
  // The backend called `name`, the default for "". INVALID_ARGUMENT naming options.backend and the
  // configured names otherwise.
  absl::StatusOr<std::shared_ptr<Backend>> Resolve(std::string_view name) const;
  // Every backend, the default first, then by name.
  std::vector<std::shared_ptr<Backend>> List() const;
  std::string default_name() const;

 private:
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<Backend>> backends_;  // guarded by mutex_
  std::string default_;                            // guarded by mutex_
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_BACKENDS_H_
