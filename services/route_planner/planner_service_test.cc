// PlannerService over real gRPC on loopback, with the sample building in an in-process BIM service and
// a VLM proxy whose model is the scripted fake OpenAI-compatible server: routes from a building id or an
// inline graph, instruction parsing, selection and text by the VLM (floor plans sent as images), a VLM
// that picks a candidate that does not exist (rejected, scorer used, reported), text that fails the
// route validation, every bad field named, and the metrics series.
#include "services/route_planner/planner_service.h"

#include <cmath>

#include <filesystem>
#include <memory>

#include "absl/time/time.h"
#include "common/client.h"
#include "common/file.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "prometheus/metric_family.h"
#include "prometheus/registry.h"
#include "services/bim_ingest/bim_service.h"
#include "services/route_planner/grid_proto.h"
#include "services/route_planner/grid_testing.h"
#include "services/route_planner/route_choice.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/vlm_service.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/in_process_server.h"

namespace sitenav::planner {
namespace {

namespace fs = std::filesystem;
using ::sitenav::testing::FakeOpenAiServer;
using ::sitenav::testing::FakeReply;
using ::sitenav::testing::InProcessServer;

// The BIM service with the sample building, the VLM proxy over the fake model, and two planners: one
// with the VLM configured, one without.
class Stack {
 public:
  Stack() {
    const fs::path data = fs::path(::testing::TempDir()) / "planner_service_bim";
    fs::remove_all(data);
    fs::create_directories(data);
    fs::copy_file(SITENAV_SAMPLE_BUILDING, data / "sample_building.ifc");
    bim::BimServiceOptions bim_options;
    bim_options.data_dir = data;
    bim_ = std::make_unique<bim::BimServiceImpl>(bim_options, nullptr);
    EXPECT_TRUE(bim_->Open().ok());
    bim_server_ = std::make_unique<InProcessServer>(std::vector<grpc::Service*>{bim_.get()});
    {
      auto stub = v1::BimService::NewStub(bim_server_->channel());
      grpc::ClientContext context;
      SetDeadline(context, absl::Seconds(60));
      v1::IngestIfcRequest request;
      request.set_path("sample_building.ifc");
      v1::IngestIfcResponse response;
      grpc::Status status = stub->IngestIfc(&context, request, &response);
      EXPECT_TRUE(status.ok()) << status.error_message();
      building_id = response.result().building().building_id();
      grpc::ClientContext graph_context;
      SetDeadline(graph_context, absl::Seconds(10));
      v1::GetSceneGraphRequest graph_request;
      graph_request.set_building_id(building_id);
      v1::GetSceneGraphResponse graph_response;
      EXPECT_TRUE(stub->GetSceneGraph(&graph_context, graph_request, &graph_response).ok());
      scene_graph = graph_response.scene_graph();
    }

    fake = std::move(*FakeOpenAiServer::Start());
    vlm::VlmServiceOptions vlm_options;
    vlm_options.prompt_dir = vlm::DefaultPromptDir();
    vlm_options.base_url = fake->base_url();
    vlm_options.model = "qwen3-vl-8b-instruct";
    vlm_options.api_key_env = "";
    vlm_ = std::make_unique<vlm::VlmServiceImpl>(vlm_options);
    EXPECT_TRUE(vlm_->Open().ok());
    vlm_server_ = std::make_unique<InProcessServer>(std::vector<grpc::Service*>{vlm_.get()});

    PlannerServiceOptions with_vlm;
    with_vlm.bim_channel = bim_server_->channel();
    with_vlm.vlm = NewGrpcRouteVlm(vlm_server_->channel(), absl::Seconds(30));
    planner_ = std::make_unique<PlannerServiceImpl>(with_vlm, &registry);
    PlannerServiceOptions without_vlm;
    without_vlm.bim_channel = bim_server_->channel();
    plain_planner_ = std::make_unique<PlannerServiceImpl>(without_vlm, nullptr);
    planner_server_ = std::make_unique<InProcessServer>(std::vector<grpc::Service*>{planner_.get()});
    plain_server_ = std::make_unique<InProcessServer>(std::vector<grpc::Service*>{plain_planner_.get()});
    planner = v1::PlannerService::NewStub(planner_server_->channel());
    plain = v1::PlannerService::NewStub(plain_server_->channel());
  }

  std::string building_id;
  v1::SceneGraph scene_graph;
  std::unique_ptr<FakeOpenAiServer> fake;
  prometheus::Registry registry;
  std::unique_ptr<v1::PlannerService::Stub> planner;  // with the VLM
  std::unique_ptr<v1::PlannerService::Stub> plain;    // without

 private:
  std::unique_ptr<bim::BimServiceImpl> bim_;
  std::unique_ptr<InProcessServer> bim_server_;
  std::unique_ptr<vlm::VlmServiceImpl> vlm_;
  std::unique_ptr<InProcessServer> vlm_server_;
  std::unique_ptr<PlannerServiceImpl> planner_;
  std::unique_ptr<PlannerServiceImpl> plain_planner_;
  std::unique_ptr<InProcessServer> planner_server_;
  std::unique_ptr<InProcessServer> plain_server_;
};

Stack& S() {
  static Stack* stack = new Stack();
  return *stack;
}

template <typename Request, typename Response, typename Method>
grpc::Status Call(v1::PlannerService::Stub& stub, Method method, const Request& request, Response* response) {
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(60));
  return (stub.*method)(&context, request, response);
}

v1::PlanRoutesResponse Plan(const std::string& from, const std::string& to) {
  v1::PlanRoutesRequest request;
  request.set_building_id(S().building_id);
  request.set_start_code(from);
  request.set_target_code(to);
  v1::PlanRoutesResponse response;
  grpc::Status status = Call(*S().plain, &v1::PlannerService::Stub::PlanRoutes, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

TEST(PlannerServiceTest, PlansRoutesFromTheBimServiceOrAnInlineGraph) {
  v1::PlanRoutesResponse routes = Plan("H101", "H205");
  ASSERT_EQ(routes.outcome(), v1::ROUTE_PLAN_OUTCOME_SUCCEEDED);
  ASSERT_EQ(routes.candidates_size(), 5);
  EXPECT_GT(routes.planning_time_s(), 0);
  for (const v1::Route& r : routes.candidates()) {
    bool stairs = false;
    for (const v1::RouteLeg& leg : r.legs()) stairs |= leg.access() == v1::ACCESS_TYPE_STAIR;
    EXPECT_TRUE(stairs) << r.text();
  }
  v1::PlanRoutesRequest inline_request;
  *inline_request.mutable_scene_graph() = S().scene_graph;
  inline_request.set_start_code("H101");
  inline_request.set_target_code("H205");
  inline_request.set_k(3);
  v1::PlanRoutesResponse inline_routes;
  ASSERT_TRUE(Call(*S().plain, &v1::PlannerService::Stub::PlanRoutes, inline_request, &inline_routes).ok());
  ASSERT_EQ(inline_routes.candidates_size(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(inline_routes.candidates(i).text(), routes.candidates(i).text());

  // Grid planning over gRPC: a wall with a gap at its east end between start and goal.
  v1::PlanGridPathResponse grid;
  grpc::Status status = Call(*S().plain, &v1::PlannerService::Stub::PlanGridPath, v1::PlanGridPathRequest(), &grid);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("grid"), std::string::npos) << status.error_message();
  std::vector<std::string> rows(20, std::string(40, '.'));
  rows[10] = std::string(30, '#') + std::string(10, '.');
  v1::PlanGridPathRequest grid_request;
  ToProto(testing::GridFromText(rows, 0.05), grid_request.mutable_grid());
  grid_request.mutable_start()->set_x_m(0.2);
  grid_request.mutable_start()->set_y_m(0.2);
  grid_request.mutable_goal()->set_x_m(0.2);
  grid_request.mutable_goal()->set_y_m(0.8);
  grid_request.mutable_inflation()->set_inscribed_radius_m(0.05);
  grid_request.set_planner(v1::GRID_PLANNER_ASTAR);
  status = Call(*S().plain, &v1::PlannerService::Stub::PlanGridPath, grid_request, &grid);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(grid.reason(), v1::PATH_PLAN_REASON_SUCCEEDED) << grid.message();
  double length = 0;
  for (int i = 1; i < grid.poses_size(); ++i) {
    length += std::hypot(grid.poses(i).x_m() - grid.poses(i - 1).x_m(), grid.poses(i).y_m() - grid.poses(i - 1).y_m());
  }
  EXPECT_GT(length, 2.6) << "around the wall through the gap at x >= 1.5 m";
}

TEST(PlannerServiceTest, ParsesInstructionsAgainstTheBuilding) {
  v1::ParseInstructionRequest request;
  request.set_building_id(S().building_id);
  request.set_instruction("inspect the lecture hall starting from the lobby");
  v1::ParseInstructionResponse response;
  ASSERT_TRUE(Call(*S().plain, &v1::PlannerService::Stub::ParseInstruction, request, &response).ok());
  ASSERT_EQ(response.outcome(), v1::PARSE_OUTCOME_RESOLVED) << response.message();
  EXPECT_EQ(response.start().place().long_name(), "Lobby");
  EXPECT_EQ(response.target().place().long_name(), "Lecture Hall");
}

TEST(PlannerServiceTest, WithoutAVlmTheScorerAndTemplatesAnswerAndSaySo) {
  v1::PlanRoutesResponse routes = Plan("R110", "R316");
  v1::ChooseRouteRequest choose;
  choose.set_building_id(S().building_id);
  *choose.mutable_candidates() = routes.candidates();
  v1::ChooseRouteResponse chosen;
  ASSERT_TRUE(Call(*S().plain, &v1::PlannerService::Stub::ChooseRoute, choose, &chosen).ok());
  EXPECT_EQ(chosen.method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(chosen.fallback_reason(), v1::FALLBACK_REASON_NOT_CONFIGURED);
  std::vector<v1::Route> candidates(routes.candidates().begin(), routes.candidates().end());
  EXPECT_EQ(chosen.chosen_index(), BestScore(ScoreRoutes(candidates)));
  EXPECT_EQ(chosen.scores_size(), 5);

  v1::DescribeRouteRequest describe;
  describe.set_building_id(S().building_id);
  *describe.mutable_route() = chosen.route();
  v1::DescribeRouteResponse text;
  ASSERT_TRUE(Call(*S().plain, &v1::PlannerService::Stub::DescribeRoute, describe, &text).ok());
  EXPECT_EQ(text.method(), v1::GENERATION_METHOD_DETERMINISTIC);
  ASSERT_GE(text.subtasks_size(), 3);
  EXPECT_NE(text.subtasks(0).text().find("("), std::string::npos) << "long names from the building: " << text.subtasks(0).text();
  EXPECT_EQ(text.subtasks(text.subtasks_size() - 1).goal_code(), "R316");
}

TEST(PlannerServiceTest, TheVlmChoosesWithFloorPlansAndAnInventedCandidateIsRejected) {
  v1::PlanRoutesResponse routes = Plan("R110", "R316");
  ASSERT_EQ(routes.candidates_size(), 5);
  v1::ChooseRouteRequest choose;
  choose.set_building_id(S().building_id);
  choose.set_instruction("inspect R316 starting from R110");
  *choose.mutable_candidates() = routes.candidates();

  const size_t before = S().fake->request_count();
  S().fake->Enqueue(FakeReply::Completion(R"({"route_index": 3, "reason": "Wide corridors and the east stairs."})"));
  v1::ChooseRouteResponse chosen;
  grpc::Status status = Call(*S().planner, &v1::PlannerService::Stub::ChooseRoute, choose, &chosen);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(chosen.method(), v1::GENERATION_METHOD_VLM);
  EXPECT_EQ(chosen.chosen_index(), 3u);
  EXPECT_EQ(chosen.route().route_id(), routes.candidates(3).route_id());
  EXPECT_EQ(chosen.reason(), "Wide corridors and the east stairs.");
  EXPECT_EQ(chosen.vlm_call().backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
  // The model saw the candidates' texts and the floor plans of the three storeys the routes cross.
  ASSERT_EQ(S().fake->request_count(), before + 1);
  const auto body = S().fake->requests()[before].Json();
  int images = 0;
  std::string prompt;
  for (const auto& message : body["messages"]) {
    if (message["content"].is_string()) {
      prompt += message["content"].get<std::string>();
      continue;
    }
    for (const auto& part : message["content"]) {
      if (part["type"] == "image_url") ++images;
      if (part["type"] == "text") prompt += part["text"].get<std::string>();
    }
  }
  EXPECT_EQ(images, 3);
  EXPECT_NE(prompt.find(routes.candidates(4).text().substr(0, 40)), std::string::npos);

  // Candidate 9 of 5, twice (the proxy's repair re-ask too): rejected, the scorer chooses, and says why.
  S().fake->Enqueue(FakeReply::Completion(R"({"route_index": 9, "reason": "The ninth."})"));
  S().fake->Enqueue(FakeReply::Completion(R"({"route_index": 9, "reason": "Still the ninth."})"));
  v1::ChooseRouteResponse rejected;
  ASSERT_TRUE(Call(*S().planner, &v1::PlannerService::Stub::ChooseRoute, choose, &rejected).ok());
  EXPECT_EQ(rejected.method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(rejected.fallback_reason(), v1::FALLBACK_REASON_INVALID_CHOICE);
  EXPECT_NE(rejected.fallback_detail().find("9"), std::string::npos) << rejected.fallback_detail();
  std::vector<v1::Route> candidates(routes.candidates().begin(), routes.candidates().end());
  EXPECT_EQ(rejected.chosen_index(), BestScore(ScoreRoutes(candidates)));
  EXPECT_EQ(rejected.vlm_call().outcome(), v1::VLM_OUTCOME_FALLBACK);
  EXPECT_NE(rejected.reason().find("lowest score"), std::string::npos);

  // Asked for the deterministic method, the model is not called.
  choose.set_preference(v1::METHOD_PREFERENCE_DETERMINISTIC);
  const size_t calls = S().fake->request_count();
  v1::ChooseRouteResponse det;
  ASSERT_TRUE(Call(*S().planner, &v1::PlannerService::Stub::ChooseRoute, choose, &det).ok());
  EXPECT_EQ(S().fake->request_count(), calls);
  EXPECT_EQ(det.method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(det.fallback_reason(), v1::FALLBACK_REASON_UNSPECIFIED);
}

TEST(PlannerServiceTest, VlmRouteTextIsValidatedAgainstTheRoute) {
  const v1::Route route = Plan("H101", "H205").candidates(0);
  const std::string target = route.node_codes(route.node_codes_size() - 1);
  v1::DescribeRouteRequest describe;
  describe.set_building_id(S().building_id);
  describe.set_instruction("inspect " + target);
  *describe.mutable_route() = route;

  // A good answer: two sub-tasks that split the route at its first staircase.
  int stair = 0;
  while (route.node_codes(stair)[0] != 'S') ++stair;
  auto codes = [&](int from, int to) {
    nlohmann::json list = nlohmann::json::array();
    for (int i = from; i <= to; ++i) list.push_back(route.node_codes(i));
    return list;
  };
  nlohmann::json good = {
      {"global_description", "Along the corridor, up the stairs, into the east corridor."},
      {"subtasks",
       {{{"text", "Walk to staircase " + route.node_codes(stair) + "."}, {"goal_code", route.node_codes(stair)},
         {"node_codes", codes(0, stair)}},
        {{"text", "Climb the stairs and walk into " + target + "."}, {"goal_code", target},
         {"node_codes", codes(stair, route.node_codes_size() - 1)}}}}};
  S().fake->Enqueue(FakeReply::Completion(good.dump()));
  v1::DescribeRouteResponse text;
  grpc::Status status = Call(*S().planner, &v1::PlannerService::Stub::DescribeRoute, describe, &text);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(text.method(), v1::GENERATION_METHOD_VLM) << text.fallback_detail();
  ASSERT_EQ(text.subtasks_size(), 2);
  EXPECT_EQ(text.subtasks(1).goal_code(), target);
  EXPECT_GT(text.subtasks(1).instructions_size(), 0);
  EXPECT_TRUE(text.subtasks(1).has_goal_point());

  // Sub-task texts naming a room that is not on the route pass the proxy's checks (codes in the fields
  // are fine) but not the planner's: templates, VALIDATION_FAILED naming the code.
  nlohmann::json stray = good;
  stray["subtasks"][0]["text"] = "Walk through R130 to staircase " + route.node_codes(stair) + ".";
  S().fake->Enqueue(FakeReply::Completion(stray.dump()));
  v1::DescribeRouteResponse fallback;
  ASSERT_TRUE(Call(*S().planner, &v1::PlannerService::Stub::DescribeRoute, describe, &fallback).ok());
  EXPECT_EQ(fallback.method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(fallback.fallback_reason(), v1::FALLBACK_REASON_VALIDATION_FAILED);
  EXPECT_NE(fallback.fallback_detail().find("R130"), std::string::npos) << fallback.fallback_detail();
  EXPECT_GE(fallback.subtasks_size(), 3);
  EXPECT_EQ(fallback.vlm_call().backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
}

TEST(PlannerServiceTest, EvaluatesTexts) {
  v1::EvaluateTextRequest request;
  v1::TextPair* pair = request.add_pairs();
  pair->set_hypothesis("a b c d e f");
  pair->add_references("a x c e f y g");
  v1::EvaluateTextResponse response;
  ASSERT_TRUE(Call(*S().plain, &v1::PlannerService::Stub::EvaluateText, request, &response).ok());
  EXPECT_NEAR(response.rouge_l_f1(), 8.0 / 13.0, 1e-12);
  EXPECT_NEAR(response.token_f1(), 8.0 / 13.0, 1e-12);
  EXPECT_EQ(response.bleu_detail().precisions_size(), 4);
  EXPECT_EQ(response.bleu_detail().hypothesis_length(), 6u);
  ASSERT_EQ(response.per_pair_size(), 1);
}

TEST(PlannerServiceTest, BadRequestsNameTheField) {
  auto expect = [](grpc::Status status, const std::string& field, grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT) {
    EXPECT_EQ(status.error_code(), code) << status.error_message();
    EXPECT_NE(status.error_message().find(field), std::string::npos) << status.error_message();
  };
  auto& stub = *S().plain;
  v1::PlanRoutesResponse routes;
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, v1::PlanRoutesRequest(), &routes), "graph");
  v1::PlanRoutesRequest plan;
  plan.set_building_id("not-a-hash");
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, plan, &routes), "building_id");
  plan.set_building_id(std::string(64, 'a'));
  plan.set_start_code("H101");
  plan.set_target_code("R230");
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, plan, &routes), std::string(64, 'a'), grpc::StatusCode::NOT_FOUND);
  plan.set_building_id(S().building_id);
  plan.set_k(0);
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, plan, &routes), "k:");
  plan.set_k(3);
  plan.set_start_code("H999");
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, plan, &routes), "start_code");
  plan.set_start_code("H101");
  plan.mutable_cost_model()->set_stair_cost_m_per_floor(-1);
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, plan, &routes), "cost_model.stair_cost_m_per_floor");
  plan.clear_cost_model();
  plan.add_avoid_codes("X42");
  expect(Call(stub, &v1::PlannerService::Stub::PlanRoutes, plan, &routes), "avoid_codes[0]");

  v1::ParseInstructionResponse parsed;
  v1::ParseInstructionRequest parse;
  parse.set_building_id(S().building_id);
  expect(Call(stub, &v1::PlannerService::Stub::ParseInstruction, parse, &parsed), "instruction");
  parse.set_instruction("go to the kitchen");
  parse.set_default_start_code("C105");
  expect(Call(stub, &v1::PlannerService::Stub::ParseInstruction, parse, &parsed), "default_start_code");

  v1::ChooseRouteResponse chosen;
  expect(Call(stub, &v1::PlannerService::Stub::ChooseRoute, v1::ChooseRouteRequest(), &chosen), "candidates");
  v1::ChooseRouteRequest choose;
  *choose.add_candidates() = Plan("H101", "R230").candidates(0);
  choose.mutable_candidates(0)->mutable_legs(0)->set_to_code("R999");
  expect(Call(stub, &v1::PlannerService::Stub::ChooseRoute, choose, &chosen), "candidates[0].legs[0]");
  choose.mutable_candidates(0)->CopyFrom(Plan("H101", "R230").candidates(0));
  choose.set_preference(static_cast<v1::MethodPreference>(9));
  expect(Call(stub, &v1::PlannerService::Stub::ChooseRoute, choose, &chosen), "preference");

  v1::DescribeRouteResponse text;
  expect(Call(stub, &v1::PlannerService::Stub::DescribeRoute, v1::DescribeRouteRequest(), &text), "route");
  v1::DescribeRouteRequest describe;
  describe.set_building_id(S().building_id);
  *describe.mutable_route() = Plan("H101", "R230").candidates(0);
  describe.mutable_route()->set_node_codes(0, "H999");
  describe.mutable_route()->mutable_legs(0)->set_from_code("H999");
  expect(Call(stub, &v1::PlannerService::Stub::DescribeRoute, describe, &text), "route.node_codes");

  v1::EvaluateTextResponse scores;
  expect(Call(stub, &v1::PlannerService::Stub::EvaluateText, v1::EvaluateTextRequest(), &scores), "pairs");
  v1::EvaluateTextRequest evaluate;
  evaluate.add_pairs()->set_hypothesis("x");
  expect(Call(stub, &v1::PlannerService::Stub::EvaluateText, evaluate, &scores), "pairs[0].references");
}

TEST(PlannerServiceTest, MetricsCountPlansAndDecisions) {
  v1::PlanRoutesRequest request;
  request.set_building_id(S().building_id);
  request.set_start_code("H102");
  request.set_target_code("R230");
  v1::PlanRoutesResponse response;
  ASSERT_TRUE(Call(*S().planner, &v1::PlannerService::Stub::PlanRoutes, request, &response).ok());
  v1::ChooseRouteRequest choose;
  *choose.mutable_candidates() = response.candidates();
  choose.set_preference(v1::METHOD_PREFERENCE_DETERMINISTIC);
  v1::ChooseRouteResponse chosen;
  ASSERT_TRUE(Call(*S().planner, &v1::PlannerService::Stub::ChooseRoute, choose, &chosen).ok());
  std::map<std::string, double> totals;
  for (const auto& family : S().registry.Collect()) {
    for (const auto& metric : family.metric) {
      totals[family.name] += family.type == prometheus::MetricType::Histogram
                                 ? static_cast<double>(metric.histogram.sample_count)
                                 : metric.counter.value;
    }
  }
  EXPECT_GE(totals["sitenav_planner_route_plans_total"], 1);
  EXPECT_GE(totals["sitenav_planner_route_planning_seconds"], 1);
  EXPECT_GE(totals["sitenav_planner_route_decisions_total"], 1);
}

}  // namespace
}  // namespace sitenav::planner
