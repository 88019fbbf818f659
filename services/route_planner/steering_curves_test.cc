#include "services/route_planner/steering_curves.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"

namespace sitenav::planner {
namespace {

constexpr double kPi = M_PI;

void ExpectReaches(const Pose2& from, const Pose2& to, const SteeringCurve& curve) {
  ASSERT_TRUE(curve.valid());
  const Pose2 end = CurvePoseAt(from, curve, curve.length_m());
  EXPECT_NEAR(end.x, to.x, 1e-6) << curve.Word();
  EXPECT_NEAR(end.y, to.y, 1e-6) << curve.Word();
  EXPECT_NEAR(WrapAngle(end.yaw - to.yaw), 0.0, 1e-6) << curve.Word();
}

TEST(SteeringCurvesTest, StraightLine) {
  const Pose2 a{1, 2, 0.3}, b{1 + 5 * std::cos(0.3), 2 + 5 * std::sin(0.3), 0.3};
  for (const SteeringCurve& c : {ShortestDubins(a, b, 0.7), ShortestReedsShepp(a, b, 0.7)}) {
    EXPECT_NEAR(c.length_m(), 5.0, 1e-9) << c.Word();
    EXPECT_FALSE(c.has_reverse());
    ExpectReaches(a, b, c);
  }
}

TEST(SteeringCurvesTest, QuarterTurnsAtTheMinimumRadius) {
  const double r = 0.4;
  const Pose2 a{0, 0, 0};
  const Pose2 left{r, r, kPi / 2}, right{r, -r, -kPi / 2};
  EXPECT_NEAR(ShortestDubins(a, left, r).length_m(), kPi * r / 2, 1e-9);
  EXPECT_EQ(ShortestDubins(a, left, r).Word().substr(0, 2), "L+");
  EXPECT_NEAR(ShortestReedsShepp(a, left, r).length_m(), kPi * r / 2, 1e-9);
  EXPECT_NEAR(ShortestDubins(a, right, r).length_m(), kPi * r / 2, 1e-9);
  EXPECT_NEAR(ShortestReedsShepp(a, right, r).length_m(), kPi * r / 2, 1e-9);
  // The same quarter circle driven backwards.
  const Pose2 back_left{-r, r, -kPi / 2};
  const SteeringCurve rs = ShortestReedsShepp(a, back_left, r);
  EXPECT_NEAR(rs.length_m(), kPi * r / 2, 1e-9) << rs.Word();
  EXPECT_TRUE(rs.has_reverse());
  ExpectReaches(a, back_left, rs);
}

TEST(SteeringCurvesTest, UTurnAndReversing) {
  const double r = 1.0;
  const Pose2 a{0, 0, 0};
  // A half circle to the left: pi r forward.
  EXPECT_NEAR(ShortestDubins(a, {0, 2 * r, kPi}, r).length_m(), kPi * r, 1e-9);
  // Straight back 3 m: Reeds-Shepp reverses, Dubins needs a detour.
  const Pose2 behind{-3, 0, 0};
  EXPECT_NEAR(ShortestReedsShepp(a, behind, r).length_m(), 3.0, 1e-9);
  EXPECT_TRUE(ShortestReedsShepp(a, behind, r).has_reverse());
  const SteeringCurve dubins = ShortestDubins(a, behind, r);
  EXPECT_GT(dubins.length_m(), 3.0 + r);
  ExpectReaches(a, behind, dubins);
}

TEST(SteeringCurvesTest, MirrorImagesHaveEqualLengths) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> pos(-4, 4), ang(-kPi, kPi);
  for (int i = 0; i < 300; ++i) {
    const Pose2 to{pos(rng), pos(rng), ang(rng)};
    const Pose2 mirrored{to.x, -to.y, -to.yaw};
    const SteeringCurve d = ShortestDubins({0, 0, 0}, to, 0.8), dm = ShortestDubins({0, 0, 0}, mirrored, 0.8);
    EXPECT_NEAR(d.length_m(), dm.length_m(), 1e-7);
    EXPECT_NEAR(ShortestReedsShepp({0, 0, 0}, to, 0.8).length_m(),
                ShortestReedsShepp({0, 0, 0}, mirrored, 0.8).length_m(), 1e-7);
  }
}

TEST(SteeringCurvesTest, RandomPairsReachTheGoalAndRespectBounds) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> pos(-6, 6), ang(-kPi, kPi), rad(0.2, 2.0);
  int reversing = 0;
  for (int i = 0; i < 3000; ++i) {
    const Pose2 a{pos(rng), pos(rng), ang(rng)}, b{pos(rng), pos(rng), ang(rng)};
    const double r = rad(rng);
    const SteeringCurve dubins = ShortestDubins(a, b, r), rs = ShortestReedsShepp(a, b, r);
    ExpectReaches(a, b, dubins);
    ExpectReaches(a, b, rs);
    EXPECT_FALSE(dubins.has_reverse());
    const double euclid = (b.xy() - a.xy()).norm();
    EXPECT_GE(dubins.length_m(), euclid - 1e-9);
    EXPECT_GE(rs.length_m(), euclid - 1e-9);
    // Forward-only paths are Reeds-Shepp paths too.
    EXPECT_LE(rs.length_m(), dubins.length_m() + 1e-9);
    // Reeds-Shepp paths can be driven backwards from the goal: the distance is symmetric.
    EXPECT_NEAR(rs.length_m(), ShortestReedsShepp(b, a, r).length_m(), 1e-6);
    // L S L always exists: two turns of at most a full circle and the distance between the left
    // circles' centres, at most the distance plus 2 r.
    EXPECT_LE(dubins.length_m(), euclid + (4 * kPi + 2) * r + 1e-9);
    reversing += rs.has_reverse();
    if (HasFailure()) {
      ADD_FAILURE() << "pair " << i << " r " << r;
      return;
    }
  }
  EXPECT_GT(reversing, 300);
}

TEST(SteeringCurvesTest, SamplesAreCloseAndFollowTheCurve) {
  const Pose2 a{0, 0, 0}, b{1, 2, 2.0};
  const SteeringCurve curve = ShortestReedsShepp(a, b, 0.5);
  const std::vector<Pose2> samples = SampleCurve(a, curve, 0.05);
  ASSERT_GT(samples.size(), 10u);
  double length = 0;
  for (size_t i = 1; i < samples.size(); ++i) {
    const double step = (samples[i].xy() - samples[i - 1].xy()).norm();
    EXPECT_LE(step, 0.05 + 1e-9);
    // Never tighter than the radius: heading change per chord length at most 1/r (plus chord < arc).
    EXPECT_LE(std::abs(WrapAngle(samples[i].yaw - samples[i - 1].yaw)), step / 0.5 * 1.001 + 1e-9);
    length += step;
  }
  EXPECT_NEAR(length, curve.length_m(), 1e-3);
  EXPECT_NEAR(samples.back().x, b.x, 1e-6);
  EXPECT_NEAR(samples.back().y, b.y, 1e-6);
}

}  // namespace
}  // namespace sitenav::planner
