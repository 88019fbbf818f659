// sitenav-planner: the route planner service binary.
#include "common/log.h"
#include "common/service_runtime.h"
#include "services/route_planner/planner_service.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("planner", argc, argv);
  auto options = sitenav::planner::PlannerServiceOptions::FromFlags();
  if (!options.ok()) {
    sitenav::log::Error("start-up failed", {{"error", options.status().ToString()}});
    return 1;
  }
  sitenav::planner::PlannerServiceImpl service(*std::move(options), &runtime.metrics());
  runtime.AddService(&service);
  return runtime.Run();
}
