#include "services/mode_decision/traversability_judge.h"

#include "absl/time/clock.h"
#include "common/client.h"
#include "common/status.h"
#include "grpcpp/client_context.h"

namespace sitenav::trigger {
namespace {

class AbslClock final : public Clock {
 public:
  absl::Time Now() override { return absl::Now(); }
};

}  // namespace

Clock* RealClock() {
  static Clock* const clock = new AbslClock();
  return clock;
}

VlmTraversabilityJudge::VlmTraversabilityJudge(std::shared_ptr<grpc::Channel> channel)
    : stub_(v1::VlmService::NewStub(std::move(channel))) {}

absl::StatusOr<v1::AssessTraversabilityResponse> VlmTraversabilityJudge::Assess(
    const v1::AssessTraversabilityRequest& request, absl::Duration timeout) {
  grpc::ClientContext context;
  SetDeadline(context, timeout);
  v1::AssessTraversabilityResponse response;
  grpc::Status status = stub_->AssessTraversability(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status);
  return response;
}

}  // namespace sitenav::trigger
