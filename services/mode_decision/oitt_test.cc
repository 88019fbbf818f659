#include "services/mode_decision/oitt.h"

#include <cmath>
#include <limits>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/mode_decision/trigger_testing.h"

namespace sitenav::trigger {
namespace {

using ::sitenav::trigger::testing::TrajectoryAlongX;
using ::testing::HasSubstr;
using Kind = TraversabilityVerdict::Kind;

// ---- eq. (2) ----

// z_h that is not the default, so the threshold must come from the argument.
constexpr double kZh = 0.47;

TEST(TakeoffEventTest, JustBelowCriticalAltitudeDoesNotFire) {
  const TakeoffEvent event = DetectTakeoffEvent(TrajectoryAlongX({{0, 0.2, std::nextafter(kZh, 0.0), 0.1}}, 0.4), kZh);
  EXPECT_FALSE(event.fired);
  EXPECT_DOUBLE_EQ(event.max_altitude_m, std::nextafter(kZh, 0.0));
}

TEST(TakeoffEventTest, ExactlyAtCriticalAltitudeDoesNotFire) {
  // Eq. (2) asks for tau^z > z_h: a trajectory touching z_h stays on the ground.
  EXPECT_FALSE(DetectTakeoffEvent(TrajectoryAlongX({{0, kZh, kZh, 0}}, 0.4), kZh).fired);
}

TEST(TakeoffEventTest, JustAboveFiresAtTheFirstSampleAboveAcrossSegments) {
  // Flattened order: segment 0 has 3 samples (0..2), segment 1 starts at 3; the first above z_h is 4.
  const TakeoffEvent event =
      DetectTakeoffEvent(TrajectoryAlongX({{0, 0, 0.3}, {0.4, std::nextafter(kZh, 1.0), 1.3, 0.2}}, 0.25), kZh);
  EXPECT_TRUE(event.fired);
  EXPECT_EQ(event.first_sample, 4u);
  EXPECT_DOUBLE_EQ(event.max_altitude_m, 1.3);
}

TEST(TakeoffEventTest, ReadsAltitudeAboveGroundNotWorldZ) {
  // On an upper storey (world z 3.6 m) a ground trajectory has altitude 0: no event.
  v1::Trajectory upstairs = TrajectoryAlongX({{0, 0, 0}}, 0.5);
  for (v1::TrajectorySample& s : *upstairs.mutable_segments(0)->mutable_samples()) s.mutable_position()->set_z_m(3.6);
  EXPECT_FALSE(DetectTakeoffEvent(upstairs, kZh).fired);
}

TEST(ValidateTrajectoryTest, EmptyTrajectoryIsRefusedNamingTheField) {
  v1::Trajectory empty;
  absl::Status status = ValidateTrajectory(empty, "candidate");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("candidate: no samples"));
  empty.add_segments();  // a segment without samples is no better
  EXPECT_EQ(ValidateTrajectory(empty, "candidate").code(), absl::StatusCode::kInvalidArgument);
}

TEST(ValidateTrajectoryTest, NonFiniteValuesAreNamedByPath) {
  v1::Trajectory t = TrajectoryAlongX({{0, 0}, {0.5, 0.9, 0.5}}, 0.5);
  ASSERT_TRUE(ValidateTrajectory(t, "candidate").ok());

  v1::Trajectory nan_altitude = t;
  nan_altitude.mutable_segments(1)->mutable_samples(2)->set_altitude_m(std::numeric_limits<double>::quiet_NaN());
  EXPECT_THAT(ValidateTrajectory(nan_altitude, "candidate").message(),
              HasSubstr("candidate.segments[1].samples[2].altitude_m: NaN"));

  v1::Trajectory inf_position = t;
  inf_position.mutable_segments(0)->mutable_samples(1)->mutable_position()->set_y_m(
      std::numeric_limits<double>::infinity());
  EXPECT_THAT(ValidateTrajectory(inf_position, "candidate").message(), HasSubstr("candidate.segments[0].samples[1].position"));

  v1::Trajectory nan_control = t;
  nan_control.mutable_segments(1)->add_control_points()->set_x_m(std::numeric_limits<double>::quiet_NaN());
  EXPECT_THAT(ValidateTrajectory(nan_control, "candidate").message(), HasSubstr("candidate.segments[1].control_points[0]"));
}

// ---- consensus (seed 002 IV-A) ----

v1::TraversabilityAssessment Votes(std::initializer_list<std::pair<v1::TraversabilityClass, double>> votes) {
  v1::TraversabilityAssessment a;
  uint32_t i = 0;
  for (auto [obstacle, confidence] : votes) {
    v1::TraversabilityVote* v = a.add_votes();
    v->set_frame_index(i++);
    v->set_obstacle_class(obstacle);
    v->set_confidence(confidence);
  }
  return a;
}

constexpr auto kSoft = v1::TRAVERSABILITY_CLASS_SOFT;
constexpr auto kRigid = v1::TRAVERSABILITY_CLASS_RIGID;

TEST(JudgeVotesTest, AllFramesSoftAndConfidentIsTraversable) {
  EXPECT_EQ(JudgeVotes(Votes({{kSoft, 0.91}, {kSoft, 0.97}, {kSoft, 0.88}}), 3, 0.85).kind, Kind::kTraversable);
  // C_k >= C_th: a frame exactly at the threshold passes.
  EXPECT_EQ(JudgeVotes(Votes({{kSoft, 0.85}, {kSoft, 0.9}, {kSoft, 0.9}}), 3, 0.85).kind, Kind::kTraversable);
}

TEST(JudgeVotesTest, OneAmbiguousFrameMakesItFly) {
  const TraversabilityVerdict v = JudgeVotes(Votes({{kSoft, 0.93}, {kSoft, 0.84}, {kSoft, 0.99}}), 3, 0.85);
  EXPECT_EQ(v.kind, Kind::kRigid);
  EXPECT_EQ(v.reason, "frame 1: confidence 0.84 < 0.85");
  // The same votes pass a laxer threshold: the argument decides, not a constant.
  EXPECT_EQ(JudgeVotes(Votes({{kSoft, 0.93}, {kSoft, 0.84}, {kSoft, 0.99}}), 3, 0.8).kind, Kind::kTraversable);
}

TEST(JudgeVotesTest, OneRigidFrameMakesItFlyWhateverItsConfidence) {
  const TraversabilityVerdict v = JudgeVotes(Votes({{kSoft, 0.95}, {kSoft, 0.95}, {kRigid, 0.51}}), 3, 0.85);
  EXPECT_EQ(v.kind, Kind::kRigid);
  EXPECT_EQ(v.reason, "frame 2: rigid");
  EXPECT_EQ(JudgeVotes(Votes({{v1::TRAVERSABILITY_CLASS_UNKNOWN, 0.99}, {kSoft, 1}, {kSoft, 1}}), 3, 0.85).kind,
            Kind::kRigid);
}

TEST(JudgeVotesTest, TheProxysOwnFlagIsNotTrusted) {
  v1::TraversabilityAssessment a = Votes({{kSoft, 0.9}, {kSoft, 0.86}, {kSoft, 0.9}});
  a.set_traversable(true);  // e.g. the proxy used a laxer threshold
  EXPECT_EQ(JudgeVotes(a, 3, 0.87).kind, Kind::kRigid);
}

TEST(JudgeVotesTest, AnswersThatCannotBeTrustedAreMalformed) {
  EXPECT_EQ(JudgeVotes(Votes({{kSoft, 0.9}, {kSoft, 0.9}}), 3, 0.85).kind, Kind::kMalformed);  // a frame missing
  v1::TraversabilityAssessment twice = Votes({{kSoft, 0.9}, {kSoft, 0.9}, {kSoft, 0.9}});
  twice.mutable_votes(2)->set_frame_index(0);
  EXPECT_THAT(JudgeVotes(twice, 3, 0.85).reason, HasSubstr("frame 0 voted twice"));
  v1::TraversabilityAssessment beyond = Votes({{kSoft, 0.9}, {kSoft, 0.9}, {kSoft, 0.9}});
  beyond.mutable_votes(1)->set_frame_index(7);
  EXPECT_EQ(JudgeVotes(beyond, 3, 0.85).kind, Kind::kMalformed);
  // A malformed vote after a rigid one is still caught.
  EXPECT_EQ(JudgeVotes(Votes({{kRigid, 0.9}, {kSoft, 1.2}, {kSoft, 0.9}}), 3, 0.85).kind, Kind::kMalformed);
  EXPECT_EQ(JudgeVotes(Votes({{kSoft, std::nan("")}, {kSoft, 0.9}, {kSoft, 0.9}}), 3, 0.85).kind, Kind::kMalformed);
  EXPECT_EQ(JudgeVotes(Votes({{v1::TRAVERSABILITY_CLASS_UNSPECIFIED, 0.9}, {kSoft, 0.9}, {kSoft, 0.9}}), 3, 0.85).kind,
            Kind::kMalformed);
}

TEST(JudgeVotesTest, NoVotesIsRigidUnlessItClaimsTraversable) {
  v1::TraversabilityAssessment none;
  none.set_reason("baseline: rigid, fly");
  const TraversabilityVerdict v = JudgeVotes(none, 3, 0.85);
  EXPECT_EQ(v.kind, Kind::kRigid);
  EXPECT_THAT(v.reason, HasSubstr("baseline: rigid, fly"));
  none.set_traversable(true);
  EXPECT_EQ(JudgeVotes(none, 3, 0.85).kind, Kind::kMalformed);
}

}  // namespace
}  // namespace sitenav::trigger
