// Episodes against the real sitenav-bim and sitenav-sim binaries on loopback with the sample building:
// the expert quadruped's inspection route from H105 to H205 climbs a staircase and succeeds; a point goal
// with the ObjectNav agent; a bad place code is an invalid episode; a simulator killed mid-way ends the
// episode FAILED with the service named, and the same episode succeeds once it is back; the trigger's
// account into a land-air episode's metrics.
#include "services/orchestrator/episode_runner.h"

#include <csignal>
#include <thread>

#include "absl/time/time.h"
#include "gtest/gtest.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

class EpisodeRunnerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started = stack_->Start(SITENAV_SAMPLE_BUILDING, {});
    ASSERT_TRUE(started.ok()) << started;
  }
  static void TearDownTestSuite() { delete stack_; }

  // A fresh simulator for every test.
  void SetUp() override { StartSim(); }

  static void StartSim() {
    const absl::Status started = stack_->StartSim();
    ASSERT_TRUE(started.ok()) << started;
  }

  static Downstream Services() { return stack_->Services(); }

  static v1::EpisodeSpec Inspection(const std::string& from, const std::string& to) {
    return InspectionSpec(stack_->building_id(), from, to);
  }

  static v1::AgentSpec Expert() {
    v1::AgentSpec agent;
    agent.set_kind(v1::AGENT_KIND_EXPERT);
    return agent;
  }

  static TestStack* stack_;
};

TestStack* EpisodeRunnerTest::stack_ = nullptr;

TEST_F(EpisodeRunnerTest, ExpertInspectionRouteAcrossFloors) {
  std::vector<v1::EpisodeStep> steps;
  EpisodeRunner runner(Services(), "inspect-1", Inspection("H105", "H205"), Expert(), {},
                       [&](v1::EpisodeEvent event) {
                         if (event.has_step()) steps.push_back(event.step());
                       });
  const v1::EpisodeResult result = runner.Run();
  ASSERT_EQ(runner.outcome(), v1::EPISODE_STATE_COMPLETED) << result.error().message();
  const v1::EpisodeMetrics& m = result.metrics();
  EXPECT_TRUE(m.success()) << "ended " << m.distance_to_goal_m() << " m from the goal after " << m.steps() << " steps";
  EXPECT_TRUE(m.stop_called());
  EXPECT_GT(m.spl(), 0.6) << "p = " << m.path_length_m() << ", l = " << m.geodesic_distance_m();
  EXPECT_LE(m.spl(), 1.0);
  EXPECT_GT(m.geodesic_distance_m(), 5.0);
  ASSERT_EQ(steps.size(), m.steps());
  // It went up a floor: the last pose is about one storey (3.6 m in the sample building) above the first.
  EXPECT_GT(steps.back().pose().position().z_m() - steps.front().pose().position().z_m(), 3.0);
  EXPECT_EQ(steps.back().actions(0), v1::ACTION_STOP);
  EXPECT_LT(steps.back().distance_to_goal_m(), 1.0);
  EXPECT_EQ(result.route_plan().target_code(), "H205");
}

TEST_F(EpisodeRunnerTest, PointGoalWithTheObjectNavAgent) {
  v1::EpisodeSpec spec;
  spec.set_task(v1::TASK_KIND_OBJECT_NAV);
  spec.set_building_id(stack_->building_id());
  spec.mutable_start_position()->set_x_m(4.0);
  spec.mutable_start_position()->set_y_m(7.5);
  v1::EpisodeGoal* goal = spec.add_goals();
  goal->mutable_position()->set_x_m(30.0);
  goal->mutable_position()->set_y_m(7.5);
  EpisodeRunner runner(Services(), "point-1", spec, Expert(), {}, nullptr);
  const v1::EpisodeResult result = runner.Run();
  ASSERT_EQ(runner.outcome(), v1::EPISODE_STATE_COMPLETED) << result.error().message();
  EXPECT_TRUE(result.metrics().success());
  EXPECT_NEAR(result.metrics().geodesic_distance_m(), 26.0, 1.5);
  EXPECT_GT(result.metrics().spl(), 0.8);
}

TEST_F(EpisodeRunnerTest, UnknownPlaceIsAnInvalidEpisode) {
  EpisodeRunner runner(Services(), "bad-1", Inspection("H105", "R999"), Expert(), {}, nullptr);
  const v1::EpisodeResult result = runner.Run();
  EXPECT_EQ(runner.outcome(), v1::EPISODE_STATE_FAILED);
  EXPECT_EQ(result.error().reason(), v1::EPISODE_ERROR_REASON_INVALID_EPISODE);
  EXPECT_NE(result.error().message().find("R999"), std::string::npos) << result.error().message();
}

TEST_F(EpisodeRunnerTest, SimulatorKilledMidwayFailsTheEpisodeAndTheNextSucceeds) {
  std::atomic<int> steps{0};
  EpisodeRunner runner(Services(), "killed-1", Inspection("H105", "H205"), Expert(), {},
                       [&](v1::EpisodeEvent event) {
                         if (event.has_step() && ++steps == 20) stack_->sim().Signal(SIGKILL);
                       });
  const absl::Time start = absl::Now();
  const v1::EpisodeResult result = runner.Run();
  EXPECT_LT(absl::Now() - start, absl::Seconds(60)) << "a dead simulator must not hold the episode";
  ASSERT_EQ(runner.outcome(), v1::EPISODE_STATE_FAILED);
  EXPECT_EQ(result.error().service(), "sim");
  EXPECT_EQ(result.error().reason(), v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE) << result.error().message();
  EXPECT_GE(result.metrics().steps(), 19u) << "partial metrics are kept";

  StartSim();
  EpisodeRunner again(Services(), "killed-2", Inspection("H105", "H205"), Expert(), {}, nullptr);
  const v1::EpisodeResult second = again.Run();
  ASSERT_EQ(again.outcome(), v1::EPISODE_STATE_COMPLETED) << second.error().message();
  EXPECT_TRUE(second.metrics().success());
}

TEST_F(EpisodeRunnerTest, CancelStopsAtTheNextStep) {
  std::atomic<bool> cancelled{false};
  int steps = 0;
  EpisodeRunner runner(Services(), "cancel-1", Inspection("H105", "H205"), Expert(), {},
                       [&](v1::EpisodeEvent event) {
                         if (event.has_step() && ++steps == 5) cancelled = true;
                       },
                       &cancelled);
  runner.Run();
  EXPECT_EQ(runner.outcome(), v1::EPISODE_STATE_CANCELLED);
  EXPECT_EQ(steps, 5);
}

TEST(AddTriggerAccountTest, EnergyAndBrakedTimeBesideTheSimulators) {
  v1::TriggerSession session;
  session.mutable_energy()->set_total_energy_j(812.5);
  session.mutable_energy()->set_mode_switches(2);
  v1::ModeUsage* land = session.mutable_energy()->add_modes();
  land->set_mode(v1::LOCOMOTION_MODE_LAND);
  land->set_time_s(9.5);
  for (auto [state, seconds] : {std::pair{v1::TRIGGER_STATE_DRIVING, 7.0}, std::pair{v1::TRIGGER_STATE_BRAKING, 0.5},
                                std::pair{v1::TRIGGER_STATE_AWAITING_VERDICT, 1.5},
                                std::pair{v1::TRIGGER_STATE_REPLANNING, 0.25}}) {
    v1::StateDuration* d = session.add_state_durations();
    d->set_state(state);
    d->set_duration_s(seconds);
    d->set_entries(1);
  }
  v1::EpisodeMetrics metrics;
  metrics.mutable_energy()->set_total_energy_j(700);  // the simulator's, left alone
  AddTriggerAccount(session, &metrics);
  AddTriggerAccount(session, &metrics);  // idempotent
  EXPECT_DOUBLE_EQ(metrics.energy().total_energy_j(), 700);
  EXPECT_DOUBLE_EQ(metrics.trigger_energy().total_energy_j(), 812.5);
  EXPECT_EQ(metrics.trigger_energy().mode_switches(), 2u);
  ASSERT_EQ(metrics.trigger_energy().modes_size(), 1);
  EXPECT_DOUBLE_EQ(metrics.braked_time_s(), 2.25) << "braking, awaiting the verdict and replanning";
  ASSERT_EQ(metrics.trigger_states_size(), 4);
  EXPECT_EQ(metrics.trigger_states(1).state(), v1::TRIGGER_STATE_BRAKING);
}

}  // namespace
}  // namespace sitenav::orchestrator
