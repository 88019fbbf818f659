// sitenav-trigger: the trigger and mode decision service binary.
#include "services/mode_decision/trigger_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("trigger", argc, argv);
  sitenav::trigger::TriggerServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
