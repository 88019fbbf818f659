// The VLM proxy as route selection and route text use it (sitenav.v1.VlmService SelectRoute and
// WriteRouteText), behind a small interface so the libraries know nothing of channels and tests can
// answer for it.
//
//   std::unique_ptr<RouteVlm> vlm = NewGrpcRouteVlm(channel, absl::Seconds(120));
//   absl::StatusOr<v1::SelectRouteResponse> answer = vlm->SelectRoute(request);
//
// A non-OK status means the proxy itself could not answer (unreachable, deadline, bad request); a model
// that misbehaved comes back OK with VlmCallInfo.outcome = VLM_OUTCOME_FALLBACK (vlm.proto).
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_VLM_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_VLM_H_

#include <memory>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/channel.h"
#include "sitenav/v1/types.pb.h"
#include "sitenav/v1/vlm.pb.h"

namespace sitenav::planner {

class RouteVlm {
 public:
  virtual ~RouteVlm() = default;
  virtual absl::StatusOr<v1::SelectRouteResponse> SelectRoute(const v1::SelectRouteRequest& request) = 0;
  virtual absl::StatusOr<v1::WriteRouteTextResponse> WriteRouteText(const v1::WriteRouteTextRequest& request) = 0;
};

// Calls the VlmService on `channel` (common/client.h NewChannel), each call within `deadline`.
std::unique_ptr<RouteVlm> NewGrpcRouteVlm(std::shared_ptr<grpc::Channel> channel, absl::Duration deadline);

// The fallback reason for a proxy call that failed with `status` (deadline, unreachable, other).
v1::FallbackReason FallbackForStatus(const absl::Status& status);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_ROUTE_VLM_H_
