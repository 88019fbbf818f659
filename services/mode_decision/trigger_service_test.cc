// TriggerService over real gRPC on loopback, asking a running VLM proxy (VlmServiceImpl in process, over
// gRPC) whose backend is the fake OpenAI-compatible server or the built-in baseline: trigger sessions end
// to end, failures and time-outs, bad input, metrics.
#include "services/mode_decision/trigger_service.h"

#include <limits>
#include <memory>
#include <string>

#include "absl/strings/match.h"
#include "absl/time/clock.h"
#include "common/client.h"
#include "common/image_proto.h"
#include "gmock/gmock.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "prometheus/client_metric.h"
#include "prometheus/metric_family.h"
#include "prometheus/registry.h"
#include "services/mode_decision/trigger_testing.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/vlm_service.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/in_process_server.h"

namespace sitenav::trigger {
namespace {

using ::sitenav::testing::FakeOpenAiServer;
using ::sitenav::testing::FakeReply;
using ::sitenav::trigger::testing::TrajectoryAlongX;
using ::testing::HasSubstr;

constexpr char kCurtain[] = R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.94, "note": "fabric"},
  {"frame": 1, "obstacle": "soft", "confidence": 0.91}, {"frame": 2, "obstacle": "soft", "confidence": 0.97}]})";

v1::Trajectory Climb() { return TrajectoryAlongX({{0, 0}, {0.7, 1.2, 0.7}, {0, 0}}, 0.5); }
v1::Trajectory Flat() { return TrajectoryAlongX({{0, 0, 0, 0}}, 0.5); }

class TriggerServiceTest : public ::testing::Test {
 protected:
  enum class Vlm { kFakeEndpoint, kBaseline, kUnreachable };

  void Start(Vlm vlm) {
    auto fake = FakeOpenAiServer::Start();
    ASSERT_TRUE(fake.ok()) << fake.status();
    fake_ = std::move(*fake);
    vlm::VlmServiceOptions options;
    options.prompt_dir = vlm::DefaultPromptDir();
    if (vlm == Vlm::kFakeEndpoint) options.base_url = fake_->base_url();
    options.model = "align-ds-v";
    options.api_key_env = "";
    vlm_ = std::make_unique<vlm::VlmServiceImpl>(options);
    ASSERT_TRUE(vlm_->Open().ok());
    vlm_server_ = std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{vlm_.get()});
    // Nothing listens on port 1: the judge's calls wait for a connection until their deadline.
    auto channel = NewChannel(vlm == Vlm::kUnreachable ? "127.0.0.1:1" : vlm_server_->address());
    ASSERT_TRUE(channel.ok()) << channel.status();
    service_ = std::make_unique<TriggerServiceImpl>(TriggerServiceOptions{.max_sessions = 3},
                                                    std::make_unique<VlmTraversabilityJudge>(*channel), &registry_);
    server_ = std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{service_.get()});
    stub_ = v1::TriggerService::NewStub(server_->channel());
  }

  // Creates `id` with the event-triggered policy unless another is given.
  v1::TriggerSession Create(const std::string& id, v1::TriggerConfig config = {}) {
    v1::CreateTriggerSessionRequest request;
    request.set_session_id(id);
    *request.mutable_config() = config;
    v1::CreateTriggerSessionResponse response;
    grpc::Status status = Call(&v1::TriggerService::Stub::CreateTriggerSession, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response.session();
  }

  template <typename Method, typename Request, typename Response>
  grpc::Status Call(Method method, const Request& request, Response* response) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    return ((*stub_).*method)(&context, request, response);
  }

  static v1::Image Frame(int shade) {
    cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(shade, shade / 2, 255 - shade));
    return *MatToImage(bgr, v1::IMAGE_ENCODING_PNG);
  }

  static v1::EvaluateTrajectoryRequest Evaluate(const std::string& id, const v1::Trajectory& candidate, double time_s) {
    v1::EvaluateTrajectoryRequest r;
    r.set_session_id(id);
    *r.mutable_candidate() = candidate;
    for (int i = 0; i < 3; ++i) *r.add_recent_frames() = Frame(70 + 50 * i);
    r.mutable_camera_position()->set_x_m(3.2);
    r.mutable_camera_position()->set_z_m(0.25);
    r.set_episode_time_s(time_s);
    return r;
  }

  // The value of a counter or gauge series whose labels include `label` ("source=vlm_consensus").
  double Metric(const std::string& name, const std::string& label = "") {
    for (const prometheus::MetricFamily& family : registry_.Collect()) {
      if (family.name != name) continue;
      for (const prometheus::ClientMetric& m : family.metric) {
        std::string labels;
        for (const prometheus::ClientMetric::Label& l : m.label) labels += l.name + "=" + l.value + ";";
        if (!label.empty() && !absl::StrContains(labels, label + ";")) continue;
        return family.type == prometheus::MetricType::Gauge ? m.gauge.value : m.counter.value;
      }
    }
    return -1;
  }

  prometheus::Registry registry_;
  std::unique_ptr<FakeOpenAiServer> fake_;
  std::unique_ptr<vlm::VlmServiceImpl> vlm_;
  std::unique_ptr<sitenav::testing::InProcessServer> vlm_server_;
  std::unique_ptr<TriggerServiceImpl> service_;
  std::unique_ptr<sitenav::testing::InProcessServer> server_;
  std::unique_ptr<v1::TriggerService::Stub> stub_;
};

TEST_F(TriggerServiceTest, TriggerSessionEndToEndAgainstTheFakeEndpoint) {
  Start(Vlm::kFakeEndpoint);
  v1::TriggerConfig config;
  config.mutable_oitt()->set_d_clear_m(2.0);
  const v1::TriggerSession created = Create("episode-1", config);
  EXPECT_EQ(created.state(), v1::TRIGGER_STATE_DRIVING);
  EXPECT_EQ(created.mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_EQ(created.config().policy(), v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  EXPECT_GT(Metric("sitenav_trigger_sessions"), 0.5);

  // A flat candidate: no event, the VLM is not asked.
  v1::EvaluateTrajectoryResponse flat;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("episode-1", Flat(), 1.0), &flat).ok());
  EXPECT_EQ(flat.source(), v1::MODE_DECISION_SOURCE_NO_EVENT);
  EXPECT_EQ(fake_->request_count(), 0u);

  // The curtain: the candidate climbs, the VLM says soft in all three frames.
  fake_->Enqueue(FakeReply::Completion(kCurtain));
  v1::EvaluateTrajectoryResponse decision;
  grpc::Status status =
      Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("episode-1", Climb(), 2.0), &decision);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(decision.event());
  EXPECT_EQ(decision.source(), v1::MODE_DECISION_SOURCE_VLM_CONSENSUS);
  EXPECT_EQ(decision.decided_mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_TRUE(decision.replan_required());
  EXPECT_EQ(decision.state(), v1::TRIGGER_STATE_REPLANNING);
  EXPECT_EQ(decision.assessment().votes_size(), 3);
  EXPECT_EQ(decision.vlm_call().backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
  EXPECT_EQ(decision.vlm_call().outcome(), v1::VLM_OUTCOME_OK);
  EXPECT_DOUBLE_EQ(decision.map_update().d_clear_m(), 2.0);
  EXPECT_DOUBLE_EQ(decision.map_update().camera_position().x_m(), 3.2);
  EXPECT_FALSE(decision.map_update().update_id().empty());
  // The model saw O_seq: three images in one request.
  ASSERT_EQ(fake_->request_count(), 1u);
  const std::string body = fake_->requests()[0].body;
  size_t images = 0;
  const std::string data_url = "data:image/jpeg;base64,";
  for (size_t at = body.find(data_url); at != std::string::npos; at = body.find(data_url, at + 1)) ++images;
  EXPECT_EQ(images, 3u);

  // The replanned trajectory is tracked; the session shows what happened.
  v1::ReportProgressRequest report;
  report.set_session_id("episode-1");
  report.set_step_index(1);
  report.set_episode_time_s(2.0 + decision.braked_time_s() + 0.5);
  report.set_mode(v1::LOCOMOTION_MODE_LAND);
  report.set_distance_m(0.5);
  report.set_resumed_driving(true);
  v1::ReportProgressResponse reported;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::ReportProgress, report, &reported).ok());
  EXPECT_EQ(reported.session().state(), v1::TRIGGER_STATE_DRIVING);

  v1::GetTriggerSessionRequest get;
  get.set_session_id("episode-1");
  v1::GetTriggerSessionResponse got;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::GetTriggerSession, get, &got).ok());
  EXPECT_EQ(got.session().counters().trajectories_evaluated(), 2u);
  EXPECT_EQ(got.session().counters().events(), 1u);
  EXPECT_EQ(got.session().counters().vlm_calls(), 1u);
  EXPECT_EQ(got.session().counters().land_verdicts(), 1u);
  EXPECT_GT(got.session().energy().total_energy_j(), 0);

  EXPECT_EQ(Metric("sitenav_trigger_decisions_total", "source=vlm_consensus"), 1);
  EXPECT_EQ(Metric("sitenav_trigger_decisions_total", "source=no_event"), 1);
  EXPECT_EQ(Metric("sitenav_trigger_verdicts_total", "verdict=land"), 1);

  v1::DeleteTriggerSessionRequest del;
  del.set_session_id("episode-1");
  v1::DeleteTriggerSessionResponse deleted;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::DeleteTriggerSession, del, &deleted).ok());
  EXPECT_TRUE(deleted.deleted());
  EXPECT_EQ(deleted.final_session().counters().vlm_calls(), 1u);
  EXPECT_EQ(Call(&v1::TriggerService::Stub::GetTriggerSession, get, &got).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(TriggerServiceTest, AmbiguousFrameThroughTheProxyFlies) {
  Start(Vlm::kFakeEndpoint);
  Create("ep");
  fake_->Enqueue(FakeReply::Completion(R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.95},
    {"frame": 1, "obstacle": "soft", "confidence": 0.84}, {"frame": 2, "obstacle": "soft", "confidence": 0.9}]})"));
  v1::EvaluateTrajectoryResponse d;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("ep", Climb(), 1.0), &d).ok());
  EXPECT_EQ(d.source(), v1::MODE_DECISION_SOURCE_VLM_CONSENSUS);
  EXPECT_EQ(d.decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_THAT(d.assessment().reason(), HasSubstr("frame 1: confidence 0.84 < 0.85"));
  EXPECT_FALSE(d.has_map_update());
}

TEST_F(TriggerServiceTest, SlowModelTimesOutAndFlies) {
  Start(Vlm::kFakeEndpoint);
  v1::TriggerConfig config;
  config.mutable_oitt()->set_vlm_deadline_s(0.5);
  Create("slow", config);
  FakeReply late = FakeReply::Completion(kCurtain);
  late.delay = absl::Seconds(3);
  fake_->Enqueue(late);
  const absl::Time start = absl::Now();
  v1::EvaluateTrajectoryResponse d;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("slow", Climb(), 1.0), &d).ok());
  EXPECT_LT(absl::Now() - start, absl::Seconds(2.5));
  EXPECT_EQ(d.source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(d.decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_EQ(d.vlm_call().fallback_reason(), v1::FALLBACK_REASON_TIMEOUT);
  EXPECT_GE(d.braked_time_s(), 0.3 + 0.45);
  EXPECT_EQ(Metric("sitenav_trigger_verdicts_total", "verdict=fallback"), 1);
}

TEST_F(TriggerServiceTest, UnparseableModelAnswerFlies) {
  Start(Vlm::kFakeEndpoint);
  Create("garbled");
  fake_->Enqueue(FakeReply::Completion("The obstacle looks like a curtain, probably."));
  fake_->Enqueue(FakeReply::Completion("Sorry, still prose."));  // the proxy's repair re-ask
  v1::EvaluateTrajectoryResponse d;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("garbled", Climb(), 1.0), &d).ok());
  EXPECT_EQ(d.source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(d.decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_TRUE(d.assessment().is_fallback());
  EXPECT_EQ(d.vlm_call().fallback_reason(), v1::FALLBACK_REASON_PARSE_ERROR);
}

TEST_F(TriggerServiceTest, BaselineProxyAnswersRigidSoTheRobotFlies) {
  Start(Vlm::kBaseline);
  Create("base");
  v1::EvaluateTrajectoryResponse d;
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("base", Climb(), 1.0), &d).ok());
  EXPECT_EQ(d.source(), v1::MODE_DECISION_SOURCE_VLM_CONSENSUS);
  EXPECT_EQ(d.decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_EQ(d.vlm_call().backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
  EXPECT_THAT(d.assessment().reason(), HasSubstr("baseline"));
  EXPECT_EQ(fake_->request_count(), 0u);
}

TEST_F(TriggerServiceTest, UnreachableProxyIsAFallbackNotAnError) {
  Start(Vlm::kUnreachable);
  v1::TriggerConfig config;
  config.mutable_oitt()->set_vlm_deadline_s(0.3);
  Create("offline", config);
  v1::EvaluateTrajectoryResponse d;
  grpc::Status status = Call(&v1::TriggerService::Stub::EvaluateTrajectory, Evaluate("offline", Climb(), 1.0), &d);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(d.source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(d.decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_NE(d.vlm_call().fallback_reason(), v1::FALLBACK_REASON_UNSPECIFIED);
}

TEST_F(TriggerServiceTest, BadInputGetsTheDocumentedCodes) {
  Start(Vlm::kBaseline);
  Create("ok");
  v1::EvaluateTrajectoryResponse d;
  auto evaluate = [&](const v1::EvaluateTrajectoryRequest& r) {
    return Call(&v1::TriggerService::Stub::EvaluateTrajectory, r, &d);
  };
  EXPECT_EQ(evaluate(Evaluate("nobody", Climb(), 1.0)).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(evaluate(Evaluate("", Climb(), 1.0)).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  grpc::Status empty = evaluate(Evaluate("ok", v1::Trajectory(), 1.0));
  EXPECT_EQ(empty.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(empty.error_message(), HasSubstr("candidate"));
  v1::EvaluateTrajectoryRequest nan = Evaluate("ok", Climb(), 1.0);
  nan.mutable_candidate()->mutable_segments(1)->mutable_samples(1)->set_altitude_m(std::nan(""));
  grpc::Status bad = evaluate(nan);
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(bad.error_message(), HasSubstr("candidate.segments[1].samples[1].altitude_m: NaN"));

  v1::CreateTriggerSessionRequest create;
  v1::CreateTriggerSessionResponse created;
  create.set_session_id("has space");
  EXPECT_EQ(Call(&v1::TriggerService::Stub::CreateTriggerSession, create, &created).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  create.set_session_id("ok");
  EXPECT_TRUE(Call(&v1::TriggerService::Stub::CreateTriggerSession, create, &created).ok());  // a retry
  create.mutable_config()->mutable_oitt()->set_confidence_threshold(1.5);
  grpc::Status range = Call(&v1::TriggerService::Stub::CreateTriggerSession, create, &created);
  EXPECT_EQ(range.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(range.error_message(), HasSubstr("config.oitt.confidence_threshold"));
  create.mutable_config()->mutable_oitt()->set_confidence_threshold(0.9);
  EXPECT_EQ(Call(&v1::TriggerService::Stub::CreateTriggerSession, create, &created).error_code(),
            grpc::StatusCode::ALREADY_EXISTS);
  Create("two");
  Create("three");
  create.set_session_id("four");
  EXPECT_EQ(Call(&v1::TriggerService::Stub::CreateTriggerSession, create, &created).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);

  v1::ShouldQueryVlmRequest query;
  query.set_session_id("ok");
  query.set_distance_to_local_goal_m(std::numeric_limits<double>::quiet_NaN());
  v1::ShouldQueryVlmResponse queried;
  grpc::Status nan_distance = Call(&v1::TriggerService::Stub::ShouldQueryVlm, query, &queried);
  EXPECT_EQ(nan_distance.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(nan_distance.error_message(), HasSubstr("distance_to_local_goal_m"));
  v1::ReportProgressRequest report;
  report.set_session_id("ok");
  report.set_episode_time_s(-3);
  v1::ReportProgressResponse reported;
  EXPECT_EQ(Call(&v1::TriggerService::Stub::ReportProgress, report, &reported).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  report.set_session_id("gone");
  report.set_episode_time_s(3);
  EXPECT_EQ(Call(&v1::TriggerService::Stub::ReportProgress, report, &reported).error_code(), grpc::StatusCode::NOT_FOUND);

  v1::DeleteTriggerSessionRequest del;
  v1::DeleteTriggerSessionResponse deleted;
  del.set_session_id("gone");
  EXPECT_EQ(Call(&v1::TriggerService::Stub::DeleteTriggerSession, del, &deleted).error_code(),
            grpc::StatusCode::NOT_FOUND);
  del.set_allow_missing(true);
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::DeleteTriggerSession, del, &deleted).ok());
  EXPECT_FALSE(deleted.deleted());

  v1::ListTriggerSessionsRequest list;
  v1::ListTriggerSessionsResponse listed;
  list.set_page_token("not a token");
  EXPECT_EQ(Call(&v1::TriggerService::Stub::ListTriggerSessions, list, &listed).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  list.set_page_token("");
  list.set_page_size(2);
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::ListTriggerSessions, list, &listed).ok());
  ASSERT_EQ(listed.sessions_size(), 2);
  EXPECT_EQ(listed.sessions(0).session_id(), "ok");
  list.set_page_token(listed.next_page_token());
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::ListTriggerSessions, list, &listed).ok());
  ASSERT_EQ(listed.sessions_size(), 1);
  EXPECT_EQ(listed.sessions(0).session_id(), "two");
  EXPECT_TRUE(listed.next_page_token().empty());
}

TEST_F(TriggerServiceTest, WalkingRobotQueriesWithCauses) {
  Start(Vlm::kBaseline);
  v1::TriggerConfig config;
  config.mutable_query_policy()->set_no_progress_steps(2);
  Create("walker", config);
  v1::ShouldQueryVlmRequest q;
  q.set_session_id("walker");
  v1::ShouldQueryVlmResponse r;
  q.set_subtask_started(true);
  q.set_queued_actions(0);
  q.set_distance_to_local_goal_m(4.0);
  ASSERT_TRUE(Call(&v1::TriggerService::Stub::ShouldQueryVlm, q, &r).ok());
  EXPECT_EQ(r.cause(), v1::VLM_QUERY_CAUSE_SUBTASK_START);
  q.set_subtask_started(false);
  q.set_queued_actions(1);
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(Call(&v1::TriggerService::Stub::ShouldQueryVlm, q, &r).ok());
  EXPECT_TRUE(r.query());
  EXPECT_EQ(r.cause(), v1::VLM_QUERY_CAUSE_NO_PROGRESS);
  EXPECT_EQ(r.steps_without_progress(), 2u);
  EXPECT_EQ(Metric("sitenav_trigger_vlm_queries_total", "cause=subtask_start"), 1);
  EXPECT_EQ(Metric("sitenav_trigger_vlm_queries_total", "cause=no_progress"), 1);
}

}  // namespace
}  // namespace sitenav::trigger
