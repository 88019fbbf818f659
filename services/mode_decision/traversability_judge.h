// What the trigger needs from the outside world, behind small interfaces the tests replace (STYLE.md:
// clock and network clients behind interfaces): the clock that measures the VLM's latency, and the judge
// that asks the VLM proxy for a traversability verdict (sitenav.v1.VlmService.AssessTraversability).
//
//   auto judge = std::make_unique<VlmTraversabilityJudge>(NewChannel(PeerAddress("vlm")).value());
//   absl::StatusOr<v1::AssessTraversabilityResponse> answer = judge->Assess(request, absl::Seconds(10));
#ifndef SITENAV_SERVICES_MODE_DECISION_TRAVERSABILITY_JUDGE_H_
#define SITENAV_SERVICES_MODE_DECISION_TRAVERSABILITY_JUDGE_H_

#include <memory>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/channel.h"
#include "sitenav/v1/vlm.grpc.pb.h"

namespace sitenav::trigger {

// A source of wall-clock time. Thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual absl::Time Now() = 0;
};

// absl::Now(); a process-wide object that is never destroyed.
Clock* RealClock();

// Asks for a traversability verdict. Implementations are thread-safe.
class TraversabilityJudge {
 public:
  virtual ~TraversabilityJudge() = default;
  // The VLM's answer, or the call's error (DEADLINE_EXCEEDED when `timeout` passed, UNAVAILABLE when the
  // proxy cannot be reached, ...).
  virtual absl::StatusOr<v1::AssessTraversabilityResponse> Assess(const v1::AssessTraversabilityRequest& request,
                                                                  absl::Duration timeout) = 0;
};

// The judge over gRPC: one AssessTraversability call with a deadline of `timeout` (common/client.h).
class VlmTraversabilityJudge final : public TraversabilityJudge {
 public:
  explicit VlmTraversabilityJudge(std::shared_ptr<grpc::Channel> channel);

  absl::StatusOr<v1::AssessTraversabilityResponse> Assess(const v1::AssessTraversabilityRequest& request,
                                                          absl::Duration timeout) override;

 private:
  std::unique_ptr<v1::VlmService::Stub> stub_;
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_TRAVERSABILITY_JUDGE_H_
