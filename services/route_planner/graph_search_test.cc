// The search core against exhaustive answers: Yen's K shortest loopless paths equal the K cheapest of all
// simple paths enumerated by depth-first search on small random multigraphs, and A* with the consistent
// heuristic finds Dijkstra's costs on random geometric graphs whose edges may be shorter than the
// straight line.
#include "services/route_planner/graph_search.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "gtest/gtest.h"

namespace sitenav::planner {
namespace {

// Every simple path from `u` to `target` as (cost, edges), by depth-first search.
void Enumerate(const SearchGraph& g, int u, int target, std::vector<char>& on_path, std::vector<int>& edges, double cost,
               std::vector<std::pair<double, std::vector<int>>>& out) {
  if (u == target) {
    out.push_back({cost, edges});
    return;
  }
  for (int e = 0; e < g.edge_count(); ++e) {
    const SearchEdge& edge = g.edge(e);
    if (edge.a != u && edge.b != u) continue;
    const int v = g.Other(e, u);
    if (on_path[v]) continue;
    on_path[v] = 1;
    edges.push_back(e);
    Enumerate(g, v, target, on_path, edges, cost + edge.cost, out);
    edges.pop_back();
    on_path[v] = 0;
  }
}

// A path is a walk along its edges from source to target that repeats no node, with the cost it claims.
void ExpectValidPath(const SearchGraph& g, const GraphPath& p, int source, int target) {
  ASSERT_EQ(p.nodes.size(), p.edges.size() + 1);
  EXPECT_EQ(p.nodes.front(), source);
  EXPECT_EQ(p.nodes.back(), target);
  double cost = 0;
  for (size_t i = 0; i < p.edges.size(); ++i) {
    const SearchEdge& e = g.edge(p.edges[i]);
    EXPECT_TRUE((e.a == p.nodes[i] && e.b == p.nodes[i + 1]) || (e.b == p.nodes[i] && e.a == p.nodes[i + 1]));
    cost += e.cost;
  }
  EXPECT_NEAR(cost, p.cost, 1e-9);
  EXPECT_EQ(std::set<int>(p.nodes.begin(), p.nodes.end()).size(), p.nodes.size()) << "a node repeats";
}

SearchGraph RandomMultigraph(std::mt19937& rng, int n, int m, bool integer_costs) {
  SearchGraph g(n);
  std::uniform_int_distribution<int> node(0, n - 1);
  std::uniform_real_distribution<double> real(0.5, 10.0);
  std::uniform_int_distribution<int> integer(1, 4);  // many ties
  for (int i = 0; i < m; ++i) {
    int a = node(rng), b = node(rng);
    if (a == b) b = (a + 1) % n;
    g.AddEdge(a, b, integer_costs ? integer(rng) : real(rng));
  }
  return g;
}

TEST(KShortestPathsTest, EqualsBruteForceEnumerationOnRandomMultigraphs) {
  std::mt19937 rng(20240611);
  int compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 4 + trial % 5;
    const int m = n + static_cast<int>(rng() % (2 * n));
    const bool ties = trial % 3 == 0;
    SearchGraph g = RandomMultigraph(rng, n, m, ties);
    const int source = static_cast<int>(rng() % n);
    const int target = (source + 1 + static_cast<int>(rng() % (n - 1))) % n;
    std::vector<std::pair<double, std::vector<int>>> all;
    std::vector<char> on_path(n, 0);
    on_path[source] = 1;
    std::vector<int> edges;
    Enumerate(g, source, target, on_path, edges, 0.0, all);
    std::sort(all.begin(), all.end());
    const int k = 1 + trial % 8;
    std::vector<GraphPath> paths = KShortestPaths(g, source, target, k, nullptr, SearchMask(g));
    ASSERT_EQ(paths.size(), std::min<size_t>(k, all.size())) << "trial " << trial;
    std::set<std::vector<int>> distinct;
    for (size_t i = 0; i < paths.size(); ++i) {
      ExpectValidPath(g, paths[i], source, target);
      EXPECT_NEAR(paths[i].cost, all[i].first, 1e-9) << "trial " << trial << " path " << i;
      if (i > 0) {
        EXPECT_GE(paths[i].cost, paths[i - 1].cost);
      }
      distinct.insert(paths[i].edges);
    }
    EXPECT_EQ(distinct.size(), paths.size()) << "trial " << trial << ": a path repeats";
    compared += static_cast<int>(paths.size());
  }
  EXPECT_GT(compared, 600);
}

TEST(KShortestPathsTest, UnreachableTargetGivesNoPathAndBlockedNodesAreAvoided) {
  SearchGraph g(5);
  g.AddEdge(0, 1, 1);
  g.AddEdge(1, 2, 1);
  g.AddEdge(0, 3, 2);
  g.AddEdge(3, 2, 2);
  // Node 4 is isolated.
  EXPECT_TRUE(KShortestPaths(g, 0, 4, 3, nullptr, SearchMask(g)).empty());
  SearchMask mask(g);
  mask.blocked_node[1] = 1;
  std::vector<GraphPath> paths = KShortestPaths(g, 0, 2, 3, nullptr, mask);
  ASSERT_EQ(paths.size(), 1u);
  EXPECT_EQ(paths[0].nodes, (std::vector<int>{0, 3, 2}));
  mask.blocked_edge[3] = 1;
  EXPECT_TRUE(KShortestPaths(g, 0, 2, 3, nullptr, mask).empty());
}

TEST(KShortestPathsTest, ParallelEdgesAreDistinctPaths) {
  SearchGraph g(2);
  g.AddEdge(0, 1, 3.0);  // door A
  g.AddEdge(0, 1, 2.0);  // door B
  std::vector<GraphPath> paths = KShortestPaths(g, 0, 1, 5, nullptr, SearchMask(g));
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_EQ(paths[0].edges, std::vector<int>{1});
  EXPECT_EQ(paths[1].edges, std::vector<int>{0});
}

TEST(AStarTest, EqualsDijkstraOnRandomGeometricGraphs) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coord(0.0, 100.0);
  std::uniform_real_distribution<double> stretch(0.6, 2.0);  // some edges shorter than the straight line
  int differing_expansions = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 300;
    std::vector<Eigen::Vector3d> positions(n);
    std::vector<int> floors(n);
    for (int i = 0; i < n; ++i) {
      floors[i] = static_cast<int>(rng() % 3);
      positions[i] = {coord(rng), coord(rng), 3.5 * floors[i]};
    }
    SearchGraph g(n);
    const double stair = trial % 2 == 0 ? 10.0 : 0.0;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < 3; ++j) {
        const int v = static_cast<int>(rng() % n);
        if (v == i) continue;
        g.AddEdge(i, v, (positions[i] - positions[v]).norm() * stretch(rng) + stair * std::abs(floors[i] - floors[v]));
      }
    }
    for (int q = 0; q < 30; ++q) {
      const int s = static_cast<int>(rng() % n), t = static_cast<int>(rng() % n);
      std::vector<double> h = ConsistentHeuristic(g, positions, floors, stair, t);
      for (int e = 0; e < g.edge_count(); ++e) {
        const SearchEdge& edge = g.edge(e);
        ASSERT_LE(h[edge.a], edge.cost + h[edge.b] + 1e-9) << "inconsistent on edge " << e;
        ASSERT_LE(h[edge.b], edge.cost + h[edge.a] + 1e-9) << "inconsistent on edge " << e;
      }
      std::optional<GraphPath> astar = ShortestPath(g, s, t, &h, SearchMask(g));
      std::optional<GraphPath> dijkstra = ShortestPath(g, s, t, nullptr, SearchMask(g));
      ASSERT_EQ(astar.has_value(), dijkstra.has_value());
      if (!astar) continue;
      ExpectValidPath(g, *astar, s, t);
      EXPECT_NEAR(astar->cost, dijkstra->cost, 1e-9) << "trial " << trial << " query " << q;
      differing_expansions += astar->edges != dijkstra->edges ? 1 : 0;
    }
    // K shortest with and without the heuristic agree too.
    const int s = 0, t = n - 1;
    std::vector<double> h = ConsistentHeuristic(g, positions, floors, stair, t);
    std::vector<GraphPath> a = KShortestPaths(g, s, t, 5, &h, SearchMask(g));
    std::vector<GraphPath> d = KShortestPaths(g, s, t, 5, nullptr, SearchMask(g));
    ASSERT_EQ(a.size(), d.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i].cost, d[i].cost, 1e-9);
  }
  // Equal-cost alternatives are rare with real-valued costs; the comparison is of costs either way.
  EXPECT_LT(differing_expansions, 20);
}

TEST(AStarTest, CancelStopsTheSearch) {
  const int n = 2000;
  SearchGraph g(n);
  for (int i = 0; i + 1 < n; ++i) g.AddEdge(i, i + 1, 1.0);
  int calls = 0;
  CancelCheck cancel = [&calls] { return ++calls > 1; };
  EXPECT_FALSE(ShortestPath(g, 0, n - 1, nullptr, SearchMask(g), cancel).has_value());
  EXPECT_TRUE(ShortestPath(g, 0, n - 1, nullptr, SearchMask(g)).has_value());
}

}  // namespace
}  // namespace sitenav::planner
