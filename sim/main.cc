// sitenav-sim: the simulator service binary.
#include "sim/sim_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("sim", argc, argv);
  sitenav::sim::SimServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
