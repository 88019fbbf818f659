// Episode sets and benchmarks of OrchestratorService over gRPC, with real sitenav-bim and sitenav-sim
// processes and the sample building: import (validation errors naming the field, idempotent re-import,
// ALREADY_EXISTS for other content), get/export/list/delete, sets surviving a restart; a benchmark of
// three expert episodes with two agents, two in parallel, watched to the end, and its report; a benchmark
// over mixed tasks skipping the (agent, episode) pairs the agent does not run.
#include <algorithm>
#include <filesystem>
#include <set>

#include "absl/strings/str_replace.h"
#include "common/client.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "services/orchestrator/episode_set.h"
#include "services/orchestrator/orchestrator_service.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/in_process_server.h"

namespace sitenav::orchestrator {
namespace {

namespace fs = std::filesystem;
using sitenav::testing::InProcessServer;

// Two point goals along the ground-floor corridor and an inspection H105 -> H205; BUILDING is replaced.
constexpr char kSet[] = R"({"name": "small", "episodes": [
  {"episode_id": "corridor-5m", "task": "object_nav", "building_id": "BUILDING", "seed": 3,
   "start_position": [4.0, 7.5, 0.0], "goals": [{"position": [9.0, 7.5, 0.0]}]},
  {"episode_id": "corridor-3m", "task": "object_nav", "building_id": "BUILDING", "seed": 4,
   "start_position": [4.0, 7.5, 0.0], "goals": [{"position": [7.0, 7.5, 0.0]}]},
  {"episode_id": "h105-h205", "task": "inspection_route", "building_id": "BUILDING", "seed": 11,
   "start_code": "H105", "target_code": "H205"}]})";

class BenchmarkServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started = stack_->Start(SITENAV_SAMPLE_BUILDING, {.sim = true});
    ASSERT_TRUE(started.ok()) << started;
  }
  static void TearDownTestSuite() { delete stack_; }

  void SetUp() override { data_dir_ = FreshTestDataDir("orchestrator_bench"); }
  void TearDown() override {
    server_.reset();
    service_.reset();
    fs::remove_all(data_dir_);
  }

  void StartService() {
    server_.reset();
    service_.reset();
    service_ = std::make_unique<OrchestratorServiceImpl>(stack_->ServiceOptions(data_dir_, 2));
    ASSERT_TRUE(service_->Open().ok());
    server_ = std::make_unique<InProcessServer>(std::vector<grpc::Service*>{service_.get()});
    stub_ = v1::OrchestratorService::NewStub(server_->channel());
  }

  static std::string SetJson() { return absl::StrReplaceAll(kSet, {{"BUILDING", stack_->building_id()}}); }

  // A benchmark `id` of the imported set "small" without agents yet, top-down maps skipped.
  static v1::CreateBenchmarkRequest SmallSetBenchmark(const std::string& id, uint32_t parallelism) {
    v1::CreateBenchmarkRequest request;
    request.set_benchmark_id(id);
    request.mutable_spec()->set_episode_set_id("small");
    request.mutable_spec()->set_parallelism(parallelism);
    request.mutable_spec()->mutable_run_options()->set_skip_top_down_map(true);
    return request;
  }

  grpc::Status Import(const std::string& id, const std::string& json, v1::EpisodeSet* out = nullptr) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    v1::ImportEpisodeSetRequest request;
    request.set_episode_set_id(id);
    request.set_json(json);
    v1::ImportEpisodeSetResponse response;
    grpc::Status status = stub_->ImportEpisodeSet(&context, request, &response);
    if (out) *out = response.episode_set();
    return status;
  }

  grpc::Status GetSet(const std::string& id, v1::ResourceView view, v1::EpisodeSet* out) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    v1::GetEpisodeSetRequest request;
    request.set_episode_set_id(id);
    request.set_view(view);
    v1::GetEpisodeSetResponse response;
    grpc::Status status = stub_->GetEpisodeSet(&context, request, &response);
    *out = response.episode_set();
    return status;
  }

  static void ExpectError(const grpc::Status& status, grpc::StatusCode code, const std::string& where) {
    EXPECT_EQ(status.error_code(), code) << status.error_message();
    EXPECT_NE(status.error_message().find(where), std::string::npos) << status.error_message();
  }

  static inline TestStack* stack_ = nullptr;
  fs::path data_dir_;
  std::unique_ptr<OrchestratorServiceImpl> service_;
  std::unique_ptr<InProcessServer> server_;
  std::unique_ptr<v1::OrchestratorService::Stub> stub_;
};

TEST_F(BenchmarkServiceTest, ImportValidatesIsIdempotentAndSetsSurviveARestart) {
  StartService();
  ExpectError(Import("bad id!", SetJson()), grpc::StatusCode::INVALID_ARGUMENT, "episode_set_id");
  ExpectError(Import("s", ""), grpc::StatusCode::INVALID_ARGUMENT, "json: required");
  ExpectError(Import("s", absl::StrReplaceAll(SetJson(), {{"[4.0, 7.5, 0.0], \"goals\": [{\"position\": [7.0", "[4.0, 7.5], \"goals\": [{\"position\": [7.0"}})),
              grpc::StatusCode::INVALID_ARGUMENT, "episodes[1].start_position");
  ExpectError(Import("s", absl::StrReplaceAll(SetJson(), {{stack_->building_id(), "not-a-building"}})),
              grpc::StatusCode::INVALID_ARGUMENT, "episodes[0].building_id");

  v1::EpisodeSet imported;
  ASSERT_TRUE(Import("small", SetJson(), &imported).ok());
  EXPECT_EQ(imported.episode_set_id(), "small");
  EXPECT_EQ(imported.name(), "small");
  EXPECT_EQ(imported.episode_count(), 3u);
  EXPECT_EQ(imported.episodes_size(), 0) << "view BASIC";
  ASSERT_EQ(imported.task_counts_size(), 2);
  EXPECT_GT(imported.create_time_unix_s(), 0);
  v1::EpisodeSet again;
  ASSERT_TRUE(Import("small", SetJson(), &again).ok()) << "the same id and content is a no-op";
  EXPECT_EQ(again.create_time_unix_s(), imported.create_time_unix_s());
  ExpectError(Import("small", absl::StrReplaceAll(SetJson(), {{"\"seed\": 3", "\"seed\": 5"}})),
              grpc::StatusCode::ALREADY_EXISTS, "small");

  v1::EpisodeSet full;
  ASSERT_TRUE(GetSet("small", v1::RESOURCE_VIEW_FULL, &full).ok());
  ASSERT_EQ(full.episodes_size(), 3);
  EXPECT_EQ(full.episodes(2).target_code(), "H205");
  EXPECT_DOUBLE_EQ(full.episodes(0).goals(0).position().x_m(), 9.0);
  {
    grpc::ClientContext context;
    v1::ExportEpisodeSetRequest request;
    request.set_episode_set_id("small");
    v1::ExportEpisodeSetResponse response;
    ASSERT_TRUE(stub_->ExportEpisodeSet(&context, request, &response).ok());
    auto parsed = ParseEpisodeSet(response.json());
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    ASSERT_EQ(parsed->episodes_size(), 3);
    EXPECT_EQ(parsed->episodes(1).episode_id(), "corridor-3m");
    EXPECT_DOUBLE_EQ(parsed->episodes(1).goals(0).position().x_m(), 7.0);
  }

  StartService();  // a new process over the same folder
  v1::EpisodeSet after;
  ASSERT_TRUE(GetSet("small", v1::RESOURCE_VIEW_BASIC, &after).ok());
  EXPECT_EQ(after.episode_count(), 3u);
  EXPECT_EQ(after.episodes_size(), 0);
  {
    grpc::ClientContext context;
    v1::ListEpisodeSetsResponse response;
    ASSERT_TRUE(stub_->ListEpisodeSets(&context, v1::ListEpisodeSetsRequest(), &response).ok());
    ASSERT_EQ(response.episode_sets_size(), 1);
    EXPECT_EQ(response.episode_sets(0).episode_set_id(), "small");
  }
  for (bool expect_deleted : {true, false}) {
    grpc::ClientContext context;
    v1::DeleteEpisodeSetRequest request;
    request.set_episode_set_id("small");
    request.set_allow_missing(!expect_deleted);
    v1::DeleteEpisodeSetResponse response;
    ASSERT_TRUE(stub_->DeleteEpisodeSet(&context, request, &response).ok());
    EXPECT_EQ(response.deleted(), expect_deleted);
  }
  ExpectError(GetSet("small", v1::RESOURCE_VIEW_FULL, &after), grpc::StatusCode::NOT_FOUND, "small");
}

TEST_F(BenchmarkServiceTest, TwoAgentsTwoInParallelWatchedToTheEndWithAReport) {
  StartService();
  ASSERT_TRUE(Import("small", SetJson()).ok());
  v1::CreateBenchmarkRequest request = SmallSetBenchmark("b1", 2);
  v1::BenchmarkSpec* spec = request.mutable_spec();
  for (const char* name : {"expert-a", "expert-b"}) {
    v1::AgentSpec* agent = spec->add_agents();
    agent->set_name(name);
    agent->set_kind(v1::AGENT_KIND_EXPERT);
  }
  {
    v1::CreateBenchmarkRequest twice = request;
    twice.mutable_spec()->mutable_agents(1)->set_name("expert-a");
    grpc::ClientContext context;
    v1::CreateBenchmarkResponse response;
    ExpectError(stub_->CreateBenchmark(&context, twice, &response), grpc::StatusCode::INVALID_ARGUMENT, "spec.agents[1].name");
  }
  {
    v1::CreateBenchmarkRequest missing = request;
    missing.mutable_spec()->set_episode_set_id("nope");
    grpc::ClientContext context;
    v1::CreateBenchmarkResponse response;
    ExpectError(stub_->CreateBenchmark(&context, missing, &response), grpc::StatusCode::NOT_FOUND, "episode_set_id");
  }
  {
    grpc::ClientContext context;
    v1::CreateBenchmarkResponse response;
    ASSERT_TRUE(stub_->CreateBenchmark(&context, request, &response).ok());
    EXPECT_EQ(response.benchmark().progress().total(), 6u);
    EXPECT_EQ(response.benchmark().state(), v1::BENCHMARK_STATE_RUNNING);
  }

  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(280));
  v1::WatchBenchmarkRequest watch;
  watch.set_benchmark_id("b1");
  watch.set_min_interval_s(0.5);
  auto reader = stub_->WatchBenchmark(&context, watch);
  v1::WatchBenchmarkResponse message;
  std::vector<v1::Episode> finished;
  uint32_t max_running = 0, last_done = 0;
  v1::BenchmarkEvent last;
  while (reader->Read(&message)) {
    const v1::BenchmarkEvent& event = message.event();
    max_running = std::max(max_running, event.progress().running());
    EXPECT_GE(event.progress().done(), last_done) << "progress only moves forward";
    last_done = event.progress().done();
    if (event.has_finished_episode()) finished.push_back(event.finished_episode());
    last = event;
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(last.state(), v1::BENCHMARK_STATE_COMPLETED);
  EXPECT_EQ(last.progress().done(), 6u);
  EXPECT_EQ(last.progress().succeeded(), 6u);
  EXPECT_LE(max_running, 2u);
  ASSERT_EQ(finished.size(), 6u);
  std::set<std::string> runs;
  for (const v1::Episode& e : finished) {
    EXPECT_EQ(e.state(), v1::EPISODE_STATE_COMPLETED) << e.result().error().message();
    EXPECT_EQ(e.benchmark_id(), "b1");
    EXPECT_EQ(e.episode_set_id(), "small");
    runs.insert(e.agent().name() + "/" + e.spec().episode_id());
  }
  EXPECT_EQ(runs.size(), 6u) << "every episode once per agent";

  grpc::ClientContext report_context;
  v1::GetBenchmarkReportRequest report_request;
  report_request.add_benchmark_ids("b1");
  report_request.set_include_csv(true);
  report_request.set_include_json(true);
  report_request.set_include_plots(true);
  v1::GetBenchmarkReportResponse report;
  ASSERT_TRUE(stub_->GetBenchmarkReport(&report_context, report_request, &report).ok());
  EXPECT_FALSE(report.is_partial());
  EXPECT_EQ(report.overall().run_count(), 6u);
  EXPECT_DOUBLE_EQ(report.overall().success_rate(), 1.0);
  const v1::ReportTable* by_agent = nullptr;
  for (const v1::ReportTable& t : report.tables()) {
    if (t.name() == "by_agent") by_agent = &t;
  }
  ASSERT_NE(by_agent, nullptr);
  ASSERT_EQ(by_agent->rows_size(), 4);  // 2 agents x (object_nav, inspection_route)
  for (const v1::ReportRow& row : by_agent->rows()) {
    EXPECT_EQ(row.metrics().run_count(), row.task() == v1::TASK_KIND_OBJECT_NAV ? 2u : 1u) << row.agent_name();
    EXPECT_DOUBLE_EQ(row.metrics().success_rate(), 1.0);
    EXPECT_GT(row.metrics().spl(), 0.5);
  }
  EXPECT_EQ(by_agent->rows(0).agent_name(), "expert-a");
  EXPECT_NE(report.csv().find("by_agent,expert-b,object_nav,"), std::string::npos) << report.csv();
  EXPECT_NE(report.json().find("\"inspection\""), std::string::npos);
  ASSERT_EQ(report.plots_size(), 3);  // by_category, by_agent, inspection
  EXPECT_EQ(report.plots(1).name(), "sr_spl_by_agent");
  EXPECT_EQ(report.plots(1).png().encoding(), v1::IMAGE_ENCODING_PNG);
  EXPECT_FALSE(report.plots(1).png().data().empty());

  StartService();  // the benchmark record survives a restart
  grpc::ClientContext get_context;
  v1::GetBenchmarkRequest get;
  get.set_benchmark_id("b1");
  v1::GetBenchmarkResponse got;
  ASSERT_TRUE(stub_->GetBenchmark(&get_context, get, &got).ok());
  EXPECT_EQ(got.benchmark().state(), v1::BENCHMARK_STATE_COMPLETED);
  EXPECT_EQ(got.benchmark().progress().done(), 6u);
}

TEST_F(BenchmarkServiceTest, MixedTasksSkipThePairsAnAgentDoesNotRun) {
  StartService();
  ASSERT_TRUE(Import("small", SetJson()).ok());
  v1::CreateBenchmarkRequest request = SmallSetBenchmark("mixed", 1);
  v1::BenchmarkSpec* spec = request.mutable_spec();
  spec->add_agents()->set_kind(v1::AGENT_KIND_EXPERT);
  v1::AgentSpec* frontier = spec->add_agents();
  frontier->set_name("frontier");
  frontier->set_kind(v1::AGENT_KIND_FRONTIER);
  {
    // The frontier agent runs object search only: none is selected by the task filter.
    v1::CreateBenchmarkRequest no_runs = request;
    no_runs.mutable_spec()->add_tasks(v1::TASK_KIND_INSPECTION_ROUTE);
    grpc::ClientContext context;
    v1::CreateBenchmarkResponse response;
    const grpc::Status status = stub_->CreateBenchmark(&context, no_runs, &response);
    ExpectError(status, grpc::StatusCode::INVALID_ARGUMENT, "spec.agents[1]");
    EXPECT_NE(status.error_message().find("does not run TASK_KIND_INSPECTION_ROUTE"), std::string::npos)
        << status.error_message();
  }
  v1::Benchmark created;
  {
    grpc::ClientContext context;
    v1::CreateBenchmarkResponse response;
    ASSERT_TRUE(stub_->CreateBenchmark(&context, request, &response).ok());
    created = response.benchmark();
  }
  // Expert: all 3 episodes; frontier: the 2 object_nav ones, not the inspection route.
  EXPECT_EQ(created.progress().total(), 5u);
  EXPECT_EQ(created.skipped_run_count(), 1u);
  ASSERT_EQ(created.skipped_runs_size(), 1);
  EXPECT_EQ(created.skipped_runs(0).agent_name(), "frontier");
  EXPECT_EQ(created.skipped_runs(0).task(), v1::TASK_KIND_INSPECTION_ROUTE);
  EXPECT_EQ(created.skipped_runs(0).count(), 1u);
  EXPECT_NE(created.skipped_runs(0).reason().find("does not run TASK_KIND_INSPECTION_ROUTE"), std::string::npos)
      << created.skipped_runs(0).reason();
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    v1::CancelBenchmarkRequest cancel;
    cancel.set_benchmark_id("mixed");
    v1::CancelBenchmarkResponse response;
    ASSERT_TRUE(stub_->CancelBenchmark(&context, cancel, &response).ok());
  }
  StartService();  // the skipped runs are part of the record
  grpc::ClientContext context;
  v1::GetBenchmarkRequest get;
  get.set_benchmark_id("mixed");
  v1::GetBenchmarkResponse got;
  ASSERT_TRUE(stub_->GetBenchmark(&context, get, &got).ok());
  EXPECT_EQ(got.benchmark().skipped_run_count(), 1u);
  ASSERT_EQ(got.benchmark().skipped_runs_size(), 1);
  EXPECT_EQ(got.benchmark().skipped_runs(0).agent_name(), "frontier");
}

TEST_F(BenchmarkServiceTest, GeneratedSetBenchmarkCancelled) {
  StartService();
  v1::GenerateEpisodeSetRequest generate;
  generate.set_episode_set_id("generated");
  generate.set_name("two routes");
  {
    grpc::ClientContext context;
    v1::GenerateEpisodeSetResponse response;
    generate.mutable_config()->set_building_id(stack_->building_id());
    ExpectError(stub_->GenerateEpisodeSet(&context, generate, &response), grpc::StatusCode::INVALID_ARGUMENT, "config.quotas");
  }
  v1::TaskQuota* quota = generate.mutable_config()->add_quotas();
  quota->set_task(v1::TASK_KIND_INSPECTION_ROUTE);
  quota->set_count(2);
  generate.mutable_config()->set_seed(5);
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(120));
    v1::GenerateEpisodeSetResponse response;
    const grpc::Status status = stub_->GenerateEpisodeSet(&context, generate, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.episode_set().episode_count(), 2u);
    EXPECT_EQ(response.episode_set().name(), "two routes");
    EXPECT_EQ(response.episode_set().generator().building_id(), stack_->building_id());
  }

  v1::CreateBenchmarkRequest request;
  request.mutable_spec()->set_episode_set_id("generated");
  request.mutable_spec()->set_parallelism(1);
  request.mutable_spec()->add_agents()->set_kind(v1::AGENT_KIND_EXPERT);
  v1::CreateBenchmarkResponse created;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->CreateBenchmark(&context, request, &created).ok());
  }
  const std::string id = created.benchmark().benchmark_id();
  EXPECT_EQ(id.rfind("bench-", 0), 0u) << id;
  grpc::ClientContext cancel_context;
  SetDeadline(cancel_context, absl::Seconds(30));
  v1::CancelBenchmarkRequest cancel;
  cancel.set_benchmark_id(id);
  v1::CancelBenchmarkResponse cancelled;
  ASSERT_TRUE(stub_->CancelBenchmark(&cancel_context, cancel, &cancelled).ok());
  EXPECT_EQ(cancelled.benchmark().state(), v1::BENCHMARK_STATE_CANCELLED);
  EXPECT_LT(cancelled.benchmark().progress().done(), 2u) << "parallelism 1: the second run never started";
  EXPECT_EQ(cancelled.benchmark().progress().running(), 0u);

  grpc::ClientContext list_context;
  v1::ListBenchmarksResponse listed;
  ASSERT_TRUE(stub_->ListBenchmarks(&list_context, v1::ListBenchmarksRequest(), &listed).ok());
  ASSERT_EQ(listed.benchmarks_size(), 1);
  EXPECT_EQ(listed.benchmarks(0).benchmark_id(), id);
  grpc::ClientContext report_context;
  v1::GetBenchmarkReportRequest report_request;
  report_request.add_benchmark_ids(id);
  v1::GetBenchmarkReportResponse report;
  ASSERT_TRUE(stub_->GetBenchmarkReport(&report_context, report_request, &report).ok());
  EXPECT_FALSE(report.is_partial());
  EXPECT_LE(report.overall().run_count(), 1u);
}

}  // namespace
}  // namespace sitenav::orchestrator
