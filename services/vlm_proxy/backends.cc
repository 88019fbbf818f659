#include "services/vlm_proxy/backends.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "common/file.h"
#include "common/status.h"

namespace sitenav::vlm {
namespace {

absl::Status Bad(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("config.", field, ": ", what));
}

bool HasControlOrSpace(std::string_view text) {
  return std::any_of(text.begin(), text.end(), [](char c) { return absl::ascii_iscntrl(c) || c == ' '; });
}

absl::Status CheckRange(const std::string& field, double value, double low, double high, bool low_open = false) {
  const bool above_low = low_open ? value > low : value >= low;
  if (std::isfinite(value) && above_low && value <= high) return absl::OkStatus();
  return Bad(field, absl::StrCat(value, " is outside ", low_open ? "(" : "[", low, ", ", high, "]"));
}

// Every field of `config`, for its kind. Optional fields are range-checked whatever the kind.
absl::Status Validate(const v1::VlmBackendConfig& config) {
  const std::string& name = config.name();
  if (name.empty()) return Bad("name", "required");
  if (name.size() > 64 || !std::all_of(name.begin(), name.end(), [](char c) {
        return absl::ascii_isalnum(c) || c == '-' || c == '_' || c == '.';
      })) {
    return Bad("name", absl::StrCat("'", name.substr(0, 64), "' must be 1-64 letters, digits, '-', '_' or '.'"));
  }
  const v1::VlmBackendKind kind = config.kind();
  if (kind != v1::VLM_BACKEND_KIND_OPENAI && kind != v1::VLM_BACKEND_KIND_BASELINE &&
      kind != v1::VLM_BACKEND_KIND_REPLAY) {
    return Bad("kind", absl::StrCat(static_cast<int>(kind), " is not OPENAI, BASELINE or REPLAY"));
  }
  const bool openai = kind == v1::VLM_BACKEND_KIND_OPENAI;
  // Fields of another kind are refused rather than ignored: they are a mistake in the request.
  const std::pair<const char*, const std::string*> openai_only[] = {
      {"base_url", &config.base_url()},         {"model", &config.model()},
      {"api_key_env", &config.api_key_env()},   {"api_key_file", &config.api_key_file()},
      {"ca_bundle_file", &config.ca_bundle_file()}};
  if (!openai) {
    for (const auto& [field, value] : openai_only) {
      if (!value->empty()) return Bad(field, "only for VLM_BACKEND_KIND_OPENAI");
    }
    if (config.insecure_skip_tls_verify()) return Bad("insecure_skip_tls_verify", "only for VLM_BACKEND_KIND_OPENAI");
  }
  if (kind == v1::VLM_BACKEND_KIND_REPLAY) {
    if (config.replay_trace_file().empty()) return Bad("replay_trace_file", "required for VLM_BACKEND_KIND_REPLAY");
  } else if (!config.replay_trace_file().empty()) {
    return Bad("replay_trace_file", "only for VLM_BACKEND_KIND_REPLAY");
  }
  if (openai) {
    const std::string& url = config.base_url();
    if (url.empty()) return Bad("base_url", "required for VLM_BACKEND_KIND_OPENAI");
    if ((!absl::StartsWith(url, "http://") && !absl::StartsWith(url, "https://")) || url.size() > 2048 ||
        HasControlOrSpace(url)) {
      return Bad("base_url", absl::StrCat("'", url.substr(0, 100), "' is not an http:// or https:// URL"));
    }
    if (config.model().empty()) return Bad("model", "required for VLM_BACKEND_KIND_OPENAI");
    if (config.model().size() > 256 || HasControlOrSpace(config.model())) {
      return Bad("model", "at most 256 characters, no spaces or control characters");
    }
    if (!config.api_key_env().empty() && !config.api_key_file().empty()) {
      return Bad("api_key_env", "set at most one of api_key_env and api_key_file");
    }
    const std::string& env = config.api_key_env();
    if (!env.empty() && (env.size() > 128 || absl::ascii_isdigit(env[0]) ||
                         !std::all_of(env.begin(), env.end(), [](char c) { return absl::ascii_isalnum(c) || c == '_'; }))) {
      return Bad("api_key_env", absl::StrCat("'", env.substr(0, 128), "' is not an environment variable name"));
    }
  }
  if (config.has_temperature()) SITENAV_RETURN_IF_ERROR(CheckRange("temperature", config.temperature(), 0, 2));
  if (config.has_max_tokens()) SITENAV_RETURN_IF_ERROR(CheckRange("max_tokens", config.max_tokens(), 1, 32768));
  if (config.has_connect_timeout_s()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("connect_timeout_s", config.connect_timeout_s(), 0, 300, true));
  }
  if (config.has_request_timeout_s()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("request_timeout_s", config.request_timeout_s(), 0, 3600, true));
  }
  if (config.has_max_retries()) SITENAV_RETURN_IF_ERROR(CheckRange("max_retries", config.max_retries(), 0, 10));
  if (config.has_initial_backoff_s()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("initial_backoff_s", config.initial_backoff_s(), 0, 60, true));
  }
  if (config.has_max_backoff_s()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("max_backoff_s", config.max_backoff_s(), 0, 600, true));
    const double initial = config.has_initial_backoff_s() ? config.initial_backoff_s() : 0.5;
    if (config.max_backoff_s() < initial) {
      return Bad("max_backoff_s", absl::StrCat(config.max_backoff_s(), " is below initial_backoff_s ", initial));
    }
  }
  if (config.has_max_concurrency()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("max_concurrency", config.max_concurrency(), 1, 1024));
  }
  if (config.has_breaker_failure_threshold()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("breaker_failure_threshold", config.breaker_failure_threshold(), 1, 1000));
  }
  if (config.has_breaker_open_s()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("breaker_open_s", config.breaker_open_s(), 0, 3600, true));
  }
  if (config.has_max_image_side_px()) {
    SITENAV_RETURN_IF_ERROR(CheckRange("max_image_side_px", config.max_image_side_px(), 64, 8192));
  }
  if (config.has_jpeg_quality()) SITENAV_RETURN_IF_ERROR(CheckRange("jpeg_quality", config.jpeg_quality(), 1, 100));
  return absl::OkStatus();
}

// `config` with every optional field at its effective value (vlm.proto's defaults).
v1::VlmBackendConfig WithDefaults(v1::VlmBackendConfig config) {
  if (!config.has_temperature()) config.set_temperature(kDefaultTemperature);
  if (!config.has_max_tokens()) config.set_max_tokens(kDefaultMaxTokens);
  if (!config.has_max_image_side_px()) config.set_max_image_side_px(kDefaultMaxImageSidePx);
  if (!config.has_jpeg_quality()) config.set_jpeg_quality(kDefaultJpegQuality);
  if (config.kind() != v1::VLM_BACKEND_KIND_OPENAI) return config;
  if (!config.has_connect_timeout_s()) config.set_connect_timeout_s(5);
  if (!config.has_request_timeout_s()) config.set_request_timeout_s(60);
  if (!config.has_max_retries()) config.set_max_retries(3);
  if (!config.has_initial_backoff_s()) config.set_initial_backoff_s(0.5);
  if (!config.has_max_backoff_s()) config.set_max_backoff_s(10);
  if (!config.has_max_concurrency()) config.set_max_concurrency(16);
  if (!config.has_breaker_failure_threshold()) config.set_breaker_failure_threshold(5);
  if (!config.has_breaker_open_s()) config.set_breaker_open_s(30);
  return config;
}

// Errors of the client's own checks, named as config fields (the client's messages never quote a key).
absl::Status AsConfigError(const absl::Status& status, const v1::VlmBackendConfig& config) {
  const std::string message(status.message());
  const char* field = absl::StrContains(message, "api_key_file")     ? "api_key_file"
                      : absl::StrContains(message, "api_key_env")    ? "api_key_env"
                      : absl::StrContains(message, "ca_bundle_file") ? "ca_bundle_file"
                      : absl::StrContains(message, "API key")        ? (config.api_key_file().empty() ? "api_key_env"
                                                                                                      : "api_key_file")
                                                                     : "base_url";
  return Bad(field, std::string(absl::StripPrefix(message, absl::StrCat(field, ": "))));
}

}  // namespace

absl::StatusOr<std::shared_ptr<Backend>> BuildBackendFromConfig(const v1::VlmBackendConfig& given,
                                                               const BackendBuildContext& context) {
  SITENAV_RETURN_IF_ERROR(Validate(given));
  std::shared_ptr<Backend> backend(new Backend());
  backend->config_ = WithDefaults(given);
  const v1::VlmBackendConfig& config = backend->config_;
  if (config.kind() == v1::VLM_BACKEND_KIND_REPLAY) {
    std::filesystem::path path = config.replay_trace_file();
    if (context.source == BackendSource::kRequest) {
      SITENAV_ASSIGN_OR_RETURN(path, PathInsideFolder(context.data_dir, config.replay_trace_file(),
                                                      "config.replay_trace_file"));
    }
    absl::StatusOr<std::unique_ptr<ReplayTrace>> replay = ReplayTrace::Load(path);
    if (!replay.ok()) return Bad("replay_trace_file", std::string(replay.status().message()));
    backend->replay_ = *std::move(replay);
  }
  if (config.kind() != v1::VLM_BACKEND_KIND_OPENAI) return backend;

  OpenAiClientOptions client;
  client.base_url = config.base_url();
  client.model = config.model();
  client.api_key_env = config.api_key_env();
  // The operator's default variable may be unset (local servers need no key); a request naming one
  // means a key is expected.
  if (context.source == BackendSource::kFlags && !client.api_key_env.empty() &&
      std::getenv(client.api_key_env.c_str()) == nullptr) {
    client.api_key_env.clear();
    backend->config_.clear_api_key_env();
  }
  client.api_key_file = config.api_key_file();
  client.temperature = config.temperature();
  client.max_tokens = config.max_tokens();
  client.connect_timeout = absl::Seconds(config.connect_timeout_s());
  client.attempt_timeout = absl::Seconds(config.request_timeout_s());
  // A caller's deadline normally ends a call first; this bounds calls without one.
  client.call_timeout = std::max(absl::Seconds(120), 2 * client.attempt_timeout);
  client.max_attempts = config.max_retries() + 1;
  client.initial_backoff = absl::Seconds(config.initial_backoff_s());
  client.max_backoff = absl::Seconds(config.max_backoff_s());
  client.max_concurrency = config.max_concurrency();
  client.breaker_failure_threshold = config.breaker_failure_threshold();
  client.breaker_open_time = absl::Seconds(config.breaker_open_s());
  client.ca_bundle_file = config.ca_bundle_file();
  client.insecure_skip_tls_verify = config.insecure_skip_tls_verify();
  absl::StatusOr<std::unique_ptr<OpenAiClient>> created = OpenAiClient::Create(client);
  if (!created.ok()) return AsConfigError(created.status(), config);
  backend->client_ = *std::move(created);
  backend->api_key_present_ = !client.api_key_env.empty() || !client.api_key_file.empty();
  SITENAV_ASSIGN_OR_RETURN(VlmTasks tasks, VlmTasks::Create(backend->client_.get(), context.prompts));
  backend->tasks_ = std::make_unique<VlmTasks>(std::move(tasks));
  return backend;
}

BreakerState Backend::breaker() const {
  return client_ != nullptr ? client_->status().breaker : BreakerState::kClosed;
}

void Backend::CountCall(const v1::VlmCallInfo& info) {
  ++calls_total_;
  std::lock_guard<std::mutex> lock(mutex_);
  if (info.outcome() == v1::VLM_OUTCOME_FALLBACK) {
    ++fallbacks_total_;
    last_error_ = info.detail().substr(0, 1000);
  } else {
    last_latency_s_ = info.latency_s();
  }
}

v1::VlmBackend Backend::Status(bool is_default) const {
  v1::VlmBackend out;
  *out.mutable_config() = config_;
  out.set_is_default(is_default);
  out.set_api_key_present(api_key_present_);
  switch (breaker()) {
    case BreakerState::kClosed: out.set_breaker(v1::BREAKER_STATE_CLOSED); break;
    case BreakerState::kOpen: out.set_breaker(v1::BREAKER_STATE_OPEN); break;
    case BreakerState::kHalfOpen: out.set_breaker(v1::BREAKER_STATE_HALF_OPEN); break;
  }
  out.set_in_flight(in_flight_.load());
  out.set_calls_total(calls_total_.load());
  out.set_fallbacks_total(fallbacks_total_.load());
  std::lock_guard<std::mutex> lock(mutex_);
  out.set_last_error(last_error_);
  out.set_last_latency_s(last_latency_s_);
  return out;
}

absl::Status BackendRegistry::Put(std::shared_ptr<Backend> backend, bool make_default) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto same = std::find_if(backends_.begin(), backends_.end(),
                           [&](const std::shared_ptr<Backend>& b) { return b->name() == backend->name(); });
  if (same == backends_.end() && backends_.size() >= kMaxBackends) {
    return absl::ResourceExhaustedError(
        absl::StrCat("config.name: ", kMaxBackends, " backends are configured already; replace one by its name"));
  }
  if (make_default || default_.empty()) default_ = backend->name();
  if (same != backends_.end()) {
    *same = std::move(backend);
  } else {
    backends_.push_back(std::move(backend));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<Backend>> BackendRegistry::Resolve(std::string_view name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string wanted = name.empty() ? default_ : std::string(name);
  std::vector<std::string> names;
  for (const std::shared_ptr<Backend>& backend : backends_) {
    if (backend->name() == wanted) return backend;
    names.push_back(backend->name());
  }
  return absl::InvalidArgumentError(absl::StrCat("options.backend: no backend '", wanted.substr(0, 64),
                                                 "' (configured: ", absl::StrJoin(names, ", "), ")"));
}

std::vector<std::shared_ptr<Backend>> BackendRegistry::List() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::shared_ptr<Backend>> out = backends_;
  std::sort(out.begin(), out.end(), [this](const std::shared_ptr<Backend>& a, const std::shared_ptr<Backend>& b) {
    if ((a->name() == default_) != (b->name() == default_)) return a->name() == default_;
    return a->name() < b->name();
  });
  return out;
}

std::string BackendRegistry::default_name() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return default_;
}

}  // namespace sitenav::vlm
