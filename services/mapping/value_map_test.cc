#include "services/mapping/value_map.h"

#include <cmath>

#include "gtest/gtest.h"

namespace sitenav::mapping {
namespace {

constexpr double kRes = 0.1;
const double kFov = M_PI / 2;

// The value and confidence of the cell holding (x, y).
std::pair<float, float> CellAt(const ValueLayer& layer, double x, double y) {
  return {layer.value.Get(CellOf(x, kRes), CellOf(y, kRes)), layer.confidence.Get(CellOf(x, kRes), CellOf(y, kRes))};
}

// The angle of the centre of the cell holding (x, y), seen from `origin` along +X.
double ThetaOfCell(const Eigen::Vector2d& origin, double heading, double x, double y) {
  const double cx = CellCentre(CellOf(x, kRes), kRes), cy = CellCentre(CellOf(y, kRes), kRes);
  return std::remainder(std::atan2(cy - origin.y(), cx - origin.x()) - heading, 2 * M_PI);
}

ValueObservation Looking(const Eigen::Vector2d& origin, double heading, double score) {
  ValueObservation obs;
  obs.origin = origin;
  obs.cone = ViewCone{heading, kFov};
  obs.max_range_m = 5.0;
  obs.score = score;
  return obs;
}

TEST(ValueMapTest, ConfidenceIsCosSquaredOfTheNormalisedAngle) {
  EXPECT_DOUBLE_EQ(ViewConfidence(0.0, kFov), 1.0);
  EXPECT_NEAR(ViewConfidence(kFov / 4, kFov), 0.5, 1e-12);   // cos^2(pi/4)
  EXPECT_NEAR(ViewConfidence(-kFov / 6, kFov), 0.75, 1e-12);  // cos^2(pi/6)
  EXPECT_NEAR(ViewConfidence(kFov / 2, kFov), 0.0, 1e-12);
  EXPECT_EQ(ViewConfidence(kFov, kFov), 0.0);
}

TEST(ValueMapTest, FusionReproducesEquations1And2ByHand) {
  float v = std::numeric_limits<float>::quiet_NaN(), c = 0.0f;
  FuseValue(0.8, 0.5, &v, &c);  // first observation: taken as is
  EXPECT_FLOAT_EQ(v, 0.8f);
  EXPECT_FLOAT_EQ(c, 0.5f);
  FuseValue(0.2, 1.0, &v, &c);
  EXPECT_NEAR(v, (1.0 * 0.2 + 0.5 * 0.8) / 1.5, 1e-6);   // 0.4
  EXPECT_NEAR(c, (1.0 * 1.0 + 0.5 * 0.5) / 1.5, 1e-6);   // 0.8333
  FuseValue(0.9, 0.25, &v, &c);
  const double v2 = (1.0 * 0.2 + 0.5 * 0.8) / 1.5, c2 = 1.25 / 1.5;
  EXPECT_NEAR(v, (0.25 * 0.9 + c2 * v2) / (0.25 + c2), 1e-6);
  EXPECT_NEAR(c, (0.25 * 0.25 + c2 * c2) / (0.25 + c2), 1e-6);
  FuseValue(0.0, 0.0, &v, &c);  // zero confidence: the average keeps the previous value
  EXPECT_NEAR(v, (0.25 * 0.9 + c2 * v2) / (0.25 + c2), 1e-6);
}

TEST(ValueMapTest, ObservationsFuseOverTheVisibleCone) {
  ValueLayer layer;
  const Eigen::Vector2d a(0.0, 0.0), b(1.0, -1.5);
  UpdateLayer(Looking(a, 0.0, 0.6), std::nullopt, kRes, &layer);
  // On the axis: c ~ 1, v = s. Off the axis at 30 degrees: c = cos^2(theta / (fov/2) * pi/2).
  auto [v0, c0] = CellAt(layer, 2.0, 0.0);
  EXPECT_FLOAT_EQ(v0, 0.6f);
  EXPECT_NEAR(c0, ViewConfidence(ThetaOfCell(a, 0.0, 2.0, 0.0), kFov), 1e-6);
  const double x30 = 2.0 * std::cos(M_PI / 6), y30 = 2.0 * std::sin(M_PI / 6);
  const double c_a = ViewConfidence(ThetaOfCell(a, 0.0, x30, y30), kFov);
  EXPECT_NEAR(CellAt(layer, x30, y30).second, c_a, 1e-6);
  EXPECT_NEAR(c_a, 0.25, 0.05);
  // Behind the camera, beyond the range, outside the FOV: never observed.
  EXPECT_TRUE(std::isnan(CellAt(layer, -1.0, 0.0).first));
  EXPECT_TRUE(std::isnan(CellAt(layer, 5.5, 0.0).first));
  EXPECT_TRUE(std::isnan(CellAt(layer, 1.0, 1.5).first));
  // A second view from elsewhere, by hand at the 30-degree cell.
  UpdateLayer(Looking(b, M_PI / 2, 0.1), std::nullopt, kRes, &layer);
  const double c_b = ViewConfidence(ThetaOfCell(b, M_PI / 2, x30, y30), kFov);
  ASSERT_GT(c_b, 0.0);
  auto [v, c] = CellAt(layer, x30, y30);
  EXPECT_NEAR(v, (c_b * 0.1 + c_a * 0.6) / (c_b + c_a), 1e-5);
  EXPECT_NEAR(c, (c_b * c_b + c_a * c_a) / (c_b + c_a), 1e-5);
}

TEST(ValueMapTest, DepthStopsTheCone) {
  ValueLayer layer;
  ValueObservation obs = Looking({0, 0}, 0.0, 0.7);
  obs.reach_m.assign(16, 5.0);
  obs.reach_m[7] = obs.reach_m[8] = 1.0;  // an obstacle 1 m ahead, in the middle sectors
  UpdateLayer(obs, std::nullopt, kRes, &layer);
  EXPECT_FLOAT_EQ(CellAt(layer, 0.8, 0.0).first, 0.7f);
  EXPECT_TRUE(std::isnan(CellAt(layer, 2.0, 0.0).first));
  EXPECT_FLOAT_EQ(CellAt(layer, 2.0, 1.5).first, 0.7f);  // a side sector sees on
}

TEST(ValueMapTest, ObjectTargetScoresDecayOutsideTheSector) {
  const ObjectSector sector{0.3, 0.2, 2.0};
  EXPECT_DOUBLE_EQ(AngularDecay(0.35, sector), 1.0);
  EXPECT_DOUBLE_EQ(AngularDecay(0.25, sector), 1.0);
  EXPECT_NEAR(AngularDecay(-0.2, sector), std::exp(-2.0 * 0.5), 1e-12);
  EXPECT_NEAR(AngularDecay(0.7, sector), std::exp(-2.0 * 0.4), 1e-12);
  ValueLayer layer;
  const Eigen::Vector2d o(0, 0);
  UpdateLayer(Looking(o, 0.0, 0.9), sector, kRes, &layer);
  const double x = 3.0 * std::cos(-0.4), y = 3.0 * std::sin(-0.4);
  EXPECT_NEAR(CellAt(layer, x, y).first, 0.9 * AngularDecay(ThetaOfCell(o, 0, x, y), sector), 1e-5);
  const double xs = 3.0 * std::cos(0.3), ys = 3.0 * std::sin(0.3);
  EXPECT_FLOAT_EQ(CellAt(layer, xs, ys).first, 0.9f);
}

// Fills the 3 m x 3 m window around the origin (and more) with `value(i, j)`.
ValueLayer Filled(const std::function<float(int, int)>& value) {
  ValueLayer layer;
  for (int j = -20; j < 20; ++j) {
    for (int i = -20; i < 20; ++i) {
      *layer.value.Mutable(i, j) = value(i, j);
      *layer.confidence.Mutable(i, j) = 1.0f;
    }
  }
  return layer;
}

TEST(ValueMapTest, SceneWeightIsDeltaForAUniformMapAndNearOneForAPeakedOne) {
  const ValueLayer uniform = Filled([](int, int) { return 0.37f; });
  const SceneWeight u = ComputeSceneWeight(uniform, {0, 0}, 3.0, 0.5, kRes);
  EXPECT_EQ(u.cells, 30 * 30);
  EXPECT_NEAR(u.differentiation, 0.0, 1e-9);
  EXPECT_NEAR(u.w_st, 0.5, 1e-9);
  const ValueLayer peaked = Filled([](int i, int j) { return i == 3 && j == -2 ? 0.9f : 1e-6f; });
  const SceneWeight p = ComputeSceneWeight(peaked, {0, 0}, 3.0, 0.5, kRes);
  EXPECT_GT(p.w_st, 0.97);
  EXPECT_LE(p.w_st, 1.0);
  // In between for a gradient, and monotonic in delta.
  const ValueLayer ramp = Filled([](int i, int) { return 0.05f + 0.02f * (i + 20); });
  const SceneWeight r = ComputeSceneWeight(ramp, {0, 0}, 3.0, 0.5, kRes);
  EXPECT_GT(r.w_st, 0.5);
  EXPECT_LT(r.w_st, p.w_st);
  EXPECT_NEAR(ComputeSceneWeight(ramp, {0, 0}, 3.0, 0.2, kRes).w_st, 0.2 + 0.8 * r.differentiation, 1e-12);
  // The peak outside the window does not count.
  EXPECT_NEAR(ComputeSceneWeight(peaked, {-1.0, 1.0}, 1.0, 0.5, kRes).w_st, 0.5, 1e-6);
}

TEST(ValueMapTest, IntegratedMapIsEquation10) {
  ValueLayer scene = Filled([](int, int) { return 0.6f; });
  ValueLayer o1 = Filled([](int, int) { return 0.2f; });
  ValueLayer o2;  // observed in one cell only
  *o2.value.Mutable(0, 0) = 0.4f;
  const CellBox box{-1, -1, 1, 1};
  const Raster<float> v = IntegratedValues(scene, {&o1, &o2}, 0.7, box);
  EXPECT_NEAR(v.at(0, 0), 0.7 * 0.6 + 0.3 * (0.2 + 0.4) / 2, 1e-6);
  EXPECT_NEAR(v.at(1, 1), 0.7 * 0.6 + 0.3 * (0.2 + 0.0) / 2, 1e-6);
  // K = 0: the scene layer.
  EXPECT_FLOAT_EQ(IntegratedValues(scene, {}, 0.7, box).at(1, 0), 0.6f);
  // Nothing observed: NaN.
  EXPECT_TRUE(std::isnan(IntegratedValues(scene, {&o1}, 0.7, CellBox{50, 50, 51, 51}).at(50, 50)));
}

TEST(ValueMapTest, FrontierValueIsTheMaximumWithinTheRadius) {
  Raster<float> values(CellBox{0, 0, 30, 30}, std::numeric_limits<float>::quiet_NaN());
  values.at(10, 10) = 0.3f;
  values.at(14, 10) = 0.8f;  // 0.4 m away from (10, 10)
  values.at(17, 10) = 0.95f;  // 0.7 m away
  const Eigen::Vector2d centre(CellCentre(10, kRes), CellCentre(10, kRes));
  EXPECT_FLOAT_EQ(MaxValueWithin(values, centre, 0.5, kRes), 0.8f);
  EXPECT_FLOAT_EQ(MaxValueWithin(values, centre, 0.75, kRes), 0.95f);
  EXPECT_TRUE(std::isnan(MaxValueWithin(values, {2.5, 0.5}, 0.2, kRes)));
}

}  // namespace
}  // namespace sitenav::mapping
