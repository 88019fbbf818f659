// sitenav.v1.VlmService: the gRPC layer of the VLM proxy. It converts protos, validates input and calls
// the service's library; no algorithm lives here.
//
// RPCs whose capability has not landed yet answer UNIMPLEMENTED (the generated base class's answer),
// so clients can be written against the whole contract today.
#ifndef SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_
#define SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_

#include "sitenav/v1/vlm.grpc.pb.h"

namespace sitenav::vlm {

class VlmServiceImpl final : public v1::VlmService::Service {
 public:
  VlmServiceImpl() = default;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_
