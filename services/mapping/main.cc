// sitenav-mapping: the mapping service binary.
#include "services/mapping/mapping_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("mapping", argc, argv);
  sitenav::mapping::MappingServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
