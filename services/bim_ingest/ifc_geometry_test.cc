#include "services/bim_ingest/ifc_geometry.h"

#include <cmath>

#include "gtest/gtest.h"

namespace sitenav::bim::internal {
namespace {

using Eigen::Affine3d;
using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;

void ExpectNear(const Vector3d& a, const Vector3d& b, double tolerance = 1e-9) {
  EXPECT_LT((a - b).norm(), tolerance) << a.transpose() << " vs " << b.transpose();
}

bool Orthonormal(const Affine3d& frame) {
  const Eigen::Matrix3d r = frame.linear();
  return (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-9 && std::abs(r.determinant() - 1) < 1e-9;
}

double Area(const std::vector<Polygon2>& polygons) {
  Footprint f;
  f.polygons = polygons;
  return f.Area();
}

TEST(IfcGeometryTest, AxisPlacementDefaultsAndOrthonormalisation) {
  // No Axis and no RefDirection: the identity rotation at the origin given.
  Affine3d identity = AxisPlacement(Vector3d(1, 2, 3), std::nullopt, std::nullopt);
  EXPECT_TRUE(identity.linear().isIdentity(1e-12));
  ExpectNear(identity.translation(), Vector3d(1, 2, 3));

  // RefDirection not orthogonal to Axis: its component along Axis is removed.
  Affine3d tilted = AxisPlacement(Vector3d::Zero(), Vector3d(0, 0, 2), Vector3d(1, 1, 5));
  EXPECT_TRUE(Orthonormal(tilted));
  ExpectNear(tilted.linear().col(0), Vector3d(1, 1, 0).normalized());
  ExpectNear(tilted.linear().col(1), Vector3d(-1, 1, 0).normalized());

  // Axis along +X without RefDirection: X falls back to +Y (the IFC FirstProjAxis rule).
  Affine3d along_x = AxisPlacement(Vector3d::Zero(), Vector3d(1, 0, 0), std::nullopt);
  EXPECT_TRUE(Orthonormal(along_x));
  ExpectNear(along_x.linear().col(0), Vector3d(0, 1, 0));

  // RefDirection parallel to Axis, zero and non-finite vectors: defaults, still a rotation.
  EXPECT_TRUE(Orthonormal(AxisPlacement(Vector3d::Zero(), Vector3d(0, 0, 1), Vector3d(0, 0, -3))));
  EXPECT_TRUE(Orthonormal(AxisPlacement(Vector3d::Zero(), Vector3d(0, 0, 0), Vector3d(0, 0, 0))));
  Affine3d bad = AxisPlacement(Vector3d(NAN, 0, 0), Vector3d(INFINITY, 0, 1), Vector3d(NAN, 1, 0));
  EXPECT_TRUE(Orthonormal(bad));
  EXPECT_TRUE(bad.translation().allFinite());
}

TEST(IfcGeometryTest, PlacementsCompose) {
  // A storey 3 m up, a room turned 90 degrees about Z at (10, 0), a door 2 m along the room's X.
  Affine3d storey = AxisPlacement(Vector3d(0, 0, 3), std::nullopt, std::nullopt);
  Affine3d room = AxisPlacement(Vector3d(10, 0, 0), Vector3d::UnitZ(), Vector3d(0, 1, 0));
  Affine3d door = AxisPlacement(Vector3d(2, 0, 0), Vector3d::UnitZ(), Vector3d(0, 1, 0));
  Affine3d world = storey * room * door;
  ExpectNear(world * Vector3d::Zero(), Vector3d(10, 2, 3));
  // Two quarter turns make a half turn.
  ExpectNear(world.linear().col(0), Vector3d(-1, 0, 0));
  EXPECT_TRUE(Orthonormal(world));
}

TEST(IfcGeometryTest, CartesianTransformScalesAndMirrors) {
  Affine3d scaled = CartesianTransform(Vector3d(1, 0, 0), Vector3d(0, 1, 0), std::nullopt, std::nullopt, 2, 2, 2);
  ExpectNear(scaled * Vector3d(1, 0, 0), Vector3d(1, 2, 0));
  ExpectNear(scaled * Vector3d(0, 1, 0), Vector3d(-1, 0, 0));
  // Axis2 against Z x X: a mirror, kept as written.
  Affine3d mirror = CartesianTransform(Vector3d::Zero(), Vector3d(1, 0, 0), Vector3d(0, -1, 0), Vector3d(0, 0, 1), 1, 1, 1);
  EXPECT_NEAR(mirror.linear().determinant(), -1, 1e-12);
  // Non-uniform scales (IfcCartesianTransformationOperator3DnonUniform).
  Affine3d stretched = CartesianTransform(Vector3d::Zero(), std::nullopt, std::nullopt, std::nullopt, 1, 2, 3);
  ExpectNear(stretched * Vector3d(1, 1, 1), Vector3d(1, 2, 3));
}

TEST(IfcGeometryTest, RingsAreaContainmentAndCleaning) {
  Ring2 square = {{0, 0}, {2, 0}, {2, 2}, {0, 2}};
  EXPECT_DOUBLE_EQ(SignedArea(square), 4);
  Ring2 clockwise(square.rbegin(), square.rend());
  EXPECT_DOUBLE_EQ(SignedArea(clockwise), -4);
  EXPECT_TRUE(RingContains(square, {1, 1}));
  EXPECT_FALSE(RingContains(square, {3, 1}));

  // The closing copy of the first point and repeated points go; a sliver is not a ring.
  Ring2 closed = {{0, 0}, {2, 0}, {2, 0}, {2, 2}, {0, 2}, {0, 0}};
  EXPECT_TRUE(CleanRing(&closed, 1e-6));
  EXPECT_EQ(closed.size(), 4u);
  Ring2 sliver = {{0, 0}, {1, 0}, {2, 0}};
  EXPECT_FALSE(CleanRing(&sliver, 1e-6));
  Ring2 with_nan = {{0, 0}, {NAN, 1}, {1, 0}, {1, 1}};
  EXPECT_TRUE(CleanRing(&with_nan, 1e-6));
  EXPECT_EQ(with_nan.size(), 3u);

  // Normalising orients the outer ring counter-clockwise and holes clockwise.
  Polygon2 polygon{clockwise, {{{0.5, 0.5}, {1, 0.5}, {1, 1}}}};
  ASSERT_TRUE(NormalizePolygon(&polygon, 1e-6));
  EXPECT_GT(SignedArea(polygon.outer), 0);
  EXPECT_LT(SignedArea(polygon.holes[0]), 0);
}

TEST(IfcGeometryTest, FootprintWithHoles) {
  // A 10 x 10 square with a 2 x 2 hole at (1..3, 1..3), and a separate 1 x 1 square at (20, 0).
  Footprint f;
  f.polygons.push_back({{{0, 0}, {10, 0}, {10, 10}, {0, 10}}, {{{1, 1}, {1, 3}, {3, 3}, {3, 1}}}});
  f.polygons.push_back({{{20, 0}, {21, 0}, {21, 1}, {20, 1}}, {}});
  EXPECT_DOUBLE_EQ(f.Area(), 100 - 4 + 1);
  EXPECT_TRUE(f.Contains({5, 5}));
  EXPECT_FALSE(f.Contains({2, 2}));  // in the hole
  EXPECT_TRUE(f.Contains({20.5, 0.5}));
  EXPECT_FALSE(f.Contains({15, 5}));
  // Centroid: (100 * (5,5) - 4 * (2,2) + 1 * (20.5,0.5)) / 97.
  const Vector2d expected = (100 * Vector2d(5, 5) - 4 * Vector2d(2, 2) + Vector2d(20.5, 0.5)) / 97;
  EXPECT_LT((f.Centroid() - expected).norm(), 1e-9);
  // Holes count against the area whatever their orientation (hand-made polygons).
  Footprint reversed;
  reversed.polygons.push_back({{{0, 0}, {0, 10}, {10, 10}, {10, 0}}, {{{1, 1}, {3, 1}, {3, 3}, {1, 3}}}});
  EXPECT_DOUBLE_EQ(reversed.Area(), 96);
  EXPECT_LT((reversed.Centroid() - (100 * Vector2d(5, 5) - 4 * Vector2d(2, 2)) / 96).norm(), 1e-9);
  EXPECT_TRUE(Footprint().Centroid().isZero());
  EXPECT_EQ(Footprint().Area(), 0);
}

TEST(IfcGeometryTest, ArcsAndCircles) {
  Ring2 arc;
  AppendArc({1, 1}, 2, 0, kPi / 2, &arc);
  ASSERT_GE(arc.size(), 3u);
  EXPECT_LT((arc.front() - Vector2d(3, 1)).norm(), 1e-12);
  EXPECT_LT((arc.back() - Vector2d(1, 3)).norm(), 1e-12);
  for (const Vector2d& p : arc) EXPECT_NEAR((p - Vector2d(1, 1)).norm(), 2, 1e-12);
  // A full circle's polygon area approaches pi r^2.
  Ring2 circle;
  AppendArc({0, 0}, 1, 0, 2 * kPi, &circle);
  ASSERT_TRUE(CleanRing(&circle, 1e-9));
  EXPECT_NEAR(SignedArea(circle), kPi, 0.03);
  // Clockwise when end < start; a hostile sweep is bounded.
  Ring2 cw;
  AppendArc({0, 0}, 1, kPi / 2, 0, &cw);
  EXPECT_LT((cw.back() - Vector2d(1, 0)).norm(), 1e-12);
  Ring2 huge;
  AppendArc({0, 0}, 1, 0, 1e300, &huge);
  EXPECT_LE(huge.size(), 4097u);

  auto c = CircleThrough({1, 0}, {0, 1}, {-1, 0});
  ASSERT_TRUE(c.has_value());
  EXPECT_LT(c->first.norm(), 1e-12);
  EXPECT_NEAR(c->second, 1, 1e-12);
  EXPECT_FALSE(CircleThrough({0, 0}, {1, 1}, {2, 2}).has_value());
}

TEST(IfcGeometryTest, PrismsProjectToTheirPlan) {
  // An L-shaped profile (area 3) extruded up, down (against its normal) and sideways.
  Polygon2 l_shape{{{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}}, {}};
  const Affine3d at = AxisPlacement(Vector3d(5, 5, 1), std::nullopt, std::nullopt);
  EXPECT_NEAR(Area(ProjectShell(PrismFaces(l_shape, at, Vector3d(0, 0, 3)), 1e-6)), 3, 1e-9);
  EXPECT_NEAR(Area(ProjectShell(PrismFaces(l_shape, at, Vector3d(0, 0, -3)), 1e-6)), 3, 1e-9);
  std::vector<Polygon2> plan = ProjectShell(PrismFaces(l_shape, at, Vector3d(0, 0, 3)), 1e-6);
  ASSERT_EQ(plan.size(), 1u);
  EXPECT_EQ(plan[0].outer.size(), 6u);

  // The L standing in the XZ plane, swept 0.5 m along -Y: a 2 x 0.5 rectangle in plan.
  const Affine3d standing = AxisPlacement(Vector3d::Zero(), Vector3d(0, -1, 0), Vector3d(1, 0, 0));
  std::vector<Polygon2> side = ProjectShell(PrismFaces(l_shape, standing, Vector3d(0, -0.5, 0)), 1e-6);
  EXPECT_NEAR(Area(side), 1.0, 1e-9);
  ASSERT_EQ(side.size(), 1u);

  // A profile with a void keeps it in plan.
  Polygon2 frame{{{0, 0}, {4, 0}, {4, 4}, {0, 4}}, {{{1, 1}, {3, 1}, {3, 3}, {1, 3}}}};
  ASSERT_TRUE(NormalizePolygon(&frame, 1e-9));
  std::vector<Polygon2> framed = ProjectShell(PrismFaces(frame, Affine3d::Identity(), Vector3d(0, 0, 1)), 1e-6);
  EXPECT_NEAR(Area(framed), 12, 1e-9);
  ASSERT_EQ(framed.size(), 1u);
  EXPECT_EQ(framed[0].holes.size(), 1u);
}

TEST(IfcGeometryTest, ShellsOrientedAnyWayGiveTheirPlan) {
  // A 2 x 3 x 1 box whose faces are written with random orientations (as in Revit surface models).
  const Vector3d p[8] = {{0, 0, 0}, {2, 0, 0}, {2, 3, 0}, {0, 3, 0}, {0, 0, 1}, {2, 0, 1}, {2, 3, 1}, {0, 3, 1}};
  std::vector<Face3> faces = {
      {{p[0], p[1], p[2], p[3]}, {}},  // bottom, normal up (wrong)
      {{p[4], p[5], p[6], p[7]}, {}},  // top, normal up
      {{p[0], p[1], p[5], p[4]}, {}},  // front, -Y (right)
      {{p[1], p[2], p[6], p[5]}, {}},  // right, +X
      {{p[2], p[3], p[7], p[6]}, {}},  // back, +Y
      {{p[0], p[4], p[7], p[3]}, {}},  // left, wrong
  };
  std::vector<Polygon2> plan = ProjectShell(faces, 1e-6);
  EXPECT_NEAR(Area(plan), 6, 1e-9);
  ASSERT_EQ(plan.size(), 1u);
  // Consistently inward: the same plan.
  for (Face3& face : faces) std::reverse(face.outer.begin(), face.outer.end());
  EXPECT_NEAR(Area(ProjectShell(faces, 1e-6)), 6, 1e-9);
  // An open shell (a floor alone), non-finite faces and nothing at all.
  EXPECT_NEAR(Area(ProjectShell({{{p[0], p[1], p[2], p[3]}, {}}}, 1e-6)), 6, 1e-9);
  EXPECT_TRUE(ProjectShell({{{Vector3d(NAN, 0, 0), p[1], p[2]}, {}}}, 1e-6).empty());
  EXPECT_TRUE(ProjectShell({}, 1e-6).empty());
}

TEST(IfcGeometryTest, TilesMergeIntoOutlines) {
  // Two unit squares sharing an edge: one 2 x 1 rectangle.
  std::vector<Polygon2> two = MergeTiles({{{{0, 0}, {1, 0}, {1, 1}, {0, 1}}, {}}, {{{1, 0}, {2, 0}, {2, 1}, {1, 1}}, {}}}, 1e-6);
  ASSERT_EQ(two.size(), 1u);
  EXPECT_NEAR(SignedArea(two[0].outer), 2, 1e-12);
  EXPECT_EQ(two[0].outer.size(), 6u);  // the vertices at x = 1 stay (collinear, harmless)

  // A T-junction: a 2 x 2 square beside two 1 x 1 squares stacked along its edge.
  std::vector<Polygon2> t = MergeTiles({{{{0, 0}, {2, 0}, {2, 2}, {0, 2}}, {}},
                                        {{{2, 0}, {3, 0}, {3, 1}, {2, 1}}, {}},
                                        {{{2, 1}, {3, 1}, {3, 2}, {2, 2}}, {}}},
                                       1e-6);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR(SignedArea(t[0].outer), 6, 1e-12);

  // Four tiles around a hole: one polygon with one hole.
  std::vector<Polygon2> ring = MergeTiles({{{{0, 0}, {3, 0}, {3, 1}, {0, 1}}, {}},
                                           {{{0, 2}, {3, 2}, {3, 3}, {0, 3}}, {}},
                                           {{{0, 1}, {1, 1}, {1, 2}, {0, 2}}, {}},
                                           {{{2, 1}, {3, 1}, {3, 2}, {2, 2}}, {}}},
                                          1e-6);
  ASSERT_EQ(ring.size(), 1u);
  ASSERT_EQ(ring[0].holes.size(), 1u);
  EXPECT_NEAR(Area(ring), 8, 1e-12);

  // Squares touching at one corner stay two polygons; disjoint ones are kept as they are.
  std::vector<Polygon2> corner = MergeTiles({{{{0, 0}, {1, 0}, {1, 1}, {0, 1}}, {}}, {{{1, 1}, {2, 1}, {2, 2}, {1, 2}}, {}}}, 1e-6);
  EXPECT_EQ(corner.size(), 2u);
  EXPECT_NEAR(Area(corner), 2, 1e-12);
  std::vector<Polygon2> overlapping =
      MergeTiles({{{{0, 0}, {2, 0}, {2, 2}, {0, 2}}, {}}, {{{1, 1}, {3, 1}, {3, 3}, {1, 3}}, {}}}, 1e-6);
  EXPECT_EQ(overlapping.size(), 2u);
}

TEST(IfcGeometryTest, ExtentInStripIsTheWallWhereTheDoorIs) {
  // An L-shaped wall: 0.2 m thick along X for 4 m, then 3 m up along Y at its end.
  Footprint wall;
  wall.polygons.push_back({{{0, 0}, {4, 0}, {4, 3}, {3.8, 3}, {3.8, 0.2}, {0, 0.2}}, {}});
  auto strip = ExtentInStrip(wall, Vector2d::UnitX(), 1.5, 2.5, Vector2d::UnitY());
  ASSERT_TRUE(strip.has_value());
  EXPECT_NEAR(strip->first, 0, 1e-12);
  EXPECT_NEAR(strip->second, 0.2, 1e-12);
  // Across the whole L the extent is the L's; beside it, nothing.
  EXPECT_NEAR(ExtentInStrip(wall, Vector2d::UnitX(), 0, 4, Vector2d::UnitY())->second, 3, 1e-12);
  EXPECT_FALSE(ExtentInStrip(wall, Vector2d::UnitX(), 5, 6, Vector2d::UnitY()).has_value());
}

TEST(IfcGeometryTest, MinimumWidthIsAWallsThickness) {
  // A 5 m x 0.3 m wall turned 30 degrees.
  const double a = kPi / 6;
  const Vector2d u(std::cos(a), std::sin(a));
  const Vector2d v(-std::sin(a), std::cos(a));
  std::vector<Vector2d> wall = {Vector2d::Zero(), 5 * u, 5 * u + 0.3 * v, 0.3 * v};
  EXPECT_NEAR(MinimumWidth(wall), 0.3, 1e-9);
  EXPECT_EQ(MinimumWidth({{0, 0}, {1, 1}}), 0);
  EXPECT_EQ(MinimumWidth({{0, 0}, {1, 1}, {2, 2}}), 0);
}

}  // namespace
}  // namespace sitenav::bim::internal
