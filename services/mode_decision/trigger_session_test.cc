// Trigger sessions with a fake clock and a scripted judge: the decision per policy and verdict, the
// brake-and-wait timeline, failures and time-outs, O_seq, accounting, and the registry.
#include "services/mode_decision/trigger_session.h"

#include <deque>
#include <functional>
#include <limits>
#include <utility>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/mode_decision/trigger_testing.h"

namespace sitenav::trigger {
namespace {

using ::sitenav::trigger::testing::FrameBytes;
using ::sitenav::trigger::testing::TrajectoryAlongX;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

class FakeClock final : public Clock {
 public:
  absl::Time Now() override { return now_; }
  void Advance(absl::Duration d) { now_ += d; }

 private:
  absl::Time now_ = absl::FromUnixSeconds(1'700'000'000);
};

// Answers from a handler, taking `latency` on the fake clock; records what it was asked.
class ScriptedJudge final : public TraversabilityJudge {
 public:
  using Handler = std::function<absl::StatusOr<v1::AssessTraversabilityResponse>(const v1::AssessTraversabilityRequest&)>;
  ScriptedJudge(FakeClock* clock, absl::Duration latency) : clock_(clock), latency_(latency) {}

  void SetHandler(Handler handler) { handler_ = std::move(handler); }
  // Runs inside the next call, before it answers.
  void DuringNextCall(std::function<void()> hook) { hook_ = std::move(hook); }

  absl::StatusOr<v1::AssessTraversabilityResponse> Assess(const v1::AssessTraversabilityRequest& request,
                                                          absl::Duration timeout) override {
    requests.push_back(request);
    timeouts.push_back(timeout);
    if (hook_) std::exchange(hook_, nullptr)();
    clock_->Advance(std::min(latency_, timeout));
    if (latency_ > timeout) return absl::DeadlineExceededError("Deadline Exceeded");
    return handler_(request);
  }

  std::vector<v1::AssessTraversabilityRequest> requests;
  std::vector<absl::Duration> timeouts;

 private:
  FakeClock* clock_;
  absl::Duration latency_;
  Handler handler_;
  std::function<void()> hook_;
};

v1::AssessTraversabilityResponse Answer(std::vector<std::pair<v1::TraversabilityClass, double>> votes) {
  v1::AssessTraversabilityResponse r;
  for (size_t i = 0; i < votes.size(); ++i) {
    v1::TraversabilityVote* v = r.mutable_assessment()->add_votes();
    v->set_frame_index(static_cast<uint32_t>(i));
    v->set_obstacle_class(votes[i].first);
    v->set_confidence(votes[i].second);
  }
  r.mutable_call()->set_call_id("call-1");
  r.mutable_call()->set_outcome(v1::VLM_OUTCOME_OK);
  return r;
}

constexpr auto kSoft = v1::TRAVERSABILITY_CLASS_SOFT;
constexpr auto kRigid = v1::TRAVERSABILITY_CLASS_RIGID;
constexpr auto kUnknown = v1::TRAVERSABILITY_CLASS_UNKNOWN;

v1::AssessTraversabilityResponse Curtain() { return Answer({{kSoft, 0.93}, {kSoft, 0.9}, {kSoft, 0.96}}); }
v1::AssessTraversabilityResponse Crate() { return Answer({{kRigid, 0.9}, {kRigid, 0.95}, {kRigid, 0.97}}); }
v1::AssessTraversabilityResponse Nothing() { return Answer({{kUnknown, 0.7}, {kUnknown, 0.8}, {kUnknown, 0.75}}); }

// A candidate that climbs over an obstacle (peak 1.1 m) and one that stays on the ground.
v1::Trajectory Climb() { return TrajectoryAlongX({{0, 0}, {0.6, 1.1, 1.1, 0.6}, {0, 0}}, 0.5); }
v1::Trajectory Flat() { return TrajectoryAlongX({{0, 0, 0, 0, 0}}, 0.5); }

class TriggerSessionTest : public ::testing::Test {
 protected:
  void Open(v1::TriggerPolicy policy, absl::Duration latency = absl::Seconds(3)) {
    judge_ = std::make_unique<ScriptedJudge>(&clock_, latency);
    judge_->SetHandler([](const v1::AssessTraversabilityRequest&) { return Curtain(); });
    v1::TriggerConfig config;
    config.set_policy(policy);
    config.mutable_oitt()->set_braking_time_s(0.4);
    config.mutable_oitt()->set_d_clear_m(2.5);
    config.mutable_oitt()->set_vlm_deadline_s(6.0);
    auto session = TriggerSession::Create("episode-7", config, judge_.get(), &clock_);
    ASSERT_TRUE(session.ok()) << session.status();
    session_ = std::move(*session);
  }

  v1::EvaluateTrajectoryRequest Evaluate(const v1::Trajectory& candidate, double time_s, uint32_t step = 0,
                                         int frames = 3) {
    v1::EvaluateTrajectoryRequest r;
    r.set_session_id("episode-7");
    *r.mutable_candidate() = candidate;
    for (int i = 0; i < frames; ++i) *r.add_recent_frames() = FrameBytes("frame-" + std::to_string(step) + "-" + std::to_string(i));
    r.mutable_camera_position()->set_x_m(4.0);
    r.mutable_camera_position()->set_y_m(1.5);
    r.mutable_camera_position()->set_z_m(0.3);
    r.set_episode_time_s(time_s);
    r.set_step_index(step);
    return r;
  }

  v1::ReportProgressResponse Report(uint32_t step, double time_s, v1::LocomotionMode mode, double distance_m,
                                    bool resumed = false) {
    v1::ReportProgressRequest r;
    r.set_step_index(step);
    r.set_episode_time_s(time_s);
    r.set_mode(mode);
    r.set_distance_m(distance_m);
    r.set_resumed_driving(resumed);
    auto out = session_->ReportProgress(r);
    EXPECT_TRUE(out.ok()) << out.status();
    return out.ok() ? *out : v1::ReportProgressResponse();
  }

  static double Duration(const v1::TriggerSession& s, v1::TriggerState state) {
    for (const v1::StateDuration& d : s.state_durations()) {
      if (d.state() == state) return d.duration_s();
    }
    return -1;
  }

  FakeClock clock_;
  std::unique_ptr<ScriptedJudge> judge_;
  std::unique_ptr<TriggerSession> session_;
};

TEST_F(TriggerSessionTest, FlatCandidateNeedsNoVlm) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  auto d = session_->EvaluateTrajectory(Evaluate(Flat(), 1.0));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_FALSE(d->event());
  EXPECT_EQ(d->source(), v1::MODE_DECISION_SOURCE_NO_EVENT);
  EXPECT_EQ(d->cause(), v1::VLM_QUERY_CAUSE_NOT_NEEDED);
  EXPECT_EQ(d->decided_mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_FALSE(d->has_vlm_call());
  EXPECT_TRUE(judge_->requests.empty());
}

TEST_F(TriggerSessionTest, TraversableVerdictKeepsLandAndReturnsTheMapUpdate) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  auto d = session_->EvaluateTrajectory(Evaluate(Climb(), 4.0, 12));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_TRUE(d->event());
  EXPECT_EQ(d->first_event_sample(), 2u);  // the first sample of the climbing segment above 0.3 m
  EXPECT_EQ(d->cause(), v1::VLM_QUERY_CAUSE_TRAJECTORY_EVENT);
  EXPECT_EQ(d->source(), v1::MODE_DECISION_SOURCE_VLM_CONSENSUS);
  EXPECT_EQ(d->decided_mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_TRUE(d->replan_required());
  EXPECT_TRUE(d->assessment().traversable());
  EXPECT_EQ(d->state(), v1::TRIGGER_STATE_REPLANNING);
  EXPECT_DOUBLE_EQ(d->braked_time_s(), 0.4 + 3.0);
  // Eq. (4): free within d_clear of the camera that took the frames.
  EXPECT_EQ(d->map_update().camera_position().x_m(), 4.0);
  EXPECT_EQ(d->map_update().camera_position().y_m(), 1.5);
  EXPECT_DOUBLE_EQ(d->map_update().d_clear_m(), 2.5);
  EXPECT_FALSE(d->map_update().allow_later_hits());
  // What the VLM was asked: O_seq, C_th, the episode, within the deadline.
  ASSERT_EQ(judge_->requests.size(), 1u);
  const v1::AssessTraversabilityRequest& asked = judge_->requests[0];
  EXPECT_EQ(asked.frames_size(), 3);
  EXPECT_DOUBLE_EQ(asked.confidence_threshold(), 0.85);
  EXPECT_EQ(asked.options().episode_id(), "episode-7");
  EXPECT_EQ(asked.options().step_index(), 12u);
  EXPECT_EQ(judge_->timeouts[0], absl::Seconds(6));

  // A second traversable verdict gets another update id.
  Report(1, 8.0, v1::LOCOMOTION_MODE_LAND, 0.0, /*resumed=*/true);
  auto again = session_->EvaluateTrajectory(Evaluate(Climb(), 9.0));
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->map_update().update_id().empty());
  EXPECT_NE(again->map_update().update_id(), d->map_update().update_id());
}

TEST_F(TriggerSessionTest, OneAmbiguousFrameOrOneRigidFrameFlies) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  judge_->SetHandler([](const v1::AssessTraversabilityRequest&) {
    return Answer({{kSoft, 0.97}, {kSoft, 0.84}, {kSoft, 0.95}});
  });
  auto ambiguous = session_->EvaluateTrajectory(Evaluate(Climb(), 1.0));
  ASSERT_TRUE(ambiguous.ok());
  EXPECT_EQ(ambiguous->source(), v1::MODE_DECISION_SOURCE_VLM_CONSENSUS);
  EXPECT_EQ(ambiguous->decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_FALSE(ambiguous->replan_required());
  EXPECT_FALSE(ambiguous->has_map_update());
  EXPECT_EQ(ambiguous->assessment().reason(), "frame 1: confidence 0.84 < 0.85");
  EXPECT_EQ(ambiguous->state(), v1::TRIGGER_STATE_DRIVING);  // the flight is executed as planned

  judge_->SetHandler([](const v1::AssessTraversabilityRequest&) {
    return Answer({{kRigid, 0.6}, {kSoft, 0.99}, {kSoft, 0.99}});
  });
  auto rigid = session_->EvaluateTrajectory(Evaluate(Climb(), 6.0));
  ASSERT_TRUE(rigid.ok());
  EXPECT_EQ(rigid->decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_EQ(rigid->assessment().reason(), "frame 0: rigid");
  const v1::TriggerSession s = session_->Snapshot();
  EXPECT_EQ(s.counters().air_verdicts(), 2u);
  EXPECT_EQ(s.counters().land_verdicts(), 0u);
  EXPECT_EQ(s.counters().vlm_fallbacks(), 0u);
}

TEST_F(TriggerSessionTest, VlmErrorFliesAndSaysSo) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  judge_->SetHandler([](const v1::AssessTraversabilityRequest&) -> absl::StatusOr<v1::AssessTraversabilityResponse> {
    return absl::UnavailableError("connection refused");
  });
  auto d = session_->EvaluateTrajectory(Evaluate(Climb(), 2.0));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(d->decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_TRUE(d->assessment().is_fallback());
  EXPECT_THAT(d->assessment().reason(), HasSubstr("connection refused"));
  EXPECT_EQ(d->vlm_call().outcome(), v1::VLM_OUTCOME_FALLBACK);
  EXPECT_EQ(d->vlm_call().fallback_reason(), v1::FALLBACK_REASON_UNAVAILABLE);
  EXPECT_EQ(d->state(), v1::TRIGGER_STATE_DRIVING);
  EXPECT_EQ(session_->Snapshot().counters().vlm_fallbacks(), 1u);
}

TEST_F(TriggerSessionTest, TimeOutFliesAfterTheDeadline) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED, /*latency=*/absl::Seconds(40));
  auto d = session_->EvaluateTrajectory(Evaluate(Climb(), 2.0));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(d->decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_EQ(d->vlm_call().fallback_reason(), v1::FALLBACK_REASON_TIMEOUT);
  EXPECT_DOUBLE_EQ(d->braked_time_s(), 0.4 + 6.0);  // braking, then the whole deadline
  EXPECT_DOUBLE_EQ(session_->Snapshot().counters().vlm_latency_s(), 6.0);
}

TEST_F(TriggerSessionTest, ShorterCallerBudgetBoundsTheVlmWait) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED, /*latency=*/absl::Seconds(5));
  auto d = session_->EvaluateTrajectory(Evaluate(Climb(), 2.0), /*caller_budget=*/absl::Seconds(2));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(judge_->timeouts[0], absl::Seconds(2));
  EXPECT_EQ(d->vlm_call().fallback_reason(), v1::FALLBACK_REASON_TIMEOUT);
  EXPECT_DOUBLE_EQ(d->braked_time_s(), 0.4 + 2.0);
}

TEST_F(TriggerSessionTest, MalformedOrFallbackAnswersFly) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  judge_->SetHandler([](const v1::AssessTraversabilityRequest&) { return Answer({{kSoft, 0.99}, {kSoft, 0.99}}); });
  auto missing_vote = session_->EvaluateTrajectory(Evaluate(Climb(), 1.0));
  ASSERT_TRUE(missing_vote.ok());
  EXPECT_EQ(missing_vote->source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(missing_vote->decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_EQ(missing_vote->vlm_call().fallback_reason(), v1::FALLBACK_REASON_SCHEMA_INVALID);
  EXPECT_THAT(missing_vote->assessment().reason(), HasSubstr("2 vote(s) for 3 frame(s)"));

  judge_->SetHandler([](const v1::AssessTraversabilityRequest&) {
    v1::AssessTraversabilityResponse r;
    r.mutable_assessment()->set_is_fallback(true);
    r.mutable_assessment()->set_reason("no valid VLM answer (parse_error): rigid, fly");
    r.mutable_call()->set_outcome(v1::VLM_OUTCOME_FALLBACK);
    r.mutable_call()->set_fallback_reason(v1::FALLBACK_REASON_PARSE_ERROR);
    return r;
  });
  auto fallback = session_->EvaluateTrajectory(Evaluate(Climb(), 5.0));
  ASSERT_TRUE(fallback.ok());
  EXPECT_EQ(fallback->source(), v1::MODE_DECISION_SOURCE_VLM_FAILURE);
  EXPECT_EQ(fallback->vlm_call().fallback_reason(), v1::FALLBACK_REASON_PARSE_ERROR);
  EXPECT_EQ(session_->Snapshot().counters().vlm_fallbacks(), 2u);
}

TEST_F(TriggerSessionTest, StateMachineTimelineAndEnergyOnEpisodeTime) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED, absl::Milliseconds(2500));
  Report(0, 0.0, v1::LOCOMOTION_MODE_LAND, 0.0);
  Report(1, 4.0, v1::LOCOMOTION_MODE_LAND, 3.6);
  auto d = session_->EvaluateTrajectory(Evaluate(Climb(), 4.0));
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->state(), v1::TRIGGER_STATE_REPLANNING);
  EXPECT_DOUBLE_EQ(session_->Snapshot().episode_time_s(), 4.0 + 0.4 + 2.5);
  // The caller's clock includes the braked time; the replanned trajectory is tracked from 7.5 s.
  v1::TriggerSession s = Report(2, 7.5, v1::LOCOMOTION_MODE_LAND, 0.0, /*resumed=*/true).session();
  EXPECT_EQ(s.state(), v1::TRIGGER_STATE_DRIVING);
  s = Report(3, 10.25, v1::LOCOMOTION_MODE_LAND, 2.5).session();
  EXPECT_NEAR(Duration(s, v1::TRIGGER_STATE_DRIVING), 4.0 + (10.25 - 7.5), 1e-12);
  EXPECT_NEAR(Duration(s, v1::TRIGGER_STATE_BRAKING), 0.4, 1e-12);
  EXPECT_NEAR(Duration(s, v1::TRIGGER_STATE_AWAITING_VERDICT), 2.5, 1e-12);
  EXPECT_NEAR(Duration(s, v1::TRIGGER_STATE_REPLANNING), 7.5 - 6.9, 1e-12);
  for (const v1::StateDuration& sd : s.state_durations()) {
    EXPECT_EQ(sd.entries(), sd.state() == v1::TRIGGER_STATE_DRIVING ? 2u : 1u) << v1::TriggerState_Name(sd.state());
  }
  // Braked time stands on the ground: all 10.25 s at land power.
  ASSERT_EQ(s.energy().modes_size(), 1);
  EXPECT_NEAR(s.energy().modes(0).time_s(), 10.25, 1e-12);
  EXPECT_DOUBLE_EQ(s.energy().modes(0).distance_m(), 6.1);
  EXPECT_NEAR(s.energy().total_energy_j(), 10.25 * 87.7, 1e-9);
  EXPECT_EQ(s.last_step_index(), 3u);
}

TEST_F(TriggerSessionTest, TakeOffAndLandingIntervalsAreChargedAsFlight) {
  Open(v1::TRIGGER_POLICY_GEOMETRIC);
  Report(0, 0.0, v1::LOCOMOTION_MODE_LAND, 0);
  Report(1, 3.0, v1::LOCOMOTION_MODE_LAND, 3.0);
  Report(2, 4.5, v1::LOCOMOTION_MODE_AIR, 0.2);  // take-off
  Report(3, 7.0, v1::LOCOMOTION_MODE_AIR, 2.0);
  Report(4, 8.5, v1::LOCOMOTION_MODE_LAND, 0.3);  // landing
  const v1::TriggerSession s = Report(5, 10.5, v1::LOCOMOTION_MODE_LAND, 2.0).session();
  ASSERT_EQ(s.energy().modes_size(), 2);
  EXPECT_DOUBLE_EQ(s.energy().modes(0).time_s(), 3.0 + 2.0);
  EXPECT_DOUBLE_EQ(s.energy().modes(1).time_s(), 1.5 + 2.5 + 1.5);
  EXPECT_DOUBLE_EQ(s.energy().modes(1).distance_m(), 2.5);
  EXPECT_EQ(s.energy().mode_switches(), 2u);
  EXPECT_DOUBLE_EQ(s.energy().total_energy_j(), 5.0 * 87.7 + 5.5 * 504.3);
  EXPECT_EQ(s.mode(), v1::LOCOMOTION_MODE_LAND);
}

TEST_F(TriggerSessionTest, RepeatedOrOlderReportsAreIgnored) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  Report(4, 2.0, v1::LOCOMOTION_MODE_LAND, 1.0);
  const v1::ReportProgressResponse repeat = Report(4, 2.0, v1::LOCOMOTION_MODE_LAND, 1.0);
  EXPECT_TRUE(repeat.ignored());
  EXPECT_TRUE(Report(3, 9.0, v1::LOCOMOTION_MODE_AIR, 5.0).ignored());
  const v1::TriggerSession s = session_->Snapshot();
  EXPECT_EQ(s.mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_DOUBLE_EQ(s.energy().modes(0).distance_m(), 1.0);
  EXPECT_DOUBLE_EQ(s.episode_time_s(), 2.0);
}

TEST_F(TriggerSessionTest, OSeqIsTheNewestFramesReportedOrPassed) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  v1::ReportProgressRequest r;
  r.set_step_index(1);
  for (const char* f : {"a", "b", "c", "d"}) *r.add_frames() = FrameBytes(f);
  ASSERT_TRUE(session_->ReportProgress(r).ok());
  v1::EvaluateTrajectoryRequest e = Evaluate(Climb(), 1.0, 0, /*frames=*/0);
  *e.add_recent_frames() = FrameBytes("e");
  ASSERT_TRUE(session_->EvaluateTrajectory(e).ok());
  ASSERT_EQ(judge_->requests.size(), 1u);
  std::vector<std::string> sent;
  for (const v1::Image& i : judge_->requests[0].frames()) sent.push_back(i.data());
  EXPECT_THAT(sent, ElementsAre("c", "d", "e"));
}

TEST_F(TriggerSessionTest, TooFewFramesOrNoCameraPositionWhenTheVlmIsNeeded) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  auto few = session_->EvaluateTrajectory(Evaluate(Climb(), 1.0, 0, /*frames=*/2));
  EXPECT_EQ(few.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(few.status().message(), HasSubstr("recent_frames: 2 passed and 0 kept, the VLM needs 3"));
  // Not needed without an event.
  EXPECT_TRUE(session_->EvaluateTrajectory(Evaluate(Flat(), 1.0, 0, /*frames=*/0)).ok());
  v1::EvaluateTrajectoryRequest no_camera = Evaluate(Climb(), 1.0);
  no_camera.clear_camera_position();
  EXPECT_THAT(session_->EvaluateTrajectory(no_camera).status().message(), HasSubstr("camera_position: required"));
  // Nothing was counted for the refused calls.
  EXPECT_EQ(session_->Snapshot().counters().trajectories_evaluated(), 1u);
  EXPECT_TRUE(judge_->requests.empty());
}

TEST_F(TriggerSessionTest, BadNumbersAreRefusedNamingTheField) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  v1::EvaluateTrajectoryRequest nan_time = Evaluate(Flat(), std::numeric_limits<double>::quiet_NaN());
  EXPECT_THAT(session_->EvaluateTrajectory(nan_time).status().message(), HasSubstr("episode_time_s"));
  v1::EvaluateTrajectoryRequest empty = Evaluate(v1::Trajectory(), 1.0);
  EXPECT_THAT(session_->EvaluateTrajectory(empty).status().message(), HasSubstr("candidate: no samples"));
  v1::ReportProgressRequest r;
  r.set_distance_m(-1);
  EXPECT_THAT(session_->ReportProgress(r).status().message(), HasSubstr("distance_m"));
  r.set_distance_m(1);
  r.set_mode(static_cast<v1::LocomotionMode>(9));
  EXPECT_THAT(session_->ReportProgress(r).status().message(), HasSubstr("mode: 9"));
  v1::ShouldQueryVlmRequest q;
  q.set_distance_to_local_goal_m(std::numeric_limits<double>::infinity());
  EXPECT_EQ(session_->ShouldQueryVlm(q).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(TriggerSessionTest, OneDecisionAtATimeAndTheSessionReadableWhileTheVlmWorks) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  judge_->DuringNextCall([this] {
    EXPECT_EQ(session_->Snapshot().state(), v1::TRIGGER_STATE_AWAITING_VERDICT);
    EXPECT_EQ(session_->EvaluateTrajectory(Evaluate(Climb(), 5.0)).status().code(),
              absl::StatusCode::kFailedPrecondition);
    v1::ReportProgressRequest r;
    r.set_step_index(9);
    EXPECT_EQ(session_->ReportProgress(r).status().code(), absl::StatusCode::kFailedPrecondition);
  });
  ASSERT_TRUE(session_->EvaluateTrajectory(Evaluate(Climb(), 1.0)).ok());
  EXPECT_EQ(judge_->requests.size(), 1u);
}

// A scripted episode of 8 planning steps: a curtain (soft) seen at step 2, a crate (rigid) at step 5,
// nothing elsewhere. The driver follows the decisions: a traversable verdict is followed by one replanned
// flat candidate; a flight takes off, spends the next step in the air and lands.
struct RunResult {
  v1::TriggerSession session;
  int air_decisions = 0;
};

RunResult ScriptedRun(v1::TriggerPolicy policy) {
  FakeClock clock;
  ScriptedJudge judge(&clock, absl::Seconds(3));
  judge.SetHandler([](const v1::AssessTraversabilityRequest& r) {
    const uint32_t step = r.options().step_index();
    return step == 2 ? Curtain() : step == 5 ? Crate() : Nothing();
  });
  v1::TriggerConfig config;
  config.set_policy(policy);
  auto session = TriggerSession::Create("run", config, &judge, &clock).value();
  RunResult result;
  v1::LocomotionMode mode = v1::LOCOMOTION_MODE_LAND;
  int air_steps_left = 0;
  double t = 0;
  for (uint32_t step = 0; step < 8; ++step) {
    if (air_steps_left > 0) {
      --air_steps_left;
    } else {
      mode = v1::LOCOMOTION_MODE_LAND;
    }
    v1::ReportProgressRequest report;
    report.set_step_index(step);
    report.set_episode_time_s(t);
    report.set_mode(mode);
    report.set_distance_m(step == 0 ? 0 : 1.0);
    report.set_resumed_driving(true);
    for (int f = 0; f < 3; ++f) *report.add_frames() = FrameBytes("f");
    EXPECT_TRUE(session->ReportProgress(report).ok());
    v1::EvaluateTrajectoryRequest e;
    *e.mutable_candidate() = (step == 2 || step == 5) ? Climb() : Flat();
    e.mutable_camera_position()->set_x_m(step);
    e.set_episode_time_s(t);
    e.set_step_index(step);
    v1::EvaluateTrajectoryResponse d = session->EvaluateTrajectory(e).value();
    t += d.braked_time_s();
    if (d.replan_required()) {
      *e.mutable_candidate() = Flat();
      e.set_episode_time_s(t);
      d = session->EvaluateTrajectory(e).value();
      t += d.braked_time_s();
    }
    if (d.decided_mode() == v1::LOCOMOTION_MODE_AIR && mode == v1::LOCOMOTION_MODE_LAND) {
      ++result.air_decisions;
      mode = v1::LOCOMOTION_MODE_AIR;
      air_steps_left = 1;
    }
    t += 1.0;
  }
  result.session = session->Snapshot();
  return result;
}

TEST(TriggerPolicyTest, ScriptedRunCallsTheVlmAsEachPolicySays) {
  const RunResult geometric = ScriptedRun(v1::TRIGGER_POLICY_GEOMETRIC);
  const RunResult continuous = ScriptedRun(v1::TRIGGER_POLICY_CONTINUOUS);
  const RunResult event = ScriptedRun(v1::TRIGGER_POLICY_EVENT_TRIGGERED);

  // Geometric: never asks, flies over both obstacles.
  EXPECT_EQ(geometric.session.counters().vlm_calls(), 0u);
  EXPECT_EQ(geometric.air_decisions, 2);
  EXPECT_EQ(geometric.session.counters().events(), 2u);
  EXPECT_EQ(geometric.session.energy().mode_switches(), 4u);
  // Continuous: every land-mode planning step (7 of 8; step 6 is in the air) plus the replan at step 2.
  EXPECT_EQ(continuous.session.counters().vlm_calls(), 8u);
  EXPECT_EQ(continuous.session.counters().land_verdicts(), 2u);  // the curtain, seen twice
  EXPECT_EQ(continuous.air_decisions, 1);                        // only the crate is flown
  EXPECT_DOUBLE_EQ(continuous.session.counters().vlm_latency_s(), 8 * 3.0);
  // Event-triggered: once per obstacle.
  EXPECT_EQ(event.session.counters().vlm_calls(), 2u);
  EXPECT_EQ(event.session.counters().land_verdicts(), 1u);
  EXPECT_EQ(event.session.counters().air_verdicts(), 1u);
  EXPECT_EQ(event.air_decisions, 1);
  EXPECT_EQ(event.session.energy().mode_switches(), 2u);
  // Time and energy order of seed 002 table I.
  EXPECT_LT(event.session.episode_time_s(), continuous.session.episode_time_s());
  EXPECT_LT(event.session.energy().total_energy_j(), continuous.session.energy().total_energy_j());
  EXPECT_LT(event.session.energy().total_energy_j(), geometric.session.energy().total_energy_j());
}

TEST_F(TriggerSessionTest, AirborneSessionsNeverAsk) {
  v1::TriggerConfig config;
  config.set_policy(v1::TRIGGER_POLICY_CONTINUOUS);
  config.set_initial_mode(v1::LOCOMOTION_MODE_AIR);
  ScriptedJudge judge(&clock_, absl::Seconds(1));
  auto session = TriggerSession::Create("air", config, &judge, &clock_).value();
  auto d = session->EvaluateTrajectory(Evaluate(Climb(), 1.0));
  ASSERT_TRUE(d.ok());
  EXPECT_FALSE(d->event());
  EXPECT_EQ(d->source(), v1::MODE_DECISION_SOURCE_ALREADY_AIRBORNE);
  EXPECT_EQ(d->decided_mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_TRUE(judge.requests.empty());
}

TEST_F(TriggerSessionTest, ShouldQueryCountsVlmCalls) {
  Open(v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  v1::ShouldQueryVlmRequest q;
  q.set_subtask_started(true);
  q.set_distance_to_local_goal_m(5);
  EXPECT_EQ(session_->ShouldQueryVlm(q)->cause(), v1::VLM_QUERY_CAUSE_SUBTASK_START);
  q.set_subtask_started(false);
  q.set_queued_actions(1);
  q.set_distance_to_local_goal_m(4.7);
  EXPECT_FALSE(session_->ShouldQueryVlm(q)->query());
  EXPECT_EQ(session_->Snapshot().counters().vlm_calls(), 1u);
}

// ---- configuration and registry ----

TEST(EffectiveConfigTest, FillsTheDocumentedDefaults) {
  const v1::TriggerConfig c = EffectiveConfig(v1::TriggerConfig()).value();
  EXPECT_EQ(c.policy(), v1::TRIGGER_POLICY_EVENT_TRIGGERED);
  EXPECT_EQ(c.initial_mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_DOUBLE_EQ(c.oitt().critical_altitude_m(), 0.3);
  EXPECT_DOUBLE_EQ(c.oitt().confidence_threshold(), 0.85);
  EXPECT_EQ(c.oitt().frame_count(), 3u);
  EXPECT_DOUBLE_EQ(c.oitt().d_clear_m(), 1.5);
  EXPECT_DOUBLE_EQ(c.oitt().vlm_deadline_s(), 10);
  EXPECT_DOUBLE_EQ(c.oitt().braking_time_s(), 0.3);
  EXPECT_TRUE(c.query_policy().at_subtask_start());
  EXPECT_EQ(c.query_policy().no_progress_steps(), 10u);
  EXPECT_DOUBLE_EQ(c.query_policy().min_progress_m(), 0.1);
  EXPECT_DOUBLE_EQ(c.energy().land_power_w(), 87.7);
  EXPECT_DOUBLE_EQ(c.energy().air_power_w(), 504.3);
  EXPECT_DOUBLE_EQ(c.energy().battery_capacity_wh(), 98.1);
}

TEST(EffectiveConfigTest, OutOfRangeValuesAreNamed) {
  auto refused = [](std::function<void(v1::TriggerConfig*)> edit) {
    v1::TriggerConfig c;
    edit(&c);
    return std::string(EffectiveConfig(c).status().message());
  };
  EXPECT_THAT(refused([](auto* c) { c->mutable_oitt()->set_confidence_threshold(0); }),
              HasSubstr("config.oitt.confidence_threshold"));
  EXPECT_THAT(refused([](auto* c) { c->mutable_oitt()->set_frame_count(0); }), HasSubstr("config.oitt.frame_count"));
  EXPECT_THAT(refused([](auto* c) { c->mutable_oitt()->set_d_clear_m(std::nan("")); }), HasSubstr("config.oitt.d_clear_m"));
  EXPECT_THAT(refused([](auto* c) { c->mutable_oitt()->set_vlm_deadline_s(-1); }), HasSubstr("config.oitt.vlm_deadline_s"));
  EXPECT_THAT(refused([](auto* c) { c->mutable_energy()->set_air_power_w(-5); }), HasSubstr("config.energy.air_power_w"));
  EXPECT_THAT(refused([](auto* c) { c->set_policy(static_cast<v1::TriggerPolicy>(7)); }), HasSubstr("config.policy"));
}

TEST(TriggerSessionRegistryTest, CreateIsRetrySafeBoundedAndChecked) {
  FakeClock clock;
  ScriptedJudge judge(&clock, absl::Seconds(1));
  TriggerSessionRegistry registry(2, &judge, &clock);
  v1::TriggerConfig config;
  config.set_policy(v1::TRIGGER_POLICY_CONTINUOUS);
  auto a = registry.CreateOrGet("ep-a", config);
  ASSERT_TRUE(a.ok());
  // Explicit defaults are the same configuration.
  v1::TriggerConfig explicit_defaults = config;
  explicit_defaults.mutable_oitt()->set_confidence_threshold(0.85);
  EXPECT_EQ(registry.CreateOrGet("ep-a", explicit_defaults).value(), *a);
  v1::TriggerConfig other = config;
  other.set_policy(v1::TRIGGER_POLICY_GEOMETRIC);
  EXPECT_EQ(registry.CreateOrGet("ep-a", other).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(registry.CreateOrGet("bad id!", config).status().code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(registry.CreateOrGet("ep-b", config).ok());
  EXPECT_EQ(registry.CreateOrGet("ep-c", config).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(registry.Get("ep-z").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(registry.Get("").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(registry.Remove("ep-a"), nullptr);
  EXPECT_EQ(registry.Remove("ep-a"), nullptr);
  EXPECT_TRUE(registry.CreateOrGet("ep-c", config).ok());
  bool more = true;
  const auto all = registry.Page("", 0, &more);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0]->id(), "ep-b");
  EXPECT_FALSE(more);
  // Keyed pages: after "ep-b" comes "ep-c", whatever was deleted meanwhile.
  EXPECT_EQ(registry.Page("ep-a", 1, &more)[0]->id(), "ep-b");
  EXPECT_TRUE(more);
  EXPECT_EQ(registry.Page("ep-b", 1, &more)[0]->id(), "ep-c");
  EXPECT_FALSE(more);
}

}  // namespace
}  // namespace sitenav::trigger
