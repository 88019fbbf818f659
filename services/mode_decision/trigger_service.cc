#include "services/mode_decision/trigger_service.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/status.h"
#include "grpcpp/server_context.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "services/mode_decision/trigger_session.h"

ABSL_FLAG(int, max_trigger_sessions, 64, "Trigger sessions open at once; more are refused with RESOURCE_EXHAUSTED");

namespace sitenav::trigger {

struct TriggerMetrics {
  explicit TriggerMetrics(prometheus::Registry& registry)
      : sessions(prometheus::BuildGauge()
                     .Name("sitenav_trigger_sessions")
                     .Help("Trigger sessions open")
                     .Register(registry)
                     .Add({})),
        decisions(prometheus::BuildCounter()
                      .Name("sitenav_trigger_decisions_total")
                      .Help("Trajectory decisions by how they were reached (ModeDecisionSource)")
                      .Register(registry)),
        verdicts(prometheus::BuildCounter()
                     .Name("sitenav_trigger_verdicts_total")
                     .Help("VLM traversability verdicts: land (A = 0), air (A = 1), fallback (VLM failure, AIR)")
                     .Register(registry)),
        land(verdicts.Add({{"verdict", "land"}})),
        air(verdicts.Add({{"verdict", "air"}})),
        fallback(verdicts.Add({{"verdict", "fallback"}})),
        vlm_wait_seconds(prometheus::BuildHistogram()
                             .Name("sitenav_trigger_vlm_wait_seconds")
                             .Help("Time the robot stood braked waiting for a VLM verdict")
                             .Register(registry)
                             .Add({}, prometheus::Histogram::BucketBoundaries{0.1, 0.3, 1, 2, 3, 5, 10, 30})),
        queries(prometheus::BuildCounter()
                    .Name("sitenav_trigger_vlm_queries_total")
                    .Help("Walking-robot control steps that ask the VLM, by cause")
                    .Register(registry)) {
    // Every series exists before traffic (labels are enum names: bounded); the trigger never decides by
    // ground truth (the orchestrator's privileged expert does).
    for (int s = v1::ModeDecisionSource_MIN + 1; s <= v1::ModeDecisionSource_MAX; ++s) {
      const auto source = static_cast<v1::ModeDecisionSource>(s);
      if (source == v1::MODE_DECISION_SOURCE_GROUND_TRUTH) continue;
      by_source[source] = &decisions.Add({{"source", Label(v1::ModeDecisionSource_Name(source), "MODE_DECISION_SOURCE_")}});
    }
    for (int c = v1::VLM_QUERY_CAUSE_SUBTASK_START; c <= v1::VLM_QUERY_CAUSE_EVERY_STEP; ++c) {
      const auto cause = static_cast<v1::VlmQueryCause>(c);
      by_cause[cause] = &queries.Add({{"cause", Label(v1::VlmQueryCause_Name(cause), "VLM_QUERY_CAUSE_")}});
    }
  }

  // "MODE_DECISION_SOURCE_VLM_FAILURE" -> "vlm_failure".
  static std::string Label(const std::string& name, const std::string& prefix) {
    std::string out = name.substr(std::min(prefix.size(), name.size()));
    std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
    return out;
  }

  void Observe(const v1::EvaluateTrajectoryResponse& decision) {
    if (auto it = by_source.find(decision.source()); it != by_source.end()) it->second->Increment();
    if (!decision.has_vlm_call()) return;
    vlm_wait_seconds.Observe(decision.braked_time_s());
    if (decision.source() == v1::MODE_DECISION_SOURCE_VLM_FAILURE) {
      fallback.Increment();
    } else {
      (decision.assessment().traversable() ? land : air).Increment();
    }
  }

  prometheus::Gauge& sessions;
  prometheus::Family<prometheus::Counter>& decisions;
  prometheus::Family<prometheus::Counter>& verdicts;
  prometheus::Counter& land;
  prometheus::Counter& air;
  prometheus::Counter& fallback;
  prometheus::Histogram& vlm_wait_seconds;
  prometheus::Family<prometheus::Counter>& queries;
  std::map<v1::ModeDecisionSource, prometheus::Counter*> by_source;
  std::map<v1::VlmQueryCause, prometheus::Counter*> by_cause;
};

namespace {

// Looks up the request's session (INVALID_ARGUMENT for no id, NOT_FOUND for an unknown one) and runs
// `call` on it; the one status conversion of the RPCs on a session.
template <typename Request, typename Call>
grpc::Status OnSession(const TriggerSessionRegistry& sessions, const Request& request, Call call) {
  absl::StatusOr<std::shared_ptr<TriggerSession>> session = sessions.Get(request.session_id());
  if (!session.ok()) return ToGrpcStatus(session.status());
  return ToGrpcStatus(call(**session));
}

}  // namespace

TriggerServiceOptions TriggerServiceOptions::FromFlags() {
  TriggerServiceOptions options;
  options.max_sessions = std::max(1, absl::GetFlag(FLAGS_max_trigger_sessions));
  return options;
}

TriggerServiceImpl::TriggerServiceImpl(TriggerServiceOptions options, std::unique_ptr<TraversabilityJudge> judge,
                                       prometheus::Registry* metrics, Clock* clock)
    : options_(options),
      judge_(std::move(judge)),
      sessions_(std::make_unique<TriggerSessionRegistry>(static_cast<size_t>(std::max(1, options_.max_sessions)),
                                                         judge_.get(), clock)) {
  if (metrics != nullptr) metrics_ = std::make_unique<TriggerMetrics>(*metrics);
}

TriggerServiceImpl::~TriggerServiceImpl() = default;

grpc::Status TriggerServiceImpl::CreateTriggerSession(grpc::ServerContext*, const v1::CreateTriggerSessionRequest* request,
                                                      v1::CreateTriggerSessionResponse* response) {
  auto session = sessions_->CreateOrGet(request->session_id(), request->config());
  if (!session.ok()) return ToGrpcStatus(session.status());
  *response->mutable_session() = (*session)->Snapshot();
  if (metrics_) metrics_->sessions.Set(static_cast<double>(sessions_->size()));
  return grpc::Status::OK;
}

grpc::Status TriggerServiceImpl::DeleteTriggerSession(grpc::ServerContext*, const v1::DeleteTriggerSessionRequest* request,
                                                      v1::DeleteTriggerSessionResponse* response) {
  if (request->session_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("session_id: required"));
  std::shared_ptr<TriggerSession> removed = sessions_->Remove(request->session_id());
  if (removed == nullptr && !request->allow_missing()) {
    return ToGrpcStatus(
        absl::NotFoundError(absl::StrCat("session_id: no trigger session '", request->session_id().substr(0, 130), "'")));
  }
  response->set_deleted(removed != nullptr);
  if (removed != nullptr) *response->mutable_final_session() = removed->Snapshot();
  if (metrics_) metrics_->sessions.Set(static_cast<double>(sessions_->size()));
  return grpc::Status::OK;
}

grpc::Status TriggerServiceImpl::GetTriggerSession(grpc::ServerContext*, const v1::GetTriggerSessionRequest* request,
                                                   v1::GetTriggerSessionResponse* response) {
  return OnSession(*sessions_, *request, [&](TriggerSession& session) {
    *response->mutable_session() = session.Snapshot();
    return absl::OkStatus();
  });
}

grpc::Status TriggerServiceImpl::ListTriggerSessions(grpc::ServerContext*, const v1::ListTriggerSessionsRequest* request,
                                                     v1::ListTriggerSessionsResponse* response) {
  if (request->page_size() < 0) {
    return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("page_size: ", request->page_size(), " is negative")));
  }
  // The token is the id of the last session of the previous page.
  if (!request->page_token().empty() && !IsTriggerSessionId(request->page_token())) {
    return ToGrpcStatus(absl::InvalidArgumentError("page_token: not a token of a previous ListTriggerSessions answer"));
  }
  bool more = false;
  const std::vector<std::shared_ptr<TriggerSession>> page =
      sessions_->Page(request->page_token(), static_cast<size_t>(request->page_size()), &more);
  for (const std::shared_ptr<TriggerSession>& session : page) *response->add_sessions() = session->Snapshot();
  if (more && !page.empty()) response->set_next_page_token(page.back()->id());
  return grpc::Status::OK;
}

grpc::Status TriggerServiceImpl::EvaluateTrajectory(grpc::ServerContext* context, const v1::EvaluateTrajectoryRequest* request,
                                                    v1::EvaluateTrajectoryResponse* response) {
  // The VLM must answer in time for this call's own deadline, with a margin to send the decision back.
  absl::Duration budget = absl::InfiniteDuration();
  if (context->deadline() != std::chrono::system_clock::time_point::max()) {
    budget = absl::FromChrono(context->deadline()) - absl::Now() - absl::Milliseconds(50);
  }
  return OnSession(*sessions_, *request, [&](TriggerSession& session) -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(*response, session.EvaluateTrajectory(*request, budget));
    if (metrics_) metrics_->Observe(*response);
    return absl::OkStatus();
  });
}

grpc::Status TriggerServiceImpl::ShouldQueryVlm(grpc::ServerContext*, const v1::ShouldQueryVlmRequest* request,
                                                v1::ShouldQueryVlmResponse* response) {
  return OnSession(*sessions_, *request, [&](TriggerSession& session) -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(*response, session.ShouldQueryVlm(*request));
    if (metrics_ && response->query()) {
      if (auto it = metrics_->by_cause.find(response->cause()); it != metrics_->by_cause.end()) it->second->Increment();
    }
    return absl::OkStatus();
  });
}

grpc::Status TriggerServiceImpl::ReportProgress(grpc::ServerContext*, const v1::ReportProgressRequest* request,
                                                v1::ReportProgressResponse* response) {
  return OnSession(*sessions_, *request, [&](TriggerSession& session) -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(*response, session.ReportProgress(*request));
    return absl::OkStatus();
  });
}

}  // namespace sitenav::trigger
