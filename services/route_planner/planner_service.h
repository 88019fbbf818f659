// sitenav.v1.PlannerService: the gRPC layer of the route planner. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_PLANNER_SERVICE_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_PLANNER_SERVICE_H_

#include "sitenav/v1/planner.grpc.pb.h"

namespace sitenav::planner {

class PlannerServiceImpl final : public v1::PlannerService::Service {
 public:
  PlannerServiceImpl() = default;
};

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_PLANNER_SERVICE_H_
