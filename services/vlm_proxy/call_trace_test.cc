// The call trace: request digests (image hashes, no image data, options that do not change the answer
// left out), trace lines that read back, the ring with its filters and pages, concurrent writers that
// never interleave or lose lines, and the replay index.
#include "services/vlm_proxy/call_trace.h"

#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sitenav::vlm {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

v1::DecideActionsRequest Request(const std::string& frame_bytes) {
  v1::DecideActionsRequest request;
  v1::Image* frame = request.add_frames();
  frame->set_encoding(v1::IMAGE_ENCODING_JPEG);
  frame->set_width_px(1280);
  frame->set_height_px(720);
  frame->set_data(frame_bytes);
  request.mutable_subtask()->set_text("Walk through door D12.");
  request.add_memory("Turned left at H105.");
  request.mutable_options()->set_temperature(0.2);
  return request;
}

TEST(DigestRequestTest, ImagesBecomeHashesAndCallMechanicsDoNotChangeTheKey) {
  const std::string bytes = std::string("\xff\xd8\xff\xe0", 4) + std::string(5000, 'j');
  v1::DecideActionsRequest request = Request(bytes);
  request.mutable_context()->mutable_latest_frame()->mutable_depth()->set_data(std::string(3000, 'd'));
  const RequestDigest digest = DigestRequest(request);
  EXPECT_EQ(digest.sha256.size(), 64u);
  const nlohmann::json& frame = digest.json["frames"][0];
  EXPECT_EQ(frame["encoding"], "IMAGE_ENCODING_JPEG");
  EXPECT_EQ(frame["width_px"], 1280);
  EXPECT_EQ(frame["data"]["sha256"], Sha256Hex(bytes));
  EXPECT_EQ(frame["data"]["bytes"], bytes.size());
  EXPECT_EQ(digest.json["context"]["latest_frame"]["depth"]["data"]["sha256"], Sha256Hex(std::string(3000, 'd')));
  EXPECT_THAT(digest.json.dump(), Not(HasSubstr("jjjj"))) << "no image data";
  EXPECT_EQ(digest.json["options"]["temperature"], 0.2);

  // Backend, cache policy, episode and step say how and for whom to ask, not what: same key.
  v1::DecideActionsRequest elsewhere = request;
  elsewhere.mutable_options()->set_backend("replay");
  elsewhere.mutable_options()->set_cache(v1::CACHE_POLICY_BYPASS);
  elsewhere.mutable_options()->set_episode_id("episode-42");
  elsewhere.mutable_options()->set_step_index(17);
  elsewhere.mutable_options()->set_include_rendered_prompt(true);
  EXPECT_EQ(DigestRequest(elsewhere).sha256, digest.sha256);
  v1::DecideActionsRequest bare = request;
  bare.clear_options();
  v1::DecideActionsRequest mechanics_only = bare;
  mechanics_only.mutable_options()->set_episode_id("episode-42");
  EXPECT_EQ(DigestRequest(mechanics_only).sha256, DigestRequest(bare).sha256) << "options of call mechanics only";

  // What the model sees does change it: a pixel, the memory, the sampling.
  v1::DecideActionsRequest other_frame = Request(bytes + "x");
  other_frame.mutable_context()->mutable_latest_frame()->mutable_depth()->set_data(std::string(3000, 'd'));
  EXPECT_NE(DigestRequest(other_frame).sha256, digest.sha256);
  v1::DecideActionsRequest other_memory = request;
  other_memory.add_memory("Stepped forward.");
  EXPECT_NE(DigestRequest(other_memory).sha256, digest.sha256);
  v1::DecideActionsRequest other_temperature = request;
  other_temperature.mutable_options()->set_temperature(0.0);
  EXPECT_NE(DigestRequest(other_temperature).sha256, digest.sha256);
}

TraceEntry Entry(const std::string& call_id, v1::VlmTask task, const std::string& episode, double start_s,
                 v1::VlmOutcome outcome = v1::VLM_OUTCOME_OK) {
  TraceEntry entry;
  v1::VlmCallInfo* info = entry.trace.mutable_info();
  info->set_call_id(call_id);
  info->set_task(task);
  info->set_backend_name("openai");
  info->set_backend_kind(v1::VLM_BACKEND_KIND_OPENAI);
  info->set_template_id("decide_actions");
  info->set_template_version("1");
  info->set_rendered_prompt("prompt of " + call_id);
  info->set_start_time_unix_s(start_s);
  info->set_latency_s(0.25);
  info->mutable_tokens()->set_prompt_tokens(900);
  info->set_outcome(outcome);
  entry.trace.set_episode_id(episode);
  entry.trace.set_raw_response("```json\n{\"actions\": [\"stop\"]}\n```");
  entry.trace.set_parsed_json(R"({"actions":["stop"],"done":true,"rationale":"at the door"})");
  entry.request_sha256 = Sha256Hex(call_id);
  entry.request = {{"subtask", {{"text", "go"}}}};
  entry.extraction_fixes = {"code_fence"};
  entry.response_json = R"({"actions":["ACTION_STOP"],"subtask_done":true})";
  return entry;
}

TEST(TraceLineTest, ALineReadsBackAsTheEntry) {
  const TraceEntry entry = Entry("c1", v1::VLM_TASK_DECIDE_ACTIONS, "ep", 1700000000.5);
  const std::string line = TraceLine(entry);
  EXPECT_EQ(line.find('\n'), std::string::npos) << "one line";
  const nlohmann::json value = nlohmann::json::parse(line);
  EXPECT_EQ(value["info"]["task"], "VLM_TASK_DECIDE_ACTIONS");
  EXPECT_EQ(value["info"]["template_version"], "1");
  EXPECT_EQ(value["parsed"]["done"], true) << "the parse result is an object, not a string";
  absl::StatusOr<TraceEntry> back = ParseTraceLine(line);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->trace.info().call_id(), "c1");
  EXPECT_EQ(back->trace.info().tokens().prompt_tokens(), 900u);
  EXPECT_EQ(back->trace.raw_response(), entry.trace.raw_response());
  EXPECT_EQ(nlohmann::json::parse(back->trace.parsed_json()), nlohmann::json::parse(entry.trace.parsed_json()));
  EXPECT_EQ(back->request_sha256, entry.request_sha256);
  EXPECT_EQ(back->request, entry.request);
  EXPECT_EQ(nlohmann::json::parse(back->response_json), nlohmann::json::parse(entry.response_json));
  EXPECT_EQ(back->extraction_fixes, entry.extraction_fixes);

  EXPECT_THAT(ParseTraceLine("{}").status().message(), HasSubstr("info"));
  EXPECT_THAT(ParseTraceLine(R"({"info": {"task": "VLM_TASK_DECIDE_ACTIONS"}, "request_sha256": "abc"})").status().message(),
              HasSubstr("request_sha256"));
  EXPECT_FALSE(ParseTraceLine("not json").ok());
}

TEST(CallLogTest, RingFiltersAndPagesNewestFirst) {
  auto log = CallLog::Open({/*capacity=*/4, /*path=*/""});
  ASSERT_TRUE(log.ok()) << log.status();
  (*log)->Record(Entry("c1", v1::VLM_TASK_DECIDE_ACTIONS, "ep1", 100));
  (*log)->Record(Entry("c2", v1::VLM_TASK_ASSESS_TRAVERSABILITY, "ep1", 200));
  (*log)->Record(Entry("c3", v1::VLM_TASK_DECIDE_ACTIONS, "ep2", 300, v1::VLM_OUTCOME_FALLBACK));
  (*log)->Record(Entry("c4", v1::VLM_TASK_DECIDE_ACTIONS, "ep1", 400));
  (*log)->Record(Entry("c5", v1::VLM_TASK_DECIDE_ACTIONS, "ep1", 500));  // c1 leaves the ring

  auto ids = [&](const v1::ListVlmCallsRequest& request, std::string* next = nullptr) {
    v1::ListVlmCallsResponse response;
    EXPECT_TRUE((*log)->List(request, &response).ok());
    std::vector<std::string> out;
    for (const v1::VlmCallTrace& call : response.calls()) out.push_back(call.info().call_id());
    if (next != nullptr) *next = response.next_page_token();
    return out;
  };
  v1::ListVlmCallsRequest all;
  EXPECT_THAT(ids(all), ::testing::ElementsAre("c5", "c4", "c3", "c2"));
  v1::ListVlmCallsRequest decide;
  decide.set_task(v1::VLM_TASK_DECIDE_ACTIONS);
  decide.set_episode_id("ep1");
  EXPECT_THAT(ids(decide), ::testing::ElementsAre("c5", "c4"));
  v1::ListVlmCallsRequest fallbacks;
  fallbacks.set_outcome(v1::VLM_OUTCOME_FALLBACK);
  EXPECT_THAT(ids(fallbacks), ::testing::ElementsAre("c3"));
  v1::ListVlmCallsRequest recent;
  recent.set_since_time_unix_s(300);
  EXPECT_THAT(ids(recent), ::testing::ElementsAre("c5", "c4", "c3"));

  v1::ListVlmCallsRequest paged;
  paged.set_page_size(3);
  std::string next;
  EXPECT_THAT(ids(paged, &next), ::testing::ElementsAre("c5", "c4", "c3"));
  ASSERT_FALSE(next.empty());
  paged.set_page_token(next);
  EXPECT_THAT(ids(paged, &next), ::testing::ElementsAre("c2"));
  EXPECT_TRUE(next.empty()) << "the last page has no token";

  // Raw data only when asked for.
  v1::ListVlmCallsResponse response;
  ASSERT_TRUE((*log)->List(all, &response).ok());
  EXPECT_TRUE(response.calls(0).raw_response().empty());
  EXPECT_TRUE(response.calls(0).request_json().empty());
  EXPECT_FALSE(response.calls(0).info().rendered_prompt().empty());
  all.set_include_raw(true);
  response.Clear();
  ASSERT_TRUE((*log)->List(all, &response).ok());
  EXPECT_FALSE(response.calls(0).raw_response().empty());
  EXPECT_EQ(nlohmann::json::parse(response.calls(0).request_json())["subtask"]["text"], "go");

  absl::StatusOr<v1::VlmCallTrace> got = (*log)->Get("c3");
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->episode_id(), "ep2");
  EXPECT_FALSE(got->raw_response().empty());
  EXPECT_EQ((*log)->Get("c1").status().code(), absl::StatusCode::kNotFound) << "evicted from the ring";
  EXPECT_EQ((*log)->Get("").status().code(), absl::StatusCode::kInvalidArgument);

  v1::ListVlmCallsRequest bad;
  bad.set_page_size(5000);
  EXPECT_THAT((*log)->List(bad, &response).message(), HasSubstr("page_size"));
  bad.set_page_size(0);
  bad.set_page_token("garbage");
  EXPECT_THAT((*log)->List(bad, &response).message(), HasSubstr("page_token"));
}

TEST(CallLogTest, ConcurrentCallsWriteWholeLinesAndLoseNone) {
  const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / "trace_concurrent" / "calls.jsonl";
  std::filesystem::remove_all(path.parent_path());
  constexpr int kThreads = 8;
  constexpr int kPerThread = 100;
  {
    auto log = CallLog::Open({/*capacity=*/16, path});
    ASSERT_TRUE(log.ok()) << log.status();
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        for (int i = 0; i < kPerThread; ++i) {
          TraceEntry entry = Entry(absl::StrCat("t", t, "-", i), v1::VLM_TASK_DECIDE_ACTIONS, "ep", i);
          // Long raw replies make partial writes likely if lines were not written whole.
          entry.trace.set_raw_response(std::string(8000 + 37 * i, static_cast<char>('a' + t)));
          (*log)->Record(std::move(entry));
        }
      });
    }
    for (std::thread& thread : threads) thread.join();
    EXPECT_EQ((*log)->write_errors(), 0u);
  }
  std::ifstream in(path);
  std::string line;
  std::set<std::string> ids;
  while (std::getline(in, line)) {
    absl::StatusOr<TraceEntry> entry = ParseTraceLine(line);
    ASSERT_TRUE(entry.ok()) << "line " << ids.size() + 1 << ": " << entry.status();
    const std::string& raw = entry->trace.raw_response();
    EXPECT_EQ(raw.find_first_not_of(raw[0]), std::string::npos) << "a line mixes two calls";
    ids.insert(entry->trace.info().call_id());
  }
  EXPECT_EQ(ids.size(), static_cast<size_t>(kThreads * kPerThread));
}

TEST(ReplayTraceTest, RepeatedRequestsReplayInRecordedOrderThenTheLastRepeats) {
  const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / "replay_order.jsonl";
  {
    std::ofstream out(path);
    TraceEntry first = Entry("r1", v1::VLM_TASK_DECIDE_ACTIONS, "ep", 1);
    TraceEntry second = Entry("r2", v1::VLM_TASK_DECIDE_ACTIONS, "ep", 2);
    second.request_sha256 = first.request_sha256;  // the same request asked twice, answered differently
    TraceEntry other_task = Entry("r3", v1::VLM_TASK_ASSESS_TRAVERSABILITY, "ep", 3);
    other_task.request_sha256 = first.request_sha256;
    out << TraceLine(first) << "\n\n" << TraceLine(second) << "\n" << TraceLine(other_task) << "\n";
    // A writer killed mid-line leaves a cut last line.
    const std::string cut = TraceLine(Entry("r4", v1::VLM_TASK_DECIDE_ACTIONS, "ep", 4));
    out << cut.substr(0, cut.size() / 2);
  }
  auto replay = ReplayTrace::Load(path);
  ASSERT_TRUE(replay.ok()) << replay.status();
  EXPECT_EQ((*replay)->size(), 3u);
  const std::string key = Sha256Hex("r1");
  EXPECT_EQ((*replay)->Next(v1::VLM_TASK_DECIDE_ACTIONS, key)->trace.info().call_id(), "r1");
  EXPECT_EQ((*replay)->Next(v1::VLM_TASK_DECIDE_ACTIONS, key)->trace.info().call_id(), "r2");
  EXPECT_EQ((*replay)->Next(v1::VLM_TASK_DECIDE_ACTIONS, key)->trace.info().call_id(), "r2");
  EXPECT_EQ((*replay)->Next(v1::VLM_TASK_ASSESS_TRAVERSABILITY, key)->trace.info().call_id(), "r3");
  EXPECT_EQ((*replay)->Next(v1::VLM_TASK_SCORE_RELEVANCE, key), nullptr) << "the task is part of the key";
  EXPECT_EQ((*replay)->Next(v1::VLM_TASK_DECIDE_ACTIONS, Sha256Hex("unknown")), nullptr);
}

TEST(ReplayTraceTest, ABrokenLineInTheMiddleIsAnErrorNamingIt) {
  const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / "replay_broken.jsonl";
  {
    std::ofstream out(path);
    out << TraceLine(Entry("r1", v1::VLM_TASK_DECIDE_ACTIONS, "ep", 1)) << "\n{\"info\": 3}\n"
        << TraceLine(Entry("r2", v1::VLM_TASK_DECIDE_ACTIONS, "ep", 2)) << "\n";
  }
  auto replay = ReplayTrace::Load(path);
  ASSERT_FALSE(replay.ok());
  EXPECT_EQ(replay.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(replay.status().message(), HasSubstr("line 2: info"));
  EXPECT_EQ(ReplayTrace::Load(path.string() + ".missing").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace sitenav::vlm
