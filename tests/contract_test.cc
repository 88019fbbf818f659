// The contract every SiteNav service binary keeps, checked against the real binary on free ports:
// health, reflection, Diagnostics, metrics (promtool-clean, per-method series), UNIMPLEMENTED for unknown
// methods, no crash on any RPC of its contract, and a graceful drain on SIGTERM.
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <future>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/services.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor.pb.h"
#include "google/protobuf/descriptor_database.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "grpcpp/generic/generic_stub.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "sitenav/v1/diagnostics.grpc.pb.h"
#include "tests/support/http_get.h"
#include "tests/support/service_process.h"


namespace sitenav {
namespace {

using grpc::health::v1::HealthCheckResponse;
using testing::HttpGet;
using testing::ServiceProcess;

// An empty message on the wire (a default-constructed ByteBuffer is not a valid message).
grpc::ByteBuffer EmptyMessage() {
  grpc::Slice slice("");
  return grpc::ByteBuffer(&slice, 1);
}

std::chrono::system_clock::time_point In(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(std::chrono::duration<double>(seconds));
}

class ContractTest : public ::testing::TestWithParam<ServiceSpec> {
 protected:
  void SetUp() override { StartService({}); }

  void StartService(const std::vector<std::string>& args) {
    process_ = std::make_unique<ServiceProcess>();
    absl::Status started = process_->Start(GetParam().binary, args);
    ASSERT_TRUE(started.ok()) << started;
    channel_ = grpc::CreateChannel(process_->grpc_address(), grpc::InsecureChannelCredentials());
    health_ = grpc::health::v1::Health::NewStub(channel_);
    ASSERT_TRUE(WaitForServing(absl::Seconds(5))) << process_->Stderr();
  }

  HealthCheckResponse::ServingStatus Check(const std::string& service) {
    grpc::ClientContext context;
    context.set_deadline(In(1));
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    HealthCheckResponse response;
    return health_->Check(&context, request, &response).ok() ? response.status() : HealthCheckResponse::UNKNOWN;
  }

  bool WaitForServing(absl::Duration timeout) {
    const absl::Time deadline = absl::Now() + timeout;
    while (absl::Now() < deadline) {
      if (Check("") == HealthCheckResponse::SERVING) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

  grpc::Status Ping(double delay_s, std::string payload = "") {
    auto stub = v1::Diagnostics::NewStub(channel_);
    grpc::ClientContext context;
    context.set_deadline(In(delay_s + 10));
    v1::PingRequest request;
    request.set_delay_s(delay_s);
    request.set_payload(payload);
    v1::PingResponse response;
    grpc::Status status = stub->Ping(&context, request, &response);
    if (status.ok() && response.payload() != payload) return grpc::Status(grpc::StatusCode::DATA_LOSS, "payload");
    return status;
  }

  // The service's descriptor as its server describes it through reflection (file and dependencies).
  const google::protobuf::ServiceDescriptor* ReflectedService() {
    auto stub = grpc::reflection::v1alpha::ServerReflection::NewStub(channel_);
    grpc::ClientContext context;
    context.set_deadline(In(3));
    auto stream = stub->ServerReflectionInfo(&context);
    grpc::reflection::v1alpha::ServerReflectionRequest request;
    request.set_file_containing_symbol(GetParam().grpc_service);
    grpc::reflection::v1alpha::ServerReflectionResponse response;
    if (!stream->Write(request) || !stream->WritesDone() || !stream->Read(&response)) return nullptr;
    while (stream->Read(&request_sink_)) {
    }
    if (!stream->Finish().ok()) return nullptr;
    database_ = std::make_unique<google::protobuf::SimpleDescriptorDatabase>();
    for (const std::string& bytes : response.file_descriptor_response().file_descriptor_proto()) {
      google::protobuf::FileDescriptorProto file;
      if (!file.ParseFromString(bytes) || !database_->Add(file)) return nullptr;
    }
    pool_ = std::make_unique<google::protobuf::DescriptorPool>(database_.get());
    return pool_->FindServiceByName(GetParam().grpc_service);
  }

  std::string Metrics() {
    auto body = HttpGet(absl::StrCat("http://127.0.0.1:", process_->metrics_port(), "/metrics"));
    EXPECT_TRUE(body.ok()) << body.status();
    return body.ok() ? *body : "";
  }

  std::unique_ptr<ServiceProcess> process_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<grpc::health::v1::Health::Stub> health_;
  std::unique_ptr<google::protobuf::SimpleDescriptorDatabase> database_;
  std::unique_ptr<google::protobuf::DescriptorPool> pool_;
  grpc::reflection::v1alpha::ServerReflectionResponse request_sink_;
};

TEST_P(ContractTest, HealthIsServingForTheServerAndItsServices) {
  EXPECT_EQ(Check(""), HealthCheckResponse::SERVING);
  EXPECT_EQ(Check(GetParam().grpc_service), HealthCheckResponse::SERVING);
  EXPECT_EQ(Check(kDiagnosticsService), HealthCheckResponse::SERVING);
  grpc::ClientContext context;
  context.set_deadline(In(1));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service("sitenav.v1.NoSuchService");
  HealthCheckResponse response;
  EXPECT_EQ(health_->Check(&context, request, &response).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_P(ContractTest, ReflectionListsItsServices) {
  auto stub = grpc::reflection::v1alpha::ServerReflection::NewStub(channel_);
  grpc::ClientContext context;
  context.set_deadline(In(3));
  auto stream = stub->ServerReflectionInfo(&context);
  grpc::reflection::v1alpha::ServerReflectionRequest request;
  request.set_list_services("");
  ASSERT_TRUE(stream->Write(request));
  grpc::reflection::v1alpha::ServerReflectionResponse listed;
  ASSERT_TRUE(stream->Read(&listed));
  // The service's file descriptor is there too, so tools like grpcurl can call it.
  request.set_file_containing_symbol(GetParam().grpc_service);
  ASSERT_TRUE(stream->Write(request));
  grpc::reflection::v1alpha::ServerReflectionResponse file;
  ASSERT_TRUE(stream->Read(&file));
  stream->WritesDone();
  ASSERT_TRUE(stream->Finish().ok());

  std::set<std::string> names;
  for (const auto& service : listed.list_services_response().service()) names.insert(service.name());
  EXPECT_TRUE(names.count(GetParam().grpc_service)) << GetParam().grpc_service;
  EXPECT_TRUE(names.count(kDiagnosticsService));
  EXPECT_TRUE(names.count("grpc.health.v1.Health"));
  EXPECT_TRUE(names.count("grpc.reflection.v1alpha.ServerReflection"));
  EXPECT_GT(file.file_descriptor_response().file_descriptor_proto_size(), 0);
  const google::protobuf::ServiceDescriptor* service = ReflectedService();
  ASSERT_NE(service, nullptr) << "reflection does not describe " << GetParam().grpc_service;
  EXPECT_GT(service->method_count(), 0);
}

TEST_P(ContractTest, UnknownMethodsAnswerUnimplemented) {
  grpc::GenericStub generic(channel_);
  for (const std::string& method : {absl::StrCat("/", GetParam().grpc_service, "/NoSuchMethod"),
                                    std::string("/sitenav.v1.NoSuchService/Get")}) {
    grpc::ClientContext context;
    context.set_deadline(In(3));
    grpc::ByteBuffer request = EmptyMessage();
    grpc::ByteBuffer response;
    std::promise<grpc::Status> done;
    generic.UnaryCall(&context, method, grpc::StubOptions(), &request, &response,
                      [&done](grpc::Status status) { done.set_value(status); });
    EXPECT_EQ(done.get_future().get().error_code(), grpc::StatusCode::UNIMPLEMENTED) << method;
  }
}

// Every unary RPC of the contract, called with an empty request, answers with a deliberate status
// (UNIMPLEMENTED until its issue lands, then a validation error or a result), never a crash.
TEST_P(ContractTest, EveryUnaryRpcOfTheContractAnswers) {
  const google::protobuf::ServiceDescriptor* service = ReflectedService();
  ASSERT_NE(service, nullptr) << GetParam().grpc_service;
  ASSERT_GT(service->method_count(), 0);
  grpc::GenericStub generic(channel_);
  for (int i = 0; i < service->method_count(); ++i) {
    const google::protobuf::MethodDescriptor* method = service->method(i);
    if (method->client_streaming() || method->server_streaming()) continue;
    grpc::ClientContext context;
    context.set_deadline(In(5));
    grpc::ByteBuffer request = EmptyMessage();
    grpc::ByteBuffer response;
    std::promise<grpc::Status> done;
    generic.UnaryCall(&context, absl::StrCat("/", service->full_name(), "/", method->name()), grpc::StubOptions(),
                      &request, &response, [&done](grpc::Status status) { done.set_value(status); });
    grpc::StatusCode code = done.get_future().get().error_code();
    EXPECT_NE(code, grpc::StatusCode::UNKNOWN) << method->full_name();
    EXPECT_NE(code, grpc::StatusCode::INTERNAL) << method->full_name();
    EXPECT_NE(code, grpc::StatusCode::UNAVAILABLE) << method->full_name();
  }
  EXPECT_FALSE(process_->WaitForExit(absl::ZeroDuration())) << "the service exited";
  EXPECT_EQ(Check(""), HealthCheckResponse::SERVING);
}

TEST_P(ContractTest, MetricsHoldPerMethodSeriesAndPassPromtool) {
  ASSERT_TRUE(Ping(0, "hello").ok());
  const std::string text = Metrics();
  auto value_of = [&text](const std::string& name, const std::vector<std::string>& labels) -> double {
    for (absl::string_view line : absl::StrSplit(text, '\n')) {
      if (!absl::StartsWith(line, name + "{")) continue;
      bool all = true;
      for (const std::string& label : labels) all = all && absl::StrContains(line, label);
      if (all) return std::stod(std::string(line.substr(line.rfind(' ') + 1)));
    }
    return -1;
  };
  const std::vector<std::string> ping = {"grpc_service=\"sitenav.v1.Diagnostics\"", "grpc_method=\"Ping\"",
                                         "grpc_type=\"unary\""};
  EXPECT_EQ(value_of("grpc_server_started_total", ping), 1);
  std::vector<std::string> ping_ok = ping;
  ping_ok.push_back("grpc_code=\"OK\"");
  EXPECT_EQ(value_of("grpc_server_handled_total", ping_ok), 1);
  EXPECT_EQ(value_of("grpc_server_handling_seconds_count", ping), 1);
  // Series of the service's own methods exist before any call.
  const google::protobuf::ServiceDescriptor* service = ReflectedService();
  ASSERT_NE(service, nullptr);
  for (int i = 0; i < service->method_count(); ++i) {
    EXPECT_EQ(value_of("grpc_server_started_total",
                       {absl::StrCat("grpc_service=\"", GetParam().grpc_service, "\""),
                        absl::StrCat("grpc_method=\"", service->method(i)->name(), "\"")}),
              0)
        << service->method(i)->name();
  }
  EXPECT_NE(text.find("process_resident_memory_bytes"), std::string::npos);
  EXPECT_NE(text.find(absl::StrCat("sitenav_build_info{")), std::string::npos);
  EXPECT_EQ(value_of("sitenav_service_serving", {}), 1);

  // promtool (Debian's prometheus package) lints the exposition format and naming.
  std::string path = ::testing::TempDir() + "/metrics_" + GetParam().name + ".txt";
  std::ofstream(path) << text;
  std::string command = "promtool check metrics < " + path + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[512];
  while (fgets(buffer, sizeof(buffer), pipe)) output += buffer;
  int status = pclose(pipe);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "promtool check metrics: " << output;
}

TEST_P(ContractTest, SigtermLetsASlowCallFinishThenExitsZero) {
  // Restart with a drain delay so that a health watcher sees NOT_SERVING before calls are refused.
  process_.reset();
  StartService({"--drain_delay_s=0.3", "--shutdown_grace_s=4"});

  grpc::ClientContext watch_context;
  watch_context.set_deadline(In(10));
  grpc::health::v1::HealthCheckRequest watch_request;
  auto watch = health_->Watch(&watch_context, watch_request);
  HealthCheckResponse update;
  ASSERT_TRUE(watch->Read(&update));
  EXPECT_EQ(update.status(), HealthCheckResponse::SERVING);

  std::future<grpc::Status> slow = std::async(std::launch::async, [this] { return Ping(1.5, "slow"); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto signalled = std::chrono::steady_clock::now();
  process_->Signal(SIGTERM);

  ASSERT_TRUE(watch->Read(&update));
  EXPECT_EQ(update.status(), HealthCheckResponse::NOT_SERVING);
  grpc::Status slow_status = slow.get();
  EXPECT_TRUE(slow_status.ok()) << slow_status.error_message();
  std::optional<int> code = process_->WaitForExit(absl::Seconds(5));
  ASSERT_TRUE(code.has_value()) << "still running 5 s after SIGTERM";
  EXPECT_EQ(*code, 0) << process_->Stderr();
  EXPECT_LT(std::chrono::steady_clock::now() - signalled, std::chrono::seconds(5));
  EXPECT_NE(process_->Stderr().find("\"message\":\"stopped\""), std::string::npos);
}

TEST_P(ContractTest, IdleSigtermExitsZeroQuickly) {
  const auto signalled = std::chrono::steady_clock::now();
  process_->Signal(SIGTERM);
  std::optional<int> code = process_->WaitForExit(absl::Seconds(5));
  ASSERT_TRUE(code.has_value()) << "still running 5 s after SIGTERM; stderr:\n" << process_->Stderr();
  EXPECT_EQ(*code, 0);
  EXPECT_LT(std::chrono::steady_clock::now() - signalled, std::chrono::seconds(2)) << process_->Stderr();
}

INSTANTIATE_TEST_SUITE_P(Services, ContractTest, ::testing::ValuesIn(kServices),
                         [](const ::testing::TestParamInfo<ServiceSpec>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace sitenav
