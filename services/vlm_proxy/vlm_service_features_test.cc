// VlmService features over real gRPC on loopback, the model a fake OpenAI-compatible server on loopback:
// replay of a recorded trace without the server, the response cache and its policy, the trace file's
// contents, DetectTarget on a model and on the baseline, backend management, and the sitenav_vlm_*
// series on /metrics.
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "common/client.h"
#include "common/image_proto.h"
#include "common/metrics.h"
#include "common/sha256.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "prometheus/registry.h"
#include "services/vlm_proxy/call_trace.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/vlm_service.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/http_get.h"
#include "tests/support/in_process_server.h"

namespace sitenav::vlm {
namespace {

using ::sitenav::testing::FakeOpenAiServer;
using ::sitenav::testing::FakeReply;
using ::testing::HasSubstr;
using ::testing::Not;

constexpr char kSecretEnv[] = "SITENAV_VLM_FEATURES_TEST_KEY";
constexpr char kSecret[] = "sk-features-test-5e1f0c2b9a8d";

// A camera-like JPEG (noise, so that every frame and its hash differ).
v1::Image Frame(int seed, int width = 64, int height = 48) {
  cv::Mat bgr(height, width, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(bgr, cv::RNG::UNIFORM, 0, 255);
  return *MatToImage(bgr, v1::IMAGE_ENCODING_JPEG, 90);
}

v1::DecideActionsRequest Decide(const std::string& subtask, int first_frame = 0) {
  v1::DecideActionsRequest request;
  for (int i = 0; i < 3; ++i) *request.add_frames() = Frame(first_frame + i);
  request.mutable_subtask()->set_text(subtask);
  request.add_memory("Entered hallway H105.");
  return request;
}

std::string DecideReply(const std::string& actions, const std::string& rationale) {
  return absl::StrCat(R"({"actions": [)", actions, R"(], "done": false, "rationale": ")", rationale, R"("})");
}

template <typename Message>
Message WithoutCall(Message message) {
  message.clear_call();
  return message;
}

std::string ReadAll(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// One proxy: the service and a real gRPC server in front of it.
struct Proxy {
  std::unique_ptr<VlmServiceImpl> service;
  std::unique_ptr<sitenav::testing::InProcessServer> server;
  std::unique_ptr<v1::VlmService::Stub> stub;

  template <typename Request, typename Response, typename Method>
  grpc::Status Call(Method method, const Request& request, Response* response) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    return (stub.get()->*method)(&context, request, response);
  }
};

class VlmServiceFeaturesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto fake = FakeOpenAiServer::Start();
    ASSERT_TRUE(fake.ok()) << fake.status();
    fake_ = std::move(*fake);
    dir_ = std::filesystem::path(::testing::TempDir()) /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "data");
    setenv(kSecretEnv, kSecret, 1);
  }

  VlmServiceOptions Options(bool with_model) const {
    VlmServiceOptions options;
    options.prompt_dir = DefaultPromptDir();
    if (with_model) options.base_url = fake_->base_url();
    options.model = "qwen3-vl-8b-instruct";
    options.api_key_env = "";
    options.data_dir = dir_ / "data";
    return options;
  }

  static std::unique_ptr<Proxy> StartProxy(const VlmServiceOptions& options, prometheus::Registry* registry = nullptr) {
    auto proxy = std::make_unique<Proxy>();
    proxy->service = std::make_unique<VlmServiceImpl>(options, registry);
    absl::Status opened = proxy->service->Open();
    EXPECT_TRUE(opened.ok()) << opened;
    proxy->server =
        std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{proxy->service.get()});
    proxy->stub = v1::VlmService::NewStub(proxy->server->channel());
    return proxy;
  }

  // An openai backend on the fake server that retries quickly.
  static v1::PutVlmBackendRequest FastBackend(const std::string& name, const std::string& base_url) {
    v1::PutVlmBackendRequest put;
    v1::VlmBackendConfig* config = put.mutable_config();
    config->set_name(name);
    config->set_kind(v1::VLM_BACKEND_KIND_OPENAI);
    config->set_base_url(base_url);
    config->set_model("qwen3-vl-8b-instruct");
    config->set_initial_backoff_s(0.01);
    config->set_max_backoff_s(0.02);
    put.set_make_default(true);
    return put;
  }

  std::unique_ptr<FakeOpenAiServer> fake_;
  std::filesystem::path dir_;
};

// ---- replay ----

TEST_F(VlmServiceFeaturesTest, ARecordedTraceReplaysWithoutTheServerGivingIdenticalAnswers) {
  const std::filesystem::path trace = dir_ / "recorded.jsonl";
  v1::DecideActionsRequest door = Decide("Walk through door D12 into hallway H105.");
  v1::DecideActionsRequest stairs = Decide("Climb the stairs S206 to the second floor.", 10);
  v1::AssessTraversabilityRequest curtain;
  for (int i = 0; i < 3; ++i) *curtain.add_frames() = Frame(20 + i);
  v1::DetectTargetRequest bricks;
  *bricks.mutable_image() = Frame(30, 320, 240);
  bricks.set_target("bricks pile");
  v1::SelectRouteRequest route;
  route.set_instruction("inspect R230 starting from H105");
  *route.add_floor_plans() = Frame(40);
  for (const char* text : {"H105 -> D3 -> R230", "H105 -> H106 -> D7 -> R230"}) route.add_candidates()->set_text(text);

  // The same request twice, answered differently (temperature 0.7: no cache), then a fallback.
  fake_->Enqueue(FakeReply::Completion(DecideReply(R"("turn_left", "move_forward")", "D12 is left of centre."), 900, 30));
  fake_->Enqueue(FakeReply::Completion(DecideReply(R"("move_forward")", "D12 is straight ahead now."), 910, 28));
  fake_->Enqueue(FakeReply::Completion("The stairs are ahead."));
  fake_->Enqueue(FakeReply::Completion("Still prose."));
  fake_->Enqueue(FakeReply::Completion(R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.93},
      {"frame": 1, "obstacle": "soft", "confidence": 0.9}, {"frame": 2, "obstacle": "soft", "confidence": 0.88}]})"));
  fake_->Enqueue(FakeReply::Completion(
      R"({"detections": [{"box_2d": [100, 250, 400, 750], "confidence": 0.8, "label": "bricks pile"}]})"));
  fake_->Enqueue(FakeReply::Completion(R"({"route_index": 1, "reason": "fewer doors"})"));

  std::vector<v1::DecideActionsResponse> decided(3);
  v1::AssessTraversabilityResponse judged;
  v1::DetectTargetResponse detected;
  v1::SelectRouteResponse chosen;
  {
    VlmServiceOptions options = Options(true);
    options.trace_path = trace;
    auto recorder = StartProxy(options);
    ASSERT_TRUE(recorder->Call(&v1::VlmService::Stub::DecideActions, door, &decided[0]).ok());
    ASSERT_TRUE(recorder->Call(&v1::VlmService::Stub::DecideActions, door, &decided[1]).ok());
    ASSERT_TRUE(recorder->Call(&v1::VlmService::Stub::DecideActions, stairs, &decided[2]).ok());
    ASSERT_TRUE(recorder->Call(&v1::VlmService::Stub::AssessTraversability, curtain, &judged).ok());
    ASSERT_TRUE(recorder->Call(&v1::VlmService::Stub::DetectTarget, bricks, &detected).ok());
    ASSERT_TRUE(recorder->Call(&v1::VlmService::Stub::SelectRoute, route, &chosen).ok());
  }
  ASSERT_EQ(decided[0].actions_size(), 2);
  ASSERT_EQ(decided[1].actions_size(), 1);
  ASSERT_EQ(decided[2].call().outcome(), v1::VLM_OUTCOME_FALLBACK);
  ASSERT_TRUE(judged.assessment().traversable());
  ASSERT_EQ(detected.detections_size(), 1);
  ASSERT_EQ(chosen.chosen_index(), 1u);
  fake_.reset();  // no model from here on

  VlmServiceOptions options = Options(false);
  options.replay_trace = trace;
  auto replayer = StartProxy(options);
  using google::protobuf::util::MessageDifferencer;
  // Another episode and cache policy do not change what the request asks.
  v1::DecideActionsRequest door_elsewhere = door;
  door_elsewhere.mutable_options()->set_episode_id("episode-7");
  door_elsewhere.mutable_options()->set_cache(v1::CACHE_POLICY_BYPASS);
  const v1::DecideActionsRequest* asked[] = {&door, &door_elsewhere, &stairs};
  for (int i = 0; i < 3; ++i) {
    v1::DecideActionsResponse again;
    ASSERT_TRUE(replayer->Call(&v1::VlmService::Stub::DecideActions, *asked[i], &again).ok()) << i;
    EXPECT_TRUE(MessageDifferencer::Equals(WithoutCall(again), WithoutCall(decided[i])))
        << i << ": " << again.DebugString() << " vs " << decided[i].DebugString();
    EXPECT_EQ(again.call().backend_kind(), v1::VLM_BACKEND_KIND_REPLAY);
    EXPECT_EQ(again.call().backend_name(), "replay");
    EXPECT_EQ(again.call().outcome(), decided[i].call().outcome());
    EXPECT_EQ(again.call().fallback_reason(), decided[i].call().fallback_reason());
    EXPECT_EQ(again.call().template_version(), decided[i].call().template_version());
    EXPECT_THAT(again.call().detail(), HasSubstr(decided[i].call().call_id()));
    EXPECT_NE(again.call().call_id(), decided[i].call().call_id());
  }
  v1::AssessTraversabilityResponse judged_again;
  ASSERT_TRUE(replayer->Call(&v1::VlmService::Stub::AssessTraversability, curtain, &judged_again).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(WithoutCall(judged_again), WithoutCall(judged)));
  v1::DetectTargetResponse detected_again;
  ASSERT_TRUE(replayer->Call(&v1::VlmService::Stub::DetectTarget, bricks, &detected_again).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(WithoutCall(detected_again), WithoutCall(detected)));
  v1::SelectRouteResponse chosen_again;
  ASSERT_TRUE(replayer->Call(&v1::VlmService::Stub::SelectRoute, route, &chosen_again).ok());
  EXPECT_EQ(chosen_again.chosen_index(), 1u);
  EXPECT_EQ(chosen_again.reason(), "fewer doors");

  // A request the recording never saw: an error naming its hash, not an invented answer.
  v1::DecideActionsRequest unseen = Decide("Walk through door D12 into hallway H105.", 1);
  v1::DecideActionsResponse none;
  grpc::Status missing = replayer->Call(&v1::VlmService::Stub::DecideActions, unseen, &none);
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_THAT(missing.error_message(), HasSubstr(DigestRequest(unseen).sha256));
  EXPECT_THAT(missing.error_message(), HasSubstr("VLM_TASK_DECIDE_ACTIONS"));
  // The same frames asked as another task are another request too.
  v1::AssessTraversabilityRequest door_frames;
  *door_frames.mutable_frames() = door.frames();
  v1::AssessTraversabilityResponse no_verdict;
  EXPECT_EQ(replayer->Call(&v1::VlmService::Stub::AssessTraversability, door_frames, &no_verdict).error_code(),
            grpc::StatusCode::NOT_FOUND);
  // The baseline stays available by name beside the replay default.
  v1::DecideActionsRequest baseline = unseen;
  baseline.mutable_options()->set_backend("baseline");
  v1::DecideActionsResponse by_baseline;
  ASSERT_TRUE(replayer->Call(&v1::VlmService::Stub::DecideActions, baseline, &by_baseline).ok());
  EXPECT_EQ(by_baseline.call().backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
}

// ---- cache ----

TEST_F(VlmServiceFeaturesTest, TheCacheAnswersRepeatsAtTemperatureZeroOrWhenAskedAndNeverKeepsFallbacks) {
  fake_->SetHandler([](const sitenav::testing::RecordedRequest&) {
    return FakeReply::Completion(DecideReply(R"("turn_right")", "The corridor bends right."), 700, 20);
  });
  auto proxy = StartProxy(Options(true));  // the backend's temperature: 0.7
  auto ask = [&](const v1::DecideActionsRequest& request) {
    v1::DecideActionsResponse response;
    grpc::Status status = proxy->Call(&v1::VlmService::Stub::DecideActions, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response;
  };

  // Sampling temperature, no policy: every call asks the model.
  v1::DecideActionsRequest sampled = Decide("Follow the corridor to R230.");
  EXPECT_FALSE(ask(sampled).call().cache_hit());
  EXPECT_FALSE(ask(sampled).call().cache_hit());
  EXPECT_EQ(fake_->request_count(), 2u);

  // Temperature 0: the repeat is a hit, with no tokens spent and the same answer.
  v1::DecideActionsRequest greedy = sampled;
  greedy.mutable_options()->set_temperature(0);
  const v1::DecideActionsResponse first = ask(greedy);
  const v1::DecideActionsResponse second = ask(greedy);
  EXPECT_FALSE(first.call().cache_hit());
  EXPECT_TRUE(second.call().cache_hit());
  EXPECT_EQ(second.call().tokens().prompt_tokens(), 0u);
  EXPECT_EQ(second.call().attempts(), 0u);
  EXPECT_EQ(second.call().outcome(), v1::VLM_OUTCOME_OK);
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(WithoutCall(first), WithoutCall(second)));
  EXPECT_EQ(fake_->request_count(), 3u);

  // BYPASS at temperature 0: asks. USE at 0.7: the second is a hit.
  v1::DecideActionsRequest bypass = greedy;
  bypass.mutable_options()->set_cache(v1::CACHE_POLICY_BYPASS);
  EXPECT_FALSE(ask(bypass).call().cache_hit());
  EXPECT_EQ(fake_->request_count(), 4u);
  v1::DecideActionsRequest use = Decide("Follow the corridor to R230.", 5);
  use.mutable_options()->set_cache(v1::CACHE_POLICY_USE);
  EXPECT_FALSE(ask(use).call().cache_hit());
  EXPECT_TRUE(ask(use).call().cache_hit());
  EXPECT_EQ(fake_->request_count(), 5u);

  // Other content is another key: one other frame, another memory entry.
  v1::DecideActionsRequest other_frame = greedy;
  *other_frame.mutable_frames(2) = Frame(99);
  EXPECT_FALSE(ask(other_frame).call().cache_hit());
  v1::DecideActionsRequest other_memory = greedy;
  other_memory.add_memory("Turned right.");
  EXPECT_FALSE(ask(other_memory).call().cache_hit());
  EXPECT_EQ(fake_->request_count(), 7u);

  // A fallback is not cached: the next identical call asks again and gets the model's answer.
  v1::DecideActionsRequest flaky = Decide("Find the fire extinguisher near C111.", 50);
  flaky.mutable_options()->set_temperature(0);
  fake_->Enqueue(FakeReply::Completion("no json"));
  fake_->Enqueue(FakeReply::Completion("still no json"));
  EXPECT_EQ(ask(flaky).call().outcome(), v1::VLM_OUTCOME_FALLBACK);
  const v1::DecideActionsResponse retried = ask(flaky);
  EXPECT_FALSE(retried.call().cache_hit());
  EXPECT_EQ(retried.call().outcome(), v1::VLM_OUTCOME_OK);
  EXPECT_EQ(fake_->request_count(), 10u);

  // Another model behind another backend on the same endpoint does not share answers.
  v1::PutVlmBackendRequest put = FastBackend("other-model", fake_->base_url());
  put.mutable_config()->set_model("llava-13b");
  put.set_make_default(false);
  v1::PutVlmBackendResponse stored;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, put, &stored).ok());
  v1::DecideActionsRequest elsewhere = greedy;
  elsewhere.mutable_options()->set_backend("other-model");
  EXPECT_FALSE(ask(elsewhere).call().cache_hit());
  EXPECT_EQ(fake_->request_count(), 11u);
}

// ---- trace file and recent calls ----

TEST_F(VlmServiceFeaturesTest, TheTraceFileHoldsImageHashesAndAnswersButNoImageDataAndNoKey) {
  VlmServiceOptions options = Options(true);
  options.api_key_env = kSecretEnv;
  options.trace_path = dir_ / "trace" / "calls.jsonl";
  auto proxy = StartProxy(options);
  const std::string reply = "```json\n" + DecideReply(R"("turn_left")", "The door is on the left.") + "\n```";
  fake_->Enqueue(FakeReply::Completion(reply, 812, 33));
  v1::DecideActionsRequest request = Decide("Walk to door D103.");
  request.mutable_options()->set_episode_id("episode-3");
  request.mutable_options()->set_step_index(12);
  v1::DecideActionsResponse decided;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DecideActions, request, &decided).ok());
  fake_->Enqueue(FakeReply::Completion("nothing useful"));
  fake_->Enqueue(FakeReply::Completion("nothing useful again"));
  v1::AssessTraversabilityRequest traverse;
  *traverse.add_frames() = Frame(7);
  v1::AssessTraversabilityResponse judged;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::AssessTraversability, traverse, &judged).ok());
  ASSERT_EQ(fake_->requests()[0].Header("authorization"), absl::StrCat("Bearer ", kSecret)) << "the key was used";

  const std::string text = ReadAll(options.trace_path);
  std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(text.back(), '\n');
  const nlohmann::json first = nlohmann::json::parse(lines[0]);
  EXPECT_EQ(first["call_id"], decided.call().call_id());
  EXPECT_EQ(first["info"]["task"], "VLM_TASK_DECIDE_ACTIONS");
  EXPECT_EQ(first["info"]["template_id"], "decide_actions");
  EXPECT_EQ(first["info"]["template_version"], "1");
  EXPECT_EQ(first["info"]["backend_name"], "openai");
  EXPECT_EQ(first["info"]["outcome"], "VLM_OUTCOME_OK");
  EXPECT_EQ(first["info"]["tokens"]["prompt_tokens"], 812);
  EXPECT_GT(first["info"]["latency_s"].get<double>(), 0);
  EXPECT_THAT(first["info"]["rendered_prompt"].get<std::string>(), HasSubstr("# Navigation Strategies"))
      << "the trace always carries the rendered prompt";
  EXPECT_EQ(first["episode_id"], "episode-3");
  EXPECT_EQ(first["step_index"], 12);
  EXPECT_EQ(first["raw_response"], reply);
  EXPECT_EQ(first["parsed"]["actions"][0], "turn_left");
  EXPECT_THAT(first["extraction_fixes"], ::testing::Contains("code_fence"));
  EXPECT_EQ(first["response"]["actions"][0], "ACTION_TURN_LEFT");
  EXPECT_EQ(first["request_sha256"], DigestRequest(request).sha256);
  EXPECT_EQ(first["request"]["subtask"]["text"], "Walk to door D103.");
  for (int i = 0; i < 3; ++i) {
    const std::string sha = Sha256Hex(request.frames(i).data());
    EXPECT_EQ(first["request"]["frames"][i]["data"]["sha256"], sha);
    EXPECT_EQ(first["info"]["image_sha256"][i], sha) << "JPEG frames reach the model unchanged";
    std::string base64;
    absl::Base64Escape(request.frames(i).data(), &base64);
    EXPECT_THAT(text, Not(HasSubstr(base64.substr(40, 32)))) << "frame " << i << " data in the trace";
  }
  EXPECT_THAT(text, Not(HasSubstr("data:image")));
  EXPECT_THAT(text, Not(HasSubstr(kSecret)));
  const nlohmann::json second = nlohmann::json::parse(lines[1]);
  EXPECT_EQ(second["info"]["outcome"], "VLM_OUTCOME_FALLBACK");
  EXPECT_EQ(second["info"]["fallback_reason"], "FALLBACK_REASON_PARSE_ERROR");
  EXPECT_TRUE(second["parsed"].is_null());
  EXPECT_EQ(second["raw_response"], "nothing useful again") << "the last reply";

  // The same calls from the ring: newest first, raw data on request, one by id.
  v1::ListVlmCallsRequest list;
  list.set_include_raw(true);
  v1::ListVlmCallsResponse calls;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::ListVlmCalls, list, &calls).ok());
  ASSERT_EQ(calls.calls_size(), 2);
  EXPECT_EQ(calls.calls(0).info().task(), v1::VLM_TASK_ASSESS_TRAVERSABILITY);
  EXPECT_EQ(calls.calls(1).info().call_id(), decided.call().call_id());
  EXPECT_EQ(nlohmann::json::parse(calls.calls(1).request_json())["frames"][0]["data"]["sha256"],
            Sha256Hex(request.frames(0).data()));
  list.set_episode_id("episode-3");
  list.set_include_raw(false);
  calls.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::ListVlmCalls, list, &calls).ok());
  ASSERT_EQ(calls.calls_size(), 1);
  EXPECT_TRUE(calls.calls(0).raw_response().empty());
  v1::GetVlmCallRequest get;
  get.set_call_id(decided.call().call_id());
  v1::GetVlmCallResponse got;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::GetVlmCall, get, &got).ok());
  EXPECT_EQ(got.call().raw_response(), reply);
  EXPECT_EQ(got.call().step_index(), 12u);
  get.set_call_id("no-such-call");
  EXPECT_EQ(proxy->Call(&v1::VlmService::Stub::GetVlmCall, get, &got).error_code(), grpc::StatusCode::NOT_FOUND);
  // Nor does the key appear in what the service tells about its backends.
  v1::ListVlmBackendsResponse backends;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::ListVlmBackends, v1::ListVlmBackendsRequest(), &backends).ok());
  EXPECT_THAT(backends.DebugString(), Not(HasSubstr(kSecret)));
}

// ---- DetectTarget ----

TEST_F(VlmServiceFeaturesTest, DetectTargetOnAModelConvertsBoxesFiltersAndFallsBack) {
  auto proxy = StartProxy(Options(true));
  v1::DetectTargetRequest request;
  *request.mutable_image() = Frame(3, 640, 480);
  request.set_target("fire extinguisher");
  fake_->Enqueue(FakeReply::Completion(R"(<think>Red cylinder by the column.</think>
{"detections": [{"box_2d": [0, 0, 1000, 1000], "confidence": 0.55},
                {"box_2d": [600, 100, 700, 300], "confidence": 0.3, "label": "red bucket"},
                {"box_2d": [100, 200, 500, 800], "confidence": 0.9, "label": "fire extinguisher"}]})"));
  v1::DetectTargetResponse response;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  ASSERT_EQ(response.detections_size(), 2) << "0.3 is below seed 001's 0.4";
  EXPECT_DOUBLE_EQ(response.detections(0).confidence(), 0.9);
  EXPECT_EQ(response.detections(0).box().x_min_px(), 64u);
  EXPECT_EQ(response.detections(0).box().y_min_px(), 96u);
  EXPECT_EQ(response.detections(0).box().x_max_px(), 320u);
  EXPECT_EQ(response.detections(0).box().y_max_px(), 384u);
  EXPECT_EQ(response.detections(1).box().x_max_px(), 640u);
  EXPECT_EQ(response.detections(1).label(), "fire extinguisher") << "no label: the target";
  EXPECT_EQ(response.call().task(), v1::VLM_TASK_DETECT_TARGET);
  EXPECT_EQ(response.call().template_id(), "detect_target");
  const std::string system = fake_->requests()[0].Json()["messages"][0]["content"].get<std::string>();
  EXPECT_THAT(system, HasSubstr("\"fire extinguisher\""));
  EXPECT_THAT(system, HasSubstr("640x480"));

  // A lower threshold keeps the third.
  fake_->Enqueue(FakeReply::Completion(R"({"detections": [{"box_2d": [600, 100, 700, 300], "confidence": 0.3}]})"));
  request.set_min_confidence(0.2);
  response.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  EXPECT_EQ(response.detections_size(), 1);

  // An inverted box is repaired once, then the fallback: nothing detected, flagged.
  fake_->Enqueue(FakeReply::Completion(R"({"detections": [{"box_2d": [500, 100, 400, 300], "confidence": 0.9}]})"));
  fake_->Enqueue(FakeReply::Completion(R"({"detections": [{"box_2d": [500, 100, 400, 300], "confidence": 0.9}]})"));
  response.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  EXPECT_EQ(response.detections_size(), 0);
  EXPECT_EQ(response.call().outcome(), v1::VLM_OUTCOME_FALLBACK);
  EXPECT_EQ(response.call().fallback_reason(), v1::FALLBACK_REASON_VALIDATION_FAILED);
  const auto repair = fake_->requests().back().Json()["messages"];
  EXPECT_THAT(repair.back()["content"].get<std::string>(), HasSubstr("detections[0].box_2d"));

  v1::DetectTargetRequest bad = request;
  bad.clear_target();
  EXPECT_THAT(proxy->Call(&v1::VlmService::Stub::DetectTarget, bad, &response).error_message(), HasSubstr("target"));
  bad = request;
  bad.set_min_confidence(1.5);
  EXPECT_THAT(proxy->Call(&v1::VlmService::Stub::DetectTarget, bad, &response).error_message(),
              HasSubstr("min_confidence"));
  bad = request;
  bad.mutable_image()->set_data("not an image");
  bad.mutable_image()->set_encoding(v1::IMAGE_ENCODING_PNG);
  EXPECT_EQ(proxy->Call(&v1::VlmService::Stub::DetectTarget, bad, &response).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(VlmServiceFeaturesTest, DetectTargetOnTheBaselineReadsTheSemanticFrame) {
  auto proxy = StartProxy(Options(false));
  // 80x60 semantic frame: a wall band, a pile of 20x20 and one of 10x10, and a 2x2 speck.
  cv::Mat semantic(60, 80, CV_16UC1, cv::Scalar(0));
  semantic(cv::Rect(0, 50, 80, 10)).setTo(3);
  semantic(cv::Rect(10, 20, 20, 20)).setTo(7);
  semantic(cv::Rect(50, 5, 10, 10)).setTo(7);
  semantic(cv::Rect(70, 30, 2, 2)).setTo(7);
  v1::DetectTargetRequest request;
  *request.mutable_image() = Frame(1, 160, 120);  // twice the semantic frame's size
  request.set_target("bricks pile");
  v1::StructuredContext* context = request.mutable_context();
  *context->mutable_latest_frame()->mutable_semantic() = *MatToImage(semantic, v1::IMAGE_ENCODING_LABEL_U16);
  auto* wall = context->add_semantic_classes();
  wall->set_class_id(3);
  wall->set_name("wall");
  auto* bricks = context->add_semantic_classes();
  bricks->set_class_id(7);
  bricks->set_name("Bricks_Piles");
  v1::DetectTargetResponse response;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  ASSERT_EQ(response.detections_size(), 2) << response.DebugString();
  const v1::PixelBox& big = response.detections(0).box();
  EXPECT_EQ(big.x_min_px(), 20u);
  EXPECT_EQ(big.y_min_px(), 40u);
  EXPECT_EQ(big.x_max_px(), 60u);
  EXPECT_EQ(big.y_max_px(), 80u);
  EXPECT_EQ(response.detections(1).box().x_min_px(), 100u);
  EXPECT_EQ(response.detections(0).label(), "bricks pile");
  EXPECT_EQ(response.call().backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
  EXPECT_THAT(response.call().detail(), HasSubstr("baseline"));

  // Instance ids split touching piles.
  cv::Mat instance(60, 80, CV_16UC1, cv::Scalar(0));
  instance(cv::Rect(10, 20, 10, 20)).setTo(1);
  instance(cv::Rect(20, 20, 10, 20)).setTo(2);
  instance(cv::Rect(50, 5, 10, 10)).setTo(3);
  *context->mutable_latest_frame()->mutable_instance() = *MatToImage(instance, v1::IMAGE_ENCODING_LABEL_U16);
  response.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  EXPECT_EQ(response.detections_size(), 3);

  // Another target, or no semantics at all: found nothing, and says why.
  request.set_target("ladder");
  response.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  EXPECT_EQ(response.detections_size(), 0);
  EXPECT_THAT(response.call().detail(), HasSubstr("not found"));
  request.clear_context();
  response.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DetectTarget, request, &response).ok());
  EXPECT_EQ(response.detections_size(), 0);
  EXPECT_THAT(response.call().detail(), HasSubstr("no semantic frame"));
  EXPECT_EQ(fake_->request_count(), 0u);
}

// ---- backends ----

TEST_F(VlmServiceFeaturesTest, PutVlmBackendNamesEveryBadField) {
  auto proxy = StartProxy(Options(false));
  const v1::PutVlmBackendRequest good = FastBackend("qwen", fake_->base_url());
  struct Case {
    const char* field;
    std::function<void(v1::VlmBackendConfig*)> spoil;
  };
  const std::vector<Case> cases = {
      {"config.name", [](auto* c) { c->clear_name(); }},
      {"config.name", [](auto* c) { c->set_name("two words"); }},
      {"config.kind", [](auto* c) { c->set_kind(v1::VLM_BACKEND_KIND_UNSPECIFIED); }},
      {"config.kind", [](auto* c) { c->set_kind(static_cast<v1::VlmBackendKind>(42)); }},
      {"config.base_url", [](auto* c) { c->clear_base_url(); }},
      {"config.base_url", [](auto* c) { c->set_base_url("ftp://models.example/v1"); }},
      {"config.model", [](auto* c) { c->clear_model(); }},
      {"config.api_key_env", [](auto* c) { c->set_api_key_env("1-NOT-A-NAME"); }},
      {"config.api_key_env", [](auto* c) { c->set_api_key_env("SITENAV_VLM_FEATURES_TEST_UNSET"); }},
      {"config.api_key_env", [](auto* c) { c->set_api_key_env(kSecretEnv), c->set_api_key_file("/tmp/key"); }},
      {"config.api_key_file", [](auto* c) { c->set_api_key_file("/nonexistent/vlm.key"); }},
      {"config.temperature", [](auto* c) { c->set_temperature(-0.1); }},
      {"config.temperature", [](auto* c) { c->set_temperature(std::nan("")); }},
      {"config.max_tokens", [](auto* c) { c->set_max_tokens(0); }},
      {"config.connect_timeout_s", [](auto* c) { c->set_connect_timeout_s(0); }},
      {"config.request_timeout_s", [](auto* c) { c->set_request_timeout_s(-5); }},
      {"config.max_retries", [](auto* c) { c->set_max_retries(11); }},
      {"config.initial_backoff_s", [](auto* c) { c->set_initial_backoff_s(0); }},
      {"config.max_backoff_s", [](auto* c) { c->set_initial_backoff_s(2), c->set_max_backoff_s(1); }},
      {"config.max_concurrency", [](auto* c) { c->set_max_concurrency(0); }},
      {"config.breaker_failure_threshold", [](auto* c) { c->set_breaker_failure_threshold(0); }},
      {"config.breaker_open_s", [](auto* c) { c->set_breaker_open_s(0); }},
      {"config.ca_bundle_file", [](auto* c) { c->set_ca_bundle_file("/nonexistent/ca.pem"); }},
      {"config.max_image_side_px", [](auto* c) { c->set_max_image_side_px(10); }},
      {"config.jpeg_quality", [](auto* c) { c->set_jpeg_quality(101); }},
      {"config.replay_trace_file", [](auto* c) { c->set_replay_trace_file("calls.jsonl"); }},
      {"config.base_url", [](auto* c) { c->set_kind(v1::VLM_BACKEND_KIND_BASELINE); }},
      {"config.insecure_skip_tls_verify",
       [](auto* c) {
         c->set_kind(v1::VLM_BACKEND_KIND_REPLAY), c->clear_base_url(), c->clear_model();
         c->set_replay_trace_file("calls.jsonl"), c->set_insecure_skip_tls_verify(true);
       }},
      {"config.replay_trace_file", [](auto* c) { c->set_kind(v1::VLM_BACKEND_KIND_REPLAY), c->clear_base_url(), c->clear_model(); }},
      {"config.replay_trace_file",
       [](auto* c) { c->set_kind(v1::VLM_BACKEND_KIND_REPLAY), c->clear_base_url(), c->clear_model(), c->set_replay_trace_file("../x"); }},
      {"config.replay_trace_file",
       [](auto* c) {
         c->set_kind(v1::VLM_BACKEND_KIND_REPLAY), c->clear_base_url(), c->clear_model(), c->set_replay_trace_file("/etc/passwd");
       }},
      {"config.replay_trace_file",
       [](auto* c) {
         c->set_kind(v1::VLM_BACKEND_KIND_REPLAY), c->clear_base_url(), c->clear_model(), c->set_replay_trace_file("missing.jsonl");
       }},
  };
  ::testing::internal::CaptureStderr();
  for (const Case& c : cases) {
    v1::PutVlmBackendRequest bad = good;
    c.spoil(bad.mutable_config());
    v1::PutVlmBackendResponse response;
    grpc::Status status = proxy->Call(&v1::VlmService::Stub::PutVlmBackend, bad, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field << ": " << status.error_message();
    EXPECT_EQ(status.error_message().rfind(c.field, 0), 0u) << "expected '" << c.field << "': " << status.error_message();
  }
  v1::PutVlmBackendResponse response;
  EXPECT_THAT(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, v1::PutVlmBackendRequest(), &response).error_message(),
              HasSubstr("config"));
  v1::ListVlmBackendsResponse listed;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::ListVlmBackends, v1::ListVlmBackendsRequest(), &listed).ok());
  ASSERT_EQ(listed.backends_size(), 1) << "no bad configuration was stored";

  // A good one, with a key: stored with its defaults, used by name, the key never shown.
  v1::PutVlmBackendRequest keyed = good;
  keyed.mutable_config()->set_api_key_env(kSecretEnv);
  keyed.set_make_default(false);
  grpc::Status status = proxy->Call(&v1::VlmService::Stub::PutVlmBackend, keyed, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(response.backend().api_key_present());
  EXPECT_FALSE(response.backend().is_default());
  EXPECT_EQ(response.backend().breaker(), v1::BREAKER_STATE_CLOSED);
  EXPECT_EQ(response.backend().config().max_retries(), 3u) << "defaults filled";
  EXPECT_DOUBLE_EQ(response.backend().config().temperature(), 0.7);
  fake_->Enqueue(FakeReply::Completion(DecideReply(R"("stop")", "At the door.")));
  v1::DecideActionsRequest decide = Decide("Stop at door D12.");
  decide.mutable_options()->set_backend("qwen");
  v1::DecideActionsResponse decided;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::DecideActions, decide, &decided).ok());
  EXPECT_EQ(decided.call().backend_name(), "qwen");
  EXPECT_EQ(decided.call().backend_kind(), v1::VLM_BACKEND_KIND_OPENAI);
  EXPECT_EQ(fake_->requests().back().Header("authorization"), absl::StrCat("Bearer ", kSecret));
  const std::string logs = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(logs, HasSubstr("vlm backend stored"));
  EXPECT_THAT(logs, Not(HasSubstr(kSecret))) << "the key is never logged";

  listed.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::ListVlmBackends, v1::ListVlmBackendsRequest(), &listed).ok());
  ASSERT_EQ(listed.backends_size(), 2);
  EXPECT_EQ(listed.backends(0).config().name(), "baseline") << "the default first";
  EXPECT_TRUE(listed.backends(0).is_default());
  EXPECT_EQ(listed.backends(1).calls_total(), 1u);
  EXPECT_GT(listed.backends(1).last_latency_s(), 0);
  EXPECT_THAT(listed.DebugString(), Not(HasSubstr(kSecret)));

  // Replacing by name and making it the default; a replay trace from the data folder.
  keyed.set_make_default(true);
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, keyed, &response).ok());
  { std::ofstream(dir_ / "data" / "calls.jsonl") << ""; }
  v1::PutVlmBackendRequest replay;
  replay.mutable_config()->set_name("replayed");
  replay.mutable_config()->set_kind(v1::VLM_BACKEND_KIND_REPLAY);
  replay.mutable_config()->set_replay_trace_file("calls.jsonl");
  status = proxy->Call(&v1::VlmService::Stub::PutVlmBackend, replay, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  listed.Clear();
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::ListVlmBackends, v1::ListVlmBackendsRequest(), &listed).ok());
  ASSERT_EQ(listed.backends_size(), 3);
  EXPECT_EQ(listed.backends(0).config().name(), "qwen");
  EXPECT_TRUE(listed.backends(0).is_default());

  // Bounded: the backend name is a metric label.
  for (int i = 0; i < 13; ++i) {
    v1::PutVlmBackendRequest more = good;
    more.mutable_config()->set_name(absl::StrCat("extra-", i));
    more.set_make_default(false);
    ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, more, &response).ok()) << i;
  }
  v1::PutVlmBackendRequest one_too_many = good;
  one_too_many.mutable_config()->set_name("one-too-many");
  EXPECT_EQ(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, one_too_many, &response).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
}

// ---- metrics ----

// The value of the sample `name` whose labels include every one of `labels`; NaN when there is none.
double Sample(const std::string& text, const std::string& name, const std::map<std::string, std::string>& labels) {
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.rfind(' ');
    if (space == absl::string_view::npos) continue;
    const absl::string_view series = line.substr(0, space);
    if (series.substr(0, series.find('{')) != name) continue;
    bool all = true;
    for (const auto& [key, value] : labels) {
      all = all && series.find(absl::StrCat(key, "=\"", value, "\"")) != absl::string_view::npos;
    }
    double number = 0;
    if (all && absl::SimpleAtod(line.substr(space + 1), &number)) return number;
  }
  return std::nan("");
}

TEST_F(VlmServiceFeaturesTest, CallsShowOnTheMetricsPage) {
  auto registry = std::make_shared<prometheus::Registry>();
  auto endpoint = MetricsEndpoint::Start("127.0.0.1:0", registry);
  ASSERT_TRUE(endpoint.ok()) << endpoint.status();
  auto proxy = StartProxy(Options(false), registry.get());
  v1::PutVlmBackendResponse stored;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, FastBackend("fast", fake_->base_url()), &stored).ok());

  auto decide = [&](const v1::DecideActionsRequest& request) {
    v1::DecideActionsResponse response;
    EXPECT_TRUE(proxy->Call(&v1::VlmService::Stub::DecideActions, request, &response).ok());
    return response;
  };
  fake_->Enqueue(FakeReply::Completion(DecideReply(R"("move_forward")", "Clear ahead."), 900, 25));
  decide(Decide("Walk to R230."));
  fake_->Enqueue(FakeReply::Error(503, "loading model"));
  fake_->Enqueue(FakeReply::Completion(DecideReply(R"("turn_left")", "Door on the left."), 950, 30));
  EXPECT_EQ(decide(Decide("Walk to R231.")).call().attempts(), 2u);
  fake_->Enqueue(FakeReply::Completion("I see a door."));
  fake_->Enqueue(FakeReply::Completion("It is a door."));
  EXPECT_EQ(decide(Decide("Walk to R232.")).call().fallback_reason(), v1::FALLBACK_REASON_PARSE_ERROR);
  v1::DecideActionsRequest greedy = Decide("Walk to R233.");
  greedy.mutable_options()->set_temperature(0);
  fake_->Enqueue(FakeReply::Completion(DecideReply(R"("stop")", "Arrived."), 800, 10));
  decide(greedy);
  EXPECT_TRUE(decide(greedy).call().cache_hit());
  v1::AssessTraversabilityRequest traverse;
  *traverse.add_frames() = Frame(5);
  traverse.mutable_options()->set_backend("baseline");
  v1::AssessTraversabilityResponse judged;
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::AssessTraversability, traverse, &judged).ok());

  // A backend whose endpoint refuses connections: one failure opens its breaker.
  std::string closed_url;
  {
    auto gone = FakeOpenAiServer::Start();
    ASSERT_TRUE(gone.ok());
    closed_url = (*gone)->base_url();
  }
  v1::PutVlmBackendRequest flaky = FastBackend("flaky", closed_url);
  flaky.mutable_config()->set_max_retries(0);
  flaky.mutable_config()->set_breaker_failure_threshold(1);
  flaky.set_make_default(false);
  ASSERT_TRUE(proxy->Call(&v1::VlmService::Stub::PutVlmBackend, flaky, &stored).ok());
  v1::DecideActionsRequest refused = Decide("Walk to R234.");
  refused.mutable_options()->set_backend("flaky");
  EXPECT_EQ(decide(refused).call().fallback_reason(), v1::FALLBACK_REASON_UNAVAILABLE);

  auto body = sitenav::testing::HttpGet(absl::StrCat("http://127.0.0.1:", (*endpoint)->port(), "/metrics"));
  ASSERT_TRUE(body.ok()) << body.status();
  const std::string& text = *body;
  const std::map<std::string, std::string> fast = {{"backend", "fast"}, {"task", "decide_actions"}};
  EXPECT_EQ(Sample(text, "sitenav_vlm_call_seconds_count", fast), 5);
  EXPECT_EQ(Sample(text, "sitenav_vlm_call_seconds_bucket", {{"backend", "fast"}, {"task", "decide_actions"}, {"le", "+Inf"}}), 5);
  EXPECT_EQ(Sample(text, "sitenav_vlm_tokens_total", {{"backend", "fast"}, {"task", "decide_actions"}, {"direction", "in"}}),
            900 + 950 + 100 + 100 + 800);
  EXPECT_EQ(Sample(text, "sitenav_vlm_tokens_total", {{"backend", "fast"}, {"direction", "out"}, {"task", "decide_actions"}}),
            25 + 30 + 20 + 20 + 10);
  EXPECT_EQ(Sample(text, "sitenav_vlm_retries_total", {{"backend", "fast"}}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_parse_failures_total", {{"task", "decide_actions"}, {"reason", "parse_error"}}), 2);
  EXPECT_EQ(Sample(text, "sitenav_vlm_calls_total",
                   {{"backend", "fast"}, {"task", "decide_actions"}, {"outcome", "ok"}, {"reason", "none"}}), 4);
  EXPECT_EQ(Sample(text, "sitenav_vlm_calls_total", {{"backend", "fast"}, {"outcome", "fallback"}, {"reason", "parse_error"}}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_calls_total", {{"backend", "flaky"}, {"outcome", "fallback"}, {"reason", "unavailable"}}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_calls_total",
                   {{"backend", "baseline"}, {"task", "assess_traversability"}, {"outcome", "ok"}}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_cache_hits_total", {}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_cache_misses_total", {}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_cache_entries", {}), 1);
  EXPECT_EQ(Sample(text, "sitenav_vlm_breaker_state", {{"backend", "fast"}}), 0);
  EXPECT_EQ(Sample(text, "sitenav_vlm_breaker_state", {{"backend", "flaky"}}), 2) << "open";
  EXPECT_EQ(Sample(text, "sitenav_vlm_in_flight", {{"backend", "fast"}}), 0);
  // Series exist before traffic: every task of every backend.
  EXPECT_EQ(Sample(text, "sitenav_vlm_call_seconds_count", {{"backend", "baseline"}, {"task", "detect_target"}}), 0);
  EXPECT_EQ(Sample(text, "sitenav_vlm_replay_misses_total", {{"backend", "fast"}}), 0);
  EXPECT_EQ(Sample(text, "sitenav_vlm_trace_write_errors_total", {}), 0);
  EXPECT_THAT(text, Not(HasSubstr("episode"))) << "no unbounded labels";
}

}  // namespace
}  // namespace sitenav::vlm
