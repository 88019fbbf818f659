// ObjectNav episodes with the frontier and value-map agents against the real sitenav-bim, sitenav-sim,
// sitenav-mapping and sitenav-vlm (baseline backend) binaries on the sample building with seed 001's
// clutter (layout seed 1): the episodes end with a success or a sensible seed 001 failure mode and
// filled metrics; a detector that always confuses ends FP, a blind one FN or NE; the map session is
// deleted at the end. A disabled test measures P1 / P2 / P3 (seed 001 table 3) on a handful of episodes:
//   build/tests/orchestrator_object_search_test --gtest_also_run_disabled_tests --gtest_filter='*Ordering*'
// (OBJNAV_CATEGORIES=N: categories it uses, default 4; OBJNAV_TRACE=1 prints every step of every episode).
#include "services/orchestrator/object_search_policy.h"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "services/orchestrator/sample_building_testing.h"
#include "services/orchestrator/episode_runner.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {
namespace {

using sitenav::testing::ServiceProcess;

TEST(SemanticRelevanceTest, TargetInViewScoresAboveAnyClutter) {
  v1::FrameGroundTruth frame;
  const std::vector<std::string> objects = {"oil barrel", "rebar", "fire extinguisher"};
  EXPECT_EQ(SemanticRelevance(frame, "fire extinguisher", objects, 10000), 0.0);
  v1::VisibleInstance* barrel = frame.add_visible();
  barrel->set_category("oil barrel");
  barrel->set_pixel_count(5000);
  v1::VisibleInstance* wall = frame.add_visible();
  wall->set_category("wall");
  wall->set_pixel_count(5000);
  const double clutter = SemanticRelevance(frame, "fire extinguisher", objects, 10000);
  EXPECT_NEAR(clutter, 0.4, 1e-9) << "half the view is site objects (walls do not count)";
  v1::VisibleInstance* target = frame.add_visible();
  target->set_category("Fire Extinguisher");
  target->set_pixel_count(1);
  const double tiny = SemanticRelevance(frame, "fire extinguisher", objects, 10000);
  EXPECT_GT(tiny, 0.5);
  target->set_pixel_count(100);
  EXPECT_NEAR(SemanticRelevance(frame, "fire extinguisher", objects, 10000), 1.0, 1e-9);
  EXPECT_GT(SemanticRelevance(frame, "fire extinguisher", objects, 10000), tiny);
}

TEST(MakeObjectSearchPolicyTest, RejectsWhatItCannotRun) {
  v1::AgentSpec agent;
  agent.set_kind(v1::AGENT_KIND_FRONTIER);
  EXPECT_TRUE(MakeObjectSearchPolicy(agent, v1::TASK_KIND_OBJECT_NAV).ok());
  EXPECT_TRUE(MakePolicy(agent, v1::TASK_KIND_INTERACTIVE_OBJECT_NAV).ok());
  EXPECT_EQ(MakePolicy(agent, v1::TASK_KIND_INSPECTION_ROUTE).status().code(), absl::StatusCode::kInvalidArgument);
  agent.mutable_detector()->mutable_rates()->set_miss_rate(2);
  EXPECT_NE(MakePolicy(agent, v1::TASK_KIND_OBJECT_NAV).status().message().find("miss_rate"), std::string::npos);
  agent.Clear();
  agent.set_kind(v1::AGENT_KIND_VALUE_MAP);
  agent.mutable_exploration()->set_value_source(v1::FRONTIER_VALUE_SOURCE_NONE);
  EXPECT_EQ(MakePolicy(agent, v1::TASK_KIND_OBJECT_NAV).status().code(), absl::StatusCode::kInvalidArgument);
}

// Start of the episodes (the corridor of the sample building's ground floor).
constexpr double kStartX = 4.0, kStartY = 7.5;

class ObjectSearchTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stack_ = new TestStack();
    const absl::Status started =
        stack_->Start(SITENAV_SAMPLE_BUILDING, {.sim = true, .mapping = true, .vlm = true});
    ASSERT_TRUE(started.ok()) << started;
    categories_ = new std::vector<std::string>(CategoriesByDistance());
    ASSERT_FALSE(categories_->empty()) << "no object category reachable from the start";
  }
  static void TearDownTestSuite() {
    delete stack_;
    delete categories_;
  }

  static Downstream Services() { return stack_->Services(); }

  static v1::ClutterConfig Clutter() {
    v1::ClutterConfig clutter;
    clutter.set_enabled(true);
    clutter.set_layout_seed(1);
    return clutter;
  }

  // Ground truth of a probe session: every object instance of the world with `clutter` for `profile`,
  // with its geodesic distance from the start (infinity when unreachable).
  static std::vector<std::pair<v1::ObjectInstance, double>> ProbeInstances(const std::string& profile,
                                                                           const v1::ClutterConfig& clutter) {
    auto sim = v1::SimService::NewStub(ChannelTo(stack_->sim()));
    const std::string id = "probe-" + profile;
    v1::CreateSimSessionRequest create;
    create.set_session_id(id);
    create.mutable_world()->set_building_id(stack_->building_id());
    create.set_robot_profile_name(profile);
    *create.mutable_clutter() = clutter;
    v1::CreateSimSessionResponse created;
    grpc::ClientContext c1;
    c1.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(180));
    EXPECT_TRUE(sim->CreateSimSession(&c1, create, &created).ok());
    v1::ListObjectInstancesRequest list;
    list.set_session_id(id);
    v1::ListObjectInstancesResponse instances;
    grpc::ClientContext c2;
    EXPECT_TRUE(sim->ListObjectInstances(&c2, list, &instances).ok());
    std::vector<std::pair<v1::ObjectInstance, double>> out;
    for (const v1::ObjectInstance& i : instances.instances()) {
      v1::GetGeodesicDistanceRequest geo;
      geo.set_session_id(id);
      geo.mutable_start()->set_x_m(kStartX);
      geo.mutable_start()->set_y_m(kStartY);
      *geo.add_goals() = i.position();
      geo.set_max_snap_distance_m(3.0);  // as the runner snaps goals
      v1::GetGeodesicDistanceResponse d;
      grpc::ClientContext c3;
      const bool reachable = sim->GetGeodesicDistance(&c3, geo, &d).ok() && d.reachable();
      out.push_back({i, reachable ? d.distance_m() : std::numeric_limits<double>::infinity()});
    }
    v1::DeleteSimSessionRequest del;
    del.set_session_id(id);
    v1::DeleteSimSessionResponse deleted;
    grpc::ClientContext c4;
    (void)sim->DeleteSimSession(&c4, del, &deleted);
    return out;
  }

  // The clutter's categories, nearest instance first by geodesic distance from the start, those 8-25 m
  // away (beyond the view of the initial turn).
  static std::vector<std::string> CategoriesByDistance() {
    std::map<std::string, double> nearest;
    for (const auto& [i, d] : ProbeInstances("objectnav_agent", Clutter())) {
      if (i.element().code().size() > 0 || i.openable() || i.soft()) continue;  // building elements, doors
      auto [it, fresh] = nearest.emplace(i.category(), d);
      if (!fresh) it->second = std::min(it->second, d);
    }
    std::vector<std::pair<double, std::string>> sorted;
    for (const auto& [category, d] : nearest) {
      if (d > 8.0 && d < 25.0) sorted.push_back({d, category});
    }
    std::sort(sorted.begin(), sorted.end());
    std::vector<std::string> out;
    for (const auto& [d, category] : sorted) {
      std::printf("category %s: nearest instance %.1f m\n", category.c_str(), d);
      out.push_back(category);
    }
    return out;
  }

  static v1::EpisodeSpec ObjectNav(const std::string& category, uint64_t seed) {
    v1::EpisodeSpec spec;
    spec.set_task(v1::TASK_KIND_OBJECT_NAV);
    spec.set_building_id(stack_->building_id());
    spec.mutable_start_position()->set_x_m(kStartX);
    spec.mutable_start_position()->set_y_m(kStartY);
    spec.set_object_category(category);
    spec.set_seed(seed);
    *spec.mutable_clutter() = Clutter();
    return spec;
  }

  static v1::AgentSpec Agent(v1::AgentKind kind, double miss_rate, double false_positive_rate) {
    v1::AgentSpec agent;
    agent.set_kind(kind);
    agent.mutable_detector()->mutable_rates()->set_miss_rate(miss_rate);
    agent.mutable_detector()->mutable_rates()->set_false_positive_rate(false_positive_rate);
    return agent;
  }

  struct Run {
    v1::EpisodeState state;
    v1::EpisodeResult result;
    std::vector<v1::EpisodeStep> steps;
  };

  static Run RunEpisode(const std::string& id, const v1::EpisodeSpec& spec, const v1::AgentSpec& agent) {
    Run run;
    EpisodeRunner runner(Services(), id, spec, agent, {}, [&](v1::EpisodeEvent event) {
      if (event.has_step()) run.steps.push_back(event.step());
    });
    run.result = runner.Run();
    run.state = runner.outcome();
    if (std::getenv("OBJNAV_TRACE") != nullptr) {
      for (const v1::EpisodeStep& s : run.steps) {
        std::printf("%s %u %s pos %.2f %.2f wp %.2f %.2f frontiers %u detected %d d %.2f\n", id.c_str(), s.step_index(),
                    v1::Action_Name(s.actions(0)).c_str(), s.pose().position().x_m(), s.pose().position().y_m(),
                    s.waypoint().x_m(), s.waypoint().y_m(), s.frontier_count(), s.target_detected(),
                    s.distance_to_goal_m());
      }
      std::printf("%s: %s %s steps %u seen %d error %s\n", id.c_str(), spec.object_category().c_str(),
                  v1::FailureMode_Name(run.result.failure_mode()).c_str(), run.result.metrics().steps(),
                  run.result.metrics().target_seen(), run.result.error().message().c_str());
    }
    return run;
  }

  // What every completed object-search episode must satisfy; `explored` when no detection came before
  // the initial turn and exploration.
  static void ExpectSensible(const Run& run, bool explored = true) {
    ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
    const v1::EpisodeMetrics& m = run.result.metrics();
    EXPECT_EQ(run.steps.size(), m.steps());
    EXPECT_GT(m.steps(), 0u);
    EXPECT_LE(m.steps(), 500u);
    EXPECT_GT(m.geodesic_distance_m(), 8.0);
    EXPECT_GE(m.path_length_m(), 0.0);
    EXPECT_GE(m.spl(), 0.0);
    EXPECT_LE(m.spl(), 1.0);
    if (m.success()) {
      EXPECT_EQ(run.result.failure_mode(), v1::FAILURE_MODE_UNSPECIFIED);
      EXPECT_TRUE(m.target_seen()) << "success without ever seeing the target";
      EXPECT_GT(m.spl(), 0.0);
    } else {
      EXPECT_NE(run.result.failure_mode(), v1::FAILURE_MODE_UNSPECIFIED);
      EXPECT_NE(run.result.failure_mode(), v1::FAILURE_MODE_NO_ROUTE);
      if (run.result.failure_mode() == v1::FAILURE_MODE_NOT_ENCOUNTERED) {
        EXPECT_FALSE(m.target_seen());
      }
      if (run.result.failure_mode() == v1::FAILURE_MODE_FALSE_NEGATIVE) {
        EXPECT_TRUE(m.target_seen());
      }
    }
    if (explored) {
      uint32_t with_frontiers = 0;
      for (const v1::EpisodeStep& s : run.steps) with_frontiers += s.frontier_count() > 0;
      EXPECT_GT(with_frontiers, 0u) << "frontiers were never computed";
      // The initial 360 degree turn: 12 left turns of 30 degrees.
      ASSERT_GE(run.steps.size(), 12u);
      for (size_t i = 0; i < 12; ++i) EXPECT_EQ(run.steps[i].actions(0), v1::ACTION_TURN_LEFT) << "step " << i;
    }
    // The map session is gone.
    auto mapping = v1::MappingService::NewStub(ChannelTo(stack_->mapping()));
    grpc::ClientContext context;
    v1::ListMapSessionsResponse sessions;
    ASSERT_TRUE(mapping->ListMapSessions(&context, {}, &sessions).ok());
    EXPECT_EQ(sessions.sessions_size(), 0);
  }

  static TestStack* stack_;
  static std::vector<std::string>* categories_;
};

TestStack* ObjectSearchTest::stack_ = nullptr;
std::vector<std::string>* ObjectSearchTest::categories_ = nullptr;

// The map writes run in the background (call_queue.h): a mapping service that dies mid-episode still ends
// the episode FAILED with the mapping's status within a step or two, never a hang or a success on a map
// that stopped growing.
TEST_F(ObjectSearchTest, KilledMappingFailsTheEpisode) {
  ServiceProcess mapping;
  ASSERT_TRUE(mapping.Start("sitenav-mapping").ok()) << mapping.Stderr();
  Downstream services = Services();
  services.mapping = v1::MappingService::NewStub(ChannelTo(mapping));
  uint32_t killed_at = 0, last_step = 0;
  EpisodeRunner runner(std::move(services), "killed-mapping", ObjectNav(categories_->front(), 3),
                       Agent(v1::AGENT_KIND_VALUE_MAP, 0.0, 0.0), {}, [&](v1::EpisodeEvent event) {
                         if (!event.has_step()) return;
                         last_step = event.step().step_index();
                         if (last_step == 20) {
                           mapping.Signal(SIGKILL);
                           killed_at = last_step;
                         }
                       });
  const absl::Time start = absl::Now();
  const v1::EpisodeResult result = runner.Run();
  EXPECT_LT(absl::Now() - start, absl::Seconds(60)) << "a dead mapping service must not hold the episode";
  ASSERT_EQ(killed_at, 20u) << "the episode ended before the kill: " << result.error().message();
  EXPECT_EQ(runner.outcome(), v1::EPISODE_STATE_FAILED) << result.error().message();
  EXPECT_EQ(result.error().service(), "mapping") << result.error().message();
  EXPECT_EQ(result.error().reason(), v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE) << result.error().message();
  EXPECT_TRUE(absl::StartsWith(result.error().message(), "mapping ")) << result.error().message();
  // Found out at the next map write or read: within the writes queued behind the running one.
  EXPECT_LE(last_step, killed_at + 4) << result.error().message();
}

TEST_F(ObjectSearchTest, FrontierAgentEndsSensibly) {
  const Run run = RunEpisode("frontier-1", ObjectNav(categories_->front(), 3), Agent(v1::AGENT_KIND_FRONTIER, 0.5, 0.0));
  ExpectSensible(run);
}

TEST_F(ObjectSearchTest, ValueMapAgentWithPerfectDetectorFindsTheTarget) {
  const Run run = RunEpisode("value-1", ObjectNav(categories_->front(), 3), Agent(v1::AGENT_KIND_VALUE_MAP, 0.0, 0.0));
  ExpectSensible(run);
  const v1::EpisodeMetrics& m = run.result.metrics();
  EXPECT_TRUE(m.success()) << categories_->front() << ": " << v1::FailureMode_Name(run.result.failure_mode())
                           << " after " << m.steps() << " steps, " << m.distance_to_goal_m() << " m from the goal";
  bool detected = false;
  for (const v1::EpisodeStep& s : run.steps) detected = detected || s.target_detected();
  EXPECT_TRUE(detected);
  EXPECT_EQ(run.steps.back().actions(0), v1::ACTION_STOP);
  EXPECT_GT(m.vlm_calls(), 0u) << "the baseline proxy is asked once, then the semantic score is used";
}

TEST_F(ObjectSearchTest, AlwaysConfusedDetectorFailsAsFalsePositive) {
  const Run run = RunEpisode("fp-1", ObjectNav(categories_->front(), 4), Agent(v1::AGENT_KIND_VALUE_MAP, 1.0, 1.0));
  // The first frame with site clutter in view gives a decoy: it goes there at once.
  ExpectSensible(run, /*explored=*/false);
  bool detected = false;
  for (const v1::EpisodeStep& s : run.steps) detected = detected || s.target_detected();
  EXPECT_TRUE(detected);
  EXPECT_FALSE(run.result.metrics().success());
  EXPECT_EQ(run.result.failure_mode(), v1::FAILURE_MODE_FALSE_POSITIVE);
  EXPECT_TRUE(run.result.metrics().stop_called()) << "it stops at the decoy";
}

TEST_F(ObjectSearchTest, BlindDetectorFailsAsFalseNegativeOrNotEncountered) {
  v1::EpisodeSpec spec = ObjectNav(categories_->front(), 5);
  spec.set_max_steps(150);
  const Run run = RunEpisode("blind-1", spec, Agent(v1::AGENT_KIND_FRONTIER, 1.0, 0.0));
  ExpectSensible(run);
  EXPECT_FALSE(run.result.metrics().success());
  const v1::FailureMode mode = run.result.failure_mode();
  EXPECT_TRUE(mode == v1::FAILURE_MODE_FALSE_NEGATIVE || mode == v1::FAILURE_MODE_NOT_ENCOUNTERED)
      << v1::FailureMode_Name(mode);
  for (const v1::EpisodeStep& s : run.steps) ASSERT_FALSE(s.target_detected()) << "at step " << s.step_index();
}

// Interactive search (seed 003): targets hidden in closed containers; the value-map agent with VLION's
// integrated map opens what it chooses when in reach.
TEST_F(ObjectSearchTest, InteractiveSearchOpensContainers) {
  v1::EpisodeSpec spec = ObjectNav("", 6);
  spec.set_task(v1::TASK_KIND_INTERACTIVE_OBJECT_NAV);
  spec.mutable_clutter()->set_openable_container_count(8);
  // The nearest hidden object 4 m or more from the start: beyond the container next to it.
  uint32_t containers = 0;
  double best_m = 0.0;
  for (const auto& [i, d] : ProbeInstances("mobile_manipulator", spec.clutter())) {
    containers += i.openable() && i.element().code().empty();
    if (i.container_instance_id() == 0 || !std::isfinite(d) || d < 4.0) continue;
    if (best_m == 0.0 || d < best_m) {
      best_m = d;
      spec.set_object_category(i.category());
    }
  }
  ASSERT_FALSE(spec.object_category().empty()) << "no container 4 m or more from the start holds anything";
  spec.set_max_steps(200);  // the mobile manipulator's 0.075 m steps need ~450 to get there: not awaited
  const Run run = RunEpisode("ion-1", spec, Agent(v1::AGENT_KIND_VALUE_MAP, 0.0, 0.0));
  ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
  const v1::EpisodeMetrics& m = run.result.metrics();
  EXPECT_EQ(run.steps.front().actions(0), v1::ACTION_TURN_LEFT);
  uint32_t opens = 0;
  for (const v1::EpisodeStep& s : run.steps) opens += s.actions(0) == v1::ACTION_OPEN;
  EXPECT_LE(m.object_interactions(), opens) << "an interaction needs an OPEN";
  EXPECT_GT(m.object_interactions(), 0u) << "a closed container next to the start is in reach at once";
  if (m.success()) {
    EXPECT_EQ(run.result.failure_mode(), v1::FAILURE_MODE_UNSPECIFIED);
  } else {
    EXPECT_NE(run.result.failure_mode(), v1::FAILURE_MODE_UNSPECIFIED);
  }
  std::printf("interactive: %s (hidden %.1f m away), %u containers, %u OPEN, %u interactions, %s, %u steps\n",
              spec.object_category().c_str(), best_m, containers, opens, m.object_interactions(),
              m.success() ? "success" : v1::FailureMode_Name(run.result.failure_mode()).c_str(), m.steps());
}

// Seed 001 table 3 on the sample building: P1 (frontier, baseline detector), P2 (value map, baseline
// detector), P3 (value map, strong detector) over the nearest categories and two seeds. Reports, asserts
// nothing about the ordering (it is measured, not tuned).
TEST_F(ObjectSearchTest, DISABLED_OrderingOfSeed001Paradigms) {
  struct Paradigm {
    const char* name;
    v1::AgentKind kind;
    double miss, fp;
  };
  // Per-frame rates: a weak detector misses most glimpses and now and then confuses; a strong one rarely.
  const Paradigm paradigms[] = {{"P1 frontier", v1::AGENT_KIND_FRONTIER, 0.6, 0.004},
                                {"P2 value map, weak", v1::AGENT_KIND_VALUE_MAP, 0.6, 0.004},
                                {"P3 value map, strong", v1::AGENT_KIND_VALUE_MAP, 0.1, 0.0005}};
  const size_t n = std::min<size_t>(categories_->size(), std::getenv("OBJNAV_CATEGORIES") ? std::atoi(std::getenv("OBJNAV_CATEGORIES")) : 4);
  for (const Paradigm& p : paradigms) {
    double sr = 0, spl = 0, fn = 0, fpr = 0, ne = 0, steps = 0;
    int runs = 0;
    for (size_t c = 0; c < n; ++c) {
      for (uint64_t seed : {21, 22}) {
        const Run run = RunEpisode(absl::StrCat("order-", runs, "-", std::string(1, p.name[1])), ObjectNav((*categories_)[c], seed),
                                   Agent(p.kind, p.miss, p.fp));
        ASSERT_EQ(run.state, v1::EPISODE_STATE_COMPLETED) << run.result.error().message();
        const v1::EpisodeMetrics& m = run.result.metrics();
        ++runs;
        sr += m.success();
        spl += m.spl();
        steps += m.steps();
        fn += run.result.failure_mode() == v1::FAILURE_MODE_FALSE_NEGATIVE;
        fpr += run.result.failure_mode() == v1::FAILURE_MODE_FALSE_POSITIVE;
        ne += run.result.failure_mode() == v1::FAILURE_MODE_NOT_ENCOUNTERED;
        std::printf("  %-22s %-20s seed %llu: %s %s steps %u spl %.2f\n", p.name, (*categories_)[c].c_str(),
                    static_cast<unsigned long long>(seed), m.success() ? "success" : "fail   ",
                    v1::FailureMode_Name(run.result.failure_mode()).c_str(), m.steps(), m.spl());
      }
    }
    std::printf("%-22s runs %d SR %.2f SPL %.2f FN %.2f FP %.2f NE %.2f steps %.0f\n", p.name, runs, sr / runs,
                spl / runs, fn / runs, fpr / runs, ne / runs, steps / runs);
  }
}

}  // namespace
}  // namespace sitenav::orchestrator
