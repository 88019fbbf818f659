// sitenav.v1.OrchestratorService: the gRPC layer of the orchestrator. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_ORCHESTRATOR_SERVICE_H_
#define SITENAV_SERVICES_ORCHESTRATOR_ORCHESTRATOR_SERVICE_H_

#include "sitenav/v1/orchestrator.grpc.pb.h"

namespace sitenav::orchestrator {

class OrchestratorServiceImpl final : public v1::OrchestratorService::Service {
 public:
  OrchestratorServiceImpl() = default;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_ORCHESTRATOR_SERVICE_H_
