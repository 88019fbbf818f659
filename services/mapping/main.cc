// sitenav-mapping: the mapping service binary.
#include "common/service_runtime.h"
#include "services/mapping/mapping_service.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("mapping", argc, argv);
  sitenav::mapping::MappingServiceImpl service(sitenav::mapping::MappingServiceOptions::FromFlags(),
                                               &runtime.metrics());
  runtime.AddService(&service);
  return runtime.Run();
}
