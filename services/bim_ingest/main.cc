// sitenav-bim: the BIM ingestion service binary.
#include "services/bim_ingest/bim_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("bim", argc, argv);
  sitenav::bim::BimServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
