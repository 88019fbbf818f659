#include "services/route_planner/graph_search.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <set>
#include <utility>

namespace sitenav::planner {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Scratch arrays of one search, reused across the spur searches of Yen's algorithm: an entry is valid
// only when its stamp equals the current search's.
struct Workspace {
  explicit Workspace(int n) : g(n, kInf), parent_edge(n, -1), stamp(n, 0), closed(n, 0) {}
  std::vector<double> g;
  std::vector<int> parent_edge;
  std::vector<uint32_t> stamp;
  std::vector<uint32_t> closed;
  uint32_t current = 0;
  struct Entry {
    double f;
    double g;
    int node;
    // Min-heap on f, then on g descending (deeper first), then on node id: deterministic.
    bool operator<(const Entry& o) const {
      if (f != o.f) return f > o.f;
      if (g != o.g) return g < o.g;
      return node > o.node;
    }
  };
  std::vector<Entry> heap;
};

std::optional<GraphPath> Search(const SearchGraph& graph, int source, int target, const std::vector<double>* h,
                                const SearchMask& mask, const CancelCheck& cancel, Workspace& ws) {
  if (mask.blocked_node[source] || mask.blocked_node[target]) return std::nullopt;
  ++ws.current;
  const uint32_t stamp = ws.current;
  auto heuristic = [h](int node) { return h == nullptr ? 0.0 : (*h)[node]; };
  ws.heap.clear();
  ws.g[source] = 0.0;
  ws.parent_edge[source] = -1;
  ws.stamp[source] = stamp;
  ws.heap.push_back({heuristic(source), 0.0, source});
  int expanded = 0;
  while (!ws.heap.empty()) {
    std::pop_heap(ws.heap.begin(), ws.heap.end());
    const Workspace::Entry top = ws.heap.back();
    ws.heap.pop_back();
    const int u = top.node;
    if (ws.closed[u] == stamp || top.g > ws.g[u]) continue;
    ws.closed[u] = stamp;
    if (u == target) break;
    if (cancel && (++expanded & 255) == 0 && cancel()) return std::nullopt;
    for (int e : graph.EdgesOf(u)) {
      if (mask.blocked_edge[e]) continue;
      const int v = graph.Other(e, u);
      if (mask.blocked_node[v] || ws.closed[v] == stamp) continue;
      const double g = ws.g[u] + graph.edge(e).cost;
      if (ws.stamp[v] != stamp || g < ws.g[v]) {
        ws.stamp[v] = stamp;
        ws.g[v] = g;
        ws.parent_edge[v] = e;
        ws.heap.push_back({g + heuristic(v), g, v});
        std::push_heap(ws.heap.begin(), ws.heap.end());
      }
    }
  }
  if (ws.closed[target] != stamp) return std::nullopt;
  GraphPath path;
  path.cost = ws.g[target];
  for (int node = target; node != source;) {
    const int e = ws.parent_edge[node];
    path.nodes.push_back(node);
    path.edges.push_back(e);
    node = graph.Other(e, node);
  }
  path.nodes.push_back(source);
  std::reverse(path.nodes.begin(), path.nodes.end());
  std::reverse(path.edges.begin(), path.edges.end());
  return path;
}

}  // namespace

SearchGraph::SearchGraph(int node_count) : first_(std::max(0, node_count) + 1, 0) {}

int SearchGraph::AddEdge(int a, int b, double cost) {
  edges_.push_back({a, b, cost});
  built_ = false;
  return static_cast<int>(edges_.size()) - 1;
}

void SearchGraph::BuildIncidence() const {
  const int n = node_count();
  std::fill(first_.begin(), first_.end(), 0);
  for (const SearchEdge& e : edges_) {
    ++first_[e.a + 1];
    if (e.b != e.a) ++first_[e.b + 1];
  }
  for (int i = 0; i < n; ++i) first_[i + 1] += first_[i];
  incident_.assign(first_[n], -1);
  std::vector<int> fill(first_.begin(), first_.end() - 1);
  for (int id = 0; id < static_cast<int>(edges_.size()); ++id) {
    incident_[fill[edges_[id].a]++] = id;
    if (edges_[id].b != edges_[id].a) incident_[fill[edges_[id].b]++] = id;
  }
  built_ = true;
}

SearchGraph::Incidence SearchGraph::EdgesOf(int node) const {
  if (!built_) BuildIncidence();
  return {incident_.data() + first_[node], incident_.data() + first_[node + 1]};
}

std::vector<double> ConsistentHeuristic(const SearchGraph& graph, const std::vector<Eigen::Vector3d>& positions,
                                        const std::vector<int>& floors, double floor_weight, int target) {
  double w = std::max(0.0, floor_weight);
  for (int id = 0; id < graph.edge_count() && w > 0; ++id) {
    const SearchEdge& e = graph.edge(id);
    if (e.cost < w * std::abs(floors[e.a] - floors[e.b])) w = 0.0;
  }
  double s = 1.0;
  for (int id = 0; id < graph.edge_count(); ++id) {
    const SearchEdge& e = graph.edge(id);
    const double d = (positions[e.a] - positions[e.b]).norm();
    if (d <= 0) continue;
    s = std::min(s, (e.cost - w * std::abs(floors[e.a] - floors[e.b])) / d);
  }
  s = std::max(0.0, s);
  std::vector<double> h(graph.node_count(), 0.0);
  for (int u = 0; u < graph.node_count(); ++u) {
    h[u] = s * (positions[u] - positions[target]).norm() + w * std::abs(floors[u] - floors[target]);
  }
  // Rounding may leave h(target) at a few ulps; the target must be exact.
  h[target] = 0.0;
  return h;
}

std::optional<GraphPath> ShortestPath(const SearchGraph& graph, int source, int target,
                                      const std::vector<double>* heuristic, const SearchMask& mask,
                                      const CancelCheck& cancel) {
  Workspace ws(graph.node_count());
  return Search(graph, source, target, heuristic, mask, cancel, ws);
}

std::vector<GraphPath> KShortestPaths(const SearchGraph& graph, int source, int target, int k,
                                      const std::vector<double>* heuristic, const SearchMask& mask,
                                      const CancelCheck& cancel) {
  std::vector<GraphPath> found;
  if (k <= 0) return found;
  Workspace ws(graph.node_count());
  std::optional<GraphPath> first = Search(graph, source, target, heuristic, mask, cancel, ws);
  if (!first) return found;
  found.push_back(*std::move(first));
  if (source == target) return found;

  // Candidates B, ordered by cost then edge sequence; `seen` holds every path ever put in A or B.
  auto cheaper = [](const GraphPath& x, const GraphPath& y) {
    if (x.cost != y.cost) return x.cost < y.cost;
    return x.edges < y.edges;
  };
  std::set<GraphPath, decltype(cheaper)> candidates(cheaper);
  std::set<std::vector<int>> seen = {found.front().edges};
  SearchMask work = mask;

  while (static_cast<int>(found.size()) < k) {
    const GraphPath previous = found.back();
    double root_cost = 0.0;
    for (size_t i = 0; i + 1 < previous.nodes.size(); ++i) {
      if (cancel && cancel()) return found;
      const int spur = previous.nodes[i];
      // Edges leaving the spur node along any accepted path with this root may not be taken again.
      std::vector<int> blocked_edges;
      for (const GraphPath& p : found) {
        if (p.edges.size() > i && std::equal(previous.edges.begin(), previous.edges.begin() + i, p.edges.begin())) {
          if (!work.blocked_edge[p.edges[i]]) {
            work.blocked_edge[p.edges[i]] = 1;
            blocked_edges.push_back(p.edges[i]);
          }
        }
      }
      // The root's nodes other than the spur node may not be revisited (loopless).
      std::vector<int> blocked_nodes;
      for (size_t j = 0; j < i; ++j) {
        if (!work.blocked_node[previous.nodes[j]]) {
          work.blocked_node[previous.nodes[j]] = 1;
          blocked_nodes.push_back(previous.nodes[j]);
        }
      }
      std::optional<GraphPath> spur_path = Search(graph, spur, target, heuristic, work, cancel, ws);
      for (int e : blocked_edges) work.blocked_edge[e] = 0;
      for (int n : blocked_nodes) work.blocked_node[n] = 0;
      if (spur_path) {
        GraphPath total;
        total.nodes.assign(previous.nodes.begin(), previous.nodes.begin() + i);
        total.nodes.insert(total.nodes.end(), spur_path->nodes.begin(), spur_path->nodes.end());
        total.edges.assign(previous.edges.begin(), previous.edges.begin() + i);
        total.edges.insert(total.edges.end(), spur_path->edges.begin(), spur_path->edges.end());
        total.cost = root_cost + spur_path->cost;
        if (seen.insert(total.edges).second) candidates.insert(std::move(total));
      }
      root_cost += graph.edge(previous.edges[i]).cost;
    }
    if (candidates.empty()) break;
    found.push_back(*candidates.begin());
    candidates.erase(candidates.begin());
  }
  return found;
}

}  // namespace sitenav::planner
