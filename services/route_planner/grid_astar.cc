#include "services/route_planner/grid_astar.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <array>
#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"

namespace sitenav::planner {

const char* PlanStatusName(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSucceeded: return "SUCCEEDED";
    case PlanStatus::kStartOutsideMap: return "START_OUTSIDE_MAP";
    case PlanStatus::kGoalOutsideMap: return "GOAL_OUTSIDE_MAP";
    case PlanStatus::kStartOccupied: return "START_OCCUPIED";
    case PlanStatus::kGoalOccupied: return "GOAL_OCCUPIED";
    case PlanStatus::kNoValidPath: return "NO_VALID_PATH";
    case PlanStatus::kTimeout: return "TIMEOUT";
    case PlanStatus::kCancelled: return "CANCELLED";
  }
  return "UNKNOWN";
}

SearchDeadline::SearchDeadline(const SearchControl& control) : control_(control), start_s_(Now()) {}

double SearchDeadline::Now() const {
  if (control_.now_s) return control_.now_s();
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double SearchDeadline::Elapsed() const { return Now() - start_s_; }

PlanStatus SearchDeadline::Poll() {
  if (calls_ > 0) {
    --calls_;
    return PlanStatus::kSucceeded;
  }
  calls_ = std::max(1u, control_.poll_every) - 1;
  return Check();
}

PlanStatus SearchDeadline::Check() {
  if (control_.is_cancelled && control_.is_cancelled()) return PlanStatus::kCancelled;
  if (Elapsed() > control_.time_budget_s) return PlanStatus::kTimeout;
  return PlanStatus::kSucceeded;
}

double PathLengthM(const std::vector<Pose2>& poses) {
  double length = 0;
  for (size_t i = 1; i < poses.size(); ++i) length += (poses[i].xy() - poses[i - 1].xy()).norm();
  return length;
}

PlanStatus CheckEndpoints(const CostMap& costs, const Pose2& start, const Pose2& goal, bool allow_unknown,
                          std::string* message) {
  int col = 0, row = 0;
  if (!costs.frame().WorldToCell(start.xy(), &col, &row)) {
    *message = absl::StrCat("start (", start.x, ", ", start.y, ") lies outside the grid");
    return PlanStatus::kStartOutsideMap;
  }
  const uint8_t start_cost = costs.cost(col, row);
  if (!costs.frame().WorldToCell(goal.xy(), &col, &row)) {
    *message = absl::StrCat("goal (", goal.x, ", ", goal.y, ") lies outside the grid");
    return PlanStatus::kGoalOutsideMap;
  }
  const uint8_t goal_cost = costs.cost(col, row);
  if (!IsTraversable(start_cost, allow_unknown)) {
    *message = absl::StrCat("start cell has cost ", start_cost, " (253 inscribed, 254 lethal, 255 unknown)");
    return PlanStatus::kStartOccupied;
  }
  if (!IsTraversable(goal_cost, allow_unknown)) {
    *message = absl::StrCat("goal cell has cost ", goal_cost, " (253 inscribed, 254 lethal, 255 unknown)");
    return PlanStatus::kGoalOccupied;
  }
  return PlanStatus::kSucceeded;
}

void FinishGridPath(const CostMap& costs, const SearchDeadline& deadline, GridPath* path) {
  path->length_m = PathLengthM(path->poses);
  path->cost = 0;
  for (const Pose2& pose : path->poses) path->cost += costs.CostAt(pose.xy());
  path->planning_time_s = deadline.Elapsed();
  if (!path->message.empty()) return;
  switch (path->status) {
    case PlanStatus::kSucceeded:
      path->message = absl::StrCat("path of ", path->length_m, " m after ", path->expanded_nodes, " expansions");
      break;
    case PlanStatus::kNoValidPath:
      path->message = absl::StrCat("no path: the search space was exhausted after ", path->expanded_nodes,
                                   " expansions");
      break;
    case PlanStatus::kTimeout:
    case PlanStatus::kCancelled:
      path->message = absl::StrCat(path->status == PlanStatus::kTimeout ? "time budget ran out" : "cancelled",
                                   " after ", path->expanded_nodes, " expansions; best partial path of ",
                                   path->length_m, " m");
      break;
    default:
      break;
  }
}

namespace {

constexpr double kSqrt2 = 1.4142135623730951;
constexpr int kDc[8] = {1, -1, 0, 0, 1, 1, -1, -1};
constexpr int kDr[8] = {0, 0, 1, -1, 1, -1, 1, -1};

// Octile distance in cells.
inline double Octile(int dc, int dr) {
  const int a = std::abs(dc), b = std::abs(dr);
  return std::max(a, b) + (kSqrt2 - 1.0) * std::min(a, b);
}

// A radix heap (Ahuja, Mehlhorn, Orlin & Tarjan 1990): a priority queue for monotone keys (no key pushed
// below the last one popped), as Dijkstra's and A*'s with a consistent heuristic are. Non-negative doubles
// order like their bit patterns; a key a rounding error below the last popped one is raised to it.
class RadixHeap {
 public:
  bool empty() const { return size_ == 0; }

  void Push(double key, int value) {
    uint64_t bits = 0;
    std::memcpy(&bits, &key, sizeof bits);
    bits = std::max(bits, last_);
    buckets_[Bucket(bits)].push_back({bits, value});
    ++size_;
  }

  // Removes an entry of the smallest key; returns it.
  std::pair<double, int> Pop() {
    if (buckets_[0].empty()) {
      size_t i = 1;
      while (buckets_[i].empty()) ++i;
      uint64_t least = buckets_[i].front().key;
      for (const Entry& e : buckets_[i]) least = std::min(least, e.key);
      last_ = least;
      for (const Entry& e : buckets_[i]) buckets_[Bucket(e.key)].push_back(e);
      buckets_[i].clear();
    }
    const Entry e = buckets_[0].back();
    buckets_[0].pop_back();
    --size_;
    double key = 0;
    std::memcpy(&key, &e.key, sizeof key);
    return {key, e.value};
  }

 private:
  struct Entry {
    uint64_t key;
    int value;
  };
  size_t Bucket(uint64_t key) const { return key == last_ ? 0 : 64 - __builtin_clzll(key ^ last_); }

  std::array<std::vector<Entry>, 65> buckets_;
  uint64_t last_ = 0;
  size_t size_ = 0;
};

// Visits the traversable 8-neighbours of `index` that a step may reach without cutting the corner of a
// blocked cell: visit(neighbour_index, col, row, step_length_cells).
template <typename Visit>
inline void ForEachNeighbour(const StepCostGrid& grid, int col, int row, Visit&& visit) {
  const int w = grid.frame.width;
  bool open[4];
  for (int k = 0; k < 8; ++k) {
    const int c = col + kDc[k], r = row + kDr[k];
    const bool ok = grid.frame.Contains(c, r) && std::isfinite(grid.per_m[r * w + c]);
    if (k < 4) {
      open[k] = ok;
      if (ok) visit(r * w + c, c, r, 1.0);
    } else if (ok && open[k == 4 || k == 5 ? 0 : 1] && open[k == 4 || k == 6 ? 2 : 3]) {
      visit(r * w + c, c, r, kSqrt2);
    }
  }
}

// Finishes `path` for PlanOnStepCosts: length, step-cost sum, time, message.
void FinishStepPath(const StepCostGrid& grid, const SearchDeadline& deadline, GridPath* path) {
  CostMap none;
  FinishGridPath(none, deadline, path);
  path->cost = 0;
  for (const Pose2& pose : path->poses) {
    int col = 0, row = 0;
    if (grid.frame.WorldToCell(pose.xy(), &col, &row)) path->cost += grid.per_m[grid.frame.Index(col, row)];
  }
}

}  // namespace

StepCostGrid StepCosts(const CostMap& costs, const GridSearchOptions& options) {
  StepCostGrid grid;
  grid.frame = costs.frame();
  // One value per cost byte.
  float table[256];
  for (int c = 0; c < 256; ++c) {
    const double v = c == kUnknownCost ? kMaxNonObstacleCost : c;
    table[c] = IsTraversable(static_cast<uint8_t>(c), options.allow_unknown)
                   ? static_cast<float>(1.0 + options.cost_penalty * v / kMaxNonObstacleCost)
                   : std::numeric_limits<float>::infinity();
  }
  grid.per_m.resize(costs.costs().size());
  for (size_t i = 0; i < grid.per_m.size(); ++i) grid.per_m[i] = table[costs.costs()[i]];
  return grid;
}

GridPath PlanGridAStar(const CostMap& costs, const Pose2& start, const Pose2& goal, const GridSearchOptions& options,
                       const SearchControl& control) {
  SearchDeadline deadline(control);
  GridPath path;
  path.status = CheckEndpoints(costs, start, goal, options.allow_unknown, &path.message);
  if (path.status == PlanStatus::kSucceeded) {
    path = PlanOnStepCosts(StepCosts(costs, options), start, goal, options.goal_tolerance_m, control);
  }
  FinishGridPath(costs, deadline, &path);
  return path;
}

GridPath PlanOnStepCosts(const StepCostGrid& grid, const Pose2& start, const Pose2& goal, double goal_tolerance_m,
                         const SearchControl& control) {
  SearchDeadline deadline(control);
  GridPath path;
  const GridFrame& frame = grid.frame;
  int sc = 0, sr = 0, gc = 0, gr = 0;
  if (!frame.WorldToCell(start.xy(), &sc, &sr)) {
    path.status = PlanStatus::kStartOutsideMap;
  } else if (!frame.WorldToCell(goal.xy(), &gc, &gr)) {
    path.status = PlanStatus::kGoalOutsideMap;
  } else if (!std::isfinite(grid.per_m[frame.Index(sc, sr)])) {
    path.status = PlanStatus::kStartOccupied;
  } else if (!std::isfinite(grid.per_m[frame.Index(gc, gr)])) {
    path.status = PlanStatus::kGoalOccupied;
  } else {
    path.status = PlanStatus::kSucceeded;
  }
  if (path.status != PlanStatus::kSucceeded) {
    path.message = absl::StrCat("start or goal unusable: ", PlanStatusName(path.status));
    FinishStepPath(grid, deadline, &path);
    return path;
  }
  const double res = frame.resolution_m;
  const double tolerance_m = goal_tolerance_m < 0 ? res : goal_tolerance_m;
  // Any cell within the tolerance is at most 1.0824 x its Euclidean distance away in octile terms
  // (octile / Euclidean peaks at 22.5 degrees), so the shifted heuristic stays admissible; step costs
  // are at least 1 per metre.
  const double tolerance_cells = 1.0824 * tolerance_m / res;
  auto heuristic = [&](int c, int r) { return std::max(0.0, Octile(c - gc, r - gr) - tolerance_cells) * res; };
  // Only cells of zero heuristic can lie within the tolerance.
  auto reached = [&](int c, int r, double h) {
    return h == 0 && ((c == gc && r == gr) || (frame.CellCentre(c, r) - goal.xy()).norm() <= tolerance_m);
  };

  const size_t n = frame.cell_count();
  std::vector<double> g(n, std::numeric_limits<double>::infinity());
  std::vector<int> parent(n, -1);
  std::vector<uint8_t> closed(n, 0);
  RadixHeap open;
  const int start_index = frame.Index(sc, sr);
  g[start_index] = 0;
  open.Push(heuristic(sc, sr), start_index);
  int best = start_index;
  double best_h = heuristic(sc, sr);
  int end = -1;
  PlanStatus stop = PlanStatus::kSucceeded;
  while (!open.empty()) {
    const int u = open.Pop().second;
    if (closed[u]) continue;
    closed[u] = 1;
    ++path.expanded_nodes;
    const int uc = u % frame.width, ur = u / frame.width;
    const double hu = heuristic(uc, ur);
    if (hu < best_h) best_h = hu, best = u;
    if (reached(uc, ur, hu)) {
      end = u;
      break;
    }
    stop = deadline.Poll();
    if (stop != PlanStatus::kSucceeded) break;
    const double gu = g[u];
    ForEachNeighbour(grid, uc, ur, [&](int v, int vc, int vr, double step_cells) {
      if (closed[v]) return;
      const double cand = gu + step_cells * res * grid.per_m[v];
      if (cand < g[v]) {
        g[v] = cand;
        parent[v] = u;
        open.Push(cand + heuristic(vc, vr), v);
      }
    });
  }

  int last = end;
  if (end >= 0) {
    path.status = PlanStatus::kSucceeded;
  } else if (stop != PlanStatus::kSucceeded) {
    path.status = stop;
    last = best;
    path.is_partial = true;
  } else {
    path.status = PlanStatus::kNoValidPath;
  }
  if (last >= 0) {
    std::vector<int> cells;
    for (int i = last; i >= 0; i = parent[i]) cells.push_back(i);
    std::reverse(cells.begin(), cells.end());
    path.poses.reserve(cells.size());
    for (int i : cells) {
      const Eigen::Vector2d p = frame.CellCentre(i % frame.width, i / frame.width);
      path.poses.push_back({p.x(), p.y(), 0.0});
    }
    // The exact endpoints instead of the centres of their cells.
    path.poses.front().x = start.x;
    path.poses.front().y = start.y;
    const bool at_goal_cell = end >= 0 && end == frame.Index(gc, gr);
    if (at_goal_cell && path.poses.size() > 1) {
      path.poses.back().x = goal.x;
      path.poses.back().y = goal.y;
    }
    for (size_t i = 0; i + 1 < path.poses.size(); ++i) {
      const Eigen::Vector2d d = path.poses[i + 1].xy() - path.poses[i].xy();
      path.poses[i].yaw = std::atan2(d.y(), d.x());
    }
    path.poses.back().yaw = at_goal_cell ? goal.yaw
                            : path.poses.size() > 1 ? path.poses[path.poses.size() - 2].yaw
                                                    : start.yaw;
  }
  FinishStepPath(grid, deadline, &path);
  return path;
}

std::vector<float> CostToGoField(const StepCostGrid& grid, int goal_index, SearchDeadline* deadline) {
  const size_t n = grid.frame.cell_count();
  const double res = grid.frame.resolution_m;
  std::vector<float> dist(n, std::numeric_limits<float>::infinity());
  if (goal_index < 0 || static_cast<size_t>(goal_index) >= n) return dist;
  std::vector<uint8_t> closed(n, 0);
  RadixHeap open;
  dist[goal_index] = 0;
  open.Push(0.0, goal_index);
  while (!open.empty()) {
    const auto [du, u] = open.Pop();
    if (closed[u]) continue;
    closed[u] = 1;
    if (deadline != nullptr && deadline->Poll() != PlanStatus::kSucceeded) break;
    // A path v -> u enters u: charge u's step cost.
    const double factor = grid.per_m[u] * res;
    ForEachNeighbour(grid, u % grid.frame.width, u / grid.frame.width, [&](int v, int, int, double step_cells) {
      if (closed[v]) return;
      const double cand = du + step_cells * factor;
      if (cand < dist[v]) {
        dist[v] = static_cast<float>(cand);
        open.Push(cand, v);
      }
    });
  }
  return dist;
}

}  // namespace sitenav::planner
