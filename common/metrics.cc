#include "common/metrics.h"

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/resource.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "google/protobuf/descriptor.h"
#include "grpcpp/server_context.h"
#include "grpcpp/support/server_interceptor.h"
#include "prometheus/collectable.h"
#include "prometheus/counter.h"
#include "prometheus/exposer.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/metric_family.h"
#include "prometheus/registry.h"

#ifndef SITENAV_VERSION
#define SITENAV_VERSION "0.0.0"
#endif
#ifndef SITENAV_GIT_REVISION
#define SITENAV_GIT_REVISION "unknown"
#endif

namespace sitenav {

std::string_view SitenavVersion() { return SITENAV_VERSION; }
std::string_view SitenavGitRevision() { return SITENAV_GIT_REVISION; }

namespace {

// The 17 canonical codes in go-grpc-prometheus spelling.
constexpr std::array<const char*, 17> kCodeNames = {
    "OK",       "Canceled",          "Unknown",          "InvalidArgument",    "DeadlineExceeded",
    "NotFound", "AlreadyExists",     "PermissionDenied", "ResourceExhausted",  "FailedPrecondition",
    "Aborted",  "OutOfRange",        "Unimplemented",    "Internal",           "Unavailable",
    "DataLoss", "Unauthenticated"};

const char* TypeLabel(GrpcType type) {
  switch (type) {
    case GrpcType::kUnary: return "unary";
    case GrpcType::kClientStream: return "client_stream";
    case GrpcType::kServerStream: return "server_stream";
    case GrpcType::kBidiStream: return "bidi_stream";
  }
  return "unary";
}

// Buckets of grpc_server_handling_seconds: Prometheus' defaults, widened for VLM calls and episodes.
const prometheus::Histogram::BucketBoundaries& HandlingBuckets() {
  static const auto* buckets = new prometheus::Histogram::BucketBoundaries{
      0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 300};
  return *buckets;
}

// process_* metrics read from /proc at scrape time, as the official clients name them.
class ProcessCollector : public prometheus::Collectable {
 public:
  ProcessCollector() : start_time_s_(ProcessStartTime()) {}

  std::vector<prometheus::MetricFamily> Collect() const override {
    std::vector<prometheus::MetricFamily> families;
    auto add = [&families](const char* name, const char* help, prometheus::MetricType type, double value) {
      prometheus::MetricFamily family;
      family.name = name;
      family.help = help;
      family.type = type;
      prometheus::ClientMetric metric;
      if (type == prometheus::MetricType::Counter) {
        metric.counter.value = value;
      } else {
        metric.gauge.value = value;
      }
      family.metric.push_back(metric);
      families.push_back(std::move(family));
    };
    const double ticks = static_cast<double>(sysconf(_SC_CLK_TCK));
    const double page = static_cast<double>(sysconf(_SC_PAGESIZE));
    std::ifstream stat("/proc/self/stat");
    std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
    // Fields after the parenthesised command name, which may itself hold spaces.
    size_t close = text.rfind(')');
    if (close != std::string::npos) {
      std::vector<std::string> f = absl::StrSplit(text.substr(close + 2), ' ');
      // f[0] is field 3 (state); utime = field 14, stime = 15, vsize = 23, rss = 24.
      if (f.size() > 21) {
        add("process_cpu_seconds_total", "Total user and system CPU time spent in seconds.",
            prometheus::MetricType::Counter, (std::stod(f[11]) + std::stod(f[12])) / ticks);
        add("process_virtual_memory_bytes", "Virtual memory size in bytes.", prometheus::MetricType::Gauge,
            std::stod(f[20]));
        add("process_resident_memory_bytes", "Resident memory size in bytes.", prometheus::MetricType::Gauge,
            std::stod(f[21]) * page);
      }
    }
    add("process_open_fds", "Number of open file descriptors.", prometheus::MetricType::Gauge, CountOpenFds());
    struct rlimit limit {};
    if (getrlimit(RLIMIT_NOFILE, &limit) == 0) {
      add("process_max_fds", "Maximum number of open file descriptors.", prometheus::MetricType::Gauge,
          static_cast<double>(limit.rlim_cur));
    }
    add("process_start_time_seconds", "Start time of the process since unix epoch in seconds.",
        prometheus::MetricType::Gauge, start_time_s_);
    return families;
  }

 private:
  static double CountOpenFds() {
    DIR* dir = opendir("/proc/self/fd");
    if (dir == nullptr) return 0;
    double n = 0;
    while (struct dirent* entry = readdir(dir)) {
      if (entry->d_name[0] != '.') ++n;
    }
    closedir(dir);
    return n - 1;  // the descriptor opendir itself holds
  }

  // Boot time (btime in /proc/stat) plus the process's start in clock ticks after boot (field 22 of
  // /proc/self/stat); now, if /proc does not say.
  static double ProcessStartTime() {
    const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    std::ifstream stat("/proc/self/stat");
    std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
    size_t close = text.rfind(')');
    if (close == std::string::npos) return now;
    std::vector<std::string> f = absl::StrSplit(text.substr(close + 2), ' ');
    std::ifstream proc_stat("/proc/stat");
    std::string key;
    double boot_s = -1;
    while (proc_stat >> key) {
      if (key == "btime") {
        proc_stat >> boot_s;
        break;
      }
    }
    if (f.size() <= 19 || boot_s < 0) return now;
    return boot_s + std::stod(f[19]) / static_cast<double>(sysconf(_SC_CLK_TCK));
  }

  double start_time_s_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<MetricsEndpoint>> MetricsEndpoint::Start(
    const std::string& bind_address, std::shared_ptr<prometheus::Registry> registry) {
  std::unique_ptr<MetricsEndpoint> endpoint(new MetricsEndpoint());
  endpoint->registry_ = std::move(registry);
  endpoint->process_ = std::make_shared<ProcessCollector>();
  try {
    endpoint->exposer_ = std::make_unique<prometheus::Exposer>(bind_address, /*num_threads=*/2);
  } catch (const std::exception& e) {
    return absl::UnavailableError(absl::StrCat("cannot serve /metrics on ", bind_address, ": ", e.what()));
  }
  endpoint->exposer_->RegisterCollectable(endpoint->registry_);
  endpoint->exposer_->RegisterCollectable(endpoint->process_);
  std::vector<int> ports = endpoint->exposer_->GetListeningPorts();
  endpoint->port_ = ports.empty() ? 0 : ports.front();
  return endpoint;
}

MetricsEndpoint::~MetricsEndpoint() {
  // civetweb's listener polls with a fixed 2 s timeout and notices a stop only when that poll returns,
  // so stopping it would stall process exit by up to 2 s. Connecting to the port wakes the poll at once.
  std::atomic<bool> stopped{false};
  std::thread waker([this, &stopped] {
    while (!stopped.load()) {
      int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
      if (fd < 0) return;
      sockaddr_in address{};
      address.sin_family = AF_INET;
      address.sin_port = htons(static_cast<uint16_t>(port_));
      address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      ::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address));
      ::close(fd);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  exposer_.reset();
  stopped = true;
  waker.join();
}

struct GrpcServerMetrics::MethodSeries {
  bool counts_in_flight = true;
  prometheus::Counter* started = nullptr;
  std::array<prometheus::Counter*, kCodeNames.size()> handled{};
  prometheus::Histogram* handling_seconds = nullptr;
};

namespace {

class MetricsInterceptor : public grpc::experimental::Interceptor {
 public:
  MetricsInterceptor(GrpcServerMetrics::MethodSeries* series, grpc::ServerContextBase* context,
                     std::atomic<int>* in_flight)
      : series_(series), context_(context), in_flight_(in_flight), start_(std::chrono::steady_clock::now()) {}

  // A call the server never sent a status for (client gone, deadline passed) counts as Canceled.
  ~MetricsInterceptor() override {
    if (!finished_) Finish(grpc::StatusCode::CANCELLED);
  }

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    using grpc::experimental::InterceptionHookPoints;
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::POST_RECV_INITIAL_METADATA)) {
      series_->started->Increment();
      if (series_->counts_in_flight) ++*in_flight_;
      started_ = true;
    }
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::PRE_SEND_STATUS)) {
      grpc::StatusCode code = methods->GetSendStatus().error_code();
      // A handler may return OK after its client went away; the client saw no OK, so neither do we.
      if (code == grpc::StatusCode::OK && context_ != nullptr && context_->IsCancelled()) {
        code = context_->deadline() < std::chrono::system_clock::now() ? grpc::StatusCode::DEADLINE_EXCEEDED
                                                                       : grpc::StatusCode::CANCELLED;
      }
      Finish(code);
    }
    methods->Proceed();
  }

 private:
  void Finish(grpc::StatusCode code) {
    if (finished_) return;
    finished_ = true;
    if (!started_) return;
    if (series_->counts_in_flight) --*in_flight_;
    size_t index = static_cast<size_t>(code);
    if (index >= kCodeNames.size()) index = static_cast<size_t>(grpc::StatusCode::UNKNOWN);
    series_->handled[index]->Increment();
    series_->handling_seconds->Observe(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  }

  GrpcServerMetrics::MethodSeries* series_;
  grpc::ServerContextBase* context_;
  std::atomic<int>* in_flight_;
  std::chrono::steady_clock::time_point start_;
  bool started_ = false;
  bool finished_ = false;
};

class MetricsInterceptorFactory : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  MetricsInterceptorFactory(GrpcServerMetrics* metrics, std::atomic<int>* in_flight)
      : metrics_(metrics), in_flight_(in_flight) {}

  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    GrpcServerMetrics::MethodSeries* series = metrics_->Find(info->method() ? info->method() : "");
    return series == nullptr ? nullptr : new MetricsInterceptor(series, info->server_context(), in_flight_);
  }

 private:
  GrpcServerMetrics* metrics_;
  std::atomic<int>* in_flight_;
};

}  // namespace

GrpcServerMetrics::GrpcServerMetrics(prometheus::Registry& registry) : registry_(registry) {}
GrpcServerMetrics::~GrpcServerMetrics() = default;

absl::Status GrpcServerMetrics::AddService(std::string_view full_service_name) {
  const google::protobuf::ServiceDescriptor* service =
      google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(std::string(full_service_name));
  if (service == nullptr) {
    return absl::NotFoundError(absl::StrCat("gRPC service ", std::string(full_service_name), " is not linked into this binary"));
  }
  for (int i = 0; i < service->method_count(); ++i) {
    const google::protobuf::MethodDescriptor* method = service->method(i);
    GrpcType type = method->client_streaming()
                        ? (method->server_streaming() ? GrpcType::kBidiStream : GrpcType::kClientStream)
                        : (method->server_streaming() ? GrpcType::kServerStream : GrpcType::kUnary);
    AddMethod(absl::StrCat("/", service->full_name(), "/", method->name()), type);
  }
  return absl::OkStatus();
}

void GrpcServerMetrics::AddMethod(std::string_view full_method, GrpcType type, bool counts_in_flight) {
  std::string key(full_method);
  if (methods_.count(key) != 0) return;
  // "/pkg.Service/Method" -> service, method.
  std::vector<std::string> parts = absl::StrSplit(key.substr(key.empty() ? 0 : 1), '/');
  std::string service = parts.empty() ? "" : parts[0];
  std::string method = parts.size() > 1 ? parts[1] : "";
  prometheus::Labels labels = {{"grpc_type", TypeLabel(type)}, {"grpc_service", service}, {"grpc_method", method}};

  auto series = std::make_unique<MethodSeries>();
  series->counts_in_flight = counts_in_flight;
  series->started = &prometheus::BuildCounter()
                         .Name("grpc_server_started_total")
                         .Help("Total number of RPCs started on the server.")
                         .Register(registry_)
                         .Add(labels);
  auto& handled = prometheus::BuildCounter()
                      .Name("grpc_server_handled_total")
                      .Help("Total number of RPCs completed on the server, regardless of success or failure.")
                      .Register(registry_);
  for (size_t code = 0; code < kCodeNames.size(); ++code) {
    prometheus::Labels with_code = labels;
    with_code["grpc_code"] = kCodeNames[code];
    series->handled[code] = &handled.Add(with_code);
  }
  series->handling_seconds =
      &prometheus::BuildHistogram()
           .Name("grpc_server_handling_seconds")
           .Help("Histogram of response latency (seconds) of gRPC that had been application-level handled by the server.")
           .Register(registry_)
           .Add(labels, HandlingBuckets());
  methods_.emplace(std::move(key), std::move(series));
}

GrpcServerMetrics::MethodSeries* GrpcServerMetrics::Find(std::string_view full_method) const {
  auto it = methods_.find(std::string(full_method));
  return it == methods_.end() ? nullptr : it->second.get();
}

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> GrpcServerMetrics::NewInterceptorFactory() {
  return std::make_unique<MetricsInterceptorFactory>(this, &in_flight_);
}

ServiceInfoMetrics::ServiceInfoMetrics(prometheus::Registry& registry, std::string_view service) {
  prometheus::BuildGauge()
      .Name("sitenav_build_info")
      .Help("SiteNav build of this process; the value is always 1.")
      .Register(registry)
      .Add({{"service", std::string(service)},
            {"version", std::string(SitenavVersion())},
            {"git_revision", std::string(SitenavGitRevision())}})
      .Set(1);
  serving_ = &prometheus::BuildGauge()
                  .Name("sitenav_service_serving")
                  .Help("1 while the service reports SERVING on grpc.health.v1, 0 while starting or draining.")
                  .Register(registry)
                  .Add({{"service", std::string(service)}});
}

void ServiceInfoMetrics::SetServing(bool serving) { serving_->Set(serving ? 1 : 0); }

}  // namespace sitenav
