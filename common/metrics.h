// Prometheus metrics shared by every service: the /metrics endpoint (prometheus-cpp's Exposer), gRPC
// server series in the go-grpc-prometheus shape, process metrics and build info.
//
//   auto registry = std::make_shared<prometheus::Registry>();
//   GrpcServerMetrics grpc_metrics(*registry);
//   SITENAV_RETURN_IF_ERROR(grpc_metrics.AddService("sitenav.v1.BimService"));
//   builder.experimental().SetInterceptorCreators(...grpc_metrics.NewInterceptorFactory()...);
//   SITENAV_ASSIGN_OR_RETURN(auto endpoint, MetricsEndpoint::Start("127.0.0.1:9101", registry));
//
// Series (all methods pre-created with zero values, so dashboards and alerts see them before traffic):
//   grpc_server_started_total{grpc_type,grpc_service,grpc_method}
//   grpc_server_handled_total{grpc_type,grpc_service,grpc_method,grpc_code}
//   grpc_server_handling_seconds{grpc_type,grpc_service,grpc_method} (histogram)
// Thread-safe once methods are added; methods must be added before the server starts.
#ifndef SITENAV_COMMON_METRICS_H_
#define SITENAV_COMMON_METRICS_H_

#include <atomic>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace prometheus {
class Exposer;
class Registry;
class Collectable;
class Counter;
class Gauge;
class Histogram;
}  // namespace prometheus

namespace grpc::experimental {
class ServerInterceptorFactoryInterface;
}  // namespace grpc::experimental

namespace sitenav {

// The HTTP endpoint serving GET /metrics for one registry.
class MetricsEndpoint {
 public:
  // Serves `registry` and process_* metrics on `bind_address` ("127.0.0.1:9101"; port 0 picks a free
  // port). UNAVAILABLE when the port cannot be bound.
  static absl::StatusOr<std::unique_ptr<MetricsEndpoint>> Start(const std::string& bind_address,
                                                                std::shared_ptr<prometheus::Registry> registry);
  ~MetricsEndpoint();

  prometheus::Registry& registry() { return *registry_; }
  // The port actually bound.
  int port() const { return port_; }

 private:
  MetricsEndpoint() = default;
  std::shared_ptr<prometheus::Registry> registry_;
  std::shared_ptr<prometheus::Collectable> process_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  int port_ = 0;
};

// How a gRPC method streams, as the grpc_type label says it.
enum class GrpcType { kUnary, kClientStream, kServerStream, kBidiStream };

// gRPC server series and the interceptor that records them.
class GrpcServerMetrics {
 public:
  explicit GrpcServerMetrics(prometheus::Registry& registry);
  ~GrpcServerMetrics();
  GrpcServerMetrics(const GrpcServerMetrics&) = delete;
  GrpcServerMetrics& operator=(const GrpcServerMetrics&) = delete;

  // Pre-creates the series of every method of `full_service_name`, read from the generated protobuf
  // descriptor pool. NOT_FOUND when the service is not linked into the binary.
  absl::Status AddService(std::string_view full_service_name);
  // Pre-creates the series of one method ("/grpc.health.v1.Health/Check"). Calls of methods with
  // counts_in_flight = false (endless watch streams) are left out of InFlight().
  void AddMethod(std::string_view full_method, GrpcType type, bool counts_in_flight = true);

  // Calls started and not finished yet; what a draining server waits for.
  int InFlight() const { return in_flight_.load(); }

  // An interceptor factory for grpc::ServerBuilder; the factory refers to this object, which must outlive
  // the server. Calls to methods that were not added are not recorded (no unbounded label values).
  std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> NewInterceptorFactory();

  struct MethodSeries;
  // The series of `full_method`, or nullptr; for the interceptor and tests.
  MethodSeries* Find(std::string_view full_method) const;

 private:
  prometheus::Registry& registry_;
  std::atomic<int> in_flight_{0};
  std::unordered_map<std::string, std::unique_ptr<MethodSeries>> methods_;
};

// Sets sitenav_build_info{service,version,git_revision} 1 and the sitenav_service_serving gauge.
class ServiceInfoMetrics {
 public:
  ServiceInfoMetrics(prometheus::Registry& registry, std::string_view service);
  // 1 while health says SERVING, else 0.
  void SetServing(bool serving);

 private:
  prometheus::Gauge* serving_ = nullptr;
};

// The version and git revision compiled into the binary.
std::string_view SitenavVersion();
std::string_view SitenavGitRevision();

}  // namespace sitenav

#endif  // SITENAV_COMMON_METRICS_H_
