// sitenav.v1.MappingService: the gRPC layer of the mapping. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SERVICES_MAPPING_MAPPING_SERVICE_H_
#define SITENAV_SERVICES_MAPPING_MAPPING_SERVICE_H_

#include "sitenav/v1/mapping.grpc.pb.h"

namespace sitenav::mapping {

class MappingServiceImpl final : public v1::MappingService::Service {
 public:
  MappingServiceImpl() = default;
};

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_MAPPING_SERVICE_H_
