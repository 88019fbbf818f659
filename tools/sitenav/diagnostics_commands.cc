// sitenav services | info | ping | reflect: who the servers are and how they answer.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "common/client.h"
#include "common/services.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "grpcpp/client_context.h"
#include "sitenav/v1/diagnostics.grpc.pb.h"
#include "tools/sitenav/commands.h"

ABSL_DECLARE_FLAG(double, timeout_s);
ABSL_FLAG(int, count, 5, "ping: how many round trips");
ABSL_FLAG(double, delay_s, 0.0, "ping: how long the server waits before each answer, in seconds");

namespace sitenav::cli {
namespace {

// The single target of a command that takes exactly one.
bool OneTarget(const char* command, const std::vector<std::string>& args, Target* target) {
  std::vector<Target> targets;
  if (args.size() != 1) {
    std::fprintf(stderr, "sitenav %s: give one SERVICE or HOST:PORT\n", command);
    return false;
  }
  if (!ResolveTargets(args, &targets)) return false;
  *target = targets.front();
  return true;
}

std::unique_ptr<v1::Diagnostics::Stub> DiagnosticsStub(const Target& target) {
  auto channel = NewChannel(target.address);
  if (!channel.ok()) {
    std::fprintf(stderr, "sitenav: %s\n", channel.status().ToString().c_str());
    return nullptr;
  }
  return v1::Diagnostics::NewStub(*channel);
}

int Fail(const char* command, const Target& target, const grpc::Status& status) {
  std::fprintf(stderr, "sitenav %s: %s (%s): error %d: %s\n", command, target.label.c_str(), target.address.c_str(),
               static_cast<int>(status.error_code()), status.error_message().c_str());
  return 1;
}

}  // namespace

int RunServices(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::fprintf(stderr, "sitenav services: takes no arguments\n");
    return 2;
  }
  // Plain columns, read by tools/stack: name binary grpc_port metrics_port grpc_service.
  for (const ServiceSpec& spec : kServices) {
    std::printf("%s %s %d %d %s\n", spec.name, spec.binary, spec.grpc_port, spec.metrics_port, spec.grpc_service);
  }
  return 0;
}

int RunInfo(const std::vector<std::string>& args) {
  Target target;
  if (!OneTarget("info", args, &target)) return 2;
  auto stub = DiagnosticsStub(target);
  if (stub == nullptr) return 2;
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_timeout_s)));
  v1::GetServerInfoResponse info;
  grpc::Status status = stub->GetServerInfo(&context, v1::GetServerInfoRequest(), &info);
  if (!status.ok()) return Fail("info", target, status);
  std::printf("service       %s\nversion       %s (%s)\nuptime_s      %.1f\nready         %s\n", info.service().c_str(),
              info.version().c_str(), info.git_revision().c_str(), info.uptime_s(), info.ready() ? "yes" : "no");
  for (const std::string& name : info.grpc_services()) std::printf("grpc_service  %s\n", name.c_str());
  std::vector<std::pair<std::string, std::string>> config(info.config().begin(), info.config().end());
  std::sort(config.begin(), config.end());
  for (const auto& [key, value] : config) std::printf("config        %s=%s\n", key.c_str(), value.c_str());
  return 0;
}

int RunPing(const std::vector<std::string>& args) {
  Target target;
  if (!OneTarget("ping", args, &target)) return 2;
  auto stub = DiagnosticsStub(target);
  if (stub == nullptr) return 2;
  const int count = std::max(1, absl::GetFlag(FLAGS_count));
  std::vector<double> rtts_ms;
  for (int i = 0; i < count; ++i) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_timeout_s) + absl::GetFlag(FLAGS_delay_s)));
    v1::PingRequest request;
    request.set_delay_s(absl::GetFlag(FLAGS_delay_s));
    v1::PingResponse response;
    const auto start = std::chrono::steady_clock::now();
    grpc::Status status = stub->Ping(&context, request, &response);
    if (!status.ok()) return Fail("ping", target, status);
    rtts_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    std::printf("%s: round trip %.3f ms (server waited %.3f s)\n", target.label.c_str(), rtts_ms.back(),
                response.waited_s());
  }
  std::sort(rtts_ms.begin(), rtts_ms.end());
  std::printf("%d round trips: min %.3f ms, median %.3f ms, max %.3f ms\n", count, rtts_ms.front(),
              rtts_ms[rtts_ms.size() / 2], rtts_ms.back());
  return 0;
}

int RunReflect(const std::vector<std::string>& args) {
  Target target;
  if (!OneTarget("reflect", args, &target)) return 2;
  auto channel = NewChannel(target.address);
  if (!channel.ok()) {
    std::fprintf(stderr, "sitenav reflect: %s\n", channel.status().ToString().c_str());
    return 2;
  }
  auto stub = grpc::reflection::v1alpha::ServerReflection::NewStub(*channel);
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_timeout_s)));
  auto stream = stub->ServerReflectionInfo(&context);
  grpc::reflection::v1alpha::ServerReflectionRequest request;
  request.set_list_services("");
  grpc::reflection::v1alpha::ServerReflectionResponse response;
  if (!stream->Write(request) || !stream->WritesDone() || !stream->Read(&response)) {
    return Fail("reflect", target, stream->Finish());
  }
  grpc::reflection::v1alpha::ServerReflectionResponse rest;
  while (stream->Read(&rest)) {
  }
  grpc::Status status = stream->Finish();
  if (!status.ok()) return Fail("reflect", target, status);
  std::vector<std::string> names;
  for (const auto& service : response.list_services_response().service()) names.push_back(service.name());
  std::sort(names.begin(), names.end());
  for (const std::string& name : names) std::printf("%s\n", name.c_str());
  return 0;
}

}  // namespace sitenav::cli
