#include "common/service_runtime.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/config.h"
#include "common/diagnostics_service.h"
#include "common/health_service.h"
#include "common/log.h"
#include "common/metrics.h"
#include "common/services.h"
#include "common/transport.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/server.h"
#include "grpcpp/server_builder.h"
#include "grpcpp/support/server_interceptor.h"
#include "prometheus/registry.h"

ABSL_FLAG(std::string, listen_host, "127.0.0.1",
          "Address the gRPC and /metrics ports bind to (0.0.0.0 for every interface, as in containers)");
ABSL_FLAG(int, grpc_port, -1, "gRPC port; -1 = the service's default port, 0 = any free port");
ABSL_FLAG(int, metrics_port, -1, "Port of the Prometheus /metrics endpoint; -1 = the service's default, 0 = any free port");
ABSL_FLAG(double, shutdown_grace_s, 10.0, "Seconds calls in flight get to finish after SIGTERM before they are cancelled");
ABSL_FLAG(double, drain_delay_s, 0.0,
          "Seconds between turning health NOT_SERVING and refusing new calls, so load balancers notice first");
ABSL_FLAG(std::string, log_level, "info", "Lowest level logged: debug, info, warning or error");

namespace sitenav {
namespace {

// Self-pipe the signal handler writes to; Run() reads it.
int g_signal_pipe[2] = {-1, -1};

extern "C" void OnStopSignal(int signo) {
  const unsigned char byte = static_cast<unsigned char>(signo);
  int saved = errno;
  [[maybe_unused]] ssize_t n = ::write(g_signal_pipe[1], &byte, 1);
  errno = saved;
}

void InstallStopSignals() {
  if (g_signal_pipe[0] < 0) {
    if (::pipe2(g_signal_pipe, O_CLOEXEC | O_NONBLOCK) != 0) {
      std::perror("pipe2");
      std::exit(1);
    }
  }
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
  signal(SIGPIPE, SIG_IGN);
}

// Waits up to `timeout_ms` (-1 = forever) for a stop signal; returns its number or 0.
int WaitForStopSignal(int timeout_ms) {
  struct pollfd fd {g_signal_pipe[0], POLLIN, 0};
  while (true) {
    int ready = ::poll(&fd, 1, timeout_ms);
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) return 0;
    unsigned char byte = 0;
    if (::read(g_signal_pipe[0], &byte, 1) == 1) return byte;
  }
}

std::string HostPort(const std::string& host, int port) {
  // IPv6 literals need brackets.
  if (host.find(':') != std::string::npos && host.front() != '[') return absl::StrCat("[", host, "]:", port);
  return absl::StrCat(host, ":", port);
}

}  // namespace

struct ServiceRuntime::State {
  std::vector<std::pair<grpc::Service*, std::string>> services;
  std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
  std::atomic<int> grpc_port{0};
  std::atomic<int> metrics_port{0};
  std::function<void()> on_drain;
};

ServiceRuntime::ServiceRuntime(std::string_view name, int argc, char** argv)
    : spec_(FindService(name)), state_(std::make_unique<State>()) {
  if (spec_ == nullptr) {
    std::fprintf(stderr, "ServiceRuntime: unknown service '%.*s'\n", static_cast<int>(name.size()), name.data());
    std::exit(2);
  }
  InstallStopSignals();
  std::string usage = absl::StrCat("the SiteNav ", spec_->name, " service (", spec_->grpc_service,
                                   ").\nEvery flag can also be set as SITENAV_<FLAG> in the environment.");
  std::vector<char*> positional = ParseConfig(argc, argv, usage);
  log::Level level = log::Level::kInfo;
  if (!log::ParseLevel(absl::GetFlag(FLAGS_log_level), &level)) {
    std::fprintf(stderr, "%s: --log_level: '%s' is not debug, info, warning or error\n", argv[0],
                 absl::GetFlag(FLAGS_log_level).c_str());
    std::exit(2);
  }
  if (positional.size() > 1) {
    std::fprintf(stderr, "%s: unexpected argument '%s' (flags are --name=value)\n", argv[0], positional[1]);
    std::exit(2);
  }
  log::InitLogging(spec_->name, level);
}

ServiceRuntime::~ServiceRuntime() = default;

void ServiceRuntime::AddService(grpc::Service* service) {
  state_->services.emplace_back(service, std::string(spec_->grpc_service));
}

void ServiceRuntime::OnDrain(std::function<void()> hook) { state_->on_drain = std::move(hook); }

prometheus::Registry& ServiceRuntime::metrics() { return *state_->registry; }
int ServiceRuntime::bound_grpc_port() const { return state_->grpc_port.load(); }
int ServiceRuntime::bound_metrics_port() const { return state_->metrics_port.load(); }

int ServiceRuntime::Run(std::function<absl::Status()> warm_up) {
  const std::string host = absl::GetFlag(FLAGS_listen_host);
  int grpc_port = absl::GetFlag(FLAGS_grpc_port);
  if (grpc_port < 0) grpc_port = spec_->grpc_port;
  int metrics_port = absl::GetFlag(FLAGS_metrics_port);
  if (metrics_port < 0) metrics_port = spec_->metrics_port;
  // gRPC would take 127.0.0.1:66056 and listen on another port (the number wraps): refuse instead.
  for (const auto& [flag, port] : {std::pair{"--grpc_port", absl::GetFlag(FLAGS_grpc_port)},
                                   std::pair{"--metrics_port", absl::GetFlag(FLAGS_metrics_port)}}) {
    if (port < -1 || port > 65535) {
      log::Error("bad flag", {{"flag", flag}, {"value", port}, {"error", "not a TCP port: -1, 0 or 1-65535"}});
      return 2;
    }
  }

  std::vector<std::string> names;
  for (const auto& [service, name] : state_->services) names.push_back(name);
  names.emplace_back(kDiagnosticsService);

  GrpcServerMetrics grpc_metrics(*state_->registry);
  for (const std::string& name : names) {
    absl::Status added = grpc_metrics.AddService(name);
    if (!added.ok()) {
      log::Error("cannot describe service", {{"error", added.ToString()}});
      return 1;
    }
  }
  grpc_metrics.AddMethod("/grpc.health.v1.Health/Check", GrpcType::kUnary);
  grpc_metrics.AddMethod("/grpc.health.v1.Health/Watch", GrpcType::kServerStream, /*counts_in_flight=*/false);
  grpc_metrics.AddMethod("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", GrpcType::kBidiStream);
  ServiceInfoMetrics info_metrics(*state_->registry, spec_->name);
  info_metrics.SetServing(false);

  auto credentials = MakeServerCredentials(TlsFilesFromFlags());
  if (!credentials.ok()) {
    log::Error("bad TLS configuration", {{"error", credentials.status().ToString()}});
    return 1;
  }

  HealthService health(names);
  DiagnosticsService diagnostics(std::string(spec_->name), names);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int selected_port = 0;
  builder.AddListeningPort(HostPort(host, grpc_port), *credentials, &selected_port);
  for (const auto& [service, name] : state_->services) builder.RegisterService(service);
  builder.RegisterService(&diagnostics);
  builder.RegisterService(&health);
  ApplyServerTransport(builder);
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
  interceptors.push_back(grpc_metrics.NewInterceptorFactory());
  builder.experimental().SetInterceptorCreators(std::move(interceptors));

  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || selected_port == 0) {
    log::Error("cannot listen for gRPC", {{"address", HostPort(host, grpc_port)}});
    return 1;
  }
  auto endpoint = MetricsEndpoint::Start(HostPort(host, metrics_port), state_->registry);
  if (!endpoint.ok()) {
    log::Error("cannot serve /metrics", {{"error", endpoint.status().ToString()}});
    server->Shutdown(std::chrono::system_clock::now());
    return 1;
  }
  state_->grpc_port = selected_port;
  state_->metrics_port = (*endpoint)->port();
  log::Info("serving", {{"grpc_port", selected_port},
                        {"metrics_port", (*endpoint)->port()},
                        {"listen_host", host},
                        {"tls", !TlsFilesFromFlags().cert_file.empty()},
                        {"version", SitenavVersion()}});

  if (warm_up) {
    absl::Status warmed = warm_up();
    if (!warmed.ok()) {
      log::Error("warm-up failed", {{"error", warmed.ToString()}});
      health.Drain();
      health.EndWatches();
      server->Shutdown(std::chrono::system_clock::now());
      return 1;
    }
  }
  health.SetServing(true);
  diagnostics.SetReady(true);
  info_metrics.SetServing(true);
  log::Info("ready");

  int signo = WaitForStopSignal(-1);
  const double grace_s = absl::GetFlag(FLAGS_shutdown_grace_s);
  log::Info("draining", {{"signal", signo == SIGINT ? "SIGINT" : "SIGTERM"}, {"grace_s", grace_s}});
  health.Drain();
  diagnostics.SetReady(false);
  info_metrics.SetServing(false);
  if (state_->on_drain) state_->on_drain();

  // A second signal while draining ends the process at once.
  std::atomic<bool> stopped{false};
  std::thread second_signal([&stopped] {
    while (!stopped.load()) {
      if (WaitForStopSignal(100) != 0) {
        log::Warning("second stop signal: exiting without waiting for calls in flight");
        std::_Exit(1);
      }
    }
  });

  const double delay_s = absl::GetFlag(FLAGS_drain_delay_s);
  if (delay_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
  health.EndWatches();
  // Calls in flight get the grace period. gRPC's own Shutdown(deadline) would also wait, up to the
  // deadline, for idle client connections to go away, so wait for the calls here and then shut down
  // with a short linger for a call that slips in meanwhile.
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(grace_s));
  while (grpc_metrics.InFlight() > 0 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (grpc_metrics.InFlight() > 0) {
    log::Warning("grace period over; cancelling calls in flight", {{"calls", grpc_metrics.InFlight()}});
  }
  const auto linger = std::min<std::chrono::steady_clock::duration>(
      std::chrono::milliseconds(300), std::max(deadline - std::chrono::steady_clock::now(),
                                               std::chrono::steady_clock::duration::zero()));
  server->Shutdown(std::chrono::system_clock::now() + linger);
  server->Wait();
  stopped = true;
  second_signal.join();
  log::Info("stopped");
  return 0;
}

}  // namespace sitenav
