// sitenav-orchestrator: the orchestrator service binary.
#include "services/orchestrator/orchestrator_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("orchestrator", argc, argv);
  sitenav::orchestrator::OrchestratorServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
