// The contract every SiteNav service binary keeps, checked against the real binary on free ports:
// health, reflection, Diagnostics, metrics (promtool-clean, per-method series), UNIMPLEMENTED for unknown
// methods, no crash on any RPC of its contract, and a graceful drain on SIGTERM.
//
// Target mode (SITENAV_CONTRACT_TARGET=1, what tests/contract/run sets): instead of starting the binary,
// check the service already running at SITENAV_<SERVICE>_ADDR (a native or compose stack, a deployment).
// Its /metrics is at SITENAV_<SERVICE>_METRICS_ADDR, else the gRPC host with the metrics_port the server
// reports in GetServerInfo. Counters are compared before and after a call (others may call too), and the
// SIGTERM tests are skipped: they stop the server.
#include <signal.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <future>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/config.h"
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

bool TargetMode() {
  const char* target = std::getenv("SITENAV_CONTRACT_TARGET");
  return target != nullptr && *target != '\0' && std::string(target) != "0";
}

std::chrono::system_clock::time_point In(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(std::chrono::duration<double>(seconds));
}

class ContractTest : public ::testing::TestWithParam<ServiceSpec> {
 protected:
  void SetUp() override {
    if (TargetMode()) {
      ConnectToTarget();
    } else {
      StartService({});
    }
  }

  // SITENAV_<NAME><suffix> of the environment, or "".
  std::string TargetVariable(const std::string& suffix, std::string* name = nullptr) {
    std::string variable = absl::StrCat("SITENAV_", GetParam().name, suffix);
    for (char& c : variable) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    if (name != nullptr) *name = variable;
    const char* value = std::getenv(variable.c_str());
    return value == nullptr ? "" : value;
  }

  void ConnectToTarget() {
    std::string variable;
    grpc_address_ = TargetVariable("_ADDR", &variable);
    if (grpc_address_.empty()) grpc_address_ = PeerAddress(GetParam().name);
    if (grpc_address_.empty()) grpc_address_ = absl::StrCat("127.0.0.1:", GetParam().grpc_port);
    channel_ = grpc::CreateChannel(grpc_address_, grpc::InsecureChannelCredentials());
    health_ = grpc::health::v1::Health::NewStub(channel_);
    // One wait per service: once a target did not come up, its other tests fail at once.
    static std::set<std::string>* unreachable = new std::set<std::string>();
    ASSERT_FALSE(unreachable->count(grpc_address_)) << GetParam().name << " at " << grpc_address_
                                                    << " was not SERVING in an earlier test";
    if (!WaitForServing(absl::Seconds(10))) {
      unreachable->insert(grpc_address_);
      FAIL() << GetParam().name << " at " << grpc_address_ << " is not SERVING after 10 s (" << variable
             << " names the address)";
    }
  }

  // host:port of the service's /metrics.
  std::string MetricsAddress() {
    if (process_) return absl::StrCat("127.0.0.1:", process_->metrics_port());
    std::string variable;
    if (std::string value = TargetVariable("_METRICS_ADDR", &variable); !value.empty()) return value;
    auto stub = v1::Diagnostics::NewStub(channel_);
    grpc::ClientContext context;
    context.set_deadline(In(3));
    v1::GetServerInfoResponse info;
    grpc::Status status = stub->GetServerInfo(&context, {}, &info);
    EXPECT_TRUE(status.ok()) << "GetServerInfo: " << status.error_message();
    const std::string host = grpc_address_.substr(0, grpc_address_.rfind(':'));
    auto port = info.config().find("metrics_port");
    EXPECT_NE(port, info.config().end()) << "GetServerInfo has no metrics_port; set " << variable;
    return absl::StrCat(host, ":", port == info.config().end() ? "9100" : port->second);
  }

  void StartService(const std::vector<std::string>& args) {
    process_ = std::make_unique<ServiceProcess>();
    absl::Status started = process_->Start(GetParam().binary, args);
    ASSERT_TRUE(started.ok()) << started;
    grpc_address_ = process_->grpc_address();
    channel_ = grpc::CreateChannel(grpc_address_, grpc::InsecureChannelCredentials());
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
    auto body = HttpGet(absl::StrCat("http://", MetricsAddress(), "/metrics"));
    EXPECT_TRUE(body.ok()) << body.status();
    return body.ok() ? *body : "";
  }

  std::unique_ptr<ServiceProcess> process_;  // null in target mode
  std::string grpc_address_;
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
  if (process_) {
    EXPECT_FALSE(process_->WaitForExit(absl::ZeroDuration())) << "the service exited";
  }
  EXPECT_EQ(Check(""), HealthCheckResponse::SERVING);
}

TEST_P(ContractTest, MetricsHoldPerMethodSeriesAndPassPromtool) {
  // A running target has served calls before: its counters must grow by at least one Ping.
  const bool target = TargetMode();
  std::string text = target ? Metrics() : "";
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
  std::vector<std::string> ping_ok = ping;
  ping_ok.push_back("grpc_code=\"OK\"");
  const double started_before = std::max(0.0, value_of("grpc_server_started_total", ping));
  const double handled_before = std::max(0.0, value_of("grpc_server_handled_total", ping_ok));
  const double count_before = std::max(0.0, value_of("grpc_server_handling_seconds_count", ping));
  ASSERT_TRUE(Ping(0, "hello").ok());
  text = Metrics();
  if (target) {
    EXPECT_GE(value_of("grpc_server_started_total", ping), started_before + 1);
    EXPECT_GE(value_of("grpc_server_handled_total", ping_ok), handled_before + 1);
    EXPECT_GE(value_of("grpc_server_handling_seconds_count", ping), count_before + 1);
  } else {
    EXPECT_EQ(value_of("grpc_server_started_total", ping), 1);
    EXPECT_EQ(value_of("grpc_server_handled_total", ping_ok), 1);
    EXPECT_EQ(value_of("grpc_server_handling_seconds_count", ping), 1);
  }
  // Series of the service's own methods exist before any call.
  const google::protobuf::ServiceDescriptor* service = ReflectedService();
  ASSERT_NE(service, nullptr);
  for (int i = 0; i < service->method_count(); ++i) {
    const double started = value_of("grpc_server_started_total",
                                    {absl::StrCat("grpc_service=\"", GetParam().grpc_service, "\""),
                                     absl::StrCat("grpc_method=\"", service->method(i)->name(), "\"")});
    if (target) {
      EXPECT_GE(started, 0) << service->method(i)->name();
    } else {
      EXPECT_EQ(started, 0) << service->method(i)->name();
    }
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
  if (!process_) GTEST_SKIP() << "target mode: the drain test stops the server, so it runs on own processes only";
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
  if (!process_) GTEST_SKIP() << "target mode: the SIGTERM test stops the server, so it runs on own processes only";
  const auto signalled = std::chrono::steady_clock::now();
  process_->Signal(SIGTERM);
  std::optional<int> code = process_->WaitForExit(absl::Seconds(5));
  ASSERT_TRUE(code.has_value()) << "still running 5 s after SIGTERM; stderr:\n" << process_->Stderr();
  EXPECT_EQ(*code, 0);
  EXPECT_LT(std::chrono::steady_clock::now() - signalled, std::chrono::seconds(2)) << process_->Stderr();
}

TEST_P(ContractTest, PortOutsideTheTcpRangeIsRefusedAtStartUp) {
  if (!process_) GTEST_SKIP() << "target mode: start-up flags are checked on own processes only";
  for (const char* flag : {"--grpc_port", "--metrics_port"}) {
    SCOPED_TRACE(flag);
    ServiceProcess bad;
    // A port number past 65535 once wrapped around to another port and the service ran there.
    const absl::Status started = bad.Start(GetParam().binary, {std::string(flag) + "=70000"}, absl::Seconds(5));
    EXPECT_FALSE(started.ok()) << "started on " << bad.grpc_port();
    const std::optional<int> code = bad.WaitForExit(absl::Seconds(5));
    ASSERT_TRUE(code.has_value()) << "still running with " << flag << "=70000";
    EXPECT_EQ(*code, 2) << bad.Stderr();
    EXPECT_NE(bad.Stderr().find(flag), std::string::npos) << bad.Stderr();
    EXPECT_NE(bad.Stderr().find("70000"), std::string::npos) << bad.Stderr();
  }
}

INSTANTIATE_TEST_SUITE_P(Services, ContractTest, ::testing::ValuesIn(kServices),
                         [](const ::testing::TestParamInfo<ServiceSpec>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace sitenav
