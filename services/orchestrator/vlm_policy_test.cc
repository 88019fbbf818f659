// The VLM agent's route stage and control loop against the real sitenav-bim, sitenav-planner,
// sitenav-sim, sitenav-vlm (baseline backend) and sitenav-trigger binaries on the sample building:
// route planning fills the plan and announces it; a dead planner or a target that is no space is the
// episode's error; the baseline drives H105 -> H205 up a staircase to success, and same-floor routes
// through doors (one of them with the trigger service deciding when to ask); an endpoint that answers
// garbage or too slowly counts fallbacks and ends the episode with a reason.
#include "services/orchestrator/vlm_policy.h"

#include <csignal>
#include <map>

#include "absl/time/time.h"
#include "gtest/gtest.h"
#include "services/orchestrator/episode_runner.h"
#include "services/orchestrator/route_stage.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

using sitenav::testing::FakeOpenAiServer;
using sitenav::testing::FakeReply;
using sitenav::testing::ServiceProcess;

class VlmPolicyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started = stack_->Start(SITENAV_SAMPLE_BUILDING, {.sim = true, .vlm = true, .trigger = true});
    ASSERT_TRUE(started.ok()) << started;
  }
  static void TearDownTestSuite() { delete stack_; }

  void SetUp() override {
    planner_ = std::make_unique<ServiceProcess>();
    ASSERT_TRUE(planner_->Start("sitenav-planner", {"--bim_addr=" + stack_->bim().grpc_address(),
                                                    "--vlm_addr=" + stack_->vlm().grpc_address()})
                    .ok())
        << planner_->Stderr();
  }

  // The stack's services with this test's planner and `vlm` as the VLM proxy; without the trigger service
  // unless a test adds it.
  Downstream Services(const ServiceProcess& vlm) const {
    Downstream d = stack_->Services();
    d.trigger = nullptr;
    d.planner = v1::PlannerService::NewStub(ChannelTo(*planner_));
    d.vlm = v1::VlmService::NewStub(ChannelTo(vlm));
    return d;
  }
  Downstream Services() const { return Services(stack_->vlm()); }

  static v1::EpisodeSpec Inspection(const std::string& from, const std::string& to) {
    return InspectionSpec(stack_->building_id(), from, to);
  }

  static v1::AgentSpec Vlm() {
    v1::AgentSpec agent;
    agent.set_kind(v1::AGENT_KIND_VLM);
    agent.mutable_route_planning()->set_deterministic(true);
    return agent;
  }

  // Runs an episode and keeps its events.
  struct Run {
    v1::EpisodeResult result;
    v1::EpisodeState state;
    std::vector<v1::EpisodeStep> steps;
    std::vector<v1::SubtaskAdvanced> advances;
    std::vector<v1::RoutePlan> plans;
  };
  Run RunEpisode(const Downstream& services, const std::string& id, const v1::EpisodeSpec& spec,
                 const v1::AgentSpec& agent) {
    Run run;
    EpisodeRunner runner(services, id, spec, agent, {}, [&](v1::EpisodeEvent event) {
      if (event.has_step()) run.steps.push_back(event.step());
      if (event.has_subtask_advanced()) run.advances.push_back(event.subtask_advanced());
      if (event.has_route_planned()) run.plans.push_back(event.route_planned());
    });
    run.result = runner.Run();
    run.state = runner.outcome();
    return run;
  }

  static TestStack* stack_;
  std::unique_ptr<ServiceProcess> planner_;
};

TestStack* VlmPolicyTest::stack_ = nullptr;

TEST_F(VlmPolicyTest, RouteStageFillsThePlanAndAnnouncesIt) {
  v1::EpisodeResult result;
  std::vector<v1::RoutePlan> announced;
  v1::AgentSpec agent = Vlm();
  agent.mutable_route_planning()->set_candidate_count(3);
  EpisodeContext episode(Services(), "plan-1", Inspection("H105", "H205"), agent, {},
                         [&](v1::EpisodeEvent e) {
                           if (e.has_route_planned()) announced.push_back(e.route_planned());
                         },
                         nullptr, &result);
  episode.SetPlaces("H105", "H205");
  ASSERT_TRUE(PlanInspectionRoute(episode).ok()) << result.error().message();
  const v1::RoutePlan& plan = result.route_plan();
  EXPECT_EQ(plan.candidates_size(), 3);
  ASSERT_LT(plan.chosen_index(), 3u);
  const v1::Route& chosen = plan.candidates(static_cast<int>(plan.chosen_index()));
  EXPECT_EQ(chosen.node_codes(0), "H105");
  EXPECT_EQ(chosen.node_codes(chosen.node_codes_size() - 1), "H205");
  EXPECT_EQ(chosen.floor_changes(), 1u);
  EXPECT_EQ(plan.selection_method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_EQ(plan.text_method(), v1::GENERATION_METHOD_DETERMINISTIC);
  EXPECT_FALSE(plan.selection_reason().empty());
  EXPECT_NE(plan.global_description().find("H205"), std::string::npos) << plan.global_description();
  ASSERT_GE(plan.subtasks_size(), 2);
  EXPECT_EQ(plan.subtasks(plan.subtasks_size() - 1).goal_code(), "H205");
  for (const v1::SubTask& s : plan.subtasks()) {
    EXPECT_FALSE(s.text().empty());
    EXPECT_TRUE(s.has_goal_point()) << s.goal_code();
  }
  EXPECT_EQ(result.metrics().subtask_count(), static_cast<uint32_t>(plan.subtasks_size()));
  ASSERT_EQ(announced.size(), 1u);
  EXPECT_EQ(announced[0].subtasks_size(), plan.subtasks_size());
}

TEST_F(VlmPolicyTest, RouteStageWithADeadPlannerIsTheEpisodesError) {
  planner_->Signal(SIGKILL);
  planner_->WaitForExit(absl::Seconds(5));
  v1::EpisodeResult result;
  EpisodeContext episode(Services(), "plan-2", Inspection("H105", "H205"), Vlm(), {}, nullptr, nullptr, &result);
  episode.SetPlaces("H105", "H205");
  EXPECT_FALSE(PlanInspectionRoute(episode).ok());
  EXPECT_EQ(result.error().service(), "planner");
  EXPECT_EQ(result.error().reason(), v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE) << result.error().message();
  EXPECT_NE(result.error().message().find("PlanRoutes"), std::string::npos);
}

TEST_F(VlmPolicyTest, BaselineDrivesAnInspectionUpTheStairsToSuccess) {
  const Run run = RunEpisode(Services(), "vlm-1", Inspection("H105", "H205"), Vlm());
  ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
  const v1::EpisodeMetrics& m = run.result.metrics();
  EXPECT_TRUE(m.success()) << "ended " << m.distance_to_goal_m() << " m from the goal after " << m.steps()
                           << " steps, sub-task " << m.subtasks_completed() << " of " << m.subtask_count();
  EXPECT_GT(m.spl(), 0.0);
  EXPECT_GT(m.subtask_count(), 1u);
  EXPECT_EQ(m.subtasks_completed(), m.subtask_count());
  EXPECT_GT(m.vlm_calls(), 0u);
  EXPECT_EQ(m.vlm_fallbacks(), 0u);
  ASSERT_EQ(run.plans.size(), 1u);
  ASSERT_EQ(run.advances.size(), m.subtask_count());
  for (size_t i = 0; i < run.advances.size(); ++i) EXPECT_EQ(run.advances[i].finished_index(), i);
  ASSERT_EQ(run.steps.size(), m.steps());
  EXPECT_GT(run.steps.back().pose().position().z_m() - run.steps.front().pose().position().z_m(), 3.0);
  EXPECT_EQ(run.steps.back().actions(0), v1::ACTION_STOP);
  uint32_t calls = 0;
  for (const v1::EpisodeStep& step : run.steps) {
    if (step.has_vlm_call()) {
      ++calls;
      EXPECT_FALSE(step.rationale().empty()) << "step " << step.step_index();
      EXPECT_NE(step.query_cause(), v1::VLM_QUERY_CAUSE_NOT_NEEDED);
      EXPECT_EQ(step.vlm_call().task(), v1::VLM_TASK_DECIDE_ACTIONS);
    }
  }
  EXPECT_GT(calls, 0u);
  EXPECT_LE(calls, m.vlm_calls());
  EXPECT_GT(m.vlm_latency_s(), 0.0);
}

TEST_F(VlmPolicyTest, BaselineSucceedsOnSameFloorRoutesThroughDoors) {
  for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{{"R230", "H205"}, {"H102", "R120"}}) {
    const Run run = RunEpisode(Services(), "vlm-" + from + "-" + to, Inspection(from, to), Vlm());
    ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << from << " -> " << to << ": " << run.result.error().message();
    const v1::EpisodeMetrics& m = run.result.metrics();
    EXPECT_TRUE(m.success()) << from << " -> " << to << " ended " << m.distance_to_goal_m() << " m from the goal";
    EXPECT_GT(m.spl(), 0.5) << from << " -> " << to;
    EXPECT_EQ(m.subtasks_completed(), m.subtask_count());
    EXPECT_EQ(run.steps.back().actions(0), v1::ACTION_STOP);
  }
}

TEST_F(VlmPolicyTest, TriggerServiceDecidesWhenToAsk) {
  Downstream services = Services();
  services.trigger = v1::TriggerService::NewStub(ChannelTo(stack_->trigger()));
  const Run run = RunEpisode(services, "vlm-2", Inspection("H101", "R110"), Vlm());
  ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
  EXPECT_TRUE(run.result.metrics().success()) << run.result.metrics().distance_to_goal_m();
  std::map<v1::VlmQueryCause, int> causes;
  for (const v1::EpisodeStep& step : run.steps) ++causes[step.query_cause()];
  EXPECT_GT(causes[v1::VLM_QUERY_CAUSE_SUBTASK_START], 0);
  EXPECT_GT(causes[v1::VLM_QUERY_CAUSE_NOT_NEEDED], 0) << "with L = 2 every other step runs a queued action";
}

TEST_F(VlmPolicyTest, RouteStageToANonSpaceIsAnInvalidEpisodeNamingThePlanner) {
  // W101 is a window: a node of the scene graph, but no space a route can end in.
  v1::EpisodeResult result;
  EpisodeContext episode(Services(), "plan-3", Inspection("H105", "W101"), Vlm(), {}, nullptr, nullptr, &result);
  episode.SetPlaces("H105", "W101");
  EXPECT_FALSE(PlanInspectionRoute(episode).ok());
  EXPECT_FALSE(episode.no_route());
  EXPECT_EQ(result.error().service(), "planner");
  EXPECT_EQ(result.error().reason(), v1::EPISODE_ERROR_REASON_INVALID_EPISODE);
  EXPECT_NE(result.error().message().find("W101"), std::string::npos) << result.error().message();
}

// A real sitenav-vlm in front of a scripted endpoint.
class MisbehavingEndpointTest : public VlmPolicyTest {
 protected:
  void StartProxy() {
    auto server = FakeOpenAiServer::Start();
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    proxy_ = std::make_unique<ServiceProcess>();
    ASSERT_TRUE(proxy_->Start("sitenav-vlm", {"--vlm_base_url=" + server_->base_url(), "--vlm_model=fake"}).ok())
        << proxy_->Stderr();
  }
  std::unique_ptr<FakeOpenAiServer> server_;
  std::unique_ptr<ServiceProcess> proxy_;
};

TEST_F(MisbehavingEndpointTest, GarbageAnswersAreFallbacksAndEndTheEpisodeWithAReason) {
  StartProxy();
  server_->SetHandler([](const sitenav::testing::RecordedRequest&) { return FakeReply::Completion("no json here"); });
  const absl::Time start = absl::Now();
  const Run run = RunEpisode(Services(*proxy_), "garbage-1", Inspection("H105", "H205"), Vlm());
  EXPECT_LT(absl::Now() - start, absl::Seconds(120));
  EXPECT_EQ(run.state, v1::EPISODE_STATE_FAILED);
  EXPECT_EQ(run.result.error().service(), "vlm");
  EXPECT_NE(run.result.error().message().find("without actions"), std::string::npos) << run.result.error().message();
  EXPECT_GE(run.result.metrics().vlm_fallbacks(), 3u);
  EXPECT_EQ(run.result.metrics().vlm_fallbacks(), run.result.metrics().vlm_calls());
  EXPECT_GT(server_->request_count(), 0u) << "the proxy asked the endpoint";
  EXPECT_EQ(run.result.metrics().steps(), 0u) << "fallbacks move nothing";
}

TEST_F(MisbehavingEndpointTest, AnEndpointSlowerThanTheDeadlineIsAFallback) {
  StartProxy();
  server_->SetHandler([](const sitenav::testing::RecordedRequest&) {
    FakeReply reply = FakeReply::Completion(R"({"actions": ["move_forward"], "done": false, "rationale": "late"})");
    reply.delay = absl::Seconds(5);
    return reply;
  });
  Downstream services = Services(*proxy_);
  services.vlm_timeout = absl::Seconds(1);
  const Run run = RunEpisode(services, "slow-1", Inspection("H105", "H205"), Vlm());
  EXPECT_EQ(run.state, v1::EPISODE_STATE_FAILED);
  EXPECT_EQ(run.result.error().service(), "vlm") << run.result.error().message();
  EXPECT_GE(run.result.metrics().vlm_fallbacks(), 3u);
  EXPECT_GE(run.result.metrics().vlm_latency_s(), 2.5);
}

}  // namespace
}  // namespace sitenav::orchestrator
