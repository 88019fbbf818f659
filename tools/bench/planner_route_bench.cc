// Scene-graph route planning, K = 5 candidates (A* + Yen's K shortest loopless paths, the whole
// SceneRouteGraph::Plan: costs, search, routes with legs, turns, landmarks and text), medians of --runs
// on the sample building and on a generated building graph of 1,000 spatial nodes, with the ratio to
// the issue 6 target (under 5 ms).
//
//   build/bin/planner_route_bench [--runs=N]
//
// The generated building: 5 storeys of 200 spaces each. Per storey a grid of 4 corridors x 10 hallway
// segments joined by open passages, 4 rooms off each segment (one door; every second room also has a
// door to the next room), columns and windows in the rooms, and 4 staircases joining the storeys.
// Queries run from a room at one end of the ground floor to a room at the other end of the top floor.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "common/file.h"
#include "services/bim_ingest/ingest.h"
#include "services/route_planner/scene_routes.h"

namespace {

using sitenav::planner::RoutePlan;
using sitenav::planner::RouteQuery;
using sitenav::planner::SceneRouteGraph;
namespace v1 = sitenav::v1;

constexpr double kTargetMs = 5.0;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

v1::SceneNode* AddNode(v1::SceneGraph& g, const std::string& code, int storey, double x, double y, bool spatial) {
  v1::SceneNode* node = g.add_nodes();
  node->mutable_place()->set_code(code);
  node->mutable_place()->set_storey_index(storey);
  node->set_kind(spatial ? v1::SCENE_NODE_KIND_SPATIAL : v1::SCENE_NODE_KIND_COMPONENT);
  node->mutable_position()->set_x_m(x);
  node->mutable_position()->set_y_m(y);
  node->mutable_position()->set_z_m(3.5 * storey);
  return node;
}

void AddAccess(v1::SceneGraph& g, const v1::SceneNode& a, const v1::SceneNode& b, const std::string& door, double width,
               v1::AccessType access, int floor_delta) {
  v1::SceneEdge* e = g.add_edges();
  e->set_kind(v1::SCENE_EDGE_KIND_ACCESSIBILITY);
  e->set_from_code(a.place().code());
  e->set_to_code(b.place().code());
  e->set_door_code(door);
  e->set_access(access);
  e->set_passage_width_m(width);
  e->set_floor_delta(floor_delta);
  v1::Point3* via = e->mutable_via_point();
  via->set_x_m(0.5 * (a.position().x_m() + b.position().x_m()));
  via->set_y_m(0.5 * (a.position().y_m() + b.position().y_m()));
  via->set_z_m(std::min(a.position().z_m(), b.position().z_m()));
}

v1::SceneGraph GeneratedBuilding(int storeys, int corridors, int segments, int rooms_per_segment) {
  v1::SceneGraph g;
  int door = 0, component = 0;
  std::vector<std::vector<std::vector<int>>> hall(storeys, std::vector<std::vector<int>>(corridors, std::vector<int>(segments)));
  for (int s = 0; s < storeys; ++s) {
    for (int c = 0; c < corridors; ++c) {
      for (int k = 0; k < segments; ++k) {
        const double x = 8.0 * k, y = 20.0 * c;
        hall[s][c][k] = g.nodes_size();
        AddNode(g, "H" + std::to_string((s + 1) * 10000 + c * 100 + k), s, x, y, true);
        int previous_room = -1;
        for (int r = 0; r < rooms_per_segment; ++r) {
          const double rx = x + (r % 2 == 0 ? -2.0 : 2.0), ry = y + (r < 2 ? 5.0 : -5.0);
          const int room = g.nodes_size();
          AddNode(g, "R" + std::to_string((s + 1) * 10000 + c * 100 + k * 4 + r + 5000), s, rx, ry, true);
          AddAccess(g, g.nodes(hall[s][c][k]), g.nodes(room), "D" + std::to_string(++door), r % 3 == 0 ? 0.85 : 1.0,
                    v1::ACCESS_TYPE_DOOR, 0);
          if (previous_room >= 0 && r % 2 == 1) {
            AddAccess(g, g.nodes(previous_room), g.nodes(room), "D" + std::to_string(++door), 0.9, v1::ACCESS_TYPE_DOOR, 0);
          }
          previous_room = room;
          for (const char* letter : {"C", "W"}) {
            const int comp = g.nodes_size();
            AddNode(g, letter + std::to_string(++component), s, rx + 0.5, ry, false);
            v1::SceneEdge* e = g.add_edges();
            e->set_kind(v1::SCENE_EDGE_KIND_INCLUSION);
            e->set_from_code(g.nodes(room).place().code());
            e->set_to_code(g.nodes(comp).place().code());
          }
        }
        if (k > 0) {
          AddAccess(g, g.nodes(hall[s][c][k - 1]), g.nodes(hall[s][c][k]), "D" + std::to_string(++door), 3.0,
                    v1::ACCESS_TYPE_OPEN_PASSAGE, 0);
        }
        // Cross corridors at both ends and in the middle.
        if (c > 0 && (k == 0 || k == segments - 1 || k == segments / 2)) {
          AddAccess(g, g.nodes(hall[s][c - 1][k]), g.nodes(hall[s][c][k]), "D" + std::to_string(++door), 2.0,
                    v1::ACCESS_TYPE_OPEN_PASSAGE, 0);
        }
      }
    }
  }
  // Staircases at the four corners, one space per storey, joined by stairs.
  const int corners[4][2] = {{0, 0}, {0, segments - 1}, {corridors - 1, 0}, {corridors - 1, segments - 1}};
  for (int q = 0; q < 4; ++q) {
    int below = -1;
    for (int s = 0; s < storeys; ++s) {
      const v1::SceneNode& h = g.nodes(hall[s][corners[q][0]][corners[q][1]]);
      const int stair = g.nodes_size();
      AddNode(g, "S" + std::to_string((s + 1) * 10000 + 9000 + q), s, h.position().x_m() + 3.0, h.position().y_m() + 3.0, true);
      AddAccess(g, h, g.nodes(stair), "D" + std::to_string(++door), 1.2, v1::ACCESS_TYPE_DOOR, 0);
      if (below >= 0) AddAccess(g, g.nodes(below), g.nodes(stair), "", 1.5, v1::ACCESS_TYPE_STAIR, 1);
      below = stair;
    }
  }
  return g;
}

struct Result {
  double median_ms = 0;
  size_t candidates = 0;
  int spatial = 0;
};

Result Bench(const SceneRouteGraph& graph, const RouteQuery& query, int runs) {
  Result result;
  result.spatial = graph.spatial_count();
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    auto plan = graph.Plan(query);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    if (!plan.ok()) {
      std::fprintf(stderr, "planner_route_bench: %s\n", plan.status().ToString().c_str());
      std::exit(1);
    }
    result.candidates = plan->candidates.size();
  }
  result.median_ms = Median(ms);
  return result;
}

void Print(const char* name, const Result& r) {
  std::printf("%-28s %5d spatial nodes  K=5 -> %zu candidates  median %7.3f ms  target %.0f ms  ratio %.3f (%s)\n", name,
              r.spatial, r.candidates, r.median_ms, kTargetMs, r.median_ms / kTargetMs,
              r.median_ms < kTargetMs ? "meets" : "MISSES");
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 51;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) runs = std::max(1, std::atoi(argv[i] + 7));
  }
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  options.set_skip_world_mesh(true);
  auto bytes = sitenav::ReadFile(SITENAV_SAMPLE_BUILDING);
  auto sample = bytes.ok() ? sitenav::bim::IngestIfc(*bytes, "sample_building.ifc", options)
                           : absl::StatusOr<sitenav::bim::IngestedBuilding>(bytes.status());
  if (!sample.ok()) {
    std::fprintf(stderr, "planner_route_bench: %s\n", sample.status().ToString().c_str());
    return 1;
  }
  auto sample_graph = SceneRouteGraph::Build(sample->scene_graph);
  RouteQuery query;
  query.start_code = "R110";
  query.target_code = "R316";
  query.k = 5;
  std::printf("median of %d runs of SceneRouteGraph::Plan\n", runs);
  Print("sample building R110->R316", Bench(*sample_graph, query, runs));
  query.start_code = "H101";
  query.target_code = "H205";
  Print("sample building H101->H205", Bench(*sample_graph, query, runs));

  const v1::SceneGraph generated = GeneratedBuilding(5, 4, 10, 4);
  auto big = SceneRouteGraph::Build(generated);
  if (!big.ok()) {
    std::fprintf(stderr, "planner_route_bench: %s\n", big.status().ToString().c_str());
    return 1;
  }
  query.start_code = "R15000";  // storey 1, corridor 0, segment 0, first room
  query.target_code = "R55339";  // storey 5, corridor 3, segment 9, last room
  Print("generated 1,000-node graph", Bench(*big, query, runs));
  return 0;
}
