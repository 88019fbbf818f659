// The scene graph on a small building made by hand: two storeys, a corridor, rooms, a staircase with a
// stair, doors without space boundaries (found by geometry) and one with three bounded spaces.
#include "services/bim_ingest/scene_graph.h"

#include <algorithm>
#include <regex>
#include <set>

#include "gtest/gtest.h"

namespace sitenav::bim {
namespace {

Footprint Rect(double x0, double y0, double x1, double y1) {
  Footprint f;
  f.polygons.push_back({{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, {}});
  return f;
}

Solid MakeSolid(const Footprint& f, double z_min, double z_max) {
  Solid solid;
  solid.has_geometry = true;
  solid.footprint = f;
  solid.z_min_m = z_min;
  solid.z_max_m = z_max;
  return solid;
}

class Builder {
 public:
  Builder() {
    model_.storeys.push_back({Identity(1, "EG"), 0.0});
    model_.storeys.push_back({Identity(2, "OG"), 3.0});
  }
  int AddSpace(int storey, const Footprint& f, const std::string& name = "", const std::string& long_name = "") {
    Space s;
    s.id = Identity(next_id_++, name, long_name);
    s.storey = storey;
    s.solid = MakeSolid(f, model_.storeys[storey].elevation_m, model_.storeys[storey].elevation_m + 2.8);
    model_.spaces.push_back(s);
    return static_cast<int>(model_.spaces.size()) - 1;
  }
  int AddDoor(int storey, double x, double y, double nx, double ny, double width = 0.9) {
    model_.doors.push_back(MakeOpening(storey, x, y, nx, ny, width));
    return static_cast<int>(model_.doors.size()) - 1;
  }
  void AddWindow(int storey, double x, double y, double nx, double ny) {
    model_.windows.push_back(MakeOpening(storey, x, y, nx, ny, 1.2));
  }
  void AddColumn(int storey, double x, double y) {
    Element c;
    c.id = Identity(next_id_++, "Column");
    c.storey = storey;
    c.solid = MakeSolid(Rect(x - 0.15, y - 0.15, x + 0.15, y + 0.15), 0.0, 3.0);
    model_.columns.push_back(c);
  }
  void AddStair(int storey, const Footprint& f) {
    Stair stair;
    stair.id = Identity(next_id_++, "Stair");
    stair.storey = storey;
    Element flight;
    flight.id = Identity(next_id_++, "Flight");
    flight.storey = storey;
    flight.solid = MakeSolid(f, model_.storeys[storey].elevation_m, model_.storeys[storey].elevation_m + 3.0);
    stair.flights.push_back(flight);
    stair.solid = flight.solid;  // as ReadBuildingModel does for a stair without geometry of its own
    model_.stairs.push_back(stair);
  }
  void AddSlab(int storey, const Footprint& f) {
    Element slab;
    slab.id = Identity(next_id_++, "Slab");
    slab.storey = storey;
    slab.solid = MakeSolid(f, model_.storeys[storey].elevation_m - 0.2, model_.storeys[storey].elevation_m);
    model_.slabs.push_back(slab);
  }
  void Bound(int space, int door) {
    model_.space_boundaries.push_back({space, model_.doors[door].id.step_id, "IFCDOOR", false, false, 1});
  }
  BuildingModel& model() { return model_; }

 private:
  IfcIdentity Identity(uint64_t id, const std::string& name, const std::string& long_name = "") {
    IfcIdentity identity;
    identity.step_id = id;
    identity.line = static_cast<int>(id);
    identity.name = name;
    identity.long_name = long_name;
    return identity;
  }
  Opening MakeOpening(int storey, double x, double y, double nx, double ny, double width) {
    Opening o;
    o.id = Identity(next_id_++, "Opening");
    o.storey = storey;
    o.position = {x, y, model_.storeys[storey].elevation_m};
    o.normal = {nx, ny};
    o.width_m = width;
    o.height_m = 2.1;
    o.has_geometry = true;
    return o;
  }
  BuildingModel model_;
  uint64_t next_id_ = 100;
};

struct Fixture {
  Builder b;
  int corridor0, r1, r2, r3, stairs0, r4, corridor1, stairs1, r5;
  int d_three;
  Fixture() {
    corridor0 = b.AddSpace(0, Rect(0, 4, 20, 6));  // no name: a hallway by shape and doors
    r1 = b.AddSpace(0, Rect(0, 6.2, 5, 11), "101", "Klassenzimmer");
    r2 = b.AddSpace(0, Rect(5.2, 6.2, 10, 11), "102", "Labor");
    r3 = b.AddSpace(0, Rect(10.2, 6.2, 15, 11), "103", "Office");
    stairs0 = b.AddSpace(0, Rect(15.2, 6.2, 20, 11), "104", "");  // a staircase because a stair stands in it
    r4 = b.AddSpace(0, Rect(0, 0, 10, 3.8), "105", "Kitchen");
    corridor1 = b.AddSpace(1, Rect(0, 4, 20, 6), "201", "Flur");
    stairs1 = b.AddSpace(1, Rect(15.2, 6.2, 20, 11), "202", "Treppenhaus");
    r5 = b.AddSpace(1, Rect(0, 6.2, 10, 11), "203", "Seminar");
    b.AddStair(0, Rect(16, 7, 19, 10));
    b.AddDoor(0, 2.5, 6.1, 0, 1);
    b.AddDoor(0, 7.5, 6.1, 0, 1);
    b.AddDoor(0, 12.5, 6.1, 0, -1);   // the normal's sign does not matter
    b.AddDoor(0, 17.5, 6.1, 0, 1, 1.2);
    b.AddDoor(0, 0.0, 5.0, 1, 0);     // exterior door at the corridor's end: an exit
    b.AddDoor(1, 17.5, 6.1, 0, 1);
    b.AddDoor(1, 5.0, 6.1, 0, 1);
    // A door the space boundaries give three spaces (r4 wrongly among them); the probes pick the two.
    d_three = b.AddDoor(0, 5.0, 3.9, 0, 1);
    b.Bound(r4, d_three);
    b.Bound(corridor0, d_three);
    b.Bound(r1, d_three);
    b.AddWindow(0, 2.5, 11.0, 0, 1);
    b.AddColumn(0, 10.0, 5.0);   // in the corridor
    b.AddColumn(0, 5.1, 8.5);    // in the wall between r1 and r2
  }
};

TEST(SceneGraphTest, KindsFromNamesStairsAndShape) {
  Fixture f;
  SceneGraph g = BuildSceneGraph(f.b.model());
  EXPECT_EQ(g.space_kinds[f.corridor0], SpaceKind::kHallway);
  EXPECT_EQ(g.space_kinds[f.corridor1], SpaceKind::kHallway);
  EXPECT_EQ(g.space_kinds[f.stairs0], SpaceKind::kStaircase);
  EXPECT_EQ(g.space_kinds[f.stairs1], SpaceKind::kStaircase);
  for (int room : {f.r1, f.r2, f.r3, f.r4, f.r5}) EXPECT_EQ(g.space_kinds[room], SpaceKind::kRoom) << room;
}

TEST(SceneGraphTest, DoorsJoinTheSpacesOnBothSides) {
  Fixture f;
  SceneGraph g = BuildSceneGraph(f.b.model());
  std::set<std::pair<int, int>> pairs;
  int exits = 0;
  for (const DoorConnection& c : g.connections) {
    if (c.space_b < 0) {
      ++exits;
      EXPECT_EQ(c.space_a, f.corridor0);
      continue;
    }
    pairs.insert({std::min(c.space_a, c.space_b), std::max(c.space_a, c.space_b)});
  }
  EXPECT_EQ(exits, 1);
  auto has = [&pairs](int a, int b) { return pairs.count({std::min(a, b), std::max(a, b)}) == 1; };
  EXPECT_TRUE(has(f.r1, f.corridor0));
  EXPECT_TRUE(has(f.r2, f.corridor0));
  EXPECT_TRUE(has(f.r3, f.corridor0));
  EXPECT_TRUE(has(f.stairs0, f.corridor0));
  EXPECT_TRUE(has(f.stairs1, f.corridor1));
  EXPECT_TRUE(has(f.r5, f.corridor1));
  // The three-space door joins the two its opening joins, not r1.
  EXPECT_TRUE(has(f.r4, f.corridor0));
  EXPECT_FALSE(has(f.r4, f.r1));
  EXPECT_FALSE(has(f.r1, f.corridor1));  // different storeys never meet through a door
  ASSERT_EQ(g.stair_connections.size(), 1u);
  EXPECT_EQ(g.stair_connections[0].space_lower, f.stairs0);
  EXPECT_EQ(g.stair_connections[0].space_upper, f.stairs1);
}

TEST(SceneGraphTest, EverySpaceReachesEveryOther) {
  Fixture f;
  SceneGraph g = BuildSceneGraph(f.b.model());
  std::vector<int> components = SpaceComponents(g, static_cast<int>(f.b.model().spaces.size()));
  for (int c : components) EXPECT_EQ(c, 0);
  // Without the stair the upper storey is a component of its own.
  g.edges.erase(std::remove_if(g.edges.begin(), g.edges.end(), [](const SceneEdge& e) { return e.is_stair; }),
                g.edges.end());
  components = SpaceComponents(g, static_cast<int>(f.b.model().spaces.size()));
  EXPECT_EQ(components[f.corridor0], 0);
  EXPECT_EQ(components[f.corridor1], 1);
  EXPECT_EQ(components[f.r5], 1);
}

TEST(SceneGraphTest, CodesAreTypeFloorIdUniqueAndDeterministic) {
  Fixture f;
  SceneGraph g = BuildSceneGraph(f.b.model());
  std::regex pattern("[RHSDWC][0-9][0-9]{2,}");
  std::set<std::string> all;
  for (const auto* codes : {&g.space_codes, &g.door_codes, &g.window_codes, &g.column_codes}) {
    for (const std::string& code : *codes) {
      EXPECT_TRUE(std::regex_match(code, pattern)) << code;
      EXPECT_TRUE(all.insert(code).second) << "duplicate " << code;
    }
  }
  EXPECT_EQ(g.space_codes[f.corridor0].substr(0, 2), "H1");
  EXPECT_EQ(g.space_codes[f.stairs1].substr(0, 2), "S2");
  EXPECT_EQ(g.space_codes[f.r5].substr(0, 2), "R2");
  // The same building with its spaces listed in another order gets the same code per space.
  Fixture shuffled;
  BuildingModel& model = shuffled.b.model();
  std::vector<int> order(model.spaces.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(order.size() - 1 - i);
  std::vector<Space> reversed;
  for (int i : order) reversed.push_back(model.spaces[i]);
  model.spaces = reversed;
  for (SpaceBoundary& boundary : model.space_boundaries) boundary.space = static_cast<int>(order.size()) - 1 - boundary.space;
  SceneGraph h = BuildSceneGraph(model);
  for (size_t i = 0; i < order.size(); ++i) EXPECT_EQ(h.space_codes[order.size() - 1 - i], g.space_codes[i]);
}

TEST(SceneGraphTest, WindowsAndColumnsAreIncludedInTheirSpaces) {
  Fixture f;
  SceneGraph g = BuildSceneGraph(f.b.model());
  ASSERT_EQ(g.window_space.size(), 1u);
  EXPECT_EQ(g.window_space[0], f.r1);
  ASSERT_EQ(g.column_space.size(), 2u);
  EXPECT_EQ(g.column_space[0], f.corridor0);
  EXPECT_TRUE(g.column_space[1] == f.r1 || g.column_space[1] == f.r2) << g.column_space[1];
  int inclusion = 0;
  for (const SceneEdge& e : g.edges) inclusion += e.kind == EdgeKind::kInclusion ? 1 : 0;
  EXPECT_EQ(inclusion, 3);
  // Nodes: spaces, then windows, then columns, each with its code.
  EXPECT_EQ(g.nodes.size(), f.b.model().spaces.size() + 3);
  EXPECT_EQ(g.nodes[f.b.model().spaces.size()].letter, 'W');
  EXPECT_EQ(g.nodes.back().letter, 'C');
}

TEST(SceneGraphTest, ExitsLeadOutsideUnlessTheFarSideIsOnTheFloorSlab) {
  Fixture f;
  f.b.AddSlab(0, Rect(0, 0, 20, 11));
  // South of the corridor between x = 10 and 20 lies slab but no space (a landing).
  const int landing_door = f.b.AddDoor(0, 15.0, 3.9, 0, 1);
  SceneGraph g = BuildSceneGraph(f.b.model());
  int outside = 0;
  int inside = 0;
  for (const DoorConnection& c : g.connections) {
    if (c.space_b >= 0) continue;
    EXPECT_EQ(c.space_a, f.corridor0);
    if (c.to_outside) {
      ++outside;
      EXPECT_NE(c.door, landing_door);
    } else {
      ++inside;
      EXPECT_EQ(c.door, landing_door);
    }
  }
  EXPECT_EQ(outside, 1);
  EXPECT_EQ(inside, 1);
}

TEST(SceneGraphTest, InteriorPointOfAnLShapeIsInsideAndClearOfItsWalls) {
  Footprint l_shape;
  l_shape.polygons.push_back({{{0, 0}, {10, 0}, {10, 2}, {2, 2}, {2, 10}, {0, 10}}, {}});
  // The centroid (about 2.8, 2.8) lies outside this L.
  EXPECT_FALSE(l_shape.Contains(l_shape.Centroid()));
  Eigen::Vector2d p = InteriorPoint(l_shape);
  EXPECT_TRUE(l_shape.Contains(p)) << p.transpose();
  EXPECT_GT(std::min({p.x(), p.y(), 2.0 - std::min(p.x(), p.y())}), 0.7) << p.transpose();
  // A convex room keeps its centroid.
  Footprint square = Rect(0, 0, 4, 4);
  EXPECT_TRUE(InteriorPoint(square).isApprox(Eigen::Vector2d(2, 2), 1e-9));
}

TEST(SceneGraphTest, ADoorInNoSpaceIsAWarningNotAnEdge) {
  Fixture f;
  f.b.AddDoor(0, 100, 100, 1, 0);
  SceneGraph g = BuildSceneGraph(f.b.model());
  ASSERT_FALSE(g.warnings.empty());
  EXPECT_NE(g.warnings.back().find("joins no space"), std::string::npos);
}

}  // namespace
}  // namespace sitenav::bim
