// OrchestratorService over gRPC, with real sitenav-bim and sitenav-sim processes on loopback and the
// sample building: an expert inspection H105 -> H205 to COMPLETED with gap-free, replayable events, its
// steps, record and maps; cancelling running and queued episodes; validation errors naming the field;
// idempotent creation; records surviving a restart of the service and in-flight ones reported FAILED
// (restarted); a simulator killed mid-episode ends it FAILED naming "sim", and the next one succeeds; an
// episode recorded with record_dataset exported by ExportDataset in seed 004's layout.
#include "services/orchestrator/orchestrator_service.h"

#include <algorithm>
#include <csignal>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/client.h"
#include "common/file.h"
#include "common/image_proto.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "prometheus/registry.h"
#include "prometheus/text_serializer.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/in_process_server.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

namespace fs = std::filesystem;
using sitenav::testing::InProcessServer;

class OrchestratorServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started = stack_->Start(SITENAV_SAMPLE_BUILDING, {.sim = true});
    ASSERT_TRUE(started.ok()) << started;
  }
  static void TearDownTestSuite() { delete stack_; }

  // Starts a simulator in place of the current one, on `port` (0 = a free one).
  static void StartSim(int port) {
    const absl::Status started = stack_->StartSim(port);
    ASSERT_TRUE(started.ok()) << started;
  }

  void SetUp() override { data_dir_ = FreshTestDataDir("orchestrator"); }
  void TearDown() override {
    server_.reset();
    service_.reset();
    fs::remove_all(data_dir_);
  }

  // A service over data_dir_ serving on loopback.
  void StartService(int max_parallel = 2) {
    server_.reset();
    service_.reset();
    registry_ = std::make_shared<prometheus::Registry>();
    service_ = std::make_unique<OrchestratorServiceImpl>(stack_->ServiceOptions(data_dir_, max_parallel), registry_.get());
    ASSERT_TRUE(service_->Open().ok());
    server_ = std::make_unique<InProcessServer>(std::vector<grpc::Service*>{service_.get()});
    stub_ = v1::OrchestratorService::NewStub(server_->channel());
  }

  static v1::CreateEpisodeRequest Inspection(const std::string& id, const std::string& from = "H105",
                                             const std::string& to = "H205") {
    v1::CreateEpisodeRequest request;
    request.set_episode_id(id);
    *request.mutable_spec() = InspectionSpec(stack_->building_id(), from, to);
    request.mutable_agent()->set_kind(v1::AGENT_KIND_EXPERT);
    return request;
  }

  // A short point goal along the ground-floor corridor.
  static v1::CreateEpisodeRequest PointGoal(const std::string& id) {
    v1::CreateEpisodeRequest request;
    request.set_episode_id(id);
    v1::EpisodeSpec* spec = request.mutable_spec();
    spec->set_task(v1::TASK_KIND_OBJECT_NAV);
    spec->set_building_id(stack_->building_id());
    spec->mutable_start_position()->set_x_m(4.0);
    spec->mutable_start_position()->set_y_m(7.5);
    v1::EpisodeGoal* goal = spec->add_goals();
    goal->mutable_position()->set_x_m(9.0);
    goal->mutable_position()->set_y_m(7.5);
    request.mutable_agent()->set_kind(v1::AGENT_KIND_EXPERT);
    return request;
  }

  grpc::Status Create(const v1::CreateEpisodeRequest& request, v1::Episode* episode = nullptr) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    v1::CreateEpisodeResponse response;
    grpc::Status status = stub_->CreateEpisode(&context, request, &response);
    if (episode) *episode = response.episode();
    return status;
  }

  // Every event of the stream; `on_event` sees each as it arrives.
  std::vector<v1::EpisodeEvent> Watch(const std::string& id, uint64_t after = 0, bool skip_steps = false,
                                      const std::function<void(const v1::EpisodeEvent&)>& on_event = nullptr,
                                      grpc::Status* status = nullptr) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(240));
    v1::WatchEpisodeRequest request;
    request.set_episode_id(id);
    request.set_after_sequence(after);
    request.set_skip_steps(skip_steps);
    auto reader = stub_->WatchEpisode(&context, request);
    std::vector<v1::EpisodeEvent> events;
    v1::WatchEpisodeResponse message;
    while (reader->Read(&message)) {
      if (on_event) on_event(message.event());
      events.push_back(message.event());
    }
    grpc::Status finish = reader->Finish();
    if (status) *status = finish;
    EXPECT_TRUE(finish.ok() || status) << finish.error_message();
    return events;
  }

  v1::Episode Get(const std::string& id) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    v1::GetEpisodeRequest request;
    request.set_episode_id(id);
    v1::GetEpisodeResponse response;
    EXPECT_TRUE(stub_->GetEpisode(&context, request, &response).ok());
    return response.episode();
  }

  v1::Episode Cancel(const std::string& id) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    v1::CancelEpisodeRequest request;
    request.set_episode_id(id);
    v1::CancelEpisodeResponse response;
    EXPECT_TRUE(stub_->CancelEpisode(&context, request, &response).ok());
    return response.episode();
  }

  static TestStack* stack_;
  fs::path data_dir_;
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<OrchestratorServiceImpl> service_;
  std::unique_ptr<InProcessServer> server_;
  std::unique_ptr<v1::OrchestratorService::Stub> stub_;
};

TestStack* OrchestratorServiceTest::stack_ = nullptr;

TEST_F(OrchestratorServiceTest, InspectionRunsToCompletionWithGapFreeReplayableEvents) {
  StartService();
  v1::Episode created;
  const absl::Time start = absl::Now();
  ASSERT_TRUE(Create(Inspection("inspect-1"), &created).ok());
  EXPECT_LT(absl::Now() - start, absl::Seconds(2)) << "CreateEpisode returns at once";
  EXPECT_EQ(created.episode_id(), "inspect-1");
  EXPECT_TRUE(created.state() == v1::EPISODE_STATE_QUEUED || created.state() == v1::EPISODE_STATE_RUNNING);

  const std::vector<v1::EpisodeEvent> events = Watch("inspect-1");
  ASSERT_GE(events.size(), 5u);
  for (size_t i = 0; i < events.size(); ++i) {
    ASSERT_EQ(events[i].sequence(), i + 1) << "gap-free from 1";
    EXPECT_EQ(events[i].episode_id(), "inspect-1");
  }
  EXPECT_EQ(events[0].state_changed().state(), v1::EPISODE_STATE_QUEUED);
  EXPECT_EQ(events[1].state_changed().state(), v1::EPISODE_STATE_RUNNING);
  ASSERT_TRUE(events.back().has_finished());
  EXPECT_EQ(events[events.size() - 2].state_changed().state(), v1::EPISODE_STATE_COMPLETED);
  const v1::EpisodeResult& result = events.back().finished();
  EXPECT_TRUE(result.metrics().success()) << result.error().message();
  EXPECT_GT(result.metrics().spl(), 0.6);
  size_t steps = 0;
  for (const auto& e : events) steps += e.has_step() ? 1 : 0;
  EXPECT_EQ(steps, result.metrics().steps());

  // Replay from a sequence number; without steps.
  const std::vector<v1::EpisodeEvent> tail = Watch("inspect-1", 5);
  ASSERT_EQ(tail.size(), events.size() - 5);
  EXPECT_EQ(tail.front().sequence(), 6u);
  EXPECT_TRUE(tail.back().has_finished());
  const std::vector<v1::EpisodeEvent> summary = Watch("inspect-1", 0, /*skip_steps=*/true);
  ASSERT_EQ(summary.size(), events.size() - steps);
  for (const auto& e : summary) EXPECT_FALSE(e.has_step());

  const v1::Episode episode = Get("inspect-1");
  EXPECT_EQ(episode.state(), v1::EPISODE_STATE_COMPLETED);
  EXPECT_EQ(episode.steps_done(), result.metrics().steps());
  EXPECT_GT(episode.end_time_unix_s(), episode.start_time_unix_s());
  EXPECT_TRUE(fs::exists(data_dir_ / episode.result().artifacts().record_path()));
  ASSERT_FALSE(episode.result().artifacts().top_down_map_path().empty());
  EXPECT_TRUE(fs::exists(data_dir_ / episode.result().artifacts().top_down_map_path()));

  // The step trace in pages.
  size_t paged = 0;
  std::string token;
  do {
    grpc::ClientContext context;
    v1::ListEpisodeStepsRequest request;
    request.set_episode_id("inspect-1");
    request.set_page_size(40);
    request.set_page_token(token);
    v1::ListEpisodeStepsResponse response;
    ASSERT_TRUE(stub_->ListEpisodeSteps(&context, request, &response).ok());
    for (const auto& s : response.steps()) EXPECT_EQ(s.step_index(), paged++);
    token = response.next_page_token();
  } while (!token.empty());
  EXPECT_EQ(paged, steps);

  // The route climbs a floor: one map per storey, each a decodable PNG.
  {
    grpc::ClientContext context;
    v1::GetEpisodeMapRequest request;
    request.set_episode_id("inspect-1");
    v1::GetEpisodeMapResponse response;
    ASSERT_TRUE(stub_->GetEpisodeMap(&context, request, &response).ok());
    ASSERT_EQ(response.maps_size(), 2);
    EXPECT_LT(response.maps(0).storey_index(), response.maps(1).storey_index());
    for (const auto& map : response.maps()) {
      auto image = ImageToMat(map.image());
      ASSERT_TRUE(image.ok()) << image.status();
      EXPECT_GT(image->cols, 100);
    }
  }

  // Idempotent creation: the same request again is the same episode; a different one under the id is not.
  v1::Episode again;
  ASSERT_TRUE(Create(Inspection("inspect-1"), &again).ok());
  EXPECT_EQ(again.state(), v1::EPISODE_STATE_COMPLETED);
  EXPECT_EQ(again.create_time_unix_s(), created.create_time_unix_s());
  EXPECT_EQ(Create(Inspection("inspect-1", "H105", "H105")).error_code(), grpc::StatusCode::ALREADY_EXISTS);

  {
    grpc::ClientContext context;
    v1::ListEpisodesRequest request;
    request.set_state(v1::EPISODE_STATE_COMPLETED);
    request.set_agent_name("expert");
    v1::ListEpisodesResponse response;
    ASSERT_TRUE(stub_->ListEpisodes(&context, request, &response).ok());
    ASSERT_EQ(response.episodes_size(), 1);
    EXPECT_EQ(response.episodes(0).episode_id(), "inspect-1");
  }
  // Metrics: the completed episode is counted with its task and agent kind.
  const std::string text = prometheus::TextSerializer().Serialize(registry_->Collect());
  EXPECT_NE(text.find("sitenav_orchestrator_episodes_total{agent=\"expert\",state=\"completed\",task=\"inspection_route\"} 1"),
            std::string::npos)
      << text.substr(0, 2000);
  EXPECT_NE(text.find("sitenav_orchestrator_step_seconds_count"), std::string::npos);
}

TEST_F(OrchestratorServiceTest, CancelsRunningAndQueuedEpisodes) {
  StartService(/*max_parallel=*/1);
  ASSERT_TRUE(Create(Inspection("long")).ok());
  ASSERT_TRUE(Create(Inspection("waiting")).ok());
  EXPECT_EQ(Get("waiting").state(), v1::EPISODE_STATE_QUEUED);
  const v1::Episode queued = Cancel("waiting");
  EXPECT_EQ(queued.state(), v1::EPISODE_STATE_CANCELLED);
  EXPECT_EQ(queued.start_time_unix_s(), 0) << "it never ran";

  bool cancelled = false;
  const std::vector<v1::EpisodeEvent> events = Watch("long", 0, false, [&](const v1::EpisodeEvent& e) {
    if (e.has_step() && e.step().step_index() == 4 && !cancelled) {
      cancelled = true;
      EXPECT_EQ(Cancel("long").state(), v1::EPISODE_STATE_CANCELLED);
    }
  });
  ASSERT_TRUE(cancelled);
  ASSERT_TRUE(events.back().has_finished());
  EXPECT_EQ(events[events.size() - 2].state_changed().state(), v1::EPISODE_STATE_CANCELLED);
  EXPECT_LT(events.back().finished().metrics().steps(), 30u);
  // Cancelling a finished episode changes nothing.
  EXPECT_EQ(Cancel("long").state(), v1::EPISODE_STATE_CANCELLED);
  EXPECT_EQ(Watch("waiting").back().finished().metrics().steps(), 0u);
}

TEST_F(OrchestratorServiceTest, InvalidRequestsNameTheField) {
  StartService();
  struct Case {
    std::function<void(v1::CreateEpisodeRequest&)> mutate;
    std::string field;
  };
  const std::vector<Case> cases = {
      {[](auto& r) { r.set_episode_id("bad id!"); }, "episode_id"},
      {[](auto& r) { r.set_episode_id(std::string(129, 'a')); }, "episode_id"},
      {[](auto& r) { r.set_episode_id(".."); }, "episode_id"},
      {[](auto& r) { r.mutable_spec()->set_task(v1::TASK_KIND_UNSPECIFIED); }, "spec.task"},
      {[](auto& r) { r.mutable_spec()->clear_building_id(); }, "spec.building_id"},
      {[](auto& r) { r.mutable_spec()->set_building_id("not-a-hash"); }, "spec.building_id"},
      {[](auto& r) { r.mutable_spec()->clear_target_code(); }, "spec.target_code"},
      {[](auto& r) { r.mutable_spec()->set_max_steps(0); }, "spec.max_steps"},
      {[](auto& r) { r.mutable_spec()->set_success_distance_m(-1); }, "spec.success_distance_m"},
      {[](auto& r) { r.mutable_spec()->mutable_start_position()->set_x_m(std::nan("")); }, "spec.start_position"},
      {[](auto& r) { r.mutable_spec()->mutable_start_rotation()->set_w(3); }, "spec.start_rotation"},
      {[](auto& r) { r.mutable_spec()->add_goals()->set_radius_m(1); }, "spec.goals[0]"},
      {[](auto& r) { r.mutable_agent()->set_kind(v1::AGENT_KIND_UNSPECIFIED); }, "agent.kind"},
      {[](auto& r) { r.mutable_agent()->mutable_vlm()->set_temperature(5); }, "agent.vlm.temperature"},
      {[](auto& r) { r.mutable_options()->set_timeout_s(0); }, "options.timeout_s"},
  };
  for (const Case& c : cases) {
    v1::CreateEpisodeRequest request = Inspection("");
    c.mutate(request);
    const grpc::Status status = Create(request);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field;
    EXPECT_EQ(status.error_message().rfind(c.field, 0), 0u) << c.field << ": " << status.error_message();
  }
  v1::CreateEpisodeRequest objectnav = PointGoal("");
  objectnav.mutable_spec()->clear_start_position();
  EXPECT_EQ(Create(objectnav).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  grpc::ClientContext context;
  v1::GetEpisodeRequest get;
  get.set_episode_id("nobody");
  v1::GetEpisodeResponse response;
  EXPECT_EQ(stub_->GetEpisode(&context, get, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::Status watch;
  Watch("nobody", 0, false, nullptr, &watch);
  EXPECT_EQ(watch.error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::ClientContext list_context;
  v1::ListEpisodesRequest list;
  list.set_page_token("garbage");
  v1::ListEpisodesResponse listed;
  EXPECT_EQ(stub_->ListEpisodes(&list_context, list, &listed).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // An agent the runner cannot run for the task is a FAILED episode, not a crash.
  v1::CreateEpisodeRequest frontier = Inspection("frontier-1");
  frontier.mutable_agent()->set_kind(v1::AGENT_KIND_FRONTIER);
  ASSERT_TRUE(Create(frontier).ok());
  const auto events = Watch("frontier-1");
  ASSERT_TRUE(events.back().has_finished());
  EXPECT_EQ(events.back().finished().error().reason(), v1::EPISODE_ERROR_REASON_INVALID_EPISODE);
}

TEST_F(OrchestratorServiceTest, RecordsSurviveRestartsAndInFlightEpisodesAreReported) {
  StartService();
  ASSERT_TRUE(Create(PointGoal("short")).ok());
  const std::vector<v1::EpisodeEvent> first = Watch("short");
  ASSERT_TRUE(first.back().finished().metrics().success()) << first.back().finished().error().message();
  // A shutdown while an episode runs: it ends FAILED (restarted), recorded.
  ASSERT_TRUE(Create(Inspection("cut")).ok());
  Watch("cut", 0, false, [&](const v1::EpisodeEvent& e) {
    if (e.has_step() && e.step().step_index() == 3) service_->Shutdown();
  });
  // A record an earlier process left RUNNING.
  server_.reset();
  service_.reset();
  {
    auto store = EpisodeStore::Open(data_dir_);
    ASSERT_TRUE(store.ok());
    v1::Episode crashed;
    crashed.set_episode_id("crashed");
    crashed.set_state(v1::EPISODE_STATE_RUNNING);
    crashed.set_create_time_unix_s(1);
    ASSERT_TRUE((*store)->Save(crashed).ok());
  }
  StartService();
  const v1::Episode short_again = Get("short");
  EXPECT_EQ(short_again.state(), v1::EPISODE_STATE_COMPLETED);
  EXPECT_TRUE(short_again.result().metrics().success());
  const std::vector<v1::EpisodeEvent> replay = Watch("short");
  ASSERT_EQ(replay.size(), first.size());
  EXPECT_EQ(replay.back().sequence(), first.back().sequence());
  for (const char* id : {"cut", "crashed"}) {
    const v1::Episode e = Get(id);
    EXPECT_EQ(e.state(), v1::EPISODE_STATE_FAILED) << id;
    EXPECT_EQ(e.result().error().reason(), v1::EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED) << id;
    const auto events = Watch(id);
    ASSERT_FALSE(events.empty()) << id;
    EXPECT_TRUE(events.back().has_finished()) << id;
    for (size_t i = 0; i < events.size(); ++i) EXPECT_EQ(events[i].sequence(), i + 1) << id;
  }
  grpc::ClientContext context;
  v1::ListEpisodesRequest request;
  request.set_page_size(2);
  v1::ListEpisodesResponse response;
  ASSERT_TRUE(stub_->ListEpisodes(&context, request, &response).ok());
  EXPECT_EQ(response.episodes_size(), 2);
  EXPECT_EQ(response.episodes(0).episode_id(), "cut") << "newest first";
  EXPECT_FALSE(response.next_page_token().empty());
}

TEST_F(OrchestratorServiceTest, RecordedEpisodeExportsAsASeed004Dataset) {
  StartService(/*max_parallel=*/1);
  v1::CreateEpisodeRequest recorded = PointGoal("rec");
  recorded.mutable_options()->set_record_dataset(true);
  recorded.mutable_options()->set_skip_top_down_map(true);
  ASSERT_TRUE(Create(recorded).ok());
  ASSERT_TRUE(Create(PointGoal("never-ran")).ok());
  EXPECT_EQ(Cancel("never-ran").state(), v1::EPISODE_STATE_CANCELLED);
  const auto events = Watch("rec");
  ASSERT_TRUE(events.back().has_finished());
  const v1::EpisodeResult& result = events.back().finished();
  ASSERT_TRUE(result.metrics().success()) << result.error().message();
  EXPECT_EQ(result.artifacts().recording_path(), "episodes/rec/recording");

  auto export_dataset = [&](const v1::ExportDatasetRequest& request, v1::ExportDatasetResponse* response) {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    return stub_->ExportDataset(&context, request, response);
  };
  struct Case {
    std::function<void(v1::ExportDatasetRequest&)> mutate;
    grpc::StatusCode code;
    std::string field;
  };
  const std::vector<Case> cases = {
      {[](auto& r) { r.set_dataset_id("bad id!"); }, grpc::StatusCode::INVALID_ARGUMENT, "dataset_id"},
      {[](auto& r) { r.clear_episode_ids(); }, grpc::StatusCode::INVALID_ARGUMENT, "episode_ids"},
      {[](auto& r) { r.add_episode_ids("nobody"); }, grpc::StatusCode::NOT_FOUND, "episode_ids[2]"},
      {[](auto& r) { r.set_benchmark_id("nope"); }, grpc::StatusCode::NOT_FOUND, "benchmark_id"},
  };
  v1::ExportDatasetRequest request;
  request.set_dataset_id("ds1");
  request.add_episode_ids("rec");
  request.add_episode_ids("never-ran");
  for (const Case& c : cases) {
    v1::ExportDatasetRequest bad = request;
    c.mutate(bad);
    v1::ExportDatasetResponse response;
    const grpc::Status status = export_dataset(bad, &response);
    EXPECT_EQ(status.error_code(), c.code) << c.field << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(c.field), std::string::npos) << c.field << ": " << status.error_message();
  }

  for (int repeat = 0; repeat < 2; ++repeat) {  // a repeat rewrites the same folder
    v1::ExportDatasetResponse response;
    const grpc::Status status = export_dataset(request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.path(), "datasets/ds1");
    EXPECT_EQ(response.episode_count(), 1u);
    EXPECT_EQ(response.skipped_count(), 1u) << "never-ran was not recorded";
    EXPECT_EQ(response.frame_count(), result.metrics().steps());
  }
  const fs::path ep = data_dir_ / "datasets" / "ds1" / "rec";
  auto instruction = ReadFile(ep / "instruction.txt");
  ASSERT_TRUE(instruction.ok()) << instruction.status();
  EXPECT_EQ(instruction->rfind("go to the point (9.00, 7.50,", 0), 0u) << *instruction;
  auto actions = ReadFile(ep / "actions.txt");
  ASSERT_TRUE(actions.ok()) << actions.status();
  const size_t lines = std::count(actions->begin(), actions->end(), '\n');
  EXPECT_EQ(lines, result.metrics().steps());
  EXPECT_EQ(actions->substr(actions->size() - 5), "Stop\n");
  size_t rgbs = 0, depths = 0;
  for (const auto& entry : fs::directory_iterator(ep / "rgbs")) rgbs += entry.is_regular_file();
  for (const auto& entry : fs::directory_iterator(ep / "depths")) depths += entry.is_regular_file();
  EXPECT_EQ(rgbs, lines);
  EXPECT_EQ(depths, lines);
  v1::Image png;
  png.set_encoding(v1::IMAGE_ENCODING_PNG);
  png.set_data(*ReadFile(ep / "rgbs" / "rgb_0.png"));
  auto rgb = ImageToMat(png);
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  EXPECT_EQ(rgb->type(), CV_8UC3);
  auto npy = ReadFile(ep / "depths" / "depth_0.npy");
  ASSERT_TRUE(npy.ok()) << npy.status();
  ASSERT_EQ(npy->substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t header_len = static_cast<unsigned char>((*npy)[8]) | (static_cast<unsigned char>((*npy)[9]) << 8);
  const std::string header = npy->substr(10, header_len);
  EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos) << header;
  EXPECT_NE(header.find(absl::StrCat("'shape': (", rgb->rows, ", ", rgb->cols, ")")), std::string::npos) << header;
  EXPECT_EQ(npy->size(), 10 + header_len + 4 * static_cast<size_t>(rgb->rows) * rgb->cols);
}

TEST_F(OrchestratorServiceTest, KilledSimulatorFailsTheEpisodeAndTheNextSucceeds) {
  StartService();
  ASSERT_TRUE(Create(Inspection("killed")).ok());
  const int port = stack_->sim().grpc_port();
  const absl::Time start = absl::Now();
  const auto events = Watch("killed", 0, false, [&](const v1::EpisodeEvent& e) {
    if (e.has_step() && e.step().step_index() == 10) stack_->sim().Signal(SIGKILL);
  });
  EXPECT_LT(absl::Now() - start, absl::Seconds(90)) << "a dead simulator must not hold the episode";
  ASSERT_TRUE(events.back().has_finished());
  const v1::EpisodeError& error = events.back().finished().error();
  EXPECT_EQ(Get("killed").state(), v1::EPISODE_STATE_FAILED);
  EXPECT_EQ(error.service(), "sim") << error.message();
  EXPECT_EQ(error.reason(), v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE) << error.message();

  stack_->sim().WaitForExit(absl::Seconds(5));
  StartSim(port);
  ASSERT_TRUE(Create(Inspection("after")).ok());
  const auto after = Watch("after");
  ASSERT_TRUE(after.back().has_finished());
  EXPECT_TRUE(after.back().finished().metrics().success()) << after.back().finished().error().message();
}

}  // namespace
}  // namespace sitenav::orchestrator
