// Shortest paths on an undirected multigraph with non-negative edge costs: A* (Dijkstra with a zero
// heuristic) and Yen's K shortest loopless paths (Yen 1971), with nodes and edges that may not be used.
// Plain C++, no protos: scene_routes.h builds the graph from a scene graph.
//
//   SearchGraph graph(3);
//   graph.AddEdge(0, 1, 4.0);
//   graph.AddEdge(1, 2, 1.5);
//   std::vector<double> h = ConsistentHeuristic(graph, positions, floors, 10.0, /*target=*/2);
//   std::vector<GraphPath> paths = KShortestPaths(graph, 0, 2, 5, &h, SearchMask(graph), nullptr);
//
// Paths are edge sequences: two paths through the same nodes but different parallel edges (two doors
// between the same rooms) are different paths. "Loopless" means no node repeats. Results are
// deterministic: ties in cost are broken by the edge-id sequence. A SearchGraph is immutable once built
// and safe to search from several threads; each search uses its own scratch space.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_GRAPH_SEARCH_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_GRAPH_SEARCH_H_

#include <functional>
#include <optional>
#include <vector>

#include "Eigen/Core"

namespace sitenav::planner {

struct SearchEdge {
  int a = -1;
  int b = -1;
  double cost = 0.0;  // finite, >= 0
};

class SearchGraph {
 public:
  explicit SearchGraph(int node_count);

  // Adds an undirected edge and returns its id (0, 1, ...). Costs must be finite and non-negative.
  int AddEdge(int a, int b, double cost);

  int node_count() const { return static_cast<int>(first_.size()) - 1; }
  int edge_count() const { return static_cast<int>(edges_.size()); }
  const SearchEdge& edge(int id) const { return edges_[id]; }
  // The node at the other end of edge `id` from `node`.
  int Other(int id, int node) const { return edges_[id].a == node ? edges_[id].b : edges_[id].a; }

  // Edge ids incident to `node` (after the first search; built lazily, thread-compatible until then).
  struct Incidence {
    const int* begin_;
    const int* end_;
    const int* begin() const { return begin_; }
    const int* end() const { return end_; }
  };
  Incidence EdgesOf(int node) const;

 private:
  void BuildIncidence() const;

  std::vector<SearchEdge> edges_;
  mutable std::vector<int> first_;     // CSR offsets, node_count + 1
  mutable std::vector<int> incident_;  // edge ids
  mutable bool built_ = false;
};

// Nodes and edges a search may not use.
struct SearchMask {
  explicit SearchMask(const SearchGraph& graph)
      : blocked_node(graph.node_count(), 0), blocked_edge(graph.edge_count(), 0) {}
  std::vector<char> blocked_node;
  std::vector<char> blocked_edge;
};

struct GraphPath {
  std::vector<int> nodes;  // source first, target last; nodes.size() == edges.size() + 1
  std::vector<int> edges;
  double cost = 0.0;
};

// Returns true when the caller wants the search to stop (e.g. the RPC was cancelled).
using CancelCheck = std::function<bool()>;

// An admissible and consistent A* heuristic towards `target`: h(u) = s * |p_u - p_t| + w * |f_u - f_t|,
// with w = `floor_weight` unless some edge is cheaper than w times the floors it changes (then 0), and
// the largest s <= 1 that keeps h(u) <= cost(u, v) + h(v) on every edge. So A* stays exact whatever the
// lengths the graph carries (a stair shorter than the straight line, a generated graph).
std::vector<double> ConsistentHeuristic(const SearchGraph& graph, const std::vector<Eigen::Vector3d>& positions,
                                        const std::vector<int>& floors, double floor_weight, int target);

// The cheapest path from `source` to `target` avoiding `mask`; A* with `heuristic` (per node, must be
// consistent), Dijkstra when it is null. nullopt when the target is unreachable or the search was
// cancelled.
std::optional<GraphPath> ShortestPath(const SearchGraph& graph, int source, int target,
                                      const std::vector<double>* heuristic, const SearchMask& mask,
                                      const CancelCheck& cancel = nullptr);

// Up to `k` cheapest loopless paths from `source` to `target` avoiding `mask`, cheapest first (Yen's
// algorithm; each spur search is ShortestPath with `heuristic`). Fewer when fewer exist; empty when the
// target is unreachable. A cancelled search returns the paths found so far.
std::vector<GraphPath> KShortestPaths(const SearchGraph& graph, int source, int target, int k,
                                      const std::vector<double>* heuristic, const SearchMask& mask,
                                      const CancelCheck& cancel = nullptr);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_GRAPH_SEARCH_H_
