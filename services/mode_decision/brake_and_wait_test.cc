#include "services/mode_decision/brake_and_wait.h"

#include "gtest/gtest.h"

namespace sitenav::trigger {
namespace {

constexpr auto kDriving = v1::TRIGGER_STATE_DRIVING;
constexpr auto kBraking = v1::TRIGGER_STATE_BRAKING;
constexpr auto kAwaiting = v1::TRIGGER_STATE_AWAITING_VERDICT;
constexpr auto kReplanning = v1::TRIGGER_STATE_REPLANNING;

TEST(BrakeAndWaitTest, FullCycleRecordsTimeAndEntriesPerState) {
  BrakeAndWaitMachine m(2.0);
  EXPECT_EQ(m.state(), kDriving);
  ASSERT_TRUE(m.Enter(kBraking, 5.5).ok());
  ASSERT_TRUE(m.Enter(kAwaiting, 5.75).ok());
  ASSERT_TRUE(m.Enter(kReplanning, 8.0).ok());
  ASSERT_TRUE(m.Enter(kDriving, 8.4).ok());
  ASSERT_TRUE(m.Enter(kBraking, 11.0).ok());
  ASSERT_TRUE(m.Enter(kAwaiting, 11.25).ok());
  ASSERT_TRUE(m.Enter(kDriving, 12.0).ok());  // a fly verdict: straight back to tracking

  const std::vector<StateTime> t = m.Durations(13.0);
  ASSERT_EQ(t.size(), 4u);
  EXPECT_EQ(t[0].state, kDriving);
  EXPECT_NEAR(t[0].duration_s, (5.5 - 2.0) + (11.0 - 8.4) + (13.0 - 12.0), 1e-12);  // the open interval counts
  EXPECT_EQ(t[0].entries, 3u);
  EXPECT_NEAR(t[1].duration_s, 0.25 + 0.25, 1e-12);
  EXPECT_EQ(t[1].entries, 2u);
  EXPECT_NEAR(t[2].duration_s, 2.25 + 0.75, 1e-12);
  EXPECT_EQ(t[2].entries, 2u);
  EXPECT_NEAR(t[3].duration_s, 0.4, 1e-12);
  EXPECT_EQ(t[3].entries, 1u);
  double total = 0;
  for (const StateTime& s : t) total += s.duration_s;
  EXPECT_NEAR(total, 13.0 - 2.0, 1e-12);
}

TEST(BrakeAndWaitTest, TransitionsOutsideTheCycleAreRefusedAndChangeNothing) {
  BrakeAndWaitMachine m(0.0);
  absl::Status status = m.Enter(kReplanning, 1.0);
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(status.message(), "no transition TRIGGER_STATE_DRIVING -> TRIGGER_STATE_REPLANNING");
  EXPECT_EQ(m.state(), kDriving);
  EXPECT_EQ(m.Enter(kAwaiting, 1.0).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(m.Enter(kDriving, 1.0).code(), absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(m.Enter(kBraking, 1.0).ok());
  EXPECT_EQ(m.Enter(kReplanning, 1.0).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(m.Enter(kDriving, 1.0).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(m.Enter(v1::TRIGGER_STATE_UNSPECIFIED, 1.0).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(m.state(), kBraking);
}

TEST(BrakeAndWaitTest, TimeNeverRunsBackwards) {
  BrakeAndWaitMachine m(10.0);
  ASSERT_TRUE(m.Enter(kBraking, 4.0).ok());  // earlier than the start: taken as 10.0
  EXPECT_DOUBLE_EQ(m.entered_at_s(), 10.0);
  const std::vector<StateTime> t = m.Durations(9.0);
  EXPECT_NEAR(t[0].duration_s, 0.0, 1e-12);
  EXPECT_NEAR(t[1].duration_s, 0.0, 1e-12);
}

}  // namespace
}  // namespace sitenav::trigger
