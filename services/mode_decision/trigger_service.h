// sitenav.v1.TriggerService: the gRPC layer of the trigger and mode decision. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SERVICES_MODE_DECISION_TRIGGER_SERVICE_H_
#define SITENAV_SERVICES_MODE_DECISION_TRIGGER_SERVICE_H_

#include "sitenav/v1/trigger.grpc.pb.h"

namespace sitenav::trigger {

class TriggerServiceImpl final : public v1::TriggerService::Service {
 public:
  TriggerServiceImpl() = default;
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_TRIGGER_SERVICE_H_
