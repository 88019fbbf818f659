// The `openai` backend transport: chat completions against any OpenAI-compatible server (vLLM, Ollama,
// llama.cpp's server, DashScope, OpenAI) over libcurl, with images as base64 JPEG data URLs.
//
//   OpenAiClientOptions options;
//   options.base_url = "http://gpu-box:8000/v1";
//   options.model = "Qwen/Qwen3-VL-8B-Instruct";
//   options.api_key_env = "DASHSCOPE_API_KEY";
//   SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<OpenAiClient> client, OpenAiClient::Create(options));
//   ChatRequest request;
//   request.messages = {ChatMessage::System(prompt), ChatMessage::User(task_text, jpeg_frames)};
//   SITENAV_ASSIGN_OR_RETURN(ChatReply reply, client->Complete(request, /*stats=*/nullptr));
//
// One call makes up to max_attempts HTTP attempts: 408, 429, 5xx and transport errors are retried after
// a full-jitter exponential backoff (or the server's Retry-After), all within the call's deadline.
// Consecutive failed calls open a circuit breaker; a concurrency limit queues calls beyond it (the wait
// counts against the deadline). Errors:
//   DEADLINE_EXCEEDED   the deadline passed (in the queue, an attempt, or before a retry could start)
//   UNAVAILABLE         transport error or 5xx after the retries, TLS verification failed, an unusable
//                       200 response, or the breaker is open (the message says which)
//   RESOURCE_EXHAUSTED  429 after the retries
//   INVALID_ARGUMENT, UNAUTHENTICATED, PERMISSION_DENIED, NOT_FOUND, FAILED_PRECONDITION
//                       400 / 401 / 403 / 404 / other 4xx, with the server's own error message; also a
//                       request this client refuses to send (an image too large or not JPEG)
// CallStats::failure gives the same classification as a type, for metrics and fallback reasons.
//
// The API key is read once, at Create(), from an environment variable or a file. It never appears in a
// log line, an error message (server messages that echo it are scrubbed) or DebugString().
//
// Thread-safe: one client serves concurrent calls; it keeps a pool of curl handles so that connections
// (and TLS sessions) are reused across calls.
#ifndef SITENAV_SERVICES_VLM_PROXY_OPENAI_CLIENT_H_
#define SITENAV_SERVICES_VLM_PROXY_OPENAI_CLIENT_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace sitenav::vlm {

// One part of a message's content: text or a JPEG image (raw bytes; the client base64-encodes them).
struct ChatPart {
  static ChatPart Text(std::string text) { return {false, std::move(text)}; }
  static ChatPart Jpeg(std::string bytes) { return {true, std::move(bytes)}; }

  bool is_image = false;
  std::string data;
};

// One chat message. A single text part is sent as a plain string content (what every server accepts);
// anything else as a content-parts array, in order.
struct ChatMessage {
  static ChatMessage System(std::string text) { return {"system", {ChatPart::Text(std::move(text))}}; }
  static ChatMessage Assistant(std::string text) { return {"assistant", {ChatPart::Text(std::move(text))}}; }
  // The text followed by the images.
  static ChatMessage User(std::string text, std::vector<std::string> jpeg_images = {});

  std::string role;  // "system", "user" or "assistant"
  std::vector<ChatPart> parts;
};

// One call.
struct ChatRequest {
  std::vector<ChatMessage> messages;
  // Unset: the client's defaults.
  std::optional<double> temperature;
  std::optional<uint32_t> max_tokens;
  // Sampling seed for servers that accept one (vLLM, OpenAI, llama.cpp).
  std::optional<uint64_t> seed;
  // Absolute deadline of the whole call; the earlier of this and now + OpenAiClientOptions::call_timeout.
  absl::Time deadline = absl::InfiniteFuture();
};

// The model's answer.
struct ChatReply {
  // choices[0].message.content (text parts concatenated when the server sent an array).
  std::string text;
  // "stop", "length" (cut at max_tokens), ...; empty when the server sent none.
  std::string finish_reason;
  bool truncated() const { return finish_reason == "length"; }
  uint32_t prompt_tokens = 0;
  uint32_t completion_tokens = 0;
};

// How a call failed, as a type (the status carries the same with a message).
enum class CallFailure {
  kNone,
  kDeadline,        // the call's deadline passed
  kOverloaded,      // the deadline passed while waiting for a concurrency slot
  kBreakerOpen,     // failed fast: the circuit breaker is open
  kTransport,       // connection refused/reset, DNS, TLS, per-attempt timeout (after retries)
  kServerError,     // 5xx after retries
  kRateLimited,     // 429 after retries
  kRejected,        // 4xx other than 408/429: the request (or key) is wrong; not retried
  kBadResponse,     // 200 without a usable completion
  kInvalidRequest,  // refused before sending (image too large, not JPEG, no messages)
};

// Facts about one call, filled whether it succeeded or not.
struct CallStats {
  // HTTP attempts made (0 when the call failed before sending).
  uint32_t attempts = 0;
  // Wall time of the whole call: queue, attempts, backoff.
  absl::Duration latency;
  // Time spent waiting for a concurrency slot.
  absl::Duration queue_wait;
  // HTTP status of the last attempt; 0 when none was received.
  int http_status = 0;
  CallFailure failure = CallFailure::kNone;
};

enum class BreakerState { kClosed, kOpen, kHalfOpen };

struct OpenAiClientOptions {
  // Base URL, http:// or https://; requests go to <base_url>/chat/completions. Required.
  std::string base_url;
  // Model name sent with each request. Required.
  std::string model;
  // Environment variable holding the API key; empty = none. At most one of api_key_env / api_key_file.
  std::string api_key_env;
  // File holding the API key (surrounding whitespace ignored); empty = none. Without a key no
  // Authorization header is sent (local vLLM, Ollama).
  std::string api_key_file;
  // Default sampling temperature (seed 000: 0.7).
  double temperature = 0.7;
  // Default completion token limit.
  uint32_t max_tokens = 1024;
  // TCP (and TLS) connect timeout of one attempt.
  absl::Duration connect_timeout = absl::Seconds(5);
  // Total time of one HTTP attempt; a slower attempt is abandoned and retried.
  absl::Duration attempt_timeout = absl::Seconds(60);
  // Time of a whole call (queue, attempts, backoff) when the request sets no earlier deadline.
  absl::Duration call_timeout = absl::Seconds(120);
  // HTTP attempts per call, first included (VlmBackendConfig.max_retries + 1).
  uint32_t max_attempts = 4;
  // Backoff before retry n (1-based) is uniform in [0, min(max_backoff, initial_backoff * 2^(n-1))]
  // ("full jitter"), unless the server sent Retry-After.
  absl::Duration initial_backoff = absl::Milliseconds(500);
  absl::Duration max_backoff = absl::Seconds(10);
  // Longest Retry-After honoured; a longer one (or one past the deadline) ends the call at once.
  absl::Duration max_retry_after = absl::Seconds(30);
  // Seed of the jitter; unset = random. Tests set it for reproducible delays.
  std::optional<uint64_t> jitter_seed;
  // Consecutive failed calls (after retries; 4xx rejections do not count) that open the breaker.
  uint32_t breaker_failure_threshold = 5;
  // Time the breaker stays open before one trial call is let through (half-open).
  absl::Duration breaker_open_time = absl::Seconds(30);
  // Calls in flight at most; further calls wait for a slot.
  uint32_t max_concurrency = 16;
  // CA bundle (PEM) for TLS verification; empty = the system's CAs. Verification is always on unless
  // insecure_skip_tls_verify.
  std::string ca_bundle_file;
  // Testing only: accept any server certificate.
  bool insecure_skip_tls_verify = false;
  // Largest JPEG accepted per image, in bytes (the service scales frames down before).
  size_t max_image_bytes = 4 << 20;
  // Use the http(s)_proxy / no_proxy environment variables, as curl does by default.
  bool use_proxy_env = true;
};

// Live state, for ListVlmBackends and metrics.
struct ClientStatus {
  BreakerState breaker = BreakerState::kClosed;
  uint32_t consecutive_failures = 0;
  uint32_t in_flight = 0;
  uint32_t queued = 0;
};

// What the task layer calls to get a completion: OpenAiClient, or a test double.
class ChatCompletionClient {
 public:
  virtual ~ChatCompletionClient() = default;
  // Sends `request` and returns the first choice. `stats`, when not null, is filled in every case.
  virtual absl::StatusOr<ChatReply> Complete(const ChatRequest& request, CallStats* stats) = 0;
};

class OpenAiClient final : public ChatCompletionClient {
 public:
  // Validates `options` and reads the API key: INVALID_ARGUMENT naming the bad option, NOT_FOUND for a
  // missing key file, FAILED_PRECONDITION for an unset or empty key variable.
  static absl::StatusOr<std::unique_ptr<OpenAiClient>> Create(const OpenAiClientOptions& options);
  ~OpenAiClient();

  OpenAiClient(const OpenAiClient&) = delete;
  OpenAiClient& operator=(const OpenAiClient&) = delete;

  // See the file comment for retries and errors.
  absl::StatusOr<ChatReply> Complete(const ChatRequest& request, CallStats* stats) override;

  ClientStatus status() const;

  // The options with the key masked ("api key: from $DASHSCOPE_API_KEY, 35 characters"), for logs.
  std::string DebugString() const;

 private:
  struct Impl;
  explicit OpenAiClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_OPENAI_CLIENT_H_
