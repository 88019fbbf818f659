// Candidate routes on the sample building (sim/scenes/sample_building.ifc, ingested with the BIM library):
// routes between storeys climb a staircase, candidates are distinct, loopless and cheapest first, their
// numbers add up, and the constraints (avoid, prefer, minimum width) hold. Also the graph validation.
#include "services/route_planner/scene_routes.h"

#include <cmath>
#include <set>

#include "gtest/gtest.h"
#include "services/route_planner/sample_scene_graph.h"

namespace sitenav::planner {
namespace {

const v1::SceneGraph& SampleGraph() { return SampleSceneGraph(); }

RouteQuery Query(const std::string& start, const std::string& target) {
  RouteQuery query;
  query.start_code = start;
  query.target_code = target;
  return query;
}

const SceneRouteGraph& Sample() { return SampleRouteGraph(); }

std::vector<const v1::SceneNode*> Spaces(char letter) {
  std::vector<const v1::SceneNode*> out;
  for (const v1::SceneNode& node : SampleGraph().nodes()) {
    if (node.kind() == v1::SCENE_NODE_KIND_SPATIAL && node.place().code()[0] == letter) out.push_back(&node);
  }
  return out;
}

// What every candidate must satisfy whatever the query.
void ExpectWellFormed(const RoutePlan& plan, const RouteQuery& query) {
  std::set<std::string> sequences;
  for (size_t i = 0; i < plan.candidates.size(); ++i) {
    const v1::Route& r = plan.candidates[i];
    SCOPED_TRACE(r.text());
    ASSERT_GE(r.node_codes_size(), 2);
    EXPECT_EQ(r.node_codes(0), query.start_code);
    EXPECT_EQ(r.node_codes(r.node_codes_size() - 1), query.target_code);
    EXPECT_EQ(std::set<std::string>(r.node_codes().begin(), r.node_codes().end()).size(),
              static_cast<size_t>(r.node_codes_size()))
        << "loop";
    ASSERT_EQ(r.legs_size(), r.node_codes_size() - 1);
    double length = 0;
    uint32_t doors = 0, floors = 0, turns = 0;
    std::string sequence;
    for (int j = 0; j < r.legs_size(); ++j) {
      const v1::RouteLeg& leg = r.legs(j);
      EXPECT_EQ(leg.from_code(), r.node_codes(j));
      EXPECT_EQ(leg.to_code(), r.node_codes(j + 1));
      EXPECT_GT(leg.length_m(), 0);
      length += leg.length_m();
      doors += leg.door_code().empty() ? 0 : 1;
      floors += std::abs(leg.floor_delta());
      turns += std::abs(leg.turn_rad()) > kSharpTurnRad ? 1 : 0;
      EXPECT_EQ(leg.floor_delta(), Sample().FindNode(leg.to_code())->place().storey_index() -
                                       Sample().FindNode(leg.from_code())->place().storey_index());
      sequence += leg.from_code() + "/" + leg.door_code() + "/";
    }
    EXPECT_NEAR(r.length_m(), length, 1e-9);
    EXPECT_EQ(r.door_count(), doors);
    EXPECT_EQ(r.floor_changes(), floors);
    EXPECT_EQ(r.turn_count(), turns);
    EXPECT_GE(r.cost_m(), r.length_m() - 1e-9);
    // Centre, then door and centre per leg.
    EXPECT_EQ(r.waypoints().points_size(), 1 + 2 * r.legs_size());
    for (const v1::Landmark& landmark : r.landmarks()) {
      EXPECT_NE(std::find(r.node_codes().begin(), r.node_codes().end(), landmark.space_code()), r.node_codes().end());
    }
    EXPECT_TRUE(sequences.insert(sequence).second) << "candidate " << i << " repeats another";
    if (i > 0) {
      EXPECT_GE(r.cost_m(), plan.candidates[i - 1].cost_m() - 1e-9);
    }
    EXPECT_EQ(r.route_id(), "route-" + std::to_string(i + 1));
  }
}

TEST(SceneRoutesTest, RoutesBetweenStoreysClimbAStaircase) {
  // Every pair of hallways on different storeys, the H105 -> H205 (seed 000 figure 4c) among them:
  // H101, H102, H105 / H201, H205 / H301, H305.
  int pairs = 0;
  bool seed_pair = false;
  for (const v1::SceneNode* from : Spaces('H')) {
    for (const v1::SceneNode* to : Spaces('H')) {
      const int storeys = to->place().storey_index() - from->place().storey_index();
      if (storeys == 0) continue;
      seed_pair |= from->place().code() == "H105" && to->place().code() == "H205";
      RouteQuery query = Query(from->place().code(), to->place().code());
      auto plan = Sample().Plan(query);
      ASSERT_TRUE(plan.ok()) << plan.status();
      ASSERT_EQ(plan->outcome, v1::ROUTE_PLAN_OUTCOME_SUCCEEDED);
      ASSERT_EQ(plan->candidates.size(), 5u) << query.start_code << " -> " << query.target_code;
      ExpectWellFormed(*plan, query);
      for (const v1::Route& route : plan->candidates) {
        bool staircase = false;
        int climbed = 0;
        for (const v1::RouteLeg& leg : route.legs()) {
          if (leg.access() == v1::ACCESS_TYPE_STAIR) {
            staircase = true;
            EXPECT_EQ(leg.from_code()[0], 'S');
            EXPECT_EQ(leg.to_code()[0], 'S');
          }
          climbed += leg.floor_delta();
        }
        EXPECT_TRUE(staircase) << route.text();
        EXPECT_EQ(climbed, storeys);
        EXPECT_GE(route.cost_m(), route.length_m() + 10.0 * std::abs(storeys) - 1e-9);
        bool stair_landmark = false;
        for (const v1::Landmark& l : route.landmarks()) {
          stair_landmark |= l.element().category() == v1::ELEMENT_CATEGORY_STAIRCASE;
        }
        EXPECT_TRUE(stair_landmark);
      }
      ++pairs;
    }
  }
  EXPECT_GE(pairs, 10);
  EXPECT_TRUE(seed_pair) << "H105 -> H205 is among the pairs";
}

TEST(SceneRoutesTest, CostIsLengthPlusStairAndNarrowDoorTerms) {
  RouteQuery query = Query("R110", "R316");  // classroom on storey 0 to the physics lab on storey 2
  query.k = 8;
  query.costs.stair_cost_m_per_floor = 7.5;
  query.costs.narrow_door_width_m = 1.05;  // every 1.0 m door is narrow now
  query.costs.narrow_door_penalty_m = 3.0;
  auto plan = Sample().Plan(query);
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_EQ(plan->candidates.size(), 8u);
  ExpectWellFormed(*plan, query);
  for (const v1::Route& r : plan->candidates) {
    int narrow = 0;
    for (const v1::RouteLeg& leg : r.legs()) {
      narrow += leg.access() != v1::ACCESS_TYPE_STAIR && leg.passage_width_m() < 1.05 ? 1 : 0;
    }
    EXPECT_NEAR(r.cost_m(), r.length_m() + 7.5 * r.floor_changes() + 3.0 * narrow, 1e-6) << r.text();
  }
}

TEST(SceneRoutesTest, AvoidPreferAndMinimumWidthHold) {
  RouteQuery query = Query("H101", "H205");
  auto plain = Sample().Plan(query);
  ASSERT_TRUE(plain.ok());
  std::set<std::string> stairs_used;
  for (const v1::Route& r : plain->candidates) {
    for (const std::string& code : r.node_codes()) {
      if (code[0] == 'S') stairs_used.insert(code);
    }
  }
  ASSERT_FALSE(stairs_used.empty());

  // Avoiding one staircase of storey 0 leaves the other.
  std::string avoided;
  for (const std::string& code : plain->candidates[0].node_codes()) {
    if (code[0] == 'S' && avoided.empty()) avoided = code;
  }
  query.avoid_codes = {avoided};
  auto avoid = Sample().Plan(query);
  ASSERT_TRUE(avoid.ok()) << avoid.status();
  ASSERT_FALSE(avoid->candidates.empty());
  ExpectWellFormed(*avoid, query);
  for (const v1::Route& r : avoid->candidates) {
    EXPECT_EQ(std::find(r.node_codes().begin(), r.node_codes().end(), avoided), r.node_codes().end()) << r.text();
  }
  // Avoiding both ground-floor staircases leaves no route upstairs.
  query.avoid_codes = {"S106", "S107"};
  auto none = Sample().Plan(query);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->outcome, v1::ROUTE_PLAN_OUTCOME_NO_ROUTE);
  EXPECT_TRUE(none->candidates.empty());

  // Doors can be avoided too.
  const std::string door = plain->candidates[0].legs(0).door_code();
  query.avoid_codes = {door};
  auto no_door = Sample().Plan(query);
  ASSERT_TRUE(no_door.ok());
  for (const v1::Route& r : no_door->candidates) {
    for (const v1::RouteLeg& leg : r.legs()) EXPECT_NE(leg.door_code(), door);
  }

  // A preferred room between the lobby and the east corridor (the library, doors to both): some
  // candidate passes it although none of the plain five does.
  auto passes = [](const RoutePlan& plan, const std::string& code) {
    for (const v1::Route& r : plan.candidates) {
      if (std::find(r.node_codes().begin(), r.node_codes().end(), code) != r.node_codes().end()) return true;
    }
    return false;
  };
  query.avoid_codes.clear();
  query.k = 2;
  auto two = Sample().Plan(query);
  ASSERT_TRUE(two.ok());
  ASSERT_FALSE(passes(*two, "R130"));
  query.prefer_codes = {"R130"};
  auto prefer = Sample().Plan(query);
  ASSERT_TRUE(prefer.ok()) << prefer.status();
  ExpectWellFormed(*prefer, query);
  EXPECT_TRUE(passes(*prefer, "R130"));
  EXPECT_EQ(prefer->candidates.size(), 2u);
  EXPECT_EQ(prefer->candidates[0].text(), two->candidates[0].text()) << "the cheapest stays";
  // The toilets have both doors on the west corridor: no loopless route passes them, so none is made up.
  query.prefer_codes = {"R112"};
  auto dead_end = Sample().Plan(query);
  ASSERT_TRUE(dead_end.ok());
  ExpectWellFormed(*dead_end, query);
  EXPECT_FALSE(passes(*dead_end, "R112"));
  EXPECT_EQ(dead_end->candidates.size(), 2u);
  query.k = 5;

  // Minimum width: no leg narrower than it.
  query.prefer_codes.clear();
  query.start_code = "R110";
  query.target_code = "R314";
  query.costs.min_passage_width_m = 1.0;
  auto wide = Sample().Plan(query);
  ASSERT_TRUE(wide.ok());
  ASSERT_FALSE(wide->candidates.empty());
  for (const v1::Route& r : wide->candidates) {
    for (const v1::RouteLeg& leg : r.legs()) EXPECT_GE(leg.passage_width_m(), 1.0) << r.text();
  }
}

TEST(SceneRoutesTest, SamePlaceAndBadQueries) {
  auto same = Sample().Plan(Query("R230", "R230"));
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->outcome, v1::ROUTE_PLAN_OUTCOME_SAME_PLACE);
  ASSERT_EQ(same->candidates.size(), 1u);
  EXPECT_EQ(same->candidates[0].node_codes_size(), 1);

  auto unknown = Sample().Plan(Query("H999", "R230"));
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("start_code"), std::string::npos);
  RouteQuery bad_k = Query("H101", "R230");
  bad_k.k = 21;
  EXPECT_NE(Sample().Plan(bad_k).status().message().find("k:"), std::string::npos);
  RouteQuery avoid_target = Query("H101", "R230");
  avoid_target.avoid_codes = {"R230"};
  EXPECT_NE(Sample().Plan(avoid_target).status().message().find("avoid_codes[0]"), std::string::npos);
  RouteQuery component = Query("H101", "C105");
  EXPECT_EQ(Sample().Plan(component).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SceneRoutesTest, GraphValidationNamesTheField) {
  v1::SceneGraph graph = SampleGraph();
  graph.mutable_nodes(3)->mutable_place()->set_code(graph.nodes(0).place().code());
  auto dup = SceneRouteGraph::Build(graph);
  EXPECT_NE(dup.status().message().find("nodes[3].place.code: duplicate"), std::string::npos) << dup.status();

  graph = SampleGraph();
  graph.mutable_edges(2)->set_to_code("X1");
  EXPECT_NE(SceneRouteGraph::Build(graph).status().message().find("edges[2].to_code"), std::string::npos);

  graph = SampleGraph();
  graph.mutable_edges(0)->set_length_m(-1);
  EXPECT_NE(SceneRouteGraph::Build(graph).status().message().find("edges[0].length_m"), std::string::npos);

  EXPECT_EQ(SceneRouteGraph::Build(v1::SceneGraph()).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SceneRoutesTest, InlineGraphWithoutLengthsUsesGeometry) {
  // Three rooms in a row; lengths left 0: centre -> via -> centre from the points.
  v1::SceneGraph graph;
  for (int i = 0; i < 3; ++i) {
    v1::SceneNode* node = graph.add_nodes();
    node->mutable_place()->set_code("R10" + std::to_string(i + 1));
    node->set_kind(v1::SCENE_NODE_KIND_SPATIAL);
    node->mutable_position()->set_x_m(10.0 * i);
  }
  for (int i = 0; i < 2; ++i) {
    v1::SceneEdge* edge = graph.add_edges();
    edge->set_kind(v1::SCENE_EDGE_KIND_ACCESSIBILITY);
    edge->set_from_code("R10" + std::to_string(i + 1));
    edge->set_to_code("R10" + std::to_string(i + 2));
    edge->set_door_code("D" + std::to_string(i + 1));
    edge->mutable_via_point()->set_x_m(10.0 * i + 5);
    edge->mutable_via_point()->set_y_m(i == 0 ? 0.0 : 5.0);  // the second door is off the straight line
  }
  auto built = SceneRouteGraph::Build(graph);
  ASSERT_TRUE(built.ok()) << built.status();
  auto plan = built->Plan(Query("R101", "R103"));
  ASSERT_TRUE(plan.ok());
  ASSERT_EQ(plan->candidates.size(), 1u);
  EXPECT_NEAR(plan->candidates[0].length_m(), 10.0 + 2 * std::hypot(5.0, 5.0), 1e-9);
  // Heading east into R110, then towards the second door at 45 degrees left.
  EXPECT_NEAR(plan->candidates[0].legs(1).turn_rad(), M_PI / 4, 1e-9);
}

}  // namespace
}  // namespace sitenav::planner
