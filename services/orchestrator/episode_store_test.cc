// EpisodeStore: records round-trip through disk, in-flight episodes of an earlier process are reported
// FAILED (restarted) with their stream closed, filters and stable pages, a torn event line is ignored.
#include "services/orchestrator/episode_store.h"

#include <fstream>

#include "common/file.h"
#include "gtest/gtest.h"

namespace sitenav::orchestrator {
namespace {

namespace fs = std::filesystem;

class EpisodeStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(::testing::TempDir()) / ("episode_store_" + std::to_string(::getpid()) + "_" +
                                              ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  static v1::Episode Make(const std::string& id, v1::EpisodeState state, double created, v1::TaskKind task,
                          v1::AgentKind agent) {
    v1::Episode e;
    e.set_episode_id(id);
    e.set_state(state);
    e.set_create_time_unix_s(created);
    e.mutable_spec()->set_task(task);
    e.mutable_agent()->set_kind(agent);
    return e;
  }

  static v1::EpisodeEvent Event(const std::string& id, uint64_t sequence) {
    v1::EpisodeEvent event;
    event.set_episode_id(id);
    event.set_sequence(sequence);
    event.mutable_step()->set_step_index(static_cast<uint32_t>(sequence));
    return event;
  }

  fs::path root_;
};

TEST_F(EpisodeStoreTest, RecordsAndEventsSurviveReopening) {
  {
    auto store = EpisodeStore::Open(root_);
    ASSERT_TRUE(store.ok()) << store.status();
    v1::Episode e = Make("ep-1", v1::EPISODE_STATE_COMPLETED, 100, v1::TASK_KIND_INSPECTION_ROUTE, v1::AGENT_KIND_EXPERT);
    e.mutable_result()->mutable_metrics()->set_spl(0.75);
    ASSERT_TRUE((*store)->Save(e).ok());
    for (uint64_t s = 1; s <= 3; ++s) ASSERT_TRUE((*store)->AppendEvent(Event("ep-1", s)).ok());
  }
  EXPECT_TRUE(fs::exists(root_ / "episodes/ep-1/episode.json"));
  std::vector<std::string> restarted;
  auto store = EpisodeStore::Open(root_, &restarted);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_TRUE(restarted.empty());
  auto e = (*store)->Get("ep-1");
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->state(), v1::EPISODE_STATE_COMPLETED);
  EXPECT_DOUBLE_EQ(e->result().metrics().spl(), 0.75);
  auto events = (*store)->Events("ep-1");
  ASSERT_TRUE(events.ok());
  ASSERT_EQ(events->size(), 3u);
  EXPECT_EQ((*events)[2].step().step_index(), 3u);
}

TEST_F(EpisodeStoreTest, InFlightEpisodesAreMarkedRestartedAndTheirStreamEnds) {
  {
    auto store = EpisodeStore::Open(root_);
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE((*store)->Save(Make("run", v1::EPISODE_STATE_RUNNING, 1, v1::TASK_KIND_OBJECT_NAV, v1::AGENT_KIND_EXPERT)).ok());
    ASSERT_TRUE((*store)->Save(Make("wait", v1::EPISODE_STATE_QUEUED, 2, v1::TASK_KIND_OBJECT_NAV, v1::AGENT_KIND_EXPERT)).ok());
    for (uint64_t s = 1; s <= 4; ++s) ASSERT_TRUE((*store)->AppendEvent(Event("run", s)).ok());
  }
  // A crash mid-append left half a line.
  std::ofstream(root_ / "episodes/run/events.jsonl", std::ios::app) << "{\"episode_id\":\"run\",\"seq";
  std::vector<std::string> restarted;
  auto store = EpisodeStore::Open(root_, &restarted);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ(restarted.size(), 2u);
  for (const char* id : {"run", "wait"}) {
    auto e = (*store)->Get(id);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->state(), v1::EPISODE_STATE_FAILED) << id;
    EXPECT_EQ(e->result().error().reason(), v1::EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED) << id;
    EXPECT_GT(e->end_time_unix_s(), 0) << id;
  }
  // Gap-free: the torn line is dropped, the two closing events follow the last whole one.
  auto events = (*store)->Events("run");
  ASSERT_TRUE(events.ok());
  ASSERT_EQ(events->size(), 6u);
  for (size_t i = 0; i < events->size(); ++i) EXPECT_EQ((*events)[i].sequence(), i + 1);
  EXPECT_EQ((*events)[4].state_changed().state(), v1::EPISODE_STATE_FAILED);
  EXPECT_EQ((*events)[5].finished().error().reason(), v1::EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED);
  // The marking was recorded: a third process finds nothing in flight.
  std::vector<std::string> again;
  ASSERT_TRUE(EpisodeStore::Open(root_, &again).ok());
  EXPECT_TRUE(again.empty());
}

TEST_F(EpisodeStoreTest, ListFiltersNewestFirstInStablePages) {
  auto store = EpisodeStore::Open(root_);
  ASSERT_TRUE(store.ok());
  for (int i = 0; i < 7; ++i) {
    v1::Episode e = Make("e" + std::to_string(i), i % 2 ? v1::EPISODE_STATE_FAILED : v1::EPISODE_STATE_COMPLETED, 10 + i,
                         i < 5 ? v1::TASK_KIND_INSPECTION_ROUTE : v1::TASK_KIND_OBJECT_NAV,
                         i == 3 ? v1::AGENT_KIND_VLM : v1::AGENT_KIND_EXPERT);
    ASSERT_TRUE((*store)->Save(e).ok());
  }
  EpisodeFilter all;
  std::vector<std::string> seen;
  std::string token;
  do {
    auto page = (*store)->List(all, 3, token);
    ASSERT_TRUE(page.ok()) << page.status();
    EXPECT_LE(page->episodes.size(), 3u);
    for (const auto& e : page->episodes) seen.push_back(e.episode_id());
    token = page->next_page_token;
  } while (!token.empty());
  EXPECT_EQ(seen, (std::vector<std::string>{"e6", "e5", "e4", "e3", "e2", "e1", "e0"}));

  EpisodeFilter failed_inspections;
  failed_inspections.state = v1::EPISODE_STATE_FAILED;
  failed_inspections.task = v1::TASK_KIND_INSPECTION_ROUTE;
  auto page = (*store)->List(failed_inspections, 50, "");
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->episodes.size(), 2u);
  EXPECT_EQ(page->episodes[0].episode_id(), "e3");
  EXPECT_EQ(page->episodes[1].episode_id(), "e1");

  EpisodeFilter vlm;
  vlm.agent_name = "vlm";
  page = (*store)->List(vlm, 50, "");
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->episodes.size(), 1u);
  EXPECT_EQ(page->episodes[0].episode_id(), "e3");

  auto bad = (*store)->List(all, 3, "garbage");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("page_token"), std::string::npos);
}

TEST(AgentLabelTest, NameOrKind) {
  v1::AgentSpec agent;
  agent.set_kind(v1::AGENT_KIND_VALUE_MAP);
  EXPECT_EQ(AgentLabel(agent), "value_map");
  agent.set_name("P2");
  EXPECT_EQ(AgentLabel(agent), "P2");
}

}  // namespace
}  // namespace sitenav::orchestrator
