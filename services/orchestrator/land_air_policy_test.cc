// A land-air point-goal episode with a soft curtain across the ground-floor corridor of the sample
// building, against the real sitenav-bim, sitenav-sim, sitenav-planner, sitenav-trigger (with
// sitenav-vlm's baseline backend behind it) and sitenav-mapping binaries. The VLM agent (seed 002's
// loop): the planned trajectory rises over the mapped curtain, the trigger decides (the baseline judges
// "rigid, fly"), the robot flies over and lands, reaches the goal, the energy is accounted and its VLM
// calls are those the proxy recorded; with a model that judges the curtain soft, mapping clears it and
// the robot drives through on land. The privileged expert knows the curtain is soft from the simulator,
// keeps it out of its planning grid and drives through it on land (a rigid one gets a fly verdict), never
// calling the VLM; generated land-air episodes (episode_generator.h) run to success with it on land, with
// their precomputed geodesic distance.
#include "services/orchestrator/episode_runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "Eigen/Geometry"
#include "absl/time/time.h"
#include "common/geometry_proto.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "services/orchestrator/episode_generator.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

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
    const absl::Status started = stack_.Start(
        SITENAV_SAMPLE_BUILDING,
        {.sim = true, .mapping = true, .vlm = true, .vlm_args = vlm_args, .trigger = true, .planner = true});
    EXPECT_TRUE(started.ok()) << started;
  }

  Downstream Services() const { return stack_.Services(); }

  // The ground-floor corridor runs along y = 7.5; the curtain hangs across it halfway to the goal.
  v1::EpisodeSpec CurtainEpisode() const {
    v1::EpisodeSpec spec;
    spec.set_episode_id("landair-curtain");
    spec.set_task(v1::TASK_KIND_LAND_AIR_POINT_GOAL);
    spec.set_building_id(stack_.building_id());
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

  const std::string& building_id() const { return stack_.building_id(); }

  // The calls the VLM proxy recorded (every task, every episode).
  int VlmCallsRecorded() const {
    auto stub = v1::VlmService::NewStub(ChannelTo(stack_.vlm()));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::ListVlmCallsRequest request;
    request.set_page_size(1000);
    v1::ListVlmCallsResponse response;
    EXPECT_TRUE(stub->ListVlmCalls(&context, request, &response).ok());
    return response.calls_size();
  }

  // Runs `spec` (the curtain episode by default) with the land-air agent `kind`; `steps` gets the step
  // events.
  v1::EpisodeResult Run(v1::AgentKind kind, std::vector<v1::EpisodeStep>* steps, v1::EpisodeState* state,
                        std::optional<v1::EpisodeSpec> spec = std::nullopt) const {
    v1::AgentSpec agent;
    agent.set_kind(kind);
    EpisodeRunner runner(Services(), "landair-curtain", spec ? *spec : CurtainEpisode(), agent, {}, [&](v1::EpisodeEvent event) {
      if (event.has_step()) steps->push_back(event.step());
    });
    v1::EpisodeResult result = runner.Run();
    *state = runner.outcome();
    return result;
  }

 private:
  TestStack stack_;
};

double AirEnergy(const v1::EnergyAccount& account) {
  for (const v1::ModeUsage& u : account.modes()) {
    if (u.mode() == v1::LOCOMOTION_MODE_AIR) return u.energy_j();
  }
  return 0.0;
}

double ModeDistance(const v1::EnergyAccount& account, v1::LocomotionMode mode) {
  for (const v1::ModeUsage& u : account.modes()) {
    if (u.mode() == mode) return u.distance_m();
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
  const v1::EpisodeResult result = stack.Run(v1::AGENT_KIND_VLM, &steps, &state);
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
  EXPECT_EQ(static_cast<int>(m.vlm_calls()), stack.VlmCallsRecorded()) << "the calls reported are the proxy's";
  EXPECT_TRUE(flew);
  EXPECT_EQ(m.energy().mode_switches(), 2u) << "took off and landed once";
  EXPECT_GT(AirEnergy(m.energy()), 0.0);
  // The simulator's distance per mode (the land-air table's land_m / air_m): both parts, adding up to the path.
  const double land_m = ModeDistance(m.energy(), v1::LOCOMOTION_MODE_LAND);
  const double air_m = ModeDistance(m.energy(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_GT(land_m, 0.0);
  EXPECT_GT(air_m, 0.0);
  // The metrics' path length is measured between step poses; the simulator's also counts what a step slides.
  EXPECT_NEAR(land_m + air_m, m.path_length_m(), 0.05 * m.path_length_m() + 0.1);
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
  const v1::EpisodeResult result = stack.Run(v1::AGENT_KIND_VLM, &steps, &state);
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

TEST(LandAirPolicyTest, ExpertKnowsWhatIsSoftAndDrivesThroughItWithoutTheVlm) {
  LandAirStack stack;  // a VLM that would answer "rigid, fly", were it asked
  std::vector<v1::EpisodeStep> steps;
  v1::EpisodeState state;
  const v1::EpisodeResult result = stack.Run(v1::AGENT_KIND_EXPERT, &steps, &state);
  ASSERT_NO_FATAL_FAILURE(ExpectReachedTheGoal(state, result));
  const v1::EpisodeMetrics& m = result.metrics();
  int events = 0;
  bool passed = false;
  for (const v1::EpisodeStep& step : steps) {
    EXPECT_EQ(step.mode(), v1::LOCOMOTION_MODE_LAND) << "step " << step.step_index();
    EXPECT_FALSE(step.has_vlm_call()) << "step " << step.step_index();
    passed |= step.pose().position().x_m() > 9.5;
    if (!step.has_trigger() || !step.trigger().event()) continue;
    ++events;
    EXPECT_EQ(step.trigger().decided_mode(), v1::LOCOMOTION_MODE_LAND) << "step " << step.step_index();
  }
  EXPECT_EQ(events, 0) << "the soft curtain is kept out of the expert's planning grid: no trajectory rises over it";
  EXPECT_TRUE(passed) << "through the curtain at x = 9";
  EXPECT_EQ(m.vlm_calls(), 0u);
  EXPECT_EQ(stack.VlmCallsRecorded(), 0);
  EXPECT_EQ(m.energy().mode_switches(), 0u);
  EXPECT_EQ(AirEnergy(m.energy()), 0.0);

  // The same curtain, rigid this time: not cleared from the map; a fly verdict, still without the VLM.
  // The robot keeps to its ground path until the take-off point, and the navmesh (which a rigid curtain
  // is carved from) leads round this one on land, so it may not need to fly.
  v1::EpisodeSpec rigid = stack.CurtainEpisode();
  rigid.mutable_placements(0)->set_soft(false);
  steps.clear();
  const v1::EpisodeResult around = stack.Run(v1::AGENT_KIND_EXPERT, &steps, &state, rigid);
  ASSERT_NO_FATAL_FAILURE(ExpectReachedTheGoal(state, around));
  bool flew = false, went_round = false;
  const v1::EpisodeStep* decision = nullptr;
  for (const v1::EpisodeStep& step : steps) {
    flew |= step.mode() == v1::LOCOMOTION_MODE_AIR;
    went_round |= std::abs(step.pose().position().y_m() - 7.5) > 0.5;
    if (step.trigger().event() && decision == nullptr) decision = &step;
  }
  ASSERT_NE(decision, nullptr) << "no decision in " << steps.size() << " steps";
  for (const v1::EpisodeStep& step : steps) {
    if (!step.has_trigger()) continue;
    EXPECT_EQ(step.trigger().source(), v1::MODE_DECISION_SOURCE_GROUND_TRUTH)
        << "step " << step.step_index() << ": " << v1::ModeDecisionSource_Name(step.trigger().source());
  }
  EXPECT_EQ(decision->trigger().decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_FALSE(decision->trigger().assessment().traversable());
  EXPECT_NE(decision->trigger().assessment().reason().find("no soft object"), std::string::npos)
      << decision->trigger().assessment().reason();
  EXPECT_TRUE(flew || went_round) << "it drove through a rigid curtain";
  EXPECT_EQ(around.metrics().vlm_calls(), 0u);
  EXPECT_EQ(stack.VlmCallsRecorded(), 0);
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
  for (const v1::EpisodeSpec& spec : generated->set.episodes()) {
    SCOPED_TRACE(spec.episode_id());
    std::vector<v1::EpisodeStep> steps;
    v1::EpisodeState state;
    const v1::EpisodeResult result = stack.Run(v1::AGENT_KIND_EXPERT, &steps, &state, spec);
    ASSERT_NO_FATAL_FAILURE(ExpectReachedTheGoal(state, result));
    EXPECT_EQ(result.metrics().vlm_calls(), 0u);
    EXPECT_DOUBLE_EQ(result.metrics().geodesic_distance_m(), spec.info().geodesic_distance_m());
    // The curtain across the ground path is soft: the privileged expert pushes through it on land (it may
    // still fly over something rigid elsewhere), so no step in the air is over the 1.4 m curtain.
    ASSERT_EQ(spec.placements_size(), 1);
    const v1::Point3& curtain = spec.placements(0).pose().position();
    for (const v1::EpisodeStep& s : steps) {
      if (s.mode() != v1::LOCOMOTION_MODE_AIR) continue;
      const v1::Point3& p = s.pose().position();
      EXPECT_GT(std::hypot(p.x_m() - curtain.x_m(), p.y_m() - curtain.y_m()), 0.8)
          << "step " << s.step_index() << " flies over the soft curtain at (" << curtain.x_m() << ", " << curtain.y_m() << ")";
    }
  }
}

}  // namespace
}  // namespace sitenav::orchestrator
