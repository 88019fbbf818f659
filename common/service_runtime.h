// The shared start-up of every SiteNav service binary: configuration, logs, the gRPC server with health,
// reflection, Diagnostics and metrics, readiness and graceful drain on SIGTERM/SIGINT.
//
//   int main(int argc, char** argv) {
//     sitenav::ServiceRuntime runtime("bim", argc, argv);
//     sitenav::bim::BimServiceImpl service;
//     runtime.AddService(&service);
//     return runtime.Run();
//   }
//
// Run() listens on --listen_host:--grpc_port (the service's default port unless configured; 0 picks a
// free one) and serves /metrics on --listen_host:--metrics_port. grpc.health.v1 answers NOT_SERVING for
// the overall server ("") and for each service until the warm-up passed to Run() succeeds, then SERVING.
// On SIGTERM or SIGINT health turns NOT_SERVING, new calls are refused and calls in flight get
// --shutdown_grace_s to finish; then Run() returns 0. A second signal cancels what is still running.
// One line {"message":"serving","grpc_port":..,"metrics_port":..} is logged when the server is up.
#ifndef SITENAV_COMMON_SERVICE_RUNTIME_H_
#define SITENAV_COMMON_SERVICE_RUNTIME_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace grpc {
class Service;
}  // namespace grpc

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav {

struct ServiceSpec;

class ServiceRuntime {
 public:
  // Parses flags and SITENAV_* variables for service `name` (one of kServices) and sets up logging.
  // Blocks SIGTERM/SIGINT in all threads so that Run() receives them; construct it first in main().
  ServiceRuntime(std::string_view name, int argc, char** argv);
  ~ServiceRuntime();
  ServiceRuntime(const ServiceRuntime&) = delete;
  ServiceRuntime& operator=(const ServiceRuntime&) = delete;

  // Registers a gRPC service; it must outlive Run(). Its methods get metrics series and health status.
  void AddService(grpc::Service* service);

  // Runs `hook` once when draining starts (after health turns NOT_SERVING, before calls in flight are
  // waited for), e.g. to stop long-running work so that it ends recorded and its streams close.
  void OnDrain(std::function<void()> hook);

  // Registry for the service's own sitenav_* metrics, served on /metrics with the gRPC series.
  prometheus::Registry& metrics();

  // Serves until SIGTERM/SIGINT. `warm_up`, when given, runs after the port is bound and before health
  // says SERVING (load models, reach peers); its failure ends Run() with exit code 1.
  // Returns the process exit code: 0 after a graceful drain, 1 when start-up failed.
  int Run(std::function<absl::Status()> warm_up = nullptr);

  const ServiceSpec& spec() const { return *spec_; }
  // Ports actually bound, once Run() has logged "serving"; 0 before. Thread-safe.
  int bound_grpc_port() const;
  int bound_metrics_port() const;

 private:
  struct State;
  const ServiceSpec* spec_;
  std::unique_ptr<State> state_;
};

}  // namespace sitenav

#endif  // SITENAV_COMMON_SERVICE_RUNTIME_H_
