#include "common/metrics.h"

#include <sys/resource.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/support/server_interceptor.h"
#include "gtest/gtest.h"
#include "prometheus/registry.h"
#include "prometheus/text_serializer.h"
#include "sitenav/test/echo.grpc.pb.h"
#include "tests/support/http_get.h"

namespace sitenav {
namespace {

using ::testing::HasSubstr;
using Labels = std::map<std::string, std::string>;

constexpr char kEcho[] = "sitenav.test.Echo";

std::chrono::system_clock::time_point In(std::chrono::milliseconds timeout) {
  return std::chrono::system_clock::now() + timeout;
}

// Read, Write (INVALID_ARGUMENT for empty text) and Stream (`repeat` messages, 5 ms apart, until cancelled).
class EchoService final : public test::Echo::Service {
 public:
  grpc::Status Read(grpc::ServerContext*, const test::EchoRequest* request, test::EchoResponse* response) override {
    response->set_text(request->text());
    return grpc::Status::OK;
  }
  grpc::Status Write(grpc::ServerContext*, const test::EchoRequest* request, test::EchoResponse* response) override {
    if (request->text().empty()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "text is empty");
    response->set_text(request->text());
    return grpc::Status::OK;
  }
  grpc::Status Stream(grpc::ServerContext* context, const test::EchoRequest* request,
                      grpc::ServerWriter<test::EchoResponse>* writer) override {
    test::EchoResponse response;
    response.set_text(request->text());
    for (int i = 0; i < request->repeat(); ++i) {
      if (context->IsCancelled()) return grpc::Status::CANCELLED;
      if (i > 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      writer->Write(response);
    }
    return grpc::Status::OK;
  }
};

// The value of the sample of `family` whose labels include `labels`: counter or gauge value, or the
// histogram's sample count. nullopt when there is no such sample.
std::optional<double> Sample(const std::vector<prometheus::MetricFamily>& families, const std::string& family,
                             const Labels& labels) {
  for (const prometheus::MetricFamily& f : families) {
    if (f.name != family) continue;
    for (const prometheus::ClientMetric& metric : f.metric) {
      Labels have;
      for (const prometheus::ClientMetric::Label& label : metric.label) have[label.name] = label.value;
      bool match = true;
      for (const auto& [name, value] : labels) match = match && have.count(name) && have[name] == value;
      if (!match) continue;
      switch (f.type) {
        case prometheus::MetricType::Counter: return metric.counter.value;
        case prometheus::MetricType::Gauge: return metric.gauge.value;
        case prometheus::MetricType::Histogram: return static_cast<double>(metric.histogram.sample_count);
        default: return std::nullopt;
      }
    }
  }
  return std::nullopt;
}

// The value on the text-format line `name{labels...} value` holding every one of `labels`.
std::optional<double> TextSample(const std::string& text, const std::string& name, const Labels& labels) {
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind(name + "{", 0) != 0 && line.rfind(name + " ", 0) != 0) continue;
    bool match = true;
    for (const auto& [key, value] : labels) match = match && line.find(key + "=\"" + value + "\"") != std::string::npos;
    if (match) return std::stod(line.substr(line.rfind(' ') + 1));
  }
  return std::nullopt;
}

Labels Method(const std::string& method, const std::string& type) {
  return {{"grpc_service", kEcho}, {"grpc_method", method}, {"grpc_type", type}};
}

Labels WithCode(Labels labels, const std::string& code) {
  labels["grpc_code"] = code;
  return labels;
}

class MetricsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(grpc_metrics_.AddService(kEcho).ok());
    StartServer(grpc_metrics_);
  }
  void TearDown() override {
    if (server_ != nullptr) server_->Shutdown(In(std::chrono::seconds(5)));
  }
  // (Re)starts the echo server recording into `metrics`.
  void StartServer(GrpcServerMetrics& metrics) {
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(&service_);
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    interceptors.push_back(metrics.NewInterceptorFactory());
    builder.experimental().SetInterceptorCreators(std::move(interceptors));
    if (server_ != nullptr) server_->Shutdown(In(std::chrono::seconds(5)));
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    stub_ = test::Echo::NewStub(
        grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
  }

  grpc::Status Call(bool write, const std::string& text) {
    grpc::ClientContext context;
    context.set_deadline(In(std::chrono::seconds(5)));
    test::EchoRequest request;
    request.set_text(text);
    test::EchoResponse response;
    return write ? stub_->Write(&context, request, &response) : stub_->Read(&context, request, &response);
  }

  // Reads a whole Stream of `repeat` messages; returns how many arrived.
  int StreamAll(int repeat) {
    grpc::ClientContext context;
    context.set_deadline(In(std::chrono::seconds(5)));
    test::EchoRequest request;
    request.set_text("s");
    request.set_repeat(repeat);
    auto reader = stub_->Stream(&context, request);
    test::EchoResponse response;
    int n = 0;
    while (reader->Read(&response)) ++n;
    EXPECT_TRUE(reader->Finish().ok());
    return n;
  }

  double Value(const std::string& family, const Labels& labels) {
    std::optional<double> value = Sample(registry_->Collect(), family, labels);
    EXPECT_TRUE(value.has_value()) << family << " has no series for the labels";
    return value.value_or(-1);
  }

  std::shared_ptr<prometheus::Registry> registry_ = std::make_shared<prometheus::Registry>();
  GrpcServerMetrics grpc_metrics_{*registry_};
  EchoService service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<test::Echo::Stub> stub_;
};

// Before any call every method has its started, handled (all 17 codes) and histogram series at 0.
TEST_F(MetricsTest, SeriesArePreCreatedAtZero) {
  const std::vector<std::string> codes = {"OK",       "Canceled",          "Unknown",          "InvalidArgument",
                                          "DeadlineExceeded", "NotFound", "AlreadyExists",  "PermissionDenied",
                                          "ResourceExhausted", "FailedPrecondition", "Aborted", "OutOfRange",
                                          "Unimplemented", "Internal", "Unavailable", "DataLoss", "Unauthenticated"};
  const auto families = registry_->Collect();
  for (const auto& [method, type] : {std::pair{"Read", "unary"}, {"Write", "unary"}, {"Stream", "server_stream"}}) {
    const Labels labels = Method(method, type);
    EXPECT_EQ(Sample(families, "grpc_server_started_total", labels), 0.0) << method;
    EXPECT_EQ(Sample(families, "grpc_server_handling_seconds", labels), 0.0) << method;
    for (const std::string& code : codes) {
      EXPECT_EQ(Sample(families, "grpc_server_handled_total", WithCode(labels, code)), 0.0) << method << " " << code;
    }
  }
  // Exactly those 17 codes per method, no more.
  std::set<std::string> stream_codes;
  for (const auto& family : families) {
    if (family.name != "grpc_server_handled_total") continue;
    for (const auto& metric : family.metric) {
      Labels have;
      for (const auto& label : metric.label) have[label.name] = label.value;
      if (have["grpc_method"] == "Stream") stream_codes.insert(have["grpc_code"]);
    }
  }
  EXPECT_EQ(stream_codes, std::set<std::string>(codes.begin(), codes.end()));
  // The wrong type label is not there.
  EXPECT_FALSE(Sample(families, "grpc_server_started_total", Method("Stream", "unary")).has_value());
}

// Unary calls count started, handled by code, and one histogram observation each.
TEST_F(MetricsTest, UnaryCallsAreCountedByCode) {
  ASSERT_TRUE(Call(false, "a").ok());
  ASSERT_TRUE(Call(false, "b").ok());
  ASSERT_TRUE(Call(true, "c").ok());
  ASSERT_EQ(Call(true, "").error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  EXPECT_EQ(Value("grpc_server_started_total", Method("Read", "unary")), 2);
  EXPECT_EQ(Value("grpc_server_handled_total", WithCode(Method("Read", "unary"), "OK")), 2);
  EXPECT_EQ(Value("grpc_server_handling_seconds", Method("Read", "unary")), 2);
  EXPECT_EQ(Value("grpc_server_started_total", Method("Write", "unary")), 2);
  EXPECT_EQ(Value("grpc_server_handled_total", WithCode(Method("Write", "unary"), "OK")), 1);
  EXPECT_EQ(Value("grpc_server_handled_total", WithCode(Method("Write", "unary"), "InvalidArgument")), 1);
  EXPECT_EQ(Value("grpc_server_handling_seconds", Method("Write", "unary")), 2);
  EXPECT_EQ(Value("grpc_server_handled_total", WithCode(Method("Read", "unary"), "InvalidArgument")), 0);
  EXPECT_EQ(Value("grpc_server_started_total", Method("Stream", "server_stream")), 0);
}

// A server-streaming call is one started and one handled, however many messages it sends.
TEST_F(MetricsTest, StreamingCallIsCountedOnce) {
  EXPECT_EQ(StreamAll(3), 3);
  EXPECT_EQ(Value("grpc_server_started_total", Method("Stream", "server_stream")), 1);
  EXPECT_EQ(Value("grpc_server_handled_total", WithCode(Method("Stream", "server_stream"), "OK")), 1);
  EXPECT_EQ(Value("grpc_server_handling_seconds", Method("Stream", "server_stream")), 1);
}

// A stream the client abandons (deadline) is still handled: as Canceled or DeadlineExceeded, not lost.
TEST_F(MetricsTest, AbandonedStreamIsCountedAsHandled) {
  {
    grpc::ClientContext context;
    context.set_deadline(In(std::chrono::milliseconds(200)));
    test::EchoRequest request;
    request.set_repeat(1000000);
    auto reader = stub_->Stream(&context, request);
    test::EchoResponse response;
    ASSERT_TRUE(reader->Read(&response));
    while (reader->Read(&response)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  }
  const Labels stream = Method("Stream", "server_stream");
  auto abandoned = [&] {
    const auto families = registry_->Collect();
    return Sample(families, "grpc_server_handled_total", WithCode(stream, "Canceled")).value_or(0) +
           Sample(families, "grpc_server_handled_total", WithCode(stream, "DeadlineExceeded")).value_or(0);
  };
  // The server notices the cancellation asynchronously.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (abandoned() < 1 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(abandoned(), 1);
  EXPECT_EQ(Value("grpc_server_handled_total", WithCode(stream, "OK")), 0);
  EXPECT_EQ(Value("grpc_server_started_total", stream), 1);
  EXPECT_EQ(Value("grpc_server_handling_seconds", stream), 1);
}

// Services missing from the descriptor pool are NOT_FOUND; calls to methods never added leave no series.
TEST_F(MetricsTest, UnknownServiceAndUnaddedMethods) {
  const absl::Status status = grpc_metrics_.AddService("sitenav.test.Missing");
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(status.message()), HasSubstr("sitenav.test.Missing"));
  EXPECT_EQ(grpc_metrics_.Find("/sitenav.test.Missing/Read"), nullptr);
  EXPECT_NE(grpc_metrics_.Find("/sitenav.test.Echo/Read"), nullptr);

  // A second GrpcServerMetrics, on its own registry, that knows only Read.
  prometheus::Registry read_registry;
  GrpcServerMetrics only_read(read_registry);
  only_read.AddMethod("/sitenav.test.Echo/Read", GrpcType::kUnary);
  StartServer(only_read);
  ASSERT_TRUE(Call(true, "w").ok());
  ASSERT_TRUE(Call(false, "r").ok());
  const auto families = read_registry.Collect();
  EXPECT_EQ(Sample(families, "grpc_server_started_total", Method("Read", "unary")), 1.0);
  EXPECT_EQ(Sample(families, "grpc_server_handled_total", WithCode(Method("Read", "unary"), "OK")), 1.0);
  EXPECT_FALSE(Sample(families, "grpc_server_started_total", {{"grpc_method", "Write"}}).has_value());
  EXPECT_FALSE(Sample(families, "grpc_server_handled_total", {{"grpc_method", "Write"}}).has_value());
  server_->Shutdown(In(std::chrono::seconds(5)));
  server_.reset();  // before only_read goes away
}

// sitenav_build_info is 1 with the compiled version; sitenav_service_serving follows SetServing.
TEST_F(MetricsTest, ServiceInfoMetrics) {
  ServiceInfoMetrics info(*registry_, "echo");
  EXPECT_FALSE(SitenavVersion().empty());
  EXPECT_EQ(Value("sitenav_build_info", {{"service", "echo"},
                                         {"version", std::string(SitenavVersion())},
                                         {"git_revision", std::string(SitenavGitRevision())}}),
            1);
  EXPECT_EQ(Value("sitenav_service_serving", {{"service", "echo"}}), 0);
  info.SetServing(true);
  EXPECT_EQ(Value("sitenav_service_serving", {{"service", "echo"}}), 1);
  info.SetServing(false);
  EXPECT_EQ(Value("sitenav_service_serving", {{"service", "echo"}}), 0);
}

// Runs `promtool check metrics` on `text`; its exit status and output.
std::pair<int, std::string> Promtool(const std::string& text) {
  char path[] = "/tmp/sitenav_metrics_XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) return {-1, "mkstemp failed"};
  FILE* file = fdopen(fd, "w");
  std::fwrite(text.data(), 1, text.size(), file);
  std::fclose(file);
  const std::string command = std::string("promtool check metrics < ") + path + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[512];
  while (pipe != nullptr && std::fgets(buffer, sizeof(buffer), pipe) != nullptr) output += buffer;
  const int status = pipe == nullptr ? -1 : pclose(pipe);
  std::remove(path);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
}

// GET /metrics serves the gRPC series with their values, process_* metrics and valid exposition text.
TEST_F(MetricsTest, EndpointServesSeriesAndProcessMetrics) {
  ServiceInfoMetrics info(*registry_, "echo");
  info.SetServing(true);
  ASSERT_TRUE(Call(false, "x").ok());
  auto endpoint = MetricsEndpoint::Start("127.0.0.1:0", registry_);
  ASSERT_TRUE(endpoint.ok()) << endpoint.status();
  ASSERT_GT((*endpoint)->port(), 0);
  EXPECT_EQ(&(*endpoint)->registry(), registry_.get());
  auto body = testing::HttpGet("http://127.0.0.1:" + std::to_string((*endpoint)->port()) + "/metrics");
  ASSERT_TRUE(body.ok()) << body.status();

  EXPECT_EQ(TextSample(*body, "grpc_server_started_total", Method("Read", "unary")), 1.0);
  EXPECT_EQ(TextSample(*body, "grpc_server_handled_total", WithCode(Method("Read", "unary"), "OK")), 1.0);
  EXPECT_EQ(TextSample(*body, "grpc_server_handling_seconds_count", Method("Read", "unary")), 1.0);
  EXPECT_EQ(TextSample(*body, "grpc_server_started_total", Method("Stream", "server_stream")), 0.0);
  EXPECT_EQ(TextSample(*body, "sitenav_service_serving", {{"service", "echo"}}), 1.0);
  EXPECT_THAT(*body, HasSubstr("# TYPE grpc_server_handling_seconds histogram"));

  const std::optional<double> cpu = TextSample(*body, "process_cpu_seconds_total", {});
  ASSERT_TRUE(cpu.has_value());
  EXPECT_GE(*cpu, 0.0);
  const std::optional<double> rss = TextSample(*body, "process_resident_memory_bytes", {});
  ASSERT_TRUE(rss.has_value());
  EXPECT_GT(*rss, 1e6);  // a gRPC test binary holds more than a megabyte
  const std::optional<double> start = TextSample(*body, "process_start_time_seconds", {});
  ASSERT_TRUE(start.has_value());
  const double now_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  EXPECT_LE(*start, now_s);
  EXPECT_GT(*start, now_s - 3600);
  const std::optional<double> fds = TextSample(*body, "process_open_fds", {});
  ASSERT_TRUE(fds.has_value());
  EXPECT_GE(*fds, 3);
  struct rlimit limit {};
  ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &limit), 0);
  EXPECT_EQ(TextSample(*body, "process_max_fds", {}), static_cast<double>(limit.rlim_cur));

  auto [exit_code, output] = Promtool(*body);
  EXPECT_EQ(exit_code, 0) << output;
  // The checker is not vacuous: a malformed body fails it.
  EXPECT_NE(Promtool("grpc_server_started_total{grpc_method=\"Read\" 1\n").first, 0);
}

// A port already in use is UNAVAILABLE, naming the address.
TEST_F(MetricsTest, OccupiedPortIsUnavailable) {
  auto first = MetricsEndpoint::Start("127.0.0.1:0", registry_);
  ASSERT_TRUE(first.ok()) << first.status();
  const std::string address = "127.0.0.1:" + std::to_string((*first)->port());
  auto second = MetricsEndpoint::Start(address, registry_);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(second.status().message()), HasSubstr(address));
}

}  // namespace
}  // namespace sitenav
