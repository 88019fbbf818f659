// Test support: a scripted OpenAI-compatible chat-completions server on loopback, reached the real way
// (TCP, HTTP/1.1 keep-alive, optionally TLS), so client tests exercise libcurl, timeouts and TLS.
//
//   SITENAV_ASSIGN_OR_RETURN(auto server, FakeOpenAiServer::Start());
//   server->Enqueue(FakeReply::Error(503, "loading model"));
//   server->Enqueue(FakeReply::Completion(R"({"actions": ["stop"]})"));
//   ... point the client at server->base_url() ...
//   EXPECT_EQ(server->requests()[1].Json()["model"], "qwen3-vl");
//
// Requests are answered from the queue in arrival order; when it is empty, by the handler. Each
// connection gets its own thread, so a delayed reply does not hold up others. Thread-safe.
#ifndef SITENAV_TESTS_SUPPORT_FAKE_OPENAI_SERVER_H_
#define SITENAV_TESTS_SUPPORT_FAKE_OPENAI_SERVER_H_

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "nlohmann/json.hpp"

namespace sitenav::testing {

// One scripted answer.
struct FakeReply {
  // A chat completion whose first choice's content is `content`.
  static FakeReply Completion(std::string content, uint32_t prompt_tokens = 100, uint32_t completion_tokens = 20,
                              std::string finish_reason = "stop");
  // An OpenAI-style error: {"error": {"message": <message>, "type": "..."}}.
  static FakeReply Error(int status, std::string message);

  int status = 200;
  // Extra response headers, e.g. {"Retry-After", "1"}.
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  // Time to wait after reading the request, before answering (or closing).
  absl::Duration delay;
  // Read the request, then close the connection without answering.
  bool close_connection = false;
};

// A request as the server received it.
struct RecordedRequest {
  std::string method;
  std::string path;
  // Header names lower-cased.
  std::map<std::string, std::string> headers;
  std::string body;
  absl::Time received;

  // The body parsed as JSON; a discarded value when it is not JSON.
  nlohmann::json Json() const;
  // The header's value, or "" when absent; `name` in any case.
  std::string Header(const std::string& name) const;
};

class FakeOpenAiServer {
 public:
  struct Options {
    // PEM certificate chain and private key: serve HTTPS. Both empty: plain HTTP.
    std::string tls_cert_file;
    std::string tls_key_file;
    // Keep request bodies in requests(); benchmarks sending megabytes of frames turn it off.
    bool record_bodies = true;
  };

  // Listens on 127.0.0.1 on a free port.
  static absl::StatusOr<std::unique_ptr<FakeOpenAiServer>> Start(const Options& options);
  static absl::StatusOr<std::unique_ptr<FakeOpenAiServer>> Start() { return Start(Options()); }
  // Stops listening, cuts open connections and joins every thread.
  ~FakeOpenAiServer();

  int port() const { return port_; }
  // "http://127.0.0.1:<port>/v1" ("https://..." with TLS: the certificate must name IP:127.0.0.1).
  std::string base_url() const;

  void Enqueue(FakeReply reply);
  // Answers requests when the queue is empty; the default answers Completion("{}").
  void SetHandler(std::function<FakeReply(const RecordedRequest&)> handler);

  // Every request received so far, in arrival order.
  std::vector<RecordedRequest> requests() const;
  size_t request_count() const;
  // Most requests being answered at the same time since start.
  int max_concurrent_requests() const;
  // TCP connections accepted since start (keep-alive reuses them).
  int connections_accepted() const;

  FakeOpenAiServer(const FakeOpenAiServer&) = delete;
  FakeOpenAiServer& operator=(const FakeOpenAiServer&) = delete;

 private:
  struct State;
  FakeOpenAiServer(std::shared_ptr<State> state, int port, bool tls);

  std::shared_ptr<State> state_;
  int port_;
  bool tls_;
};

}  // namespace sitenav::testing

#endif  // SITENAV_TESTS_SUPPORT_FAKE_OPENAI_SERVER_H_
