// ObjectNav with the VLM agent (MakePolicy: the value-map search with DETECTOR_KIND_VLM) against the real
// sitenav-bim, sitenav-sim, sitenav-mapping and sitenav-vlm binaries on the sample building: a gas
// cylinder placed 3.5 m down the corridor ahead of the start is found through the proxy's DetectTarget
// (baseline backend: from the semantic image) and the episode succeeds with its VLM calls counted; behind
// a model that never detects anything (a fake OpenAI-compatible server) the same episode never detects
// the target; without a VLM proxy the episode fails naming agent.detector.kind; the same episode runs to
// success with each of the four agents.
#include <chrono>
#include <string>
#include <vector>

#include "absl/time/time.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "services/orchestrator/episode_runner.h"
#include "services/orchestrator/object_search_policy.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

using sitenav::testing::ServiceProcess;

TEST(MakePolicyTest, TheVlmAgentRunsObjectSearch) {
  v1::AgentSpec agent;
  agent.set_kind(v1::AGENT_KIND_VLM);
  EXPECT_TRUE(MakePolicy(agent, v1::TASK_KIND_OBJECT_NAV).ok());
  EXPECT_TRUE(MakePolicy(agent, v1::TASK_KIND_INTERACTIVE_OBJECT_NAV).ok());
  EXPECT_TRUE(MakePolicy(agent, v1::TASK_KIND_LAND_AIR_POINT_GOAL).ok());
  EXPECT_TRUE(MakePolicy(agent, v1::TASK_KIND_INSPECTION_ROUTE).ok());
  agent.mutable_exploration()->set_value_source(v1::FRONTIER_VALUE_SOURCE_NONE);
  const absl::Status none = MakePolicy(agent, v1::TASK_KIND_OBJECT_NAV).status();
  EXPECT_EQ(none.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(none.message().find("agent.exploration.value_source"), std::string::npos) << none;
  agent.Clear();
  agent.set_kind(v1::AGENT_KIND_VLM);
  agent.mutable_detector()->set_other_threshold(-1);
  EXPECT_NE(MakePolicy(agent, v1::TASK_KIND_OBJECT_NAV).status().message().find("agent.detector.other_threshold"),
            std::string::npos);
}

class VlmObjectSearchTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started =
        stack_->Start(SITENAV_SAMPLE_BUILDING, {.sim = true, .mapping = true, .vlm = true});
    ASSERT_TRUE(started.ok()) << started;
  }
  static void TearDownTestSuite() { delete stack_; }

  // The stack's services with `vlm` as the VLM proxy (none: without one).
  static Downstream Services(const ServiceProcess* vlm) {
    Downstream d = stack_->Services();
    d.vlm = nullptr;
    if (vlm != nullptr) d.vlm = v1::VlmService::NewStub(ChannelTo(*vlm));
    return d;
  }

  // The start faces +x along the ground-floor corridor (y = 7.5); the only gas cylinder of the world
  // stands 3.5 m ahead.
  static v1::EpisodeSpec CylinderAhead() {
    v1::EpisodeSpec spec;
    spec.set_task(v1::TASK_KIND_OBJECT_NAV);
    spec.set_building_id(stack_->building_id());
    spec.mutable_start_position()->set_x_m(4.0);
    spec.mutable_start_position()->set_y_m(7.5);
    spec.mutable_start_rotation()->set_w(1.0);
    spec.set_object_category("gas cylinder");
    spec.set_seed(7);
    spec.set_max_steps(60);
    v1::ObjectPlacement* cylinder = spec.add_placements();
    cylinder->set_category("gas cylinder");
    cylinder->mutable_pose()->mutable_position()->set_x_m(7.5);
    cylinder->mutable_pose()->mutable_position()->set_y_m(7.5);
    cylinder->mutable_pose()->mutable_orientation()->set_w(1.0);
    return spec;
  }

  struct Run {
    v1::EpisodeState state;
    v1::EpisodeResult result;
    std::vector<v1::EpisodeStep> steps;
  };

  static Run RunVlmAgent(const std::string& id, const ServiceProcess* vlm) {
    return RunAgent(v1::AGENT_KIND_VLM, id, vlm);
  }

  static Run RunAgent(v1::AgentKind kind, const std::string& id, const ServiceProcess* vlm) {
    v1::AgentSpec agent;
    agent.set_kind(kind);
    Run run;
    EpisodeRunner runner(Services(vlm), id, CylinderAhead(), agent, {}, [&](v1::EpisodeEvent event) {
      if (event.has_step()) run.steps.push_back(event.step());
    });
    run.result = runner.Run();
    run.state = runner.outcome();
    return run;
  }

  // The proxy's DetectTarget calls of episode `id`.
  static std::vector<v1::VlmCallInfo> DetectCalls(const ServiceProcess& vlm, const std::string& id) {
    auto stub = v1::VlmService::NewStub(ChannelTo(vlm));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::ListVlmCallsRequest request;
    request.set_task(v1::VLM_TASK_DETECT_TARGET);
    request.set_episode_id(id);
    request.set_page_size(1000);
    v1::ListVlmCallsResponse response;
    EXPECT_TRUE(stub->ListVlmCalls(&context, request, &response).ok());
    std::vector<v1::VlmCallInfo> out;
    for (const v1::VlmCallTrace& call : response.calls()) out.push_back(call.info());
    return out;
  }

  static TestStack* stack_;
};

TestStack* VlmObjectSearchTest::stack_ = nullptr;

TEST_F(VlmObjectSearchTest, TheVlmDetectorFindsTheTargetAndTheEpisodeSucceeds) {
  const Run run = RunVlmAgent("vlm-objnav-1", &stack_->vlm());
  ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
  const v1::EpisodeMetrics& m = run.result.metrics();
  EXPECT_TRUE(m.success()) << v1::FailureMode_Name(run.result.failure_mode()) << " after " << m.steps() << " steps, "
                           << m.distance_to_goal_m() << " m from the goal";
  EXPECT_EQ(run.result.failure_mode(), v1::FAILURE_MODE_UNSPECIFIED);
  ASSERT_FALSE(run.steps.empty());
  EXPECT_EQ(run.steps.back().actions(0), v1::ACTION_STOP);
  bool detected = false;
  for (const v1::EpisodeStep& s : run.steps) detected = detected || s.target_detected();
  EXPECT_TRUE(detected);
  const std::vector<v1::VlmCallInfo> calls = DetectCalls(stack_->vlm(), "vlm-objnav-1");
  ASSERT_FALSE(calls.empty()) << "the detector is the proxy's DetectTarget";
  for (const v1::VlmCallInfo& c : calls) EXPECT_EQ(c.backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
  // Every frame is asked (the initial render and each step but the last STOP), plus ScoreRelevance once.
  EXPECT_GE(m.vlm_calls(), calls.size());
  EXPECT_GE(calls.size(), m.steps());
}

TEST_F(VlmObjectSearchTest, AModelThatSeesNothingNeverDetectsTheTarget) {
  auto fake = sitenav::testing::FakeOpenAiServer::Start();
  ASSERT_TRUE(fake.ok()) << fake.status();
  (*fake)->SetHandler([](const sitenav::testing::RecordedRequest&) {
    return sitenav::testing::FakeReply::Completion(R"({"detections": []})");
  });
  ServiceProcess blind;
  ASSERT_TRUE(blind.Start("sitenav-vlm", {"--vlm_base_url=" + (*fake)->base_url(), "--vlm_model=fake-vl"}).ok())
      << blind.Stderr();
  const Run run = RunVlmAgent("vlm-objnav-blind", &blind);
  ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
  for (const v1::EpisodeStep& s : run.steps) ASSERT_FALSE(s.target_detected()) << "at step " << s.step_index();
  EXPECT_FALSE(run.result.metrics().success());
  EXPECT_TRUE(run.result.metrics().target_seen()) << "the cylinder was in view all along";
  EXPECT_EQ(run.result.failure_mode(), v1::FAILURE_MODE_FALSE_NEGATIVE);
  const std::vector<v1::VlmCallInfo> calls = DetectCalls(blind, "vlm-objnav-blind");
  ASSERT_FALSE(calls.empty());
  for (const v1::VlmCallInfo& c : calls) EXPECT_EQ(c.backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
  EXPECT_GE((*fake)->request_count(), calls.size()) << "the proxy asked the model";
}

TEST_F(VlmObjectSearchTest, TheSameEpisodeRunsWithEveryAgent) {
  for (const v1::AgentKind kind :
       {v1::AGENT_KIND_EXPERT, v1::AGENT_KIND_FRONTIER, v1::AGENT_KIND_VALUE_MAP, v1::AGENT_KIND_VLM}) {
    SCOPED_TRACE(v1::AgentKind_Name(kind));
    const Run run = RunAgent(kind, "every-" + std::to_string(static_cast<int>(kind)), &stack_->vlm());
    ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
    EXPECT_TRUE(run.result.metrics().success()) << run.result.metrics().distance_to_goal_m() << " m from the goal";
    EXPECT_EQ(run.result.metrics().vlm_calls() > 0, kind == v1::AGENT_KIND_VLM || kind == v1::AGENT_KIND_VALUE_MAP)
        << "the value-map agent asks ScoreRelevance once, the VLM agent DetectTarget every frame";
  }
}

TEST_F(VlmObjectSearchTest, WithoutAVlmProxyTheEpisodeFailsNamingTheDetector) {
  const Run run = RunVlmAgent("vlm-objnav-noproxy", nullptr);
  EXPECT_EQ(run.state, v1::EPISODE_STATE_FAILED);
  EXPECT_NE(run.result.error().message().find("agent.detector.kind"), std::string::npos) << run.result.error().message();
  EXPECT_TRUE(run.steps.empty());
}

}  // namespace
}  // namespace sitenav::orchestrator
