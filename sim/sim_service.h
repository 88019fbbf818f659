// sitenav.v1.SimService: the gRPC layer of the simulator. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SIM_SIM_SERVICE_H_
#define SITENAV_SIM_SIM_SERVICE_H_

#include "sitenav/v1/sim.grpc.pb.h"

namespace sitenav::sim {

class SimServiceImpl final : public v1::SimService::Service {
 public:
  SimServiceImpl() = default;
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_SIM_SERVICE_H_
