// sitenav-planner: the route planner service binary.
#include "services/route_planner/planner_service.h"
#include "common/service_runtime.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("planner", argc, argv);
  sitenav::planner::PlannerServiceImpl service;
  runtime.AddService(&service);
  return runtime.Run();
}
