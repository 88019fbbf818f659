// Test support: a RouteVlm that answers from a script and records what it was asked.
//
//   ScriptedRouteVlm vlm;
//   vlm.select = [](const v1::SelectRouteRequest&) { return Answer(2, v1::VLM_OUTCOME_OK); };
//   ChooseRoute(input, &vlm);  ... vlm.select_requests.size() ...
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_SCRIPTED_ROUTE_VLM_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_SCRIPTED_ROUTE_VLM_H_

#include <functional>
#include <vector>

#include "absl/status/status.h"
#include "services/route_planner/route_vlm.h"

namespace sitenav::planner {

class ScriptedRouteVlm final : public RouteVlm {
 public:
  std::function<absl::StatusOr<v1::SelectRouteResponse>(const v1::SelectRouteRequest&)> select;
  std::function<absl::StatusOr<v1::WriteRouteTextResponse>(const v1::WriteRouteTextRequest&)> write;
  std::vector<v1::SelectRouteRequest> select_requests;
  std::vector<v1::WriteRouteTextRequest> write_requests;

  absl::StatusOr<v1::SelectRouteResponse> SelectRoute(const v1::SelectRouteRequest& request) override {
    select_requests.push_back(request);
    if (!select) return absl::UnimplementedError("no select script");
    return select(request);
  }
  absl::StatusOr<v1::WriteRouteTextResponse> WriteRouteText(const v1::WriteRouteTextRequest& request) override {
    write_requests.push_back(request);
    if (!write) return absl::UnimplementedError("no write script");
    return write(request);
  }
};

// A call record of a model backend with `outcome` (and `reason` when it fell back).
inline v1::VlmCallInfo ModelCall(v1::VlmOutcome outcome, v1::FallbackReason reason = v1::FALLBACK_REASON_UNSPECIFIED) {
  v1::VlmCallInfo call;
  call.set_backend_kind(v1::VLM_BACKEND_KIND_OPENAI);
  call.set_outcome(outcome);
  call.set_fallback_reason(reason);
  if (reason != v1::FALLBACK_REASON_UNSPECIFIED) call.set_detail("scripted fallback");
  return call;
}

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_SCRIPTED_ROUTE_VLM_H_
