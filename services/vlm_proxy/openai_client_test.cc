#include "services/vlm_proxy/openai_client.h"

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/fake_openai_server.h"

namespace sitenav::vlm {
namespace {

using ::sitenav::testing::FakeOpenAiServer;
using ::sitenav::testing::FakeReply;
using ::sitenav::testing::RecordedRequest;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

constexpr char kKeyVariable[] = "SITENAV_TEST_VLM_KEY";
constexpr char kKey[] = "sk-test-7f3a9c2e51b04d88a6e1";

// JPEG-looking bytes (SOI, APP0, noise, EOI) of about `size` bytes.
std::string Jpeg(size_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::string bytes = "\xFF\xD8\xFF\xE0";
  while (bytes.size() + 2 < size) bytes += static_cast<char>(rng() & 0xFF);
  return bytes + "\xFF\xD9";
}

std::unique_ptr<FakeOpenAiServer> StartServer(const FakeOpenAiServer::Options& options = {}) {
  absl::StatusOr<std::unique_ptr<FakeOpenAiServer>> server = FakeOpenAiServer::Start(options);
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? std::move(*server) : nullptr;
}

// Options for a loopback server with short, deterministic backoff.
OpenAiClientOptions TestOptions(const std::string& base_url) {
  OpenAiClientOptions options;
  options.base_url = base_url;
  options.model = "qwen3-vl-8b-instruct";
  options.use_proxy_env = false;
  options.initial_backoff = absl::Milliseconds(10);
  options.max_backoff = absl::Milliseconds(50);
  options.jitter_seed = 1;
  options.attempt_timeout = absl::Seconds(5);
  options.call_timeout = absl::Seconds(10);
  return options;
}

std::unique_ptr<OpenAiClient> MakeClient(const OpenAiClientOptions& options) {
  absl::StatusOr<std::unique_ptr<OpenAiClient>> client = OpenAiClient::Create(options);
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? std::move(*client) : nullptr;
}

ChatRequest SimpleRequest() {
  ChatRequest request;
  request.messages = {ChatMessage::System("You are a navigation assistant."), ChatMessage::User("Where now?")};
  return request;
}

double SecondsSince(absl::Time start) { return absl::ToDoubleSeconds(absl::Now() - start); }

// Redirects file descriptor 2 (where log lines go) to a file until Finish().
class CapturedStderr {
 public:
  CapturedStderr() : path_(std::filesystem::path(::testing::TempDir()) / "openai_client_test_stderr.txt") {
    std::fflush(stderr);
    saved_ = ::dup(STDERR_FILENO);
    int fd = ::open(path_.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0600);
    ::dup2(fd, STDERR_FILENO);
    ::close(fd);
  }
  ~CapturedStderr() { Finish(); }
  std::string Finish() {
    if (saved_ < 0) return text_;
    std::fflush(stderr);
    ::dup2(saved_, STDERR_FILENO);
    ::close(saved_);
    saved_ = -1;
    text_ = ReadFile(path_).value_or("");
    return text_;
  }

 private:
  std::filesystem::path path_;
  int saved_ = -1;
  std::string text_;
};

class OpenAiClientTest : public ::testing::Test {
 protected:
  void SetUp() override { ::setenv(kKeyVariable, kKey, 1); }
  void TearDown() override { ::unsetenv(kKeyVariable); }
};

TEST_F(OpenAiClientTest, SendsTheChatCompletionsShape) {
  auto server = StartServer();
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.api_key_env = kKeyVariable;
  auto client = MakeClient(options);
  const std::string frame1 = Jpeg(150 << 10, 1);
  const std::string frame2 = Jpeg(2000, 2);
  ChatRequest request;
  request.messages = {ChatMessage::System("You are a navigation assistant."),
                      ChatMessage::User("Sub-task: go through the door on the left.", {frame1, frame2})};
  request.temperature = 0.2;
  request.max_tokens = 256;
  request.seed = 7;
  server->Enqueue(FakeReply::Completion(R"({"actions": ["turn_left"]})", 1234, 56));

  CallStats stats;
  absl::StatusOr<ChatReply> reply = client->Complete(request, &stats);
  ASSERT_TRUE(reply.ok()) << reply.status();
  EXPECT_EQ(reply->text, R"({"actions": ["turn_left"]})");
  EXPECT_EQ(reply->finish_reason, "stop");
  EXPECT_FALSE(reply->truncated());
  EXPECT_EQ(reply->prompt_tokens, 1234u);
  EXPECT_EQ(reply->completion_tokens, 56u);
  EXPECT_EQ(stats.attempts, 1u);
  EXPECT_EQ(stats.http_status, 200);
  EXPECT_EQ(stats.failure, CallFailure::kNone);
  EXPECT_GT(stats.latency, absl::ZeroDuration());

  ASSERT_EQ(server->request_count(), 1u);
  const RecordedRequest sent = server->requests()[0];
  EXPECT_EQ(sent.method, "POST");
  EXPECT_EQ(sent.path, "/v1/chat/completions");
  EXPECT_EQ(sent.Header("Authorization"), absl::StrCat("Bearer ", kKey));
  EXPECT_EQ(sent.Header("Content-Type"), "application/json");
  EXPECT_EQ(sent.Header("Expect"), "");
  nlohmann::json body = sent.Json();
  ASSERT_TRUE(body.is_object()) << sent.body.substr(0, 200);
  EXPECT_EQ(body["model"], "qwen3-vl-8b-instruct");
  EXPECT_EQ(body["temperature"], 0.2);
  EXPECT_EQ(body["max_tokens"], 256);
  EXPECT_EQ(body["seed"], 7);
  EXPECT_EQ(body["stream"], false);
  ASSERT_EQ(body["messages"].size(), 2u);
  EXPECT_EQ(body["messages"][0], (nlohmann::json{{"role", "system"}, {"content", "You are a navigation assistant."}}));
  const nlohmann::json& user = body["messages"][1];
  EXPECT_EQ(user["role"], "user");
  ASSERT_EQ(user["content"].size(), 3u);
  EXPECT_EQ(user["content"][0],
            (nlohmann::json{{"type", "text"}, {"text", "Sub-task: go through the door on the left."}}));
  const std::string frames[] = {frame1, frame2};
  for (int i = 0; i < 2; ++i) {
    const nlohmann::json& part = user["content"][i + 1];
    EXPECT_EQ(part["type"], "image_url");
    std::string url = part["image_url"]["url"].get<std::string>();
    constexpr std::string_view kPrefix = "data:image/jpeg;base64,";
    ASSERT_THAT(url, StartsWith(std::string(kPrefix)));
    std::string decoded;
    ASSERT_TRUE(absl::Base64Unescape(url.substr(kPrefix.size()), &decoded));
    EXPECT_EQ(decoded, frames[i]) << "image " << i;
  }
}

TEST_F(OpenAiClientTest, UsesDefaultsAndReusesTheConnection) {
  auto server = StartServer();
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.temperature = 0.7;
  options.max_tokens = 1024;
  auto client = MakeClient(options);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(client->Complete(SimpleRequest(), nullptr).ok());
  nlohmann::json body = server->requests()[0].Json();
  EXPECT_EQ(body["temperature"], 0.7);
  EXPECT_EQ(body["max_tokens"], 1024);
  EXPECT_FALSE(body.contains("seed"));
  EXPECT_EQ(server->requests()[0].Header("Authorization"), "") << "no key configured, no header";
  EXPECT_EQ(server->connections_accepted(), 1) << "keep-alive: one connection for sequential calls";
}

TEST_F(OpenAiClientTest, AcceptsContentPartsAndReportsTruncation) {
  auto server = StartServer();
  FakeReply reply;
  reply.body = R"({"choices": [{"message": {"role": "assistant", "content": [
                     {"type": "text", "text": "{\"actions\": "}, {"type": "text", "text": "[\"stop\""}]},
                   "finish_reason": "length"}],
                   "usage": {"prompt_tokens": 7, "completion_tokens": 1024}})";
  server->Enqueue(reply);
  auto client = MakeClient(TestOptions(server->base_url()));
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), nullptr);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->text, R"({"actions": ["stop")");
  EXPECT_TRUE(got->truncated());
  EXPECT_EQ(got->completion_tokens, 1024u);
}

TEST_F(OpenAiClientTest, UnusableSuccessIsUnavailable) {
  auto server = StartServer();
  FakeReply reply;
  reply.body = "<html>gateway</html>";
  server->Enqueue(reply);
  auto client = MakeClient(TestOptions(server->base_url()));
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(got.status().message(), HasSubstr("not a JSON object"));
  EXPECT_EQ(stats.failure, CallFailure::kBadResponse);
}

TEST_F(OpenAiClientTest, HonoursRetryAfterOn429) {
  auto server = StartServer();
  FakeReply limited = FakeReply::Error(429, "rate limit reached");
  limited.headers = {{"Retry-After", "1"}};
  server->Enqueue(limited);
  server->Enqueue(FakeReply::Completion("{}"));
  auto client = MakeClient(TestOptions(server->base_url()));
  CallStats stats;
  ASSERT_TRUE(client->Complete(SimpleRequest(), &stats).ok());
  EXPECT_EQ(stats.attempts, 2u);
  std::vector<RecordedRequest> requests = server->requests();
  ASSERT_EQ(requests.size(), 2u);
  double gap = absl::ToDoubleSeconds(requests[1].received - requests[0].received);
  EXPECT_GE(gap, 0.9);
  EXPECT_LT(gap, 1.5);
}

TEST_F(OpenAiClientTest, RetryAfterPastTheDeadlineEndsTheCall) {
  auto server = StartServer();
  FakeReply limited = FakeReply::Error(429, "quota");
  limited.headers = {{"Retry-After", "30"}};
  server->SetHandler([&](const RecordedRequest&) { return limited; });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.call_timeout = absl::Seconds(2);
  auto client = MakeClient(options);
  absl::Time start = absl::Now();
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  EXPECT_LT(SecondsSince(start), 0.5);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(got.status().message(), HasSubstr("retry after 30.0 s"));
  EXPECT_EQ(stats.failure, CallFailure::kRateLimited);
}

TEST_F(OpenAiClientTest, Retries5xxThenSucceeds) {
  auto server = StartServer();
  server->Enqueue(FakeReply::Error(500, "boom"));
  server->Enqueue(FakeReply::Error(503, "loading model"));
  server->Enqueue(FakeReply::Completion("ok"));
  auto client = MakeClient(TestOptions(server->base_url()));
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->text, "ok");
  EXPECT_EQ(stats.attempts, 3u);
}

TEST_F(OpenAiClientTest, Persistent5xxIsUnavailableAfterTheAttempts) {
  auto server = StartServer();
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Error(500, "CUDA out of memory"); });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.max_attempts = 3;
  auto client = MakeClient(options);
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(got.status().message(), HasSubstr("after 3 attempts"));
  EXPECT_THAT(got.status().message(), HasSubstr("HTTP 500: CUDA out of memory"));
  EXPECT_EQ(stats.attempts, 3u);
  EXPECT_EQ(stats.failure, CallFailure::kServerError);
  EXPECT_EQ(server->request_count(), 3u);
}

TEST_F(OpenAiClientTest, Persistent429IsResourceExhausted) {
  auto server = StartServer();
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Error(429, "slow down"); });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.max_attempts = 2;
  auto client = MakeClient(options);
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(stats.failure, CallFailure::kRateLimited);
  EXPECT_EQ(server->request_count(), 2u);
}

TEST_F(OpenAiClientTest, RejectionsAreNotRetriedAndCarryTheServerMessage) {
  const struct {
    int http;
    absl::StatusCode code;
  } cases[] = {{400, absl::StatusCode::kInvalidArgument},
               {401, absl::StatusCode::kUnauthenticated},
               {403, absl::StatusCode::kPermissionDenied},
               {404, absl::StatusCode::kNotFound},
               {422, absl::StatusCode::kFailedPrecondition}};
  for (const auto& c : cases) {
    auto server = StartServer();
    server->SetHandler([&](const RecordedRequest&) { return FakeReply::Error(c.http, "the model says no"); });
    auto client = MakeClient(TestOptions(server->base_url()));
    CallStats stats;
    absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
    EXPECT_EQ(got.status().code(), c.code) << c.http;
    EXPECT_THAT(got.status().message(), HasSubstr(absl::StrCat("HTTP ", c.http, ": the model says no")));
    EXPECT_EQ(stats.attempts, 1u) << c.http;
    EXPECT_EQ(stats.failure, CallFailure::kRejected);
  }
}

TEST_F(OpenAiClientTest, SlowAttemptIsAbandonedAndRetried) {
  auto server = StartServer();
  FakeReply slow = FakeReply::Completion("late");
  slow.delay = absl::Seconds(3);
  server->Enqueue(slow);
  server->Enqueue(FakeReply::Completion("on time"));
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.attempt_timeout = absl::Milliseconds(300);
  auto client = MakeClient(options);
  absl::Time start = absl::Now();
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->text, "on time");
  EXPECT_EQ(stats.attempts, 2u);
  EXPECT_LT(SecondsSince(start), 1.0);
}

TEST_F(OpenAiClientTest, SlowServerHitsTheCallDeadline) {
  auto server = StartServer();
  server->SetHandler([](const RecordedRequest&) {
    FakeReply slow = FakeReply::Completion("late");
    slow.delay = absl::Seconds(5);
    return slow;
  });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.attempt_timeout = absl::Milliseconds(400);
  options.call_timeout = absl::Seconds(1);
  options.max_attempts = 10;
  auto client = MakeClient(options);
  absl::Time start = absl::Now();
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  double elapsed = SecondsSince(start);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kDeadlineExceeded) << got.status();
  EXPECT_EQ(stats.failure, CallFailure::kDeadline);
  EXPECT_GE(stats.attempts, 2u) << "per-attempt timeouts are retried";
  EXPECT_GE(elapsed, 0.95);
  EXPECT_LT(elapsed, 1.25);

  // The request's own deadline wins when earlier.
  ChatRequest request = SimpleRequest();
  request.deadline = absl::Now() + absl::Milliseconds(250);
  start = absl::Now();
  got = client->Complete(request, &stats);
  elapsed = SecondsSince(start);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kDeadlineExceeded) << got.status();
  EXPECT_GE(elapsed, 0.2);
  EXPECT_LT(elapsed, 0.45);
}

TEST_F(OpenAiClientTest, ConnectionRefusedIsUnavailableQuickly) {
  // A port nobody listens on: bind one, close it.
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t size = sizeof(address);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  ASSERT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &size), 0);
  ::close(fd);
  const int port = ntohs(address.sin_port);

  OpenAiClientOptions options = TestOptions(absl::StrCat("http://127.0.0.1:", port, "/v1"));
  options.max_attempts = 3;
  auto client = MakeClient(options);
  absl::Time start = absl::Now();
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  EXPECT_LT(SecondsSince(start), 0.5);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(got.status().message(), HasSubstr(absl::StrCat("127.0.0.1:", port)));
  EXPECT_THAT(got.status().message(), HasSubstr("after 3 attempts"));
  EXPECT_EQ(stats.failure, CallFailure::kTransport);
  EXPECT_EQ(stats.http_status, 0);
}

TEST_F(OpenAiClientTest, DroppedConnectionIsRetried) {
  auto server = StartServer();
  FakeReply drop;
  drop.close_connection = true;
  server->Enqueue(drop);
  server->Enqueue(FakeReply::Completion("second try"));
  auto client = MakeClient(TestOptions(server->base_url()));
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(stats.attempts, 2u);
}

TEST_F(OpenAiClientTest, BreakerOpensThenClosesAfterASuccessfulTrial) {
  auto server = StartServer();
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Error(502, "bad gateway"); });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.max_attempts = 1;
  options.breaker_failure_threshold = 2;
  options.breaker_open_time = absl::Milliseconds(300);
  auto client = MakeClient(options);

  EXPECT_FALSE(client->Complete(SimpleRequest(), nullptr).ok());
  EXPECT_EQ(client->status().breaker, BreakerState::kClosed);
  EXPECT_FALSE(client->Complete(SimpleRequest(), nullptr).ok());
  EXPECT_EQ(client->status().breaker, BreakerState::kOpen);

  absl::Time start = absl::Now();
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  EXPECT_LT(SecondsSince(start), 0.05);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(got.status().message(), HasSubstr("circuit breaker open after 2 consecutive failed calls"));
  EXPECT_EQ(stats.failure, CallFailure::kBreakerOpen);
  EXPECT_EQ(stats.attempts, 0u);
  EXPECT_EQ(server->request_count(), 2u) << "an open breaker sends nothing";

  // After the cool-down a failing trial opens it again at once.
  absl::SleepFor(absl::Milliseconds(350));
  EXPECT_EQ(client->status().breaker, BreakerState::kHalfOpen);
  EXPECT_FALSE(client->Complete(SimpleRequest(), nullptr).ok());
  EXPECT_EQ(server->request_count(), 3u);
  EXPECT_EQ(client->status().breaker, BreakerState::kOpen);

  // A successful trial closes it.
  absl::SleepFor(absl::Milliseconds(350));
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Completion("recovered"); });
  got = client->Complete(SimpleRequest(), nullptr);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(client->status().breaker, BreakerState::kClosed);
  EXPECT_EQ(client->status().consecutive_failures, 0u);
  EXPECT_TRUE(client->Complete(SimpleRequest(), nullptr).ok());
}

TEST_F(OpenAiClientTest, RejectionsDoNotOpenTheBreaker) {
  auto server = StartServer();
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Error(400, "image too large"); });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.breaker_failure_threshold = 1;
  auto client = MakeClient(options);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(client->Complete(SimpleRequest(), nullptr).status().code(), absl::StatusCode::kInvalidArgument);
  }
  EXPECT_EQ(server->request_count(), 3u);
  EXPECT_EQ(client->status().breaker, BreakerState::kClosed);
}

TEST_F(OpenAiClientTest, ConcurrencyLimitBoundsRequestsAtTheServer) {
  auto server = StartServer();
  server->SetHandler([](const RecordedRequest&) {
    FakeReply slow = FakeReply::Completion("ok");
    slow.delay = absl::Milliseconds(150);
    return slow;
  });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.max_concurrency = 3;
  auto client = MakeClient(options);
  std::vector<std::thread> threads;
  std::vector<absl::Status> results(8);
  std::vector<CallStats> stats(8);
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&, i] { results[i] = client->Complete(SimpleRequest(), &stats[i]).status(); });
  }
  for (std::thread& t : threads) t.join();
  for (const absl::Status& status : results) EXPECT_TRUE(status.ok()) << status;
  EXPECT_EQ(server->request_count(), 8u);
  EXPECT_EQ(server->max_concurrent_requests(), 3);
  absl::Duration longest_wait;
  for (const CallStats& s : stats) longest_wait = std::max(longest_wait, s.queue_wait);
  EXPECT_GE(longest_wait, absl::Milliseconds(250)) << "the last three calls waited for two rounds";
  EXPECT_EQ(client->status().in_flight, 0u);
}

TEST_F(OpenAiClientTest, QueueWaitCountsAgainstTheDeadline) {
  auto server = StartServer();
  FakeReply slow = FakeReply::Completion("ok");
  slow.delay = absl::Milliseconds(700);
  server->Enqueue(slow);
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.max_concurrency = 1;
  auto client = MakeClient(options);
  std::thread first([&] { EXPECT_TRUE(client->Complete(SimpleRequest(), nullptr).ok()); });
  while (server->request_count() == 0) absl::SleepFor(absl::Milliseconds(5));

  ChatRequest request = SimpleRequest();
  request.deadline = absl::Now() + absl::Milliseconds(200);
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(request, &stats);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(got.status().message(), HasSubstr("waiting for one of 1 concurrency slots"));
  EXPECT_EQ(stats.failure, CallFailure::kOverloaded);
  EXPECT_EQ(stats.attempts, 0u);
  EXPECT_EQ(server->request_count(), 1u);
  first.join();
}

TEST_F(OpenAiClientTest, RefusesImagesItMustNotSend) {
  auto server = StartServer();
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.max_image_bytes = 1000;
  auto client = MakeClient(options);
  ChatRequest request;
  request.messages = {ChatMessage::User("look", {Jpeg(500, 1), Jpeg(5000, 2)})};
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(request, &stats);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(got.status().message(), HasSubstr("image 1 holds 5000 bytes, more than max_image_bytes 1000"));
  EXPECT_EQ(stats.failure, CallFailure::kInvalidRequest);
  request.messages = {ChatMessage::User("look", {std::string("\x89PNG\r\n", 6)})};
  EXPECT_THAT(client->Complete(request, nullptr).status().message(), HasSubstr("image 0 is not a JPEG"));
  EXPECT_EQ(server->request_count(), 0u);
}

TEST_F(OpenAiClientTest, ValidatesOptionsAndKeys) {
  OpenAiClientOptions options = TestOptions("http://127.0.0.1:1/v1");
  options.base_url = "127.0.0.1:8000";
  EXPECT_EQ(OpenAiClient::Create(options).status().code(), absl::StatusCode::kInvalidArgument);
  options = TestOptions("http://127.0.0.1:1/v1");
  options.api_key_env = "SITENAV_TEST_VLM_KEY_UNSET";
  EXPECT_EQ(OpenAiClient::Create(options).status().code(), absl::StatusCode::kFailedPrecondition);
  options.api_key_env = "";
  options.api_key_file = "/nonexistent/key";
  EXPECT_EQ(OpenAiClient::Create(options).status().code(), absl::StatusCode::kNotFound);
  options.api_key_file = "";
  options.ca_bundle_file = "/nonexistent/ca.pem";
  EXPECT_EQ(OpenAiClient::Create(options).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(OpenAiClientTest, ReadsTheKeyFromAFile) {
  auto server = StartServer();
  std::filesystem::path key_file = std::filesystem::path(::testing::TempDir()) / "openai_client_test_key";
  ASSERT_TRUE(WriteFileAtomically(key_file, "  sk-from-file \n").ok());
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.api_key_file = key_file.string();
  auto client = MakeClient(options);
  ASSERT_TRUE(client->Complete(SimpleRequest(), nullptr).ok());
  EXPECT_EQ(server->requests()[0].Header("authorization"), "Bearer sk-from-file");
  EXPECT_THAT(client->DebugString(), HasSubstr(absl::StrCat("api key: from ", key_file.string(), ", 12 characters")));
}

TEST_F(OpenAiClientTest, TheKeyNeverReachesLogsOrErrors) {
  auto server = StartServer();
  server->Enqueue(FakeReply::Error(503, "warming up"));
  // Servers echo the key they refused (OpenAI prints part of it): the client must scrub it.
  server->SetHandler([](const RecordedRequest& request) {
    return FakeReply::Error(401, absl::StrCat("Incorrect API key provided: ", request.Header("authorization")));
  });
  OpenAiClientOptions options = TestOptions(server->base_url());
  options.api_key_env = kKeyVariable;
  options.breaker_failure_threshold = 1;
  auto client = MakeClient(options);

  CapturedStderr captured;
  CallStats stats;
  absl::StatusOr<ChatReply> got = client->Complete(SimpleRequest(), &stats);
  // A transport error after a retry (breaker opened and logged): more log lines to check.
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Error(500, "down"); });
  absl::Status second = client->Complete(SimpleRequest(), nullptr).status();
  std::string logs = captured.Finish();

  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(stats.attempts, 2u);
  EXPECT_THAT(got.status().message(), HasSubstr("Incorrect API key provided: Bearer [api key]"));
  EXPECT_THAT(std::string(got.status().message()), Not(HasSubstr(kKey)));
  EXPECT_THAT(std::string(second.message()), Not(HasSubstr(kKey)));
  EXPECT_THAT(logs, HasSubstr("vlm call retrying"));
  EXPECT_THAT(logs, HasSubstr("vlm circuit breaker opened"));
  EXPECT_THAT(logs, Not(HasSubstr(kKey)));
  EXPECT_THAT(client->DebugString(), HasSubstr("api key: from $SITENAV_TEST_VLM_KEY, 28 characters"));
  EXPECT_THAT(client->DebugString(), Not(HasSubstr(kKey)));
}

// A self-signed certificate for 127.0.0.1, made with the openssl command line (as tests/tls_test.sh).
struct Certificate {
  std::string cert_file;
  std::string key_file;
};
absl::StatusOr<Certificate> MakeSelfSignedCertificate(const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  Certificate c{(dir / "server.pem").string(), (dir / "server.key").string()};
  std::string command = absl::StrCat(
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 -subj /CN=127.0.0.1 "
      "-addext subjectAltName=IP:127.0.0.1 -keyout ",
      c.key_file, " -out ", c.cert_file, " 2>/dev/null");
  if (std::system(command.c_str()) != 0) return absl::InternalError("openssl req failed: " + command);
  return c;
}

TEST_F(OpenAiClientTest, HttpsVerifiesTheServerAgainstTheGivenCa) {
  absl::StatusOr<Certificate> cert =
      MakeSelfSignedCertificate(std::filesystem::path(::testing::TempDir()) / "openai_client_test_tls");
  ASSERT_TRUE(cert.ok()) << cert.status();
  auto server = StartServer({cert->cert_file, cert->key_file});
  ASSERT_THAT(server->base_url(), StartsWith("https://127.0.0.1:"));
  server->SetHandler([](const RecordedRequest&) { return FakeReply::Completion("over tls"); });

  OpenAiClientOptions options = TestOptions(server->base_url());
  options.ca_bundle_file = cert->cert_file;
  auto trusting = MakeClient(options);
  absl::StatusOr<ChatReply> got = trusting->Complete(SimpleRequest(), nullptr);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->text, "over tls");

  // The system CAs do not know the certificate: refused, and not retried.
  options.ca_bundle_file = "";
  auto system_cas = MakeClient(options);
  CallStats stats;
  got = system_cas->Complete(SimpleRequest(), &stats);
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(got.status().message(), HasSubstr("TLS verification failed"));
  EXPECT_EQ(stats.attempts, 1u);
  EXPECT_EQ(server->request_count(), 1u);
}

}  // namespace
}  // namespace sitenav::vlm
