// sitenav plan: route planning and text metrics from the command line.
//
//   sitenav plan route --building=FILE.ifc --from=H106 --to=R207 [--k=5]   # locally, the planner library
//   sitenav plan route --building=BUILDING_ID --from=H106 --to=R207 [--k=5] [--server=planner]
//   sitenav plan eval --hyp=FILE --ref=FILE[,FILE...] [--lowercase]
//
// `route` prints the candidate routes, the chosen one with the reason and who chose it, and the
// sub-tasks. With a FILE it ingests the IFC locally (as `sitenav bim ingest` does) and uses the
// deterministic scorer and templates; with a building id it calls sitenav-planner, which fetches the
// building from sitenav-bim and uses the VLM when it is configured to. `eval` scores one hypothesis per
// line against the reference file(s) line by line: corpus BLEU-4 (sacrebleu, tokenize="none"), mean
// ROUGE-L F1 and Token F1.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/client.h"
#include "common/config.h"
#include "common/file.h"
#include "common/sha256.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/bim_ingest/ingest.h"
#include "services/route_planner/route_choice.h"
#include "services/route_planner/route_text.h"
#include "tools/sitenav/plan_grid_command.h"
#include "services/route_planner/scene_routes.h"
#include "services/route_planner/text_metrics.h"
#include "sitenav/v1/planner.grpc.pb.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, building, "", "plan route: an IFC file (planned locally) or a building id of sitenav-bim");
ABSL_FLAG(int, k, 5, "plan route: number of candidate routes (1 to 20)");
ABSL_FLAG(std::string, hyp, "", "plan eval: file of generated texts, one per line");
ABSL_FLAG(std::string, ref, "", "plan eval: reference file(s), comma-separated, one text per line each");
ABSL_FLAG(bool, lowercase, false, "plan eval: lower-case before tokenising");
ABSL_FLAG(double, plan_timeout_s, 120, "plan route --building=ID: deadline of each planner call, in seconds");
// Shared with `sitenav sim path` (points there, place codes here) and `sitenav bim` / `vlm`.
ABSL_DECLARE_FLAG(std::string, from);
ABSL_DECLARE_FLAG(std::string, to);
ABSL_DECLARE_FLAG(std::string, server);

namespace sitenav::cli {
namespace {

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sitenav plan: %s\n", status.ToString().c_str());
  return 1;
}

void PrintCandidates(const std::vector<v1::Route>& candidates) {
  std::printf("candidates   %zu\n", candidates.size());
  for (const v1::Route& r : candidates) {
    std::printf("  %-8s %6.1f m  cost %6.1f  floors %u  doors %u  turns %u  landmarks %d\n           %s\n",
                r.route_id().c_str(), r.length_m(), r.cost_m(), r.floor_changes(), r.door_count(), r.turn_count(),
                r.landmarks_size(), r.text().c_str());
  }
}

void PrintChoice(const v1::ChooseRouteResponse& chosen) {
  std::printf("chosen       %s (candidate %u) by %s: %s\n", chosen.route().route_id().c_str(), chosen.chosen_index(),
              chosen.method() == v1::GENERATION_METHOD_VLM ? "the VLM" : "the deterministic scorer",
              chosen.reason().c_str());
  if (chosen.fallback_reason() != v1::FALLBACK_REASON_UNSPECIFIED) {
    std::printf("             fallback %s: %s\n", v1::FallbackReason_Name(chosen.fallback_reason()).c_str(),
                chosen.fallback_detail().c_str());
  }
}

void PrintText(const v1::DescribeRouteResponse& text) {
  std::printf("description  %s\n", text.global_description().c_str());
  std::printf("sub-tasks    %d (%s)\n", text.subtasks_size(),
              text.method() == v1::GENERATION_METHOD_VLM ? "VLM" : "templates");
  for (const v1::SubTask& s : text.subtasks()) {
    std::printf("  %u. %s\n     goal %s at (%.2f, %.2f, %.2f) within %.1f m", s.index() + 1, s.text().c_str(),
                s.goal_code().c_str(), s.goal_point().x_m(), s.goal_point().y_m(), s.goal_point().z_m(), s.goal_radius_m());
    std::string keys;
    for (const v1::SceneInstruction& i : s.instructions()) absl::StrAppend(&keys, keys.empty() ? "" : ", ", i.key());
    std::printf("; instructions: %s\n", keys.empty() ? "none" : keys.c_str());
  }
}

int RouteLocally(const std::string& path, const std::string& from, const std::string& to, int k) {
  absl::StatusOr<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return Fail(bytes.status());
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  options.set_skip_world_mesh(true);
  absl::StatusOr<bim::IngestedBuilding> building = bim::IngestIfc(*std::move(bytes), path, options);
  if (!building.ok()) return Fail(building.status());
  absl::StatusOr<planner::SceneRouteGraph> graph = planner::SceneRouteGraph::Build(building->scene_graph);
  if (!graph.ok()) return Fail(graph.status());
  planner::RouteQuery query;
  query.start_code = from;
  query.target_code = to;
  query.k = k;
  absl::StatusOr<planner::RoutePlan> plan = graph->Plan(query);
  if (!plan.ok()) return Fail(plan.status());
  std::printf("building     %s (%s), locally\n", path.c_str(), building->building.building_id().c_str());
  if (plan->candidates.empty()) {
    std::printf("no route     %s\n", plan->message.c_str());
    return 1;
  }
  PrintCandidates(plan->candidates);
  planner::RouteChoiceInput choice;
  choice.instruction = absl::StrCat("inspect ", to, " starting from ", from);
  choice.candidates = plan->candidates;
  choice.preference = v1::METHOD_PREFERENCE_DETERMINISTIC;
  absl::StatusOr<v1::ChooseRouteResponse> chosen = planner::ChooseRoute(choice, nullptr);
  if (!chosen.ok()) return Fail(chosen.status());
  PrintChoice(*chosen);
  planner::RouteTextInput text_input;
  text_input.instruction = choice.instruction;
  text_input.route = chosen->route();
  text_input.preference = v1::METHOD_PREFERENCE_DETERMINISTIC;
  for (const v1::SceneNode& node : building->scene_graph.nodes()) {
    text_input.long_names[node.place().code()] = node.place().long_name();
  }
  absl::StatusOr<v1::DescribeRouteResponse> text = planner::DescribeRoute(text_input, nullptr);
  if (!text.ok()) return Fail(text.status());
  PrintText(*text);
  return 0;
}

int RouteThroughService(const std::string& building_id, const std::string& from, const std::string& to, int k) {
  std::string address;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ServerChannel("planner", &address);
  if (!channel.ok()) return Fail(channel.status());
  auto stub = v1::PlannerService::NewStub(*channel);
  const absl::Duration timeout = absl::Seconds(absl::GetFlag(FLAGS_plan_timeout_s));
  auto call = [&](auto method, const auto& request, auto* response) {
    grpc::ClientContext context;
    SetDeadline(context, timeout);
    return Annotate(FromGrpcStatus(((*stub).*method)(&context, request, response)), address);
  };
  v1::PlanRoutesRequest plan;
  plan.set_building_id(building_id);
  plan.set_start_code(from);
  plan.set_target_code(to);
  plan.set_k(static_cast<uint32_t>(k));
  v1::PlanRoutesResponse routes;
  if (absl::Status s = call(&v1::PlannerService::Stub::PlanRoutes, plan, &routes); !s.ok()) return Fail(s);
  std::printf("building     %s, through %s (planned in %.2f ms)\n", building_id.c_str(), address.c_str(),
              routes.planning_time_s() * 1000);
  if (routes.candidates_size() == 0) {
    std::printf("no route     %s\n", routes.message().c_str());
    return 1;
  }
  PrintCandidates({routes.candidates().begin(), routes.candidates().end()});
  v1::ChooseRouteRequest choose;
  choose.set_building_id(building_id);
  choose.set_instruction(absl::StrCat("inspect ", to, " starting from ", from));
  *choose.mutable_candidates() = routes.candidates();
  v1::ChooseRouteResponse chosen;
  if (absl::Status s = call(&v1::PlannerService::Stub::ChooseRoute, choose, &chosen); !s.ok()) return Fail(s);
  PrintChoice(chosen);
  v1::DescribeRouteRequest describe;
  describe.set_building_id(building_id);
  describe.set_instruction(choose.instruction());
  *describe.mutable_route() = chosen.route();
  v1::DescribeRouteResponse text;
  if (absl::Status s = call(&v1::PlannerService::Stub::DescribeRoute, describe, &text); !s.ok()) return Fail(s);
  PrintText(text);
  if (text.fallback_reason() != v1::FALLBACK_REASON_UNSPECIFIED) {
    std::printf("             text fallback %s: %s\n", v1::FallbackReason_Name(text.fallback_reason()).c_str(),
                text.fallback_detail().c_str());
  }
  return 0;
}

int Route() {
  const std::string building = absl::GetFlag(FLAGS_building);
  const std::string from = absl::GetFlag(FLAGS_from), to = absl::GetFlag(FLAGS_to);
  const int k = absl::GetFlag(FLAGS_k);
  if (building.empty() || from.empty() || to.empty()) {
    std::fprintf(stderr, "sitenav plan route: --building, --from and --to are required\n");
    return 2;
  }
  if (k < 1 || k > planner::kMaxCandidates) {
    std::fprintf(stderr, "sitenav plan route: --k=%d is not in 1..%d\n", k, planner::kMaxCandidates);
    return 2;
  }
  std::error_code error;
  if (std::filesystem::is_regular_file(building, error)) return RouteLocally(building, from, to, k);
  if (IsSha256Hex(building)) return RouteThroughService(building, from, to, k);
  std::fprintf(stderr, "sitenav plan route: --building=%s is neither a file nor a building id\n", building.c_str());
  return 2;
}

absl::StatusOr<std::vector<std::string>> Lines(const std::string& path) {
  SITENAV_ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  if (!lines.empty() && lines.back().empty()) lines.pop_back();
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
  }
  return lines;
}

int Eval() {
  const std::string hyp = absl::GetFlag(FLAGS_hyp), ref = absl::GetFlag(FLAGS_ref);
  if (hyp.empty() || ref.empty()) {
    std::fprintf(stderr, "sitenav plan eval: --hyp and --ref are required\n");
    return 2;
  }
  absl::StatusOr<std::vector<std::string>> hyps = Lines(hyp);
  if (!hyps.ok()) return Fail(hyps.status());
  std::vector<planner::TextPair> pairs;
  for (const std::string& h : *hyps) pairs.push_back({h, {}});
  for (absl::string_view file : absl::StrSplit(ref, ',', absl::SkipEmpty())) {
    absl::StatusOr<std::vector<std::string>> refs = Lines(std::string(file));
    if (!refs.ok()) return Fail(refs.status());
    if (refs->size() != pairs.size()) {
      return Fail(absl::InvalidArgumentError(absl::StrCat(std::string(file), ": ", refs->size(), " lines, but ", hyp,
                                                          " has ", pairs.size())));
    }
    for (size_t i = 0; i < pairs.size(); ++i) pairs[i].references.push_back((*refs)[i]);
  }
  absl::StatusOr<planner::TextEvaluation> e = planner::EvaluateTexts(pairs, absl::GetFlag(FLAGS_lowercase));
  if (!e.ok()) return Fail(e.status());
  std::printf("segments     %zu\n", pairs.size());
  std::printf("BLEU         %.2f  %.1f/%.1f/%.1f/%.1f (BP = %.3f hyp_len = %llu ref_len = %llu; sacrebleu tokenize=none)\n",
              e->bleu.score, e->bleu.precisions[0], e->bleu.precisions[1], e->bleu.precisions[2], e->bleu.precisions[3],
              e->bleu.brevity_penalty, static_cast<unsigned long long>(e->bleu.hypothesis_length),
              static_cast<unsigned long long>(e->bleu.reference_length));
  std::printf("ROUGE-L F1   %.3f\n", e->rouge_l_f1);
  std::printf("Token F1     %.3f\n", e->token_f1);
  return 0;
}

}  // namespace

int RunPlan(const std::vector<std::string>& args) {
  if (args.empty()) {
    std::fprintf(stderr, "sitenav plan: route or eval (sitenav help)\n");
    return 2;
  }
  if (args[0] == "route" && args.size() == 1) return Route();
  if (args[0] == "eval" && args.size() == 1) return Eval();
  if (args[0] == "grid") return RunPlanGrid({args.begin() + 1, args.end()});
  std::fprintf(stderr, "sitenav plan: unknown subcommand '%s' (route, eval, grid)\n", args[0].c_str());
  return 2;
}

}  // namespace sitenav::cli
