// sitenav.v1.BimService: the gRPC layer of the BIM ingestion. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SERVICES_BIM_INGEST_BIM_SERVICE_H_
#define SITENAV_SERVICES_BIM_INGEST_BIM_SERVICE_H_

#include "sitenav/v1/bim.grpc.pb.h"

namespace sitenav::bim {

class BimServiceImpl final : public v1::BimService::Service {
 public:
  BimServiceImpl() = default;
};

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_BIM_SERVICE_H_
