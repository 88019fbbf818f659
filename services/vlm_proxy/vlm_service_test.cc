// VlmService over real gRPC on loopback, its backend a fake OpenAI-compatible server on loopback:
// frames of any encoding reach the model as JPEG, answers come back typed with their call record,
// fallbacks are flagged with their reason, and bad requests are refused naming the field.
#include "services/vlm_proxy/vlm_service.h"

#include <memory>

#include "absl/time/time.h"
#include "common/client.h"
#include "common/image_proto.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "services/vlm_proxy/prompts.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/in_process_server.h"

namespace sitenav::vlm {
namespace {

using ::sitenav::testing::FakeOpenAiServer;
using ::sitenav::testing::FakeReply;

class VlmServiceTest : public ::testing::Test {
 protected:
  void Start(bool with_backend) {
    auto fake = FakeOpenAiServer::Start();
    ASSERT_TRUE(fake.ok()) << fake.status();
    fake_ = std::move(*fake);
    VlmServiceOptions options;
    options.prompt_dir = DefaultPromptDir();
    if (with_backend) options.base_url = fake_->base_url();
    options.model = "qwen3-vl-8b-instruct";
    options.api_key_env = "";
    service_ = std::make_unique<VlmServiceImpl>(options);
    ASSERT_TRUE(service_->Open().ok());
    server_ = std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{service_.get()});
    stub_ = v1::VlmService::NewStub(server_->channel());
  }

  // A small grey PNG frame: the service must re-encode it to JPEG for the model.
  static v1::Image Frame(int shade) {
    cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(shade, shade, shade));
    return *MatToImage(bgr, v1::IMAGE_ENCODING_PNG);
  }

  static v1::DecideActionsRequest Decide() {
    v1::DecideActionsRequest request;
    for (int i = 0; i < 3; ++i) *request.add_frames() = Frame(60 + 40 * i);
    request.mutable_subtask()->set_text("Walk through door D12 into hallway H105.");
    request.add_memory("Entered room R101.");
    for (v1::Action a : {v1::ACTION_MOVE_FORWARD, v1::ACTION_TURN_LEFT, v1::ACTION_TURN_RIGHT, v1::ACTION_STOP}) {
      request.mutable_action_space()->add_allowed_actions(a);
    }
    request.mutable_action_space()->set_forward_step_m(0.3);
    request.mutable_action_space()->set_turn_angle_rad(15 * M_PI / 180);
    return request;
  }

  grpc::Status Call(const v1::DecideActionsRequest& request, v1::DecideActionsResponse* response) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    return stub_->DecideActions(&context, request, response);
  }

  std::unique_ptr<FakeOpenAiServer> fake_;
  std::unique_ptr<VlmServiceImpl> service_;
  std::unique_ptr<sitenav::testing::InProcessServer> server_;
  std::unique_ptr<v1::VlmService::Stub> stub_;
};

TEST_F(VlmServiceTest, DecideActionsReachesTheModelAndComesBackTyped) {
  Start(true);
  fake_->Enqueue(FakeReply::Completion(
      R"(<think>The door is left.</think>```json
{"actions": ["turn_left", "move_forward"], "done": false, "rationale": "D12 is left of centre."}
```)",
      900, 25));
  v1::DecideActionsRequest request = Decide();
  request.mutable_options()->set_include_rendered_prompt(true);
  v1::DecideActionsResponse response;
  grpc::Status status = Call(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.actions_size(), 2);
  EXPECT_EQ(response.actions(0), v1::ACTION_TURN_LEFT);
  EXPECT_EQ(response.actions(1), v1::ACTION_MOVE_FORWARD);
  EXPECT_EQ(response.rationale(), "D12 is left of centre.");
  const v1::VlmCallInfo& call = response.call();
  EXPECT_EQ(call.task(), v1::VLM_TASK_DECIDE_ACTIONS);
  EXPECT_EQ(call.backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
  EXPECT_EQ(call.outcome(), v1::VLM_OUTCOME_OK);
  EXPECT_EQ(call.template_id(), "decide_actions");
  EXPECT_EQ(call.tokens().prompt_tokens(), 900u);
  EXPECT_EQ(call.image_sha256_size(), 3);
  EXPECT_NE(call.rendered_prompt().find("# Action Space Definition"), std::string::npos);
  // The model got three JPEG data URLs, not the PNGs the caller sent.
  ASSERT_EQ(fake_->request_count(), 1u);
  const auto body = fake_->requests()[0].Json();
  const auto& user = body["messages"][1]["content"];
  ASSERT_EQ(user.size(), 4u);
  for (int i = 1; i <= 3; ++i) {
    EXPECT_EQ(user[i]["image_url"]["url"].get<std::string>().rfind("data:image/jpeg;base64,", 0), 0u);
  }
  EXPECT_EQ(body["model"], "qwen3-vl-8b-instruct");
}

TEST_F(VlmServiceTest, UnusableRepliesFallBackFlaggedWithTheirReason) {
  Start(true);
  fake_->Enqueue(FakeReply::Completion("I cannot help with that."));
  fake_->Enqueue(FakeReply::Completion("Still no JSON here."));
  v1::DecideActionsResponse response;
  ASSERT_TRUE(Call(Decide(), &response).ok());
  EXPECT_EQ(response.actions_size(), 0) << "the fallback is no motion";
  EXPECT_EQ(response.call().outcome(), v1::VLM_OUTCOME_FALLBACK);
  EXPECT_EQ(response.call().fallback_reason(), v1::FALLBACK_REASON_PARSE_ERROR);

  // Traversability: three soft votes at or above C_th let the robot through on land; a fallback flies.
  v1::AssessTraversabilityRequest traverse;
  for (int i = 0; i < 3; ++i) *traverse.add_frames() = Frame(100);
  fake_->Enqueue(FakeReply::Completion(R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.9},
      {"frame": 1, "obstacle": "soft", "confidence": 0.92}, {"frame": 2, "obstacle": "soft", "confidence": 0.88}]})"));
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    v1::AssessTraversabilityResponse verdict;
    ASSERT_TRUE(stub_->AssessTraversability(&context, traverse, &verdict).ok());
    EXPECT_TRUE(verdict.assessment().traversable());
    EXPECT_EQ(verdict.assessment().mode(), v1::LOCOMOTION_MODE_LAND);
    EXPECT_EQ(verdict.assessment().votes_size(), 3);
    EXPECT_FALSE(verdict.assessment().is_fallback());
  }
  fake_->Enqueue(FakeReply::Error(500, "model crashed"));
  fake_->Enqueue(FakeReply::Error(500, "model crashed"));
  fake_->Enqueue(FakeReply::Error(500, "model crashed"));
  fake_->Enqueue(FakeReply::Error(500, "model crashed"));
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(60));
    v1::AssessTraversabilityResponse verdict;
    ASSERT_TRUE(stub_->AssessTraversability(&context, traverse, &verdict).ok());
    EXPECT_FALSE(verdict.assessment().traversable());
    EXPECT_EQ(verdict.assessment().mode(), v1::LOCOMOTION_MODE_AIR);
    EXPECT_TRUE(verdict.assessment().is_fallback());
    EXPECT_EQ(verdict.call().fallback_reason(), v1::FALLBACK_REASON_BACKEND_ERROR);
  }
}

TEST_F(VlmServiceTest, BadRequestsNameTheField) {
  Start(true);
  v1::DecideActionsRequest bad_action = Decide();
  bad_action.mutable_action_space()->add_allowed_actions(static_cast<v1::Action>(42));
  v1::DecideActionsResponse response;
  grpc::Status status = Call(bad_action, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("action_space.allowed_actions[4]"), std::string::npos) << status.error_message();

  v1::DecideActionsRequest hot = Decide();
  hot.mutable_options()->set_temperature(9);
  status = Call(hot, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("options.temperature"), std::string::npos);

  v1::DecideActionsRequest broken = Decide();
  broken.mutable_frames(1)->set_data("not a png");
  status = Call(broken, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("frames[1]"), std::string::npos) << status.error_message();
  EXPECT_EQ(fake_->request_count(), 0u) << "nothing reached the model";
}

TEST_F(VlmServiceTest, WithoutAnEndpointTheBaselineAnswersAndSaysSo) {
  Start(false);
  // The goal lies to the left of the heading: the baseline turns toward it.
  v1::DecideActionsRequest request = Decide();
  request.mutable_context()->mutable_goal_in_body()->set_x_m(0.2);
  request.mutable_context()->mutable_goal_in_body()->set_y_m(2.0);
  v1::DecideActionsResponse response;
  grpc::Status status = Call(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_GE(response.actions_size(), 1);
  EXPECT_EQ(response.actions(0), v1::ACTION_TURN_LEFT);
  EXPECT_EQ(response.call().backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
  EXPECT_NE(response.call().detail().find("baseline"), std::string::npos);
  EXPECT_EQ(fake_->request_count(), 0u) << "the baseline calls no model";
  // A depth frame without intrinsics is refused, naming the field.
  *request.mutable_context()->mutable_latest_frame()->mutable_depth() = *MatToImage(
      cv::Mat(48, 64, CV_16UC1, cv::Scalar(2000)), v1::IMAGE_ENCODING_DEPTH_U16_MM);
  status = Call(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("intrinsics"), std::string::npos) << status.error_message();
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    v1::AssessTraversabilityRequest traverse;
    *traverse.add_frames() = Frame(100);
    v1::AssessTraversabilityResponse verdict;
    ASSERT_TRUE(stub_->AssessTraversability(&context, traverse, &verdict).ok());
    EXPECT_FALSE(verdict.assessment().traversable());
    EXPECT_EQ(verdict.assessment().mode(), v1::LOCOMOTION_MODE_AIR);
    EXPECT_EQ(verdict.call().backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
  }

  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(10));
  v1::ListPromptTemplatesRequest list;
  list.set_include_text(true);
  v1::ListPromptTemplatesResponse templates;
  ASSERT_TRUE(stub_->ListPromptTemplates(&context, list, &templates).ok());
  int tasks = 0;
  for (const v1::PromptTemplate& t : templates.templates()) {
    if (t.task() == v1::VLM_TASK_UNSPECIFIED) continue;
    ++tasks;
    EXPECT_FALSE(t.output_schema_json().empty()) << t.template_id();
    EXPECT_EQ(t.sha256_hex().size(), 64u);
    EXPECT_TRUE(templates.texts().count(t.template_id()));
    if (t.task() == v1::VLM_TASK_DECIDE_ACTIONS) {
      EXPECT_EQ(t.components_size(), 5) << "seed 000's five components";
    }
  }
  EXPECT_EQ(tasks, 6) << "one template per task, detect_target included";
}

}  // namespace
}  // namespace sitenav::vlm
