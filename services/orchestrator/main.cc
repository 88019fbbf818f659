// sitenav-orchestrator: the orchestrator service binary.
#include "common/service_runtime.h"
#include "services/orchestrator/orchestrator_service.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("orchestrator", argc, argv);
  sitenav::orchestrator::OrchestratorServiceImpl service(sitenav::orchestrator::OrchestratorServiceOptions::FromFlags(),
                                                         &runtime.metrics());
  runtime.AddService(&service);
  // On SIGTERM, running and queued episodes end FAILED (restarted), recorded, and their watch streams
  // close, before the drain waits for calls in flight.
  runtime.OnDrain([&] { service.Shutdown(); });
  return runtime.Run([&] { return service.Open(); });
}
