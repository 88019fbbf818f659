#include "services/vlm_proxy/tasks.h"

#include <memory>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/fake_openai_server.h"

namespace sitenav::vlm {
namespace {

using ::sitenav::testing::FakeOpenAiServer;
using ::sitenav::testing::FakeReply;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using nlohmann::json;

// JPEG-looking bytes (SOI ... EOI); the client checks the markers only.
std::string Jpeg(char fill) { return std::string("\xFF\xD8\xFF\xE0", 4) + std::string(64, fill) + "\xFF\xD9"; }

class VlmTasksTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<FakeOpenAiServer>> server = FakeOpenAiServer::Start();
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    OpenAiClientOptions options;
    options.base_url = server_->base_url();
    options.model = "qwen3-vl-8b-instruct";
    options.use_proxy_env = false;
    options.max_attempts = 2;
    options.initial_backoff = absl::Milliseconds(1);
    options.max_backoff = absl::Milliseconds(5);
    options.jitter_seed = 1;
    absl::StatusOr<std::unique_ptr<OpenAiClient>> client = OpenAiClient::Create(options);
    ASSERT_TRUE(client.ok()) << client.status();
    client_ = std::move(*client);
    absl::StatusOr<PromptLibrary> prompts = PromptLibrary::Load(DefaultPromptDir());
    ASSERT_TRUE(prompts.ok()) << prompts.status();
    prompts_ = std::make_unique<PromptLibrary>(*std::move(prompts));
    absl::StatusOr<VlmTasks> tasks = VlmTasks::Create(client_.get(), prompts_.get());
    ASSERT_TRUE(tasks.ok()) << tasks.status();
    tasks_ = std::make_unique<VlmTasks>(*std::move(tasks));
  }

  DecideActionsInput Decide() const {
    DecideActionsInput input;
    input.frames_jpeg = {Jpeg('a'), Jpeg('b'), Jpeg('c')};
    input.subtask = "Turn left to face door D12 and walk through it into hallway H105.";
    input.memory = {"Entered room R101.", "Door D12 is on the left."};
    input.allowed_actions = {NavAction::kMoveForward, NavAction::kTurnLeft, NavAction::kTurnRight, NavAction::kStop};
    input.scene_instructions = {{"doorway", "Align the door centre before walking through."}};
    return input;
  }

  TaskResult<DecideActionsAnswer> MustDecide(const DecideActionsInput& input) {
    absl::StatusOr<TaskResult<DecideActionsAnswer>> result = tasks_->DecideActions(input, {});
    EXPECT_TRUE(result.ok()) << result.status();
    return result.ok() ? *std::move(result) : TaskResult<DecideActionsAnswer>{};
  }

  std::unique_ptr<FakeOpenAiServer> server_;
  std::unique_ptr<OpenAiClient> client_;
  std::unique_ptr<PromptLibrary> prompts_;
  std::unique_ptr<VlmTasks> tasks_;
};

TEST_F(VlmTasksTest, DecideActionsSendsTheSeedPromptAndFrames) {
  server_->Enqueue(FakeReply::Completion(R"({"actions": ["turn_left", "move_forward"], "done": false,
                                             "rationale": "D12 is left of centre."})", 1200, 30));
  TaskResult<DecideActionsAnswer> result = MustDecide(Decide());
  EXPECT_EQ(result.call.outcome, TaskOutcome::kOk);
  EXPECT_THAT(result.answer.actions, ElementsAre(NavAction::kTurnLeft, NavAction::kMoveForward));
  EXPECT_FALSE(result.answer.subtask_done);
  EXPECT_EQ(result.answer.rationale, "D12 is left of centre.");
  EXPECT_EQ(result.call.template_id, "decide_actions");
  EXPECT_EQ(result.call.template_version, "1");
  EXPECT_EQ(result.call.prompt_tokens, 1200u);
  EXPECT_EQ(result.call.attempts, 1u);
  EXPECT_EQ(result.call.image_sha256.size(), 3u);
  EXPECT_THAT(result.call.rendered_prompt, HasSubstr("<image sha256=" + result.call.image_sha256[0] + ">"));

  ASSERT_EQ(server_->request_count(), 1u);
  json body = server_->requests()[0].Json();
  ASSERT_EQ(body["messages"].size(), 2u);
  std::string system = body["messages"][0]["content"].get<std::string>();
  EXPECT_TRUE(absl::StartsWith(system, "# Task Overview\nRole & Objective:")) << system;
  for (const char* component : {"# Task Overview", "# Action Space Definition", "# History Memory",
                                "# Navigation Strategies", "# Output Format"}) {
    EXPECT_THAT(system, HasSubstr(component));
  }
  EXPECT_THAT(system, HasSubstr("- move_forward: advance 0.3 m straight ahead."));
  EXPECT_THAT(system, HasSubstr("each one of: move_forward, turn_left, turn_right, stop."));
  EXPECT_THAT(system, Not(HasSubstr("take_off:")));
  EXPECT_THAT(system, HasSubstr("- Door D12 is on the left."));
  EXPECT_THAT(system, HasSubstr("- doorway: Align the door centre"));
  const json& user = body["messages"][1]["content"];
  ASSERT_TRUE(user.is_array());
  ASSERT_EQ(user.size(), 4u);  // text + 3 frames
  EXPECT_EQ(user[0]["type"], "text");
  for (int i = 1; i <= 3; ++i) {
    EXPECT_TRUE(absl::StartsWith(user[i]["image_url"]["url"].get<std::string>(), "data:image/jpeg;base64,"));
  }
}

TEST_F(VlmTasksTest, MemoryKeepsTheLastOmegaEntries) {
  DecideActionsInput input = Decide();
  input.memory.clear();
  for (int i = 0; i < 12; ++i) input.memory.push_back("entry " + std::to_string(i) + ".");
  server_->Enqueue(FakeReply::Completion(R"({"actions": [], "done": true, "rationale": "In H105."})"));
  MustDecide(input);
  std::string system = server_->requests()[0].Json()["messages"][0]["content"].get<std::string>();
  EXPECT_THAT(system, Not(HasSubstr("- entry 1.")));
  EXPECT_THAT(system, HasSubstr("- entry 2."));
  EXPECT_THAT(system, HasSubstr("- entry 11."));
}

TEST_F(VlmTasksTest, ToleratesFencesAndThinkBlocks) {
  server_->Enqueue(FakeReply::Completion("<think>The door is left.</think>\n```json\n"
                                         R"({"actions": ["turn_left"], "done": false, "rationale": "door left"})"
                                         "\n```"));
  TaskResult<DecideActionsAnswer> result = MustDecide(Decide());
  EXPECT_EQ(result.call.outcome, TaskOutcome::kOk);
  EXPECT_THAT(result.answer.actions, ElementsAre(NavAction::kTurnLeft));
  EXPECT_THAT(result.call.extraction_fixes, ElementsAre("think_block", "code_fence"));
}

TEST_F(VlmTasksTest, WrongActionIsRepairedOnReAsk) {
  server_->Enqueue(FakeReply::Completion(R"({"actions": ["fly_up"], "done": false, "rationale": "up"})", 100, 10));
  server_->Enqueue(FakeReply::Completion(R"({"actions": ["turn_right"], "done": false, "rationale": "right"})", 150, 12));
  TaskResult<DecideActionsAnswer> result = MustDecide(Decide());
  EXPECT_EQ(result.call.outcome, TaskOutcome::kRepaired);
  EXPECT_THAT(result.answer.actions, ElementsAre(NavAction::kTurnRight));
  EXPECT_EQ(result.call.raw_replies.size(), 2u);
  EXPECT_EQ(result.call.prompt_tokens, 250u);
  EXPECT_EQ(result.call.attempts, 2u);
  EXPECT_THAT(result.call.detail, HasSubstr("'fly_up' is not one of move_forward, turn_left, turn_right, stop"));

  // The re-ask carries the conversation, the model's bad reply and the validation error.
  json messages = server_->requests()[1].Json()["messages"];
  ASSERT_EQ(messages.size(), 4u);
  EXPECT_EQ(messages[2]["role"], "assistant");
  EXPECT_THAT(messages[2]["content"].get<std::string>(), HasSubstr("fly_up"));
  EXPECT_EQ(messages[3]["role"], "user");
  EXPECT_THAT(messages[3]["content"].get<std::string>(), HasSubstr("actions[0]: 'fly_up' is not one of"));
}

TEST_F(VlmTasksTest, TooManyActionsAreRejected) {
  DecideActionsInput input = Decide();
  input.max_actions = 1;
  server_->Enqueue(FakeReply::Completion(R"({"actions": ["turn_left", "turn_left"], "done": false, "rationale": "x"})"));
  server_->Enqueue(FakeReply::Completion(R"({"actions": ["turn_left", "move_forward"], "done": false, "rationale": "x"})"));
  TaskResult<DecideActionsAnswer> result = MustDecide(input);
  EXPECT_EQ(result.call.outcome, TaskOutcome::kFallback);
  EXPECT_EQ(result.call.fallback, FallbackCause::kSchemaInvalid);
  EXPECT_THAT(result.answer.actions, IsEmpty());
}

TEST_F(VlmTasksTest, GarbageTwiceFallsBackToNoMotion) {
  server_->Enqueue(FakeReply::Completion("I think we should go left."));
  server_->Enqueue(FakeReply::Completion("Sorry, left."));
  TaskResult<DecideActionsAnswer> result = MustDecide(Decide());
  EXPECT_EQ(result.call.outcome, TaskOutcome::kFallback);
  EXPECT_EQ(result.call.fallback, FallbackCause::kParseError);
  EXPECT_THAT(result.answer.actions, IsEmpty());
  EXPECT_FALSE(result.answer.subtask_done);
  EXPECT_THAT(result.call.raw_replies, ElementsAre("I think we should go left.", "Sorry, left."));
  EXPECT_TRUE(result.call.parsed_json.empty());
}

TEST_F(VlmTasksTest, ServerErrorFallsBackWithoutReAsk) {
  server_->SetHandler([](const testing::RecordedRequest&) { return FakeReply::Error(500, "model crashed"); });
  TaskResult<DecideActionsAnswer> result = MustDecide(Decide());
  EXPECT_EQ(result.call.outcome, TaskOutcome::kFallback);
  EXPECT_EQ(result.call.fallback, FallbackCause::kBackendError);
  EXPECT_THAT(result.call.detail, HasSubstr("model crashed"));
  EXPECT_EQ(result.call.attempts, 2u);  // the client's retry; no repair re-ask
  EXPECT_EQ(server_->request_count(), 2u);
  EXPECT_THAT(result.answer.actions, IsEmpty());
}

TEST_F(VlmTasksTest, InvalidInputIsAnError) {
  DecideActionsInput input = Decide();
  input.frames_jpeg.clear();
  EXPECT_EQ(tasks_->DecideActions(input, {}).status().code(), absl::StatusCode::kInvalidArgument);
  input = Decide();
  input.allowed_actions = {NavAction::kStop, NavAction::kStop};
  EXPECT_EQ(tasks_->DecideActions(input, {}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(server_->request_count(), 0u);
}

TEST_F(VlmTasksTest, SelectRouteChecksTheIndex) {
  SelectRouteInput input{"Inspect H205.", {Jpeg('p')}, {"H105 -> S106 -> S206 -> H205", "H105 -> S101 -> H205"}};
  server_->Enqueue(FakeReply::Completion(R"({"route_index": 2, "reason": "?"})"));
  server_->Enqueue(FakeReply::Completion(R"({"route_index": 1, "reason": "fewer doors"})"));
  absl::StatusOr<TaskResult<SelectRouteAnswer>> result = tasks_->SelectRoute(input, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->call.outcome, TaskOutcome::kRepaired);
  EXPECT_EQ(result->answer.chosen_index, 1u);
  EXPECT_THAT(result->call.detail, HasSubstr("route_index: 2 is not a candidate (0 to 1)"));
  std::string system = server_->requests()[0].Json()["messages"][0]["content"].get<std::string>();
  EXPECT_THAT(system, HasSubstr("1. H105 -> S101 -> H205"));

  server_->Enqueue(FakeReply::Completion(R"({"route_index": 5, "reason": "?"})"));
  server_->Enqueue(FakeReply::Completion(R"({"route_index": 7, "reason": "?"})"));
  result = tasks_->SelectRoute(input, {});
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->call.fallback, FallbackCause::kInvalidChoice);
  EXPECT_EQ(result->answer.chosen_index, 0u);
}

TEST_F(VlmTasksTest, WriteRouteTextKeepsCodesOnTheRoute) {
  WriteRouteTextInput input;
  input.instruction = "Inspect R102.";
  input.node_codes = {"H105", "R102"};
  input.door_codes = {"D7"};
  server_->Enqueue(FakeReply::Completion(
      R"({"global_description": "d", "subtasks": [{"text": "t", "goal_code": "R999", "node_codes": ["H105"]}]})"));
  server_->Enqueue(FakeReply::Completion(
      R"({"global_description": "Along H105 into R102.", "subtasks": [{"text": "Walk through D7.", "goal_code": "D7", "node_codes": ["H105", "R102"]}]})"));
  absl::StatusOr<TaskResult<WriteRouteTextAnswer>> result = tasks_->WriteRouteText(input, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->call.outcome, TaskOutcome::kRepaired);
  EXPECT_THAT(result->call.detail, HasSubstr("subtasks[0].goal_code: 'R999' is not on the route"));
  ASSERT_EQ(result->answer.subtasks.size(), 1u);
  EXPECT_EQ(result->answer.subtasks[0].goal_code, "D7");
  EXPECT_THAT(result->answer.subtasks[0].node_codes, ElementsAre("H105", "R102"));
}

// Seed 002: land only when every frame is soft at C_k >= C_th over the 3-frame sequence.
TEST(TraversabilityConsensusTest, IsStrict) {
  TraversabilityAnswer answer;
  answer.votes = {{0, ObstacleClass::kSoft, 0.9, ""}, {1, ObstacleClass::kSoft, 0.85, ""}, {2, ObstacleClass::kSoft, 0.99, ""}};
  ApplyTraversabilityConsensus(0.85, 3, &answer);
  EXPECT_TRUE(answer.traversable) << answer.reason;
  answer.votes[1].confidence = 0.84;
  ApplyTraversabilityConsensus(0.85, 3, &answer);
  EXPECT_FALSE(answer.traversable);
  EXPECT_EQ(answer.reason, "frame 1: confidence 0.84 < 0.85");
  answer.votes[1] = {1, ObstacleClass::kRigid, 0.99, ""};
  ApplyTraversabilityConsensus(0.85, 3, &answer);
  EXPECT_EQ(answer.reason, "frame 1: not soft");
  answer.votes = {{0, ObstacleClass::kSoft, 0.99, ""}, {1, ObstacleClass::kSoft, 0.99, ""}};
  ApplyTraversabilityConsensus(0.85, 3, &answer);
  EXPECT_FALSE(answer.traversable);
}

TEST_F(VlmTasksTest, TraversabilityNeedsOneVotePerFrameAndFallsBackToFly) {
  AssessTraversabilityInput input;
  input.frames_jpeg = {Jpeg('1'), Jpeg('2'), Jpeg('3')};
  server_->Enqueue(FakeReply::Completion(R"({"frames": [{"frame": 2, "obstacle": "soft", "confidence": 0.95},
      {"frame": 0, "obstacle": "soft", "confidence": 0.9}, {"frame": 1, "obstacle": "soft", "confidence": 0.88}]})"));
  absl::StatusOr<TaskResult<TraversabilityAnswer>> result = tasks_->AssessTraversability(input, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->call.outcome, TaskOutcome::kOk);
  EXPECT_TRUE(result->answer.traversable) << result->answer.reason;
  EXPECT_EQ(result->answer.votes[0].frame_index, 0u);

  server_->Enqueue(FakeReply::Completion(R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.9}]})"));
  server_->Enqueue(FakeReply::Completion(R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 1.7}]})"));
  result = tasks_->AssessTraversability(input, {});
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->call.outcome, TaskOutcome::kFallback);
  EXPECT_EQ(result->call.fallback, FallbackCause::kSchemaInvalid);
  EXPECT_THAT(result->call.detail, HasSubstr("frame 1 judged 0 times"));
  EXPECT_FALSE(result->answer.traversable);
  EXPECT_THAT(result->answer.reason, HasSubstr("rigid, fly"));
}

TEST_F(VlmTasksTest, RelevanceUsesTheSeedStatements) {
  ScoreRelevanceInput input{Jpeg('r'), "fire extinguisher", RelevanceStatement::kSceneTarget, ""};
  server_->Enqueue(FakeReply::Completion(R"({"score": 0.4})"));
  absl::StatusOr<TaskResult<ScoreRelevanceAnswer>> result = tasks_->ScoreRelevance(input, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_DOUBLE_EQ(result->answer.score, 0.4);
  input.statement = RelevanceStatement::kObjectTarget;
  server_->Enqueue(FakeReply::Completion(R"({"score": 0.1})"));
  ASSERT_TRUE(tasks_->ScoreRelevance(input, {}).ok());
  std::vector<testing::RecordedRequest> requests = server_->requests();
  EXPECT_THAT(requests[0].Json()["messages"][0]["content"].get<std::string>(),
              HasSubstr("Seems like there is a fire extinguisher ahead."));
  EXPECT_THAT(requests[1].Json()["messages"][0]["content"].get<std::string>(),
              HasSubstr("It seems to appear together with fire extinguisher."));
}

}  // namespace
}  // namespace sitenav::vlm
