#include "services/route_planner/planner_service.h"

#include <algorithm>
#include <chrono>
#include <set>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/config.h"
#include "common/sha256.h"
#include "common/status.h"
#include "services/route_planner/grid_proto.h"
#include "grpcpp/client_context.h"
#include "grpcpp/server_context.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "services/route_planner/instruction_parser.h"
#include "services/route_planner/route_choice.h"
#include "services/route_planner/route_text.h"
#include "services/route_planner/scene_routes.h"
#include "services/route_planner/text_metrics.h"

ABSL_FLAG(bool, plan_with_vlm, false,
          "Choose and describe routes through the VLM proxy at --vlm_addr; false = the deterministic scorer and "
          "templates");
ABSL_FLAG(double, planner_bim_timeout_s, 10, "Deadline of each planner call to the BIM service, in seconds");
ABSL_FLAG(double, planner_vlm_timeout_s, 120, "Deadline of each planner call to the VLM proxy, in seconds");

namespace sitenav::planner {

namespace {

constexpr size_t kMaxTextPairs = 10000;
constexpr size_t kMaxTextBytes = 64 << 10;

std::string Lower(std::string name) {
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  return name;
}

std::string EnumLabel(const std::string& name, size_t prefix) { return Lower(name.substr(std::min(prefix, name.size()))); }

absl::Status CheckBuildingId(const std::string& id, bool required) {
  if (id.empty()) return required ? absl::InvalidArgumentError("building_id: required") : absl::OkStatus();
  if (!IsSha256Hex(id)) {
    return absl::InvalidArgumentError(
        absl::StrCat("building_id: '", id.substr(0, 80), "' is not a building id (64 lower-case hex digits)"));
  }
  return absl::OkStatus();
}

absl::Status CheckPreference(v1::MethodPreference preference) {
  if (!v1::MethodPreference_IsValid(preference)) {
    return absl::InvalidArgumentError(absl::StrCat("preference: ", static_cast<int>(preference), " is not a MethodPreference"));
  }
  return absl::OkStatus();
}

}  // namespace

struct PlannerMetrics {
  explicit PlannerMetrics(prometheus::Registry& registry)
      : parses(prometheus::BuildCounter()
                   .Name("sitenav_planner_instructions_total")
                   .Help("Instructions parsed, by outcome (resolved, ambiguous, unknown_place, no_target, no_start)")
                   .Register(registry)),
        plans(prometheus::BuildCounter()
                  .Name("sitenav_planner_route_plans_total")
                  .Help("Scene-graph route plans, by outcome (succeeded, no_route, same_place)")
                  .Register(registry)),
        planning_seconds(prometheus::BuildHistogram()
                             .Name("sitenav_planner_route_planning_seconds")
                             .Help("Time to plan the K candidate routes on a scene graph (search only)")
                             .Register(registry)
                             .Add({}, prometheus::Histogram::BucketBoundaries{0.0001, 0.0003, 0.001, 0.003, 0.01,
                                                                              0.03, 0.1})),
        decisions(prometheus::BuildCounter()
                      .Name("sitenav_planner_route_decisions_total")
                      .Help("Route choices and route texts, by task (choose_route, describe_route), method "
                            "(vlm, deterministic) and fallback reason (unspecified when none)")
                      .Register(registry)) {}
  prometheus::Family<prometheus::Counter>& parses;
  prometheus::Family<prometheus::Counter>& plans;
  prometheus::Histogram& planning_seconds;
  prometheus::Family<prometheus::Counter>& decisions;

  void Decision(const std::string& task, v1::GenerationMethod method, v1::FallbackReason reason) {
    decisions
        .Add({{"task", task},
              {"method", EnumLabel(v1::GenerationMethod_Name(method), sizeof("GENERATION_METHOD_") - 1)},
              {"fallback", EnumLabel(v1::FallbackReason_Name(reason), sizeof("FALLBACK_REASON_") - 1)}})
        .Increment();
  }
};

absl::StatusOr<PlannerServiceOptions> PlannerServiceOptions::FromFlags() {
  PlannerServiceOptions options;
  SITENAV_ASSIGN_OR_RETURN(options.bim_channel, NewChannel(PeerAddress("bim")));
  options.bim_timeout = absl::Seconds(std::max(0.1, absl::GetFlag(FLAGS_planner_bim_timeout_s)));
  if (absl::GetFlag(FLAGS_plan_with_vlm)) {
    SITENAV_ASSIGN_OR_RETURN(auto channel, NewChannel(PeerAddress("vlm")));
    options.vlm = NewGrpcRouteVlm(std::move(channel), absl::Seconds(std::max(0.1, absl::GetFlag(FLAGS_planner_vlm_timeout_s))));
  }
  return options;
}

PlannerServiceImpl::PlannerServiceImpl(PlannerServiceOptions options, prometheus::Registry* metrics)
    : options_(std::move(options)) {
  if (options_.bim_channel) bim_ = v1::BimService::NewStub(options_.bim_channel);
  if (metrics != nullptr) metrics_ = std::make_unique<PlannerMetrics>(*metrics);
}

PlannerServiceImpl::~PlannerServiceImpl() = default;

absl::StatusOr<v1::SceneGraph> PlannerServiceImpl::FetchSceneGraph(const std::string& building_id) const {
  if (bim_ == nullptr) return absl::FailedPreconditionError("no BIM service is configured: pass scene_graph inline");
  grpc::ClientContext context;
  SetDeadline(context, options_.bim_timeout);
  v1::GetSceneGraphRequest request;
  request.set_building_id(building_id);
  v1::GetSceneGraphResponse response;
  SITENAV_RETURN_IF_ERROR(
      Annotate(FromGrpcStatus(bim_->GetSceneGraph(&context, request, &response)), absl::StrCat("bim GetSceneGraph ", building_id)));
  return std::move(*response.mutable_scene_graph());
}

absl::StatusOr<std::vector<v1::Image>> PlannerServiceImpl::FetchFloorPlans(const std::string& building_id,
                                                                           const v1::SceneGraph& graph,
                                                                           const std::vector<std::string>& codes) const {
  std::set<int> storeys;
  const std::set<std::string> wanted(codes.begin(), codes.end());
  for (const v1::SceneNode& node : graph.nodes()) {
    if (wanted.count(node.place().code()) && node.place().storey_index() >= 0) storeys.insert(node.place().storey_index());
  }
  std::vector<v1::Image> plans;
  for (int storey : storeys) {
    grpc::ClientContext context;
    SetDeadline(context, options_.bim_timeout);
    v1::GetFloorPlanRequest request;
    request.set_building_id(building_id);
    request.set_storey_index(storey);
    v1::GetFloorPlanResponse response;
    SITENAV_RETURN_IF_ERROR(Annotate(FromGrpcStatus(bim_->GetFloorPlan(&context, request, &response)),
                                     absl::StrCat("bim GetFloorPlan ", building_id, " storey ", storey)));
    plans.push_back(std::move(*response.mutable_floor_plan()->mutable_image()));
  }
  return plans;
}

grpc::Status PlannerServiceImpl::ParseInstruction(grpc::ServerContext*, const v1::ParseInstructionRequest* request,
                                                  v1::ParseInstructionResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id(), true));
    if (request->instruction().empty()) return absl::InvalidArgumentError("instruction: required");
    if (request->instruction().size() > kMaxInstructionBytes) {
      return absl::InvalidArgumentError(absl::StrCat("instruction: ", request->instruction().size(), " bytes; at most ",
                                                     kMaxInstructionBytes));
    }
    SITENAV_ASSIGN_OR_RETURN(v1::SceneGraph proto, FetchSceneGraph(request->building_id()));
    SITENAV_ASSIGN_OR_RETURN(SceneRouteGraph graph, SceneRouteGraph::Build(proto));
    const std::string& start = request->default_start_code();
    if (!start.empty()) {
      const v1::SceneNode* node = graph.FindNode(start);
      if (node == nullptr || node->kind() == v1::SCENE_NODE_KIND_COMPONENT) {
        return absl::InvalidArgumentError(
            absl::StrCat("default_start_code: '", start, "' is not a space of building ", request->building_id()));
      }
    }
    *response = planner::ParseInstruction(graph, request->instruction(), start);
    if (metrics_) {
      metrics_->parses.Add({{"outcome", EnumLabel(v1::ParseOutcome_Name(response->outcome()), sizeof("PARSE_OUTCOME_") - 1)}})
          .Increment();
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status PlannerServiceImpl::PlanRoutes(grpc::ServerContext* context, const v1::PlanRoutesRequest* request,
                                            v1::PlanRoutesResponse* response) {
  auto run = [&]() -> absl::Status {
    v1::SceneGraph fetched;
    const v1::SceneGraph* proto = nullptr;
    switch (request->graph_case()) {
      case v1::PlanRoutesRequest::kBuildingId:
        SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id(), true));
        break;
      case v1::PlanRoutesRequest::kSceneGraph: proto = &request->scene_graph(); break;
      default: return absl::InvalidArgumentError("graph: set building_id or scene_graph");
    }
    RouteQuery query;
    query.start_code = request->start_code();
    query.target_code = request->target_code();
    if (query.start_code.empty()) return absl::InvalidArgumentError("start_code: required");
    if (query.target_code.empty()) return absl::InvalidArgumentError("target_code: required");
    if (request->has_k() && (request->k() < 1 || request->k() > static_cast<uint32_t>(kMaxCandidates))) {
      return absl::InvalidArgumentError(absl::StrCat("k: ", request->k(), " is not in 1..", kMaxCandidates));
    }
    query.k = request->has_k() ? static_cast<int>(request->k()) : kDefaultCandidates;
    query.avoid_codes.assign(request->avoid_codes().begin(), request->avoid_codes().end());
    query.prefer_codes.assign(request->prefer_codes().begin(), request->prefer_codes().end());
    SITENAV_ASSIGN_OR_RETURN(query.costs, RouteCosts::FromProto(request->cost_model()));
    if (proto == nullptr) {
      SITENAV_ASSIGN_OR_RETURN(fetched, FetchSceneGraph(request->building_id()));
      proto = &fetched;
    }
    SITENAV_ASSIGN_OR_RETURN(SceneRouteGraph graph, SceneRouteGraph::Build(*proto));
    const auto started = std::chrono::steady_clock::now();
    SITENAV_ASSIGN_OR_RETURN(RoutePlan plan, graph.Plan(query, [context] { return context->IsCancelled(); }));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    if (context->IsCancelled()) return absl::CancelledError("the call was cancelled");
    response->set_outcome(plan.outcome);
    for (v1::Route& route : plan.candidates) *response->add_candidates() = std::move(route);
    response->set_planning_time_s(seconds);
    response->set_message(plan.message);
    if (metrics_) {
      metrics_->plans.Add({{"outcome", EnumLabel(v1::RoutePlanOutcome_Name(plan.outcome), sizeof("ROUTE_PLAN_OUTCOME_") - 1)}})
          .Increment();
      metrics_->planning_seconds.Observe(seconds);
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status PlannerServiceImpl::ChooseRoute(grpc::ServerContext*, const v1::ChooseRouteRequest* request,
                                             v1::ChooseRouteResponse* response) {
  auto run = [&]() -> absl::Status {
    if (request->candidates_size() == 0) return absl::InvalidArgumentError("candidates: at least one is required");
    if (request->candidates_size() > kMaxCandidates) {
      return absl::InvalidArgumentError(
          absl::StrCat("candidates: ", request->candidates_size(), " routes; at most ", kMaxCandidates));
    }
    for (int i = 0; i < request->candidates_size(); ++i) {
      SITENAV_RETURN_IF_ERROR(ValidateRoute(request->candidates(i), absl::StrCat("candidates[", i, "]")));
    }
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id(), false));
    SITENAV_RETURN_IF_ERROR(CheckPreference(request->preference()));
    RouteChoiceInput input;
    input.instruction = request->instruction();
    input.candidates.assign(request->candidates().begin(), request->candidates().end());
    input.preference = request->preference();
    input.vlm_backend = request->vlm_backend();
    // The floor plans are the VLM's visual prompt; without a building the VLM sees the texts only.
    if (UsesVlm(request->preference()) && !request->building_id().empty()) {
      SITENAV_ASSIGN_OR_RETURN(v1::SceneGraph graph, FetchSceneGraph(request->building_id()));
      std::vector<std::string> codes;
      for (const v1::Route& r : request->candidates()) codes.insert(codes.end(), r.node_codes().begin(), r.node_codes().end());
      SITENAV_ASSIGN_OR_RETURN(input.floor_plans, FetchFloorPlans(request->building_id(), graph, codes));
    }
    SITENAV_ASSIGN_OR_RETURN(*response, planner::ChooseRoute(input, options_.vlm.get()));
    if (metrics_) metrics_->Decision("choose_route", response->method(), response->fallback_reason());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status PlannerServiceImpl::DescribeRoute(grpc::ServerContext*, const v1::DescribeRouteRequest* request,
                                               v1::DescribeRouteResponse* response) {
  auto run = [&]() -> absl::Status {
    if (!request->has_route()) return absl::InvalidArgumentError("route: required");
    SITENAV_RETURN_IF_ERROR(ValidateRoute(request->route(), "route"));
    SITENAV_RETURN_IF_ERROR(CheckBuildingId(request->building_id(), false));
    SITENAV_RETURN_IF_ERROR(CheckPreference(request->preference()));
    RouteTextInput input;
    input.instruction = request->instruction();
    input.route = request->route();
    input.preference = request->preference();
    input.vlm_backend = request->vlm_backend();
    if (!request->building_id().empty()) {
      SITENAV_ASSIGN_OR_RETURN(v1::SceneGraph graph, FetchSceneGraph(request->building_id()));
      for (const v1::SceneNode& node : graph.nodes()) input.long_names[node.place().code()] = node.place().long_name();
      for (const std::string& code : request->route().node_codes()) {
        if (input.long_names.count(code) == 0) {
          return absl::InvalidArgumentError(
              absl::StrCat("route.node_codes: '", code, "' is not a space of building ", request->building_id()));
        }
      }
      if (UsesVlm(request->preference())) {
        const std::vector<std::string> codes(request->route().node_codes().begin(), request->route().node_codes().end());
        SITENAV_ASSIGN_OR_RETURN(input.floor_plans, FetchFloorPlans(request->building_id(), graph, codes));
      }
    }
    SITENAV_ASSIGN_OR_RETURN(*response, planner::DescribeRoute(input, options_.vlm.get()));
    if (metrics_) metrics_->Decision("describe_route", response->method(), response->fallback_reason());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status PlannerServiceImpl::PlanGridPath(grpc::ServerContext* context, const v1::PlanGridPathRequest* request,
                                              v1::PlanGridPathResponse* response) {
  return planner::PlanGridPath(*request, response, ControlOf(context));
}

grpc::Status PlannerServiceImpl::OptimizeTrajectory(grpc::ServerContext* context,
                                                    const v1::OptimizeTrajectoryRequest* request,
                                                    v1::OptimizeTrajectoryResponse* response) {
  return planner::OptimizeTrajectory(*request, response, ControlOf(context));
}

grpc::Status PlannerServiceImpl::EvaluateText(grpc::ServerContext*, const v1::EvaluateTextRequest* request,
                                              v1::EvaluateTextResponse* response) {
  auto run = [&]() -> absl::Status {
    if (request->pairs_size() == 0) return absl::InvalidArgumentError("pairs: at least one is required");
    if (static_cast<size_t>(request->pairs_size()) > kMaxTextPairs) {
      return absl::InvalidArgumentError(absl::StrCat("pairs: ", request->pairs_size(), "; at most ", kMaxTextPairs));
    }
    std::vector<TextPair> pairs;
    for (int i = 0; i < request->pairs_size(); ++i) {
      const v1::TextPair& p = request->pairs(i);
      if (p.references_size() == 0) {
        return absl::InvalidArgumentError(absl::StrCat("pairs[", i, "].references: at least one is required"));
      }
      if (p.hypothesis().size() > kMaxTextBytes) {
        return absl::InvalidArgumentError(absl::StrCat("pairs[", i, "].hypothesis: longer than ", kMaxTextBytes, " bytes"));
      }
      for (int j = 0; j < p.references_size(); ++j) {
        if (p.references(j).size() > kMaxTextBytes) {
          return absl::InvalidArgumentError(
              absl::StrCat("pairs[", i, "].references[", j, "]: longer than ", kMaxTextBytes, " bytes"));
        }
      }
      pairs.push_back({p.hypothesis(), {p.references().begin(), p.references().end()}});
    }
    SITENAV_ASSIGN_OR_RETURN(TextEvaluation e, EvaluateTexts(pairs, request->lowercase()));
    response->set_bleu(e.bleu.score);
    response->set_rouge_l_f1(e.rouge_l_f1);
    response->set_token_f1(e.token_f1);
    v1::BleuDetail* detail = response->mutable_bleu_detail();
    for (double p : e.bleu.precisions) detail->add_precisions(p);
    detail->set_brevity_penalty(e.bleu.brevity_penalty);
    detail->set_hypothesis_length(e.bleu.hypothesis_length);
    detail->set_reference_length(e.bleu.reference_length);
    for (const PairScores& s : e.per_pair) {
      v1::TextScores* out = response->add_per_pair();
      out->set_bleu(s.bleu);
      out->set_rouge_l_f1(s.rouge_l_f1);
      out->set_token_f1(s.token_f1);
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

}  // namespace sitenav::planner
