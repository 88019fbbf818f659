#include "services/vlm_proxy/openai_client.h"

#include <curl/curl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <random>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/strip.h"
#include "common/file.h"
#include "common/log.h"
#include "common/status.h"
#include "nlohmann/json.hpp"

namespace sitenav::vlm {
namespace {

using nlohmann::json;

// Replies larger than this are not a chat completion; refusing them bounds memory per call.
constexpr size_t kMaxResponseBytes = 16 << 20;
constexpr size_t kMaxServerMessageChars = 300;

std::string DumpJson(const json& value) { return value.dump(-1, ' ', false, json::error_handler_t::replace); }

double Seconds(absl::Duration d) { return absl::ToDoubleSeconds(d); }

// ---------------------------------------------------------------------------------------------------
// Request body
// ---------------------------------------------------------------------------------------------------

absl::Status CheckImages(const std::vector<ChatMessage>& messages, size_t max_bytes) {
  size_t index = 0;
  for (const ChatMessage& message : messages) {
    for (const ChatPart& part : message.parts) {
      if (!part.is_image) continue;
      if (part.data.size() > max_bytes) {
        return absl::InvalidArgumentError(absl::StrCat("image ", index, " holds ", part.data.size(),
                                                       " bytes, more than max_image_bytes ", max_bytes));
      }
      // SOI marker: anything else would be sent with a wrong media type.
      if (part.data.size() < 3 || part.data.compare(0, 3, "\xFF\xD8\xFF") != 0) {
        return absl::InvalidArgumentError(absl::StrCat("image ", index, " is not a JPEG"));
      }
      ++index;
    }
  }
  return absl::OkStatus();
}

// The chat-completions body. Written by hand around the images: their base64 needs no JSON escaping,
// and copying megabytes of frames through a json value and its dump() would cost milliseconds per call.
std::string RequestBody(const ChatRequest& request, const std::string& model, double temperature,
                        uint32_t max_tokens) {
  size_t image_bytes = 0;
  for (const ChatMessage& m : request.messages) {
    for (const ChatPart& p : m.parts) image_bytes += p.is_image ? p.data.size() : 0;
  }
  std::string body;
  body.reserve(image_bytes * 4 / 3 + 4096);
  absl::StrAppend(&body, "{\"model\":", DumpJson(model), ",\"messages\":[");
  for (size_t i = 0; i < request.messages.size(); ++i) {
    const ChatMessage& message = request.messages[i];
    absl::StrAppend(&body, i > 0 ? "," : "", "{\"role\":", DumpJson(message.role), ",\"content\":");
    if (message.parts.size() == 1 && !message.parts[0].is_image) {
      body += DumpJson(message.parts[0].data);
    } else {
      body += '[';
      for (size_t j = 0; j < message.parts.size(); ++j) {
        const ChatPart& part = message.parts[j];
        if (j > 0) body += ',';
        if (part.is_image) {
          body += R"({"type":"image_url","image_url":{"url":"data:image/jpeg;base64,)";
          std::string encoded;
          absl::Base64Escape(part.data, &encoded);
          body += encoded;
          body += "\"}}";
        } else {
          absl::StrAppend(&body, R"({"type":"text","text":)", DumpJson(part.data), "}");
        }
      }
      body += ']';
    }
    body += '}';
  }
  absl::StrAppend(&body, "],\"temperature\":", DumpJson(request.temperature.value_or(temperature)),
                  ",\"max_tokens\":", request.max_tokens.value_or(max_tokens));
  if (request.seed) absl::StrAppend(&body, ",\"seed\":", *request.seed);
  body += ",\"stream\":false}";
  return body;
}

// ---------------------------------------------------------------------------------------------------
// Response
// ---------------------------------------------------------------------------------------------------

absl::StatusOr<ChatReply> ParseCompletion(const std::string& body) {
  json root = json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (!root.is_object()) return absl::UnavailableError("the response is not a JSON object");
  auto choices = root.find("choices");
  if (choices == root.end() || !choices->is_array() || choices->empty() || !(*choices)[0].is_object()) {
    return absl::UnavailableError("the response has no choices");
  }
  const json& choice = (*choices)[0];
  auto message = choice.find("message");
  if (message == choice.end() || !message->is_object()) {
    return absl::UnavailableError("the response's first choice has no message");
  }
  ChatReply reply;
  auto content = message->find("content");
  if (content != message->end() && content->is_string()) {
    reply.text = content->get<std::string>();
  } else if (content != message->end() && content->is_array()) {
    // Content parts (some servers answer in the request's own shape).
    for (const json& part : *content) {
      if (part.is_string()) reply.text += part.get<std::string>();
      if (part.is_object() && part.value("type", "text") == "text" && part.contains("text") && part["text"].is_string()) {
        reply.text += part["text"].get<std::string>();
      }
    }
  } else if (content != message->end() && !content->is_null()) {
    return absl::UnavailableError("the response's message content is neither text nor parts");
  }
  if (auto reason = choice.find("finish_reason"); reason != choice.end() && reason->is_string()) {
    reply.finish_reason = reason->get<std::string>();
  }
  if (auto usage = root.find("usage"); usage != root.end() && usage->is_object()) {
    auto tokens = [&](const char* key) -> uint32_t {
      auto it = usage->find(key);
      return it != usage->end() && it->is_number_unsigned() ? it->get<uint32_t>() : 0;
    };
    reply.prompt_tokens = tokens("prompt_tokens");
    reply.completion_tokens = tokens("completion_tokens");
  }
  return reply;
}

// The error text of an error body: OpenAI {"error":{"message"}}, Ollama {"error":"..."}, vLLM
// {"message"}, FastAPI {"detail"}; else the start of the body.
std::string ServerMessage(const std::string& body) {
  json root = json::parse(body, nullptr, /*allow_exceptions=*/false);
  std::string message;
  if (root.is_object()) {
    const json* error = root.contains("error") ? &root["error"] : nullptr;
    if (error && error->is_object() && error->contains("message") && (*error)["message"].is_string()) {
      message = (*error)["message"].get<std::string>();
    } else if (error && error->is_string()) {
      message = error->get<std::string>();
    } else if (root.contains("message") && root["message"].is_string()) {
      message = root["message"].get<std::string>();
    } else if (root.contains("detail")) {
      message = root["detail"].is_string() ? root["detail"].get<std::string>() : DumpJson(root["detail"]);
    }
  }
  if (message.empty()) message = std::string(absl::StripAsciiWhitespace(body));
  if (message.size() > kMaxServerMessageChars) message = message.substr(0, kMaxServerMessageChars) + "...";
  return message;
}

// Retry-After as delay-seconds (fractions accepted) or an HTTP date; nullopt when absent or unreadable.
std::optional<absl::Duration> ParseRetryAfter(const std::string& value) {
  std::string text(absl::StripAsciiWhitespace(value));
  if (text.empty()) return std::nullopt;
  double seconds;
  if (absl::SimpleAtod(text, &seconds)) {
    if (!(seconds >= 0)) return std::nullopt;
    return absl::Seconds(seconds);
  }
  time_t when = curl_getdate(text.c_str(), nullptr);
  if (when == -1) return std::nullopt;
  return std::max(absl::ZeroDuration(), absl::FromTimeT(when) - absl::Now());
}

// ---------------------------------------------------------------------------------------------------
// One HTTP attempt
// ---------------------------------------------------------------------------------------------------

struct Attempt {
  CURLcode code = CURLE_OK;
  std::string curl_error;
  long http_status = 0;
  std::string body;
  std::optional<absl::Duration> retry_after;
  bool body_too_large = false;
};

size_t OnBody(char* data, size_t size, size_t count, void* user) {
  auto* attempt = static_cast<Attempt*>(user);
  if (attempt->body.size() + size * count > kMaxResponseBytes) {
    attempt->body_too_large = true;
    return 0;
  }
  attempt->body.append(data, size * count);
  return size * count;
}

size_t OnHeader(char* data, size_t size, size_t count, void* user) {
  auto* attempt = static_cast<Attempt*>(user);
  absl::string_view line(data, size * count);
  if (absl::StartsWith(line, "HTTP/")) attempt->retry_after.reset();  // a new response (after 100 Continue)
  constexpr absl::string_view kRetryAfter = "retry-after:";
  if (absl::StartsWithIgnoreCase(line, kRetryAfter)) {
    attempt->retry_after = ParseRetryAfter(std::string(line.substr(kRetryAfter.size())));
  }
  return size * count;
}

bool IsTlsTrustError(CURLcode code) {
  return code == CURLE_PEER_FAILED_VERIFICATION || code == CURLE_SSL_CACERT_BADFILE ||
         code == CURLE_SSL_ISSUER_ERROR || code == CURLE_SSL_PINNEDPUBKEYNOTMATCH;
}

struct CurlSlistDeleter {
  void operator()(curl_slist* list) const { curl_slist_free_all(list); }
};
using HeaderList = std::unique_ptr<curl_slist, CurlSlistDeleter>;

absl::Status ErrorForHttpStatus(long status, const std::string& what) {
  switch (status) {
    case 400: return absl::InvalidArgumentError(what);
    case 401: return absl::UnauthenticatedError(what);
    case 403: return absl::PermissionDeniedError(what);
    case 404: return absl::NotFoundError(what);
    case 429: return absl::ResourceExhaustedError(what);
    default: break;
  }
  if (status >= 500 || status == 408) return absl::UnavailableError(what);
  return absl::FailedPreconditionError(what);
}

}  // namespace

ChatMessage ChatMessage::User(std::string text, std::vector<std::string> jpeg_images) {
  ChatMessage message{"user", {ChatPart::Text(std::move(text))}};
  for (std::string& image : jpeg_images) message.parts.push_back(ChatPart::Jpeg(std::move(image)));
  return message;
}

struct OpenAiClient::Impl {
  OpenAiClientOptions options;
  std::string endpoint;  // <base_url>/chat/completions
  std::string api_key;
  std::string api_key_source;  // "$NAME" or the file path

  mutable std::mutex mu;
  std::condition_variable slot_freed;
  uint32_t in_flight = 0;               // guarded by mu
  uint32_t queued = 0;                  // guarded by mu
  BreakerState breaker = BreakerState::kClosed;  // guarded by mu
  uint32_t consecutive_failures = 0;    // guarded by mu
  absl::Time breaker_open_until;        // guarded by mu
  bool trial_in_flight = false;         // guarded by mu
  std::mt19937_64 rng;                  // guarded by mu
  std::vector<CURL*> idle_handles;      // guarded by mu

  ~Impl() {
    for (CURL* handle : idle_handles) curl_easy_cleanup(handle);
  }

  // Every text that leaves the client goes through here: servers echo keys in their error messages.
  std::string Redact(std::string text) const {
    if (!api_key.empty()) absl::StrReplaceAll({{api_key, "[api key]"}}, &text);
    return text;
  }

  // Breaker admission. Sets *trial when this call is the half-open trial.
  absl::Status Admit(bool* trial) {
    std::lock_guard<std::mutex> lock(mu);
    *trial = false;
    if (breaker == BreakerState::kOpen && absl::Now() >= breaker_open_until) breaker = BreakerState::kHalfOpen;
    if (breaker == BreakerState::kOpen) {
      return absl::UnavailableError(absl::StrFormat(
          "circuit breaker open after %d consecutive failed calls to %s; next trial in %.1f s", consecutive_failures,
          endpoint, Seconds(breaker_open_until - absl::Now())));
    }
    if (breaker == BreakerState::kHalfOpen) {
      if (trial_in_flight) {
        return absl::UnavailableError(
            absl::StrCat("circuit breaker half-open: a trial call to ", endpoint, " is in flight"));
      }
      trial_in_flight = true;
      *trial = true;
    }
    return absl::OkStatus();
  }

  // Records the end of an admitted call. `healthy`: the server answered (2xx or a 4xx rejection).
  void RecordOutcome(bool trial, bool healthy, const absl::Status& status) {
    std::lock_guard<std::mutex> lock(mu);
    if (trial) trial_in_flight = false;
    if (healthy) {
      if (breaker != BreakerState::kClosed) log::Info("vlm circuit breaker closed", {{"endpoint", endpoint}});
      breaker = BreakerState::kClosed;
      consecutive_failures = 0;
      return;
    }
    ++consecutive_failures;
    if (trial || consecutive_failures >= options.breaker_failure_threshold) {
      breaker = BreakerState::kOpen;
      breaker_open_until = absl::Now() + options.breaker_open_time;
      log::Warning("vlm circuit breaker opened",
                   {{"endpoint", endpoint},
                    {"consecutive_failures", consecutive_failures},
                    {"open_s", Seconds(options.breaker_open_time)},
                    {"last_error", Redact(std::string(status.message()))}});
    }
  }

  // Waits for a concurrency slot until `deadline`.
  bool AcquireSlot(absl::Time deadline) {
    std::unique_lock<std::mutex> lock(mu);
    ++queued;
    bool got = slot_freed.wait_until(lock, absl::ToChronoTime(deadline),
                                     [&] { return in_flight < options.max_concurrency; });
    --queued;
    if (got) ++in_flight;
    return got;
  }
  void ReleaseSlot() {
    {
      std::lock_guard<std::mutex> lock(mu);
      --in_flight;
    }
    slot_freed.notify_one();
  }

  absl::Duration Backoff(uint32_t retry) {
    absl::Duration cap = std::min(options.max_backoff, options.initial_backoff * std::ldexp(1.0, retry - 1));
    std::lock_guard<std::mutex> lock(mu);
    return cap * std::uniform_real_distribution<double>(0.0, 1.0)(rng);
  }

  // A handle from the pool: each keeps its connection cache, so calls reuse warm connections.
  CURL* TakeHandle() {
    {
      std::lock_guard<std::mutex> lock(mu);
      if (!idle_handles.empty()) {
        CURL* handle = idle_handles.back();
        idle_handles.pop_back();
        return handle;
      }
    }
    return curl_easy_init();
  }
  void ReturnHandle(CURL* handle) {
    std::lock_guard<std::mutex> lock(mu);
    idle_handles.push_back(handle);
  }

  Attempt Perform(const std::string& body, curl_slist* headers, absl::Duration timeout) {
    Attempt attempt;
    CURL* curl = TakeHandle();
    if (curl == nullptr) {
      attempt.code = CURLE_FAILED_INIT;
      attempt.curl_error = "curl_easy_init failed";
      return attempt;
    }
    // Reset keeps the live connections; every option is set again below.
    curl_easy_reset(curl);
    char error_buffer[CURL_ERROR_SIZE] = {0};
    long timeout_ms = std::max<long>(1, absl::ToInt64Milliseconds(timeout));
    curl_easy_setopt(curl, CURLOPT_URL, endpoint.c_str());
    curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
    curl_easy_setopt(curl, CURLOPT_POST, 1L);
    curl_easy_setopt(curl, CURLOPT_POSTFIELDS, body.data());
    curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(body.size()));
    curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
    curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, OnBody);
    curl_easy_setopt(curl, CURLOPT_WRITEDATA, &attempt);
    curl_easy_setopt(curl, CURLOPT_HEADERFUNCTION, OnHeader);
    curl_easy_setopt(curl, CURLOPT_HEADERDATA, &attempt);
    curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, error_buffer);
    curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);  // signals and threads do not mix
    curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS,
                     std::min(timeout_ms, static_cast<long>(absl::ToInt64Milliseconds(options.connect_timeout))));
    curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, timeout_ms);
    curl_easy_setopt(curl, CURLOPT_TCP_KEEPALIVE, 1L);
    // Frames make multi-megabyte bodies: fewer, larger writes than the 64 kB default.
    curl_easy_setopt(curl, CURLOPT_UPLOAD_BUFFERSIZE, 1L << 20);
    curl_easy_setopt(curl, CURLOPT_SSL_VERIFYPEER, options.insecure_skip_tls_verify ? 0L : 1L);
    curl_easy_setopt(curl, CURLOPT_SSL_VERIFYHOST, options.insecure_skip_tls_verify ? 0L : 2L);
    if (!options.ca_bundle_file.empty()) curl_easy_setopt(curl, CURLOPT_CAINFO, options.ca_bundle_file.c_str());
    if (!options.use_proxy_env) curl_easy_setopt(curl, CURLOPT_PROXY, "");
    attempt.code = curl_easy_perform(curl);
    curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &attempt.http_status);
    if (attempt.code != CURLE_OK) {
      attempt.curl_error = error_buffer[0] != '\0' ? error_buffer : curl_easy_strerror(attempt.code);
    }
    curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, nullptr);
    ReturnHandle(curl);
    return attempt;
  }

  absl::StatusOr<ChatReply> Call(const ChatRequest& request, absl::Time start, absl::Time deadline,
                                 CallStats* stats);
};

OpenAiClient::OpenAiClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
OpenAiClient::~OpenAiClient() = default;

absl::StatusOr<std::unique_ptr<OpenAiClient>> OpenAiClient::Create(const OpenAiClientOptions& options) {
  if (!absl::StartsWith(options.base_url, "http://") && !absl::StartsWith(options.base_url, "https://")) {
    return absl::InvalidArgumentError(
        absl::StrCat("base_url must start with http:// or https://, got '", options.base_url, "'"));
  }
  if (options.model.empty()) return absl::InvalidArgumentError("model is required");
  if (!options.api_key_env.empty() && !options.api_key_file.empty()) {
    return absl::InvalidArgumentError("set at most one of api_key_env and api_key_file");
  }
  if (options.max_attempts < 1) return absl::InvalidArgumentError("max_attempts must be at least 1");
  if (options.max_concurrency < 1) return absl::InvalidArgumentError("max_concurrency must be at least 1");
  if (options.breaker_failure_threshold < 1) {
    return absl::InvalidArgumentError("breaker_failure_threshold must be at least 1");
  }
  if (!(options.temperature >= 0)) return absl::InvalidArgumentError("temperature must be >= 0");
  if (options.connect_timeout <= absl::ZeroDuration() || options.attempt_timeout <= absl::ZeroDuration() ||
      options.call_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("connect_timeout, attempt_timeout and call_timeout must be positive");
  }
  if (!options.ca_bundle_file.empty() && !std::filesystem::is_regular_file(options.ca_bundle_file)) {
    return absl::NotFoundError(absl::StrCat("ca_bundle_file ", options.ca_bundle_file, " is not a readable file"));
  }

  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->endpoint = absl::StrCat(absl::StripSuffix(options.base_url, "/"), "/chat/completions");
  if (!options.api_key_env.empty()) {
    const char* value = std::getenv(options.api_key_env.c_str());
    if (value == nullptr || *value == '\0') {
      return absl::FailedPreconditionError(
          absl::StrCat("api_key_env: environment variable ", options.api_key_env, " is not set"));
    }
    impl->api_key = value;
    impl->api_key_source = absl::StrCat("$", options.api_key_env);
  } else if (!options.api_key_file.empty()) {
    absl::StatusOr<std::string> bytes = ReadFile(options.api_key_file, /*max_bytes=*/64 << 10);
    if (!bytes.ok()) return Annotate(bytes.status(), "api_key_file");
    impl->api_key = std::string(absl::StripAsciiWhitespace(*bytes));
    impl->api_key_source = options.api_key_file;
    if (impl->api_key.empty()) {
      return absl::FailedPreconditionError(absl::StrCat("api_key_file ", options.api_key_file, " is empty"));
    }
  }
  if (std::any_of(impl->api_key.begin(), impl->api_key.end(),
                  [](char c) { return absl::ascii_iscntrl(c) || c == ' '; })) {
    // The message must not quote the key.
    return absl::InvalidArgumentError(
        absl::StrCat("the API key from ", impl->api_key_source, " holds spaces or control characters"));
  }
  impl->rng.seed(options.jitter_seed ? *options.jitter_seed : std::random_device{}());

  // curl_global_init is not thread-safe in every libcurl build: once, before any handle exists.
  static std::once_flag curl_init;
  std::call_once(curl_init, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
  return std::unique_ptr<OpenAiClient>(new OpenAiClient(std::move(impl)));
}

absl::StatusOr<ChatReply> OpenAiClient::Complete(const ChatRequest& request, CallStats* stats) {
  CallStats local;
  CallStats* out = stats != nullptr ? stats : &local;
  *out = CallStats();
  const absl::Time start = absl::Now();
  const absl::Time deadline = std::min(request.deadline, start + impl_->options.call_timeout);
  absl::StatusOr<ChatReply> reply = impl_->Call(request, start, deadline, out);
  out->latency = absl::Now() - start;
  return reply;
}

absl::StatusOr<ChatReply> OpenAiClient::Impl::Call(const ChatRequest& request, absl::Time start,
                                                   absl::Time deadline, CallStats* stats) {
  if (request.messages.empty()) {
    stats->failure = CallFailure::kInvalidRequest;
    return absl::InvalidArgumentError("a chat request needs at least one message");
  }
  if (absl::Status images = CheckImages(request.messages, options.max_image_bytes); !images.ok()) {
    stats->failure = CallFailure::kInvalidRequest;
    return images;
  }

  bool trial = false;
  if (absl::Status admitted = Admit(&trial); !admitted.ok()) {
    stats->failure = CallFailure::kBreakerOpen;
    return admitted;
  }
  if (!AcquireSlot(deadline)) {
    stats->queue_wait = absl::Now() - start;
    stats->failure = CallFailure::kOverloaded;
    if (trial) {
      std::lock_guard<std::mutex> lock(mu);
      trial_in_flight = false;
    }
    return absl::DeadlineExceededError(absl::StrFormat(
        "deadline passed after %.3f s waiting for one of %d concurrency slots of %s", Seconds(stats->queue_wait),
        options.max_concurrency, endpoint));
  }
  stats->queue_wait = absl::Now() - start;

  const std::string body =
      RequestBody(request, options.model, options.temperature, options.max_tokens);
  HeaderList headers;
  for (const std::string& header :
       {std::string("Content-Type: application/json"), std::string("Accept: application/json"),
        // curl would otherwise send "Expect: 100-continue" for large bodies and wait for the server.
        std::string("Expect:"), api_key.empty() ? std::string() : "Authorization: Bearer " + api_key}) {
    if (header.empty()) continue;
    headers.reset(curl_slist_append(headers.release(), header.c_str()));
  }

  absl::Status error;
  bool healthy = false;
  for (uint32_t attempt_number = 1;; ++attempt_number) {
    healthy = false;
    absl::Duration remaining = deadline - absl::Now();
    if (remaining <= absl::ZeroDuration()) {
      stats->failure = CallFailure::kDeadline;
      error = absl::DeadlineExceededError(absl::StrCat("deadline passed before attempt ", attempt_number, " to ",
                                                       endpoint, error.ok() ? "" : "; last error: ",
                                                       error.message()));
      break;
    }
    Attempt attempt = Perform(body, headers.get(), std::min(options.attempt_timeout, remaining));
    stats->attempts = attempt_number;
    stats->http_status = static_cast<int>(attempt.http_status);

    bool retryable = false;
    if (attempt.code == CURLE_OK && attempt.http_status >= 200 && attempt.http_status < 300) {
      absl::StatusOr<ChatReply> reply = ParseCompletion(attempt.body);
      if (reply.ok()) {
        stats->failure = CallFailure::kNone;
        healthy = true;
        error = absl::OkStatus();
        ReleaseSlot();
        RecordOutcome(trial, /*healthy=*/true, error);
        return reply;
      }
      stats->failure = CallFailure::kBadResponse;
      error = absl::UnavailableError(
          absl::StrCat("POST ", endpoint, ": HTTP ", attempt.http_status, ": ", reply.status().message()));
    } else if (attempt.code == CURLE_OPERATION_TIMEDOUT && absl::Now() >= deadline - absl::Milliseconds(5)) {
      stats->failure = CallFailure::kDeadline;
      error = absl::DeadlineExceededError(absl::StrFormat("POST %s: deadline passed during attempt %d (%.3f s after the start)",
                                                          endpoint, attempt_number, Seconds(absl::Now() - start)));
    } else if (attempt.code != CURLE_OK) {
      stats->failure = CallFailure::kTransport;
      retryable = !IsTlsTrustError(attempt.code) && !attempt.body_too_large;
      std::string what = attempt.body_too_large ? "the response is larger than 16 MiB" : attempt.curl_error;
      if (IsTlsTrustError(attempt.code)) absl::StrAppend(&what, " (TLS verification failed; set ca_bundle_file?)");
      error = absl::UnavailableError(absl::StrCat("POST ", endpoint, ": ", what));
    } else {
      const long code = attempt.http_status;
      retryable = code == 408 || code == 429 || code >= 500;
      stats->failure = code == 429 ? CallFailure::kRateLimited
                       : code >= 500 || code == 408 ? CallFailure::kServerError
                                                    : CallFailure::kRejected;
      healthy = !retryable;
      error = ErrorForHttpStatus(code, absl::StrCat("POST ", endpoint, ": HTTP ", code, ": ", ServerMessage(attempt.body)));
    }
    if (!retryable) break;
    if (attempt_number >= options.max_attempts) {
      if (attempt_number > 1) error = Annotate(error, absl::StrCat("after ", attempt_number, " attempts"));
      break;
    }

    absl::Duration delay = Backoff(attempt_number);
    if (attempt.retry_after && (attempt.http_status == 429 || attempt.http_status == 503)) {
      if (*attempt.retry_after > options.max_retry_after || absl::Now() + *attempt.retry_after >= deadline) {
        error = Annotate(error, absl::StrFormat("server asked to retry after %.1f s, beyond %s",
                                                Seconds(*attempt.retry_after),
                                                *attempt.retry_after > options.max_retry_after ? "max_retry_after"
                                                                                               : "the deadline"));
        break;
      }
      delay = *attempt.retry_after;
    }
    if (absl::Now() + delay >= deadline) {
      error = Annotate(error, absl::StrFormat("no time left for a retry after %d attempts", attempt_number));
      break;
    }
    log::Warning("vlm call retrying", {{"endpoint", endpoint},
                                       {"attempt", attempt_number},
                                       {"http_status", attempt.http_status},
                                       {"error", Redact(std::string(error.message()))},
                                       {"retry_in_s", Seconds(delay)}});
    absl::SleepFor(delay);
  }
  ReleaseSlot();
  RecordOutcome(trial, healthy, error);
  return absl::Status(error.code(), Redact(std::string(error.message())));
}

ClientStatus OpenAiClient::status() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  ClientStatus status;
  status.breaker = impl_->breaker;
  if (status.breaker == BreakerState::kOpen && absl::Now() >= impl_->breaker_open_until) {
    status.breaker = BreakerState::kHalfOpen;
  }
  status.consecutive_failures = impl_->consecutive_failures;
  status.in_flight = impl_->in_flight;
  status.queued = impl_->queued;
  return status;
}

std::string OpenAiClient::DebugString() const {
  const OpenAiClientOptions& o = impl_->options;
  std::string key = impl_->api_key.empty()
                        ? "none"
                        : absl::StrCat("from ", impl_->api_key_source, ", ", impl_->api_key.size(), " characters");
  return absl::StrFormat(
      "endpoint: %s, model: %s, api key: %s, temperature: %g, max_tokens: %d, connect_timeout: %s, "
      "attempt_timeout: %s, call_timeout: %s, max_attempts: %d, backoff: %s..%s, breaker: %d failures / %s, "
      "max_concurrency: %d, tls: %s",
      impl_->endpoint, o.model, key, o.temperature, o.max_tokens, absl::FormatDuration(o.connect_timeout),
      absl::FormatDuration(o.attempt_timeout), absl::FormatDuration(o.call_timeout), o.max_attempts,
      absl::FormatDuration(o.initial_backoff), absl::FormatDuration(o.max_backoff), o.breaker_failure_threshold,
      absl::FormatDuration(o.breaker_open_time), o.max_concurrency,
      o.insecure_skip_tls_verify ? "verification OFF"
      : o.ca_bundle_file.empty() ? "system CAs"
                                 : absl::StrCat("CA ", o.ca_bundle_file));
}

}  // namespace sitenav::vlm
