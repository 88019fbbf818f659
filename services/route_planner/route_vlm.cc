#include "services/route_planner/route_vlm.h"

#include <utility>

#include "common/client.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "sitenav/v1/vlm.grpc.pb.h"

namespace sitenav::planner {
namespace {

class GrpcRouteVlm final : public RouteVlm {
 public:
  GrpcRouteVlm(std::shared_ptr<grpc::Channel> channel, absl::Duration deadline)
      : stub_(v1::VlmService::NewStub(std::move(channel))), deadline_(deadline) {}

  absl::StatusOr<v1::SelectRouteResponse> SelectRoute(const v1::SelectRouteRequest& request) override {
    grpc::ClientContext context;
    SetDeadline(context, deadline_);
    v1::SelectRouteResponse response;
    SITENAV_RETURN_IF_ERROR(Annotate(FromGrpcStatus(stub_->SelectRoute(&context, request, &response)), "vlm SelectRoute"));
    return response;
  }

  absl::StatusOr<v1::WriteRouteTextResponse> WriteRouteText(const v1::WriteRouteTextRequest& request) override {
    grpc::ClientContext context;
    SetDeadline(context, deadline_);
    v1::WriteRouteTextResponse response;
    SITENAV_RETURN_IF_ERROR(
        Annotate(FromGrpcStatus(stub_->WriteRouteText(&context, request, &response)), "vlm WriteRouteText"));
    return response;
  }

 private:
  std::unique_ptr<v1::VlmService::Stub> stub_;
  const absl::Duration deadline_;
};

}  // namespace

std::unique_ptr<RouteVlm> NewGrpcRouteVlm(std::shared_ptr<grpc::Channel> channel, absl::Duration deadline) {
  return std::make_unique<GrpcRouteVlm>(std::move(channel), deadline);
}

v1::FallbackReason FallbackForStatus(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kDeadlineExceeded: return v1::FALLBACK_REASON_TIMEOUT;
    case absl::StatusCode::kUnavailable: return v1::FALLBACK_REASON_UNAVAILABLE;
    case absl::StatusCode::kResourceExhausted: return v1::FALLBACK_REASON_OVERLOADED;
    default: return v1::FALLBACK_REASON_BACKEND_ERROR;
  }
}

}  // namespace sitenav::planner
