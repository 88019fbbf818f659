// sitenav-bim: the BIM ingestion service binary.
#include "common/service_runtime.h"
#include "services/bim_ingest/bim_service.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("bim", argc, argv);
  sitenav::bim::BimServiceImpl service(sitenav::bim::BimServiceOptions::FromFlags(), &runtime.metrics());
  runtime.AddService(&service);
  return runtime.Run([&service] { return service.Open(); });
}
