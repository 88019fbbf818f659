// sitenav-vlm: the VLM proxy service binary.
#include "common/service_runtime.h"
#include "services/vlm_proxy/vlm_service.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("vlm", argc, argv);
  sitenav::vlm::VlmServiceImpl service(sitenav::vlm::VlmServiceOptions::FromFlags(), &runtime.metrics());
  runtime.AddService(&service);
  return runtime.Run([&service] { return service.Open(); });
}
