// A land-air point-goal episode with a soft curtain across the ground-floor corridor of the sample
// building, run by the expert land-air agent against the real sitenav-bim, sitenav-sim, sitenav-planner,
// sitenav-trigger (with sitenav-vlm's baseline backend behind it) and sitenav-mapping binaries: the
// planned trajectory rises over the mapped curtain, the trigger decides (the baseline judges "rigid, fly"),
// the robot flies over and lands, reaches the goal and the energy is accounted; with a model that judges
// the curtain soft, mapping clears it and the robot drives through on land; generated land-air episodes
// (episode_generator.h) run to success with their precomputed geodesic distance.
#include "services/orchestrator/episode_runner.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "Eigen/Geometry"
#include "absl/time/time.h"
#include "common/bim_client.h"
#include "common/file.h"
#include "common/geometry_proto.h"
#include "grpcpp/create_channel.h"
#include "gtest/gtest.h"
#include "services/orchestrator/episode_generator.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

using sitenav::testing::ServiceProcess;

std::shared_ptr<grpc::Channel> Channel(const ServiceProcess& process) {
  return grpc::CreateChannel(process.grpc_address(), grpc::InsecureChannelCredentials());
}

v1::Point3 P(double x, double y) {
  v1::Point3 p;
  p.set_x_m(x);
  p.set_y_m(y);
  return p;
}

// The stack of the episode; `vlm_args` configure the VLM proxy (none: its baseline backend).
class LandAirStack {
 public:
  explicit LandAirStack(const std::vector<std::string>& vlm_args = {}) {
    EXPECT_TRUE(bim_.Start("sitenav-bim").ok()) << bim_.Stderr();
    EXPECT_TRUE(vlm_.Start("sitenav-vlm", vlm_args).ok()) << vlm_.Stderr();
    EXPECT_TRUE(sim_.Start("sitenav-sim", {"--bim_addr=" + bim_.grpc_address()}).ok()) << sim_.Stderr();
    EXPECT_TRUE(trigger_.Start("sitenav-trigger", {"--vlm_addr=" + vlm_.grpc_address()}).ok()) << trigger_.Stderr();
    EXPECT_TRUE(planner_.Start("sitenav-planner", {"--bim_addr=" + bim_.grpc_address()}).ok()) << planner_.Stderr();
    EXPECT_TRUE(mapping_.Start("sitenav-mapping").ok()) << mapping_.Stderr();
    auto bim_stub = v1::BimService::NewStub(Channel(bim_));
    auto bytes = ReadFile(SITENAV_SAMPLE_BUILDING);
    EXPECT_TRUE(bytes.ok()) << bytes.status();
    v1::IngestOptions ingest;
    ingest.set_skip_floor_plans(true);
    auto building = UploadIfc(*bim_stub, bytes.ok() ? *bytes : "", "sample_building.ifc", ingest, 1 << 20, absl::Seconds(60));
    EXPECT_TRUE(building.ok()) << building.status();
    if (building.ok()) building_id_ = building->building().building_id();
  }

  Downstream Services() const {
    Downstream services;
    services.bim = v1::BimService::NewStub(Channel(bim_));
    services.sim = v1::SimService::NewStub(Channel(sim_));
    services.vlm = v1::VlmService::NewStub(Channel(vlm_));
    services.trigger = v1::TriggerService::NewStub(Channel(trigger_));
    services.planner = v1::PlannerService::NewStub(Channel(planner_));
    services.mapping = v1::MappingService::NewStub(Channel(mapping_));
    services.call_timeout = absl::Seconds(20);
    return services;
  }

  // The ground-floor corridor runs along y = 7.5; the curtain hangs across it halfway to the goal.
  v1::EpisodeSpec CurtainEpisode() const {
    v1::EpisodeSpec spec;
    spec.set_episode_id("landair-curtain");
    spec.set_task(v1::TASK_KIND_LAND_AIR_POINT_GOAL);
    spec.set_building_id(building_id_);
    spec.set_robot_profile("land_air");
    *spec.mutable_start_position() = P(4.0, 7.5);
    spec.mutable_start_rotation()->set_w(1.0);
    *spec.add_goals()->mutable_position() = P(14.0, 7.5);
    spec.set_seed(3);
    v1::ObjectPlacement* curtain = spec.add_placements();
    curtain->set_category("curtain");
    curtain->set_soft(true);
    *curtain->mutable_pose()->mutable_position() = P(9.0, 7.5);
    ToProto(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
            curtain->mutable_pose()->mutable_orientation());
    return spec;
  }

  const std::string& building_id() const { return building_id_; }

  // Runs `spec` (the curtain episode by default) with the expert land-air agent; `steps` gets the step
  // events.
  v1::EpisodeResult Run(std::vector<v1::EpisodeStep>* steps, v1::EpisodeState* state,
                        std::optional<v1::EpisodeSpec> spec = std::nullopt) const {
    v1::AgentSpec agent;
    agent.set_kind(v1::AGENT_KIND_EXPERT);
    EpisodeRunner runner(Services(), "landair-curtain", spec ? *spec : CurtainEpisode(), agent, {}, [&](v1::EpisodeEvent event) {
      if (event.has_step()) steps->push_back(event.step());
    });
    v1::EpisodeResult result = runner.Run();
    *state = runner.outcome();
    return result;
  }

 private:
  ServiceProcess bim_, sim_, vlm_, trigger_, planner_, mapping_;
  std::string building_id_;
};

double AirEnergy(const v1::EnergyAccount& account) {
  for (const v1::ModeUsage& u : account.modes()) {
    if (u.mode() == v1::LOCOMOTION_MODE_AIR) return u.energy_j();
  }
  return 0.0;
}

// The episode ran to its end, the robot stopped at the goal, and energy was spent.
void ExpectReachedTheGoal(v1::EpisodeState state, const v1::EpisodeResult& result) {
  ASSERT_EQ(state, v1::EPISODE_STATE_COMPLETED) << result.error().message();
  const v1::EpisodeMetrics& m = result.metrics();
  EXPECT_TRUE(m.success()) << "ended " << m.distance_to_goal_m() << " m from the goal after " << m.steps() << " steps";
  EXPECT_GT(m.energy().total_energy_j(), 0.0);
}

TEST(LandAirPolicyTest, RigidVerdictFliesOverTheCurtain) {
  LandAirStack stack;  // the baseline backend answers "rigid, fly"
  std::vector<v1::EpisodeStep> steps;
  v1::EpisodeState state;
  const v1::EpisodeResult result = stack.Run(&steps, &state);
  ASSERT_NO_FATAL_FAILURE(ExpectReachedTheGoal(state, result));
  const v1::EpisodeMetrics& m = result.metrics();

  // The trigger decided on the curtain, with the VLM asked.
  const v1::EpisodeStep* decision = nullptr;
  bool flew = false;
  for (const v1::EpisodeStep& step : steps) {
    if (step.has_trigger() && step.trigger().event() && decision == nullptr) decision = &step;
    flew |= step.mode() == v1::LOCOMOTION_MODE_AIR;
  }
  ASSERT_NE(decision, nullptr) << "no OITT event in " << steps.size() << " steps";
  EXPECT_TRUE(decision->trigger().source() == v1::MODE_DECISION_SOURCE_VLM_CONSENSUS ||
              decision->trigger().source() == v1::MODE_DECISION_SOURCE_VLM_FAILURE)
      << v1::ModeDecisionSource_Name(decision->trigger().source());
  EXPECT_EQ(decision->trigger().decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_GT(decision->trigger().braked_time_s(), 0.0);
  EXPECT_LT(decision->pose().position().x_m(), 9.0) << "decided before the curtain";
  EXPECT_GE(m.vlm_calls(), 1u);
  EXPECT_TRUE(flew);
  EXPECT_EQ(m.energy().mode_switches(), 2u) << "took off and landed once";
  EXPECT_GT(AirEnergy(m.energy()), 0.0);
}

TEST(LandAirPolicyTest, TraversableVerdictClearsTheMapAndDrivesThrough) {
  auto fake = sitenav::testing::FakeOpenAiServer::Start();
  ASSERT_TRUE(fake.ok()) << fake.status();
  // Every frame of O_seq: soft, above C_th = 0.85.
  (*fake)->SetHandler([](const sitenav::testing::RecordedRequest&) {
    return sitenav::testing::FakeReply::Completion(
        R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.94, "note": "fabric"},
        {"frame": 1, "obstacle": "soft", "confidence": 0.91}, {"frame": 2, "obstacle": "soft", "confidence": 0.97}]})");
  });
  LandAirStack stack({"--vlm_base_url=" + (*fake)->base_url(), "--vlm_model=fake-vl"});
  std::vector<v1::EpisodeStep> steps;
  v1::EpisodeState state;
  const v1::EpisodeResult result = stack.Run(&steps, &state);
  ASSERT_NO_FATAL_FAILURE(ExpectReachedTheGoal(state, result));
  const v1::EpisodeMetrics& m = result.metrics();
  int events = 0;
  for (const v1::EpisodeStep& step : steps) {
    EXPECT_EQ(step.mode(), v1::LOCOMOTION_MODE_LAND) << "step " << step.step_index();
    if (!step.has_trigger() || !step.trigger().event()) continue;
    ++events;
    EXPECT_EQ(step.trigger().source(), v1::MODE_DECISION_SOURCE_VLM_CONSENSUS)
        << v1::FallbackReason_Name(step.vlm_call().fallback_reason()) << ": " << step.vlm_call().detail();
    EXPECT_EQ(step.trigger().decided_mode(), v1::LOCOMOTION_MODE_LAND);
    EXPECT_TRUE(step.trigger().assessment().traversable());
  }
  // Once mapping cleared the curtain, the replanned trajectories stay on the ground.
  EXPECT_EQ(events, 1);
  EXPECT_EQ(m.vlm_calls(), 1u);
  EXPECT_EQ((*fake)->request_count(), 1u) << "the proxy asked the model";
  EXPECT_EQ(m.energy().mode_switches(), 0u);
  EXPECT_EQ(AirEnergy(m.energy()), 0.0);
}

TEST(LandAirPolicyTest, GeneratedEpisodesBehindACurtainSucceed) {
  LandAirStack stack;
  v1::EpisodeSetGeneratorConfig config;
  config.set_building_id(stack.building_id());
  config.set_seed(21);
  config.set_min_geodesic_distance_m(5.0);
  config.set_max_geodesic_distance_m(15.0);
  v1::TaskQuota* quota = config.add_quotas();
  quota->set_task(v1::TASK_KIND_LAND_AIR_POINT_GOAL);
  quota->set_count(2);
  const Downstream services = stack.Services();
  auto generated = GenerateEpisodeSet({.sim = services.sim, .bim = services.bim}, "landair-gen", config);
  ASSERT_TRUE(generated.ok()) << generated.status();
  int decided = 0;
  for (const v1::EpisodeSpec& spec : generated->set.episodes()) {
    SCOPED_TRACE(spec.episode_id());
    std::vector<v1::EpisodeStep> steps;
    v1::EpisodeState state;
    const v1::EpisodeResult result = stack.Run(&steps, &state, spec);
    ASSERT_NO_FATAL_FAILURE(ExpectReachedTheGoal(state, result));
    EXPECT_DOUBLE_EQ(result.metrics().geodesic_distance_m(), spec.info().geodesic_distance_m());
    decided += std::any_of(steps.begin(), steps.end(), [](const v1::EpisodeStep& s) { return s.trigger().event(); });
  }
  // A 1.4 m curtain blocks the straight path; where the free width is larger the planner may go round it
  // on land, so not every generated episode needs a decision, but the curtains do make some.
  EXPECT_GE(decided, 1);
}

}  // namespace
}  // namespace sitenav::orchestrator
