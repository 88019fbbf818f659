// sitenav-vlm: the VLM proxy service binary.
#include "services/vlm_proxy/vlm_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("vlm", argc, argv);
  sitenav::vlm::VlmServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
