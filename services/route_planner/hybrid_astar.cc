#include "services/route_planner/hybrid_astar.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "services/route_planner/steering_curves.h"

namespace sitenav::planner {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Node {
  Pose2 pose;
  double g = kInf;
  int parent = -1;
  int primitive = -1;  // index into the primitives that led here; -1 for the start
  bool closed = false;
};

struct QueueEntry {
  double f;
  int node;
  bool operator>(const QueueEntry& o) const { return f > o.f; }
};

// The grid at `factor` times the cell size, as Nav2's Smac downsamples its obstacle heuristic: a coarse cell
// is blocked only when all its cells are (so narrow passages stay open) and otherwise costs as much as its
// dearest traversable cell (so the heuristic keeps the pull of the cost field).
StepCostGrid Downsample(const StepCostGrid& fine, int factor) {
  StepCostGrid coarse;
  coarse.frame = fine.frame;
  coarse.frame.resolution_m = fine.frame.resolution_m * factor;
  coarse.frame.width = (fine.frame.width + factor - 1) / factor;
  coarse.frame.height = (fine.frame.height + factor - 1) / factor;
  coarse.per_m.assign(coarse.frame.cell_count(), std::numeric_limits<float>::infinity());
  for (int r = 0; r < fine.frame.height; ++r) {
    for (int c = 0; c < fine.frame.width; ++c) {
      float& cell = coarse.per_m[coarse.frame.Index(c / factor, r / factor)];
      const float v = fine.per_m[fine.frame.Index(c, r)];
      if (std::isfinite(v)) cell = std::isfinite(cell) ? std::max(cell, v) : v;
    }
  }
  return coarse;
}

// A motion primitive's poses relative to its start (x forward, y left), every half cell and its end.
struct PrimitiveSamples {
  SteeringCurve curve;
  std::vector<Pose2> offsets;
};

class HybridSearch {
 public:
  HybridSearch(const CostMap& costs, const Pose2& start, const Pose2& goal, const HybridAStarOptions& options,
               SearchDeadline* deadline)
      : costs_(costs), frame_(costs.frame()), start_(start), goal_(goal), options_(options), deadline_(*deadline) {
    bins_ = std::max(4, options.angle_bins);
    bin_size_ = 2 * M_PI / bins_;
    radius_ = options.min_turning_radius_m;
    tolerance_m_ = options.goal_tolerance_m < 0 ? frame_.resolution_m : options.goal_tolerance_m;
    any_heading_ = options.goal_yaw_tolerance_rad >= M_PI;
    // The shortest turn that leaves the cell diagonally (at least sqrt(2) cells of chord), in whole bins,
    // as Nav2's Smac does; the straight primitive has the same length.
    const double min_chord = std::sqrt(2.0) * frame_.resolution_m;
    int steps = 1;
    while (2 * radius_ * std::sin(steps * bin_size_ / 2) < min_chord && steps < bins_ / 4) ++steps;
    const double turn = steps * bin_size_;
    for (double direction : {1.0, -1.0}) {
      if (direction < 0 && !options.allow_reverse) break;
      for (CurveSegment::Kind kind : {CurveSegment::kLeft, CurveSegment::kStraight, CurveSegment::kRight}) {
        SteeringCurve primitive;
        primitive.radius_m = radius_;
        primitive.count = 1;
        primitive.segments[0] = {kind, direction * turn};
        primitives_.push_back(primitive);
        PrimitiveSamples samples{primitive, {}};
        const int n = std::max(1, static_cast<int>(std::ceil(primitive.length_m() / (0.5 * frame_.resolution_m))));
        for (int i = 1; i <= n; ++i) {
          samples.offsets.push_back(CurvePoseAt({0, 0, 0}, primitive, primitive.length_m() * i / n));
        }
        primitive_samples_.push_back(samples);
      }
    }
    heuristic_width_ = (frame_.width + kHeuristicDownsample - 1) / kHeuristicDownsample;
  }

  // `offset` (relative to a pose at the origin facing +x) moved to `pose`.
  static Pose2 Apply(const Pose2& pose, double c, double s, const Pose2& offset) {
    return {pose.x + c * offset.x - s * offset.y, pose.y + s * offset.x + c * offset.y, pose.yaw + offset.yaw};
  }

  GridPath Run() {
    GridPath path;
    path.status = CheckEndpoints(costs_, start_, goal_, options_.allow_unknown, &path.message);
    if (path.status != PlanStatus::kSucceeded) return path;
    int gc = 0, gr = 0;
    frame_.WorldToCell(goal_.xy(), &gc, &gr);
    GridSearchOptions grid;
    grid.allow_unknown = options_.allow_unknown;
    grid.cost_penalty = options_.cost_penalty;
    const StepCostGrid coarse = Downsample(StepCosts(costs_, grid), kHeuristicDownsample);
    obstacle_h_ = CostToGoField(coarse, coarse.frame.Index(gc / kHeuristicDownsample, gr / kHeuristicDownsample),
                                &deadline_);

    nodes_.reserve(1 << 14);
    const int start_node = NodeFor(start_);
    nodes_[start_node].pose = start_;
    nodes_[start_node].g = 0;
    const double h0 = Heuristic(start_);
    if (std::isinf(h0)) {
      path.status = deadline_.Check();
      if (path.status != PlanStatus::kSucceeded) {  // the heuristic was cut short
        path.poses = {start_};
        path.is_partial = true;
        return path;
      }
      path.status = PlanStatus::kNoValidPath;
      path.message = "the goal cannot be reached from the start on the cost map";
      return path;
    }
    open_.push({h0, start_node});
    int best = start_node;
    double best_h = h0;
    PlanStatus stop = PlanStatus::kSucceeded;
    while (!open_.empty()) {
      const QueueEntry top = open_.top();
      open_.pop();
      Node& node = nodes_[top.node];
      if (node.closed) continue;
      node.closed = true;
      const int current = top.node;
      ++path.expanded_nodes;
      const Pose2 pose = node.pose;
      const double h = Heuristic(pose);
      if (h < best_h) best_h = h, best = current;
      if (AtGoal(pose)) return Finish(current, nullptr, PlanStatus::kSucceeded, &path);
      stop = deadline_.Poll();
      if (stop != PlanStatus::kSucceeded) break;
      // Analytic expansions more often the nearer the goal (Nav2's analytic_expansion_ratio 3.5): every
      // h / 3.5 expansions, h in cells.
      SteeringCurve shot;
      const int interval = static_cast<int>(h / frame_.resolution_m / 3.5);
      if (++expansions_since_shot_ > interval) {
        expansions_since_shot_ = 0;
        if (AnalyticExpansion(pose, &shot)) return Finish(current, &shot, PlanStatus::kSucceeded, &path);
      }
      Expand(current);
    }
    if (stop == PlanStatus::kSucceeded) {
      path.status = PlanStatus::kNoValidPath;
      return path;
    }
    path.is_partial = true;
    return Finish(best, nullptr, stop, &path);
  }

 private:
  int HeadingBin(double yaw) const {
    double a = std::fmod(yaw, 2 * M_PI);
    if (a < 0) a += 2 * M_PI;
    return static_cast<int>(std::lround(a / bin_size_)) % bins_;
  }

  // The node of the lattice cell holding `pose` (created on first use).
  int NodeFor(const Pose2& pose) {
    int col = 0, row = 0;
    frame_.WorldToCell(pose.xy(), &col, &row);
    const uint64_t key = static_cast<uint64_t>(frame_.Index(col, row)) * bins_ + HeadingBin(pose.yaw);
    auto [it, inserted] = index_.try_emplace(key, static_cast<int>(nodes_.size()));
    if (inserted) nodes_.emplace_back();
    return it->second;
  }

  bool Free(const Pose2& pose) const {
    int col = 0, row = 0;
    if (!frame_.WorldToCell(pose.xy(), &col, &row)) return false;
    return IsTraversable(costs_.cost(col, row), options_.allow_unknown);
  }

  double CostFactor(const Pose2& pose) const {
    const uint8_t c = costs_.CostAt(pose.xy());
    const double v = c == kUnknownCost ? kMaxNonObstacleCost : c;
    return 1.0 + options_.cost_penalty * v / kMaxNonObstacleCost;
  }

  double Heuristic(const Pose2& pose) const {
    int col = 0, row = 0;
    if (!frame_.WorldToCell(pose.xy(), &col, &row)) return kInf;
    double h = obstacle_h_[(row / kHeuristicDownsample) * heuristic_width_ + col / kHeuristicDownsample];
    if (std::isinf(h)) return h;
    const double euclid = (pose.xy() - goal_.xy()).norm();
    // Heading matters near the goal: there the obstacle-free curve is the better bound (it costs
    // microseconds, so it is not computed far away, where it is close to the straight distance).
    if (!any_heading_ && euclid < 4 * radius_) {
      const SteeringCurve curve = options_.allow_reverse ? ShortestReedsShepp(pose, goal_, radius_)
                                                         : ShortestDubins(pose, goal_, radius_);
      h = std::max(h, curve.length_m() - tolerance_m_);
    }
    return std::max(h, euclid - tolerance_m_);
  }

  bool AtGoal(const Pose2& pose) const {
    if ((pose.xy() - goal_.xy()).norm() > tolerance_m_) return false;
    return any_heading_ || std::abs(WrapAngle(pose.yaw - goal_.yaw)) <= options_.goal_yaw_tolerance_rad;
  }

  // Checks every pose of `curve` from `from` at half a cell.
  bool CurveFree(const Pose2& from, const SteeringCurve& curve) const {
    const double step = 0.5 * frame_.resolution_m;
    const int n = std::max(1, static_cast<int>(std::ceil(curve.length_m() / step)));
    for (int i = 1; i <= n; ++i) {
      if (!Free(CurvePoseAt(from, curve, curve.length_m() * i / n))) return false;
    }
    return true;
  }

  // A collision-free Dubins / Reeds-Shepp curve from `pose` to the goal, when the goal is near.
  bool AnalyticExpansion(const Pose2& pose, SteeringCurve* out) const {
    const Eigen::Vector2d to_goal = goal_.xy() - pose.xy();
    if (to_goal.norm() > options_.analytic_expansion_max_length_m) return false;
    double headings[2] = {goal_.yaw, std::atan2(to_goal.y(), to_goal.x())};
    const int candidates = any_heading_ ? 2 : 1;
    double best = kInf;
    for (int i = 0; i < candidates; ++i) {
      const Pose2 target{goal_.x, goal_.y, headings[i]};
      const SteeringCurve curve = options_.allow_reverse ? ShortestReedsShepp(pose, target, radius_)
                                                         : ShortestDubins(pose, target, radius_);
      if (!curve.valid() || curve.length_m() >= best) continue;
      if (!CurveFree(pose, curve)) continue;
      best = curve.length_m();
      *out = curve;
    }
    return std::isfinite(best);
  }

  void Expand(int current) {
    const Pose2 pose = nodes_[current].pose;
    const double g = nodes_[current].g;
    const int from_bin_key = NodeKeyCell(pose);
    const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
    for (size_t p = 0; p < primitives_.size(); ++p) {
      const SteeringCurve& primitive = primitives_[p];
      bool free = true;
      for (const Pose2& offset : primitive_samples_[p].offsets) {
        if (!Free(Apply(pose, c, s, offset))) {
          free = false;
          break;
        }
      }
      if (!free) continue;
      Pose2 child = Apply(pose, c, s, primitive_samples_[p].offsets.back());
      child.yaw = WrapAngle(child.yaw);
      if (NodeKeyCell(child) == from_bin_key && HeadingBin(child.yaw) == HeadingBin(pose.yaw)) continue;
      const double h = Heuristic(child);
      if (std::isinf(h)) continue;
      const CurveSegment& seg = primitive.segments[0];
      double step = primitive.length_m() * CostFactor(child);
      if (seg.kind != CurveSegment::kStraight) step *= options_.non_straight_penalty;
      if (seg.length < 0) step *= options_.reverse_penalty;
      const int id = NodeFor(child);  // may reallocate nodes_
      Node& node = nodes_[id];
      if (node.closed || g + step >= node.g) continue;
      node.g = g + step;
      node.pose = child;
      node.parent = current;
      node.primitive = static_cast<int>(p);
      open_.push({node.g + h, id});
    }
  }

  int NodeKeyCell(const Pose2& pose) const {
    int col = 0, row = 0;
    frame_.WorldToCell(pose.xy(), &col, &row);
    return frame_.Index(col, row);
  }

  GridPath Finish(int last, const SteeringCurve* shot, PlanStatus status, GridPath* path) {
    path->status = status;
    std::vector<int> chain;
    for (int i = last; i >= 0; i = nodes_[i].parent) chain.push_back(i);
    std::reverse(chain.begin(), chain.end());
    const double step = frame_.resolution_m;
    path->poses = {nodes_[chain.front()].pose};
    for (size_t k = 1; k < chain.size(); ++k) {
      const Node& node = nodes_[chain[k]];
      const std::vector<Pose2> samples = SampleCurve(nodes_[chain[k - 1]].pose, primitives_[node.primitive], step);
      path->poses.insert(path->poses.end(), samples.begin() + 1, samples.end());
    }
    if (shot != nullptr) {
      const std::vector<Pose2> samples = SampleCurve(path->poses.back(), *shot, step);
      path->poses.insert(path->poses.end(), samples.begin() + 1, samples.end());
      // Land exactly on the goal (the curve's end differs from it by rounding only).
      path->poses.back().x = goal_.x;
      path->poses.back().y = goal_.y;
    }
    return std::move(*path);
  }

  const CostMap& costs_;
  const GridFrame& frame_;
  const Pose2 start_;
  const Pose2 goal_;
  const HybridAStarOptions& options_;
  SearchDeadline& deadline_;
  int bins_ = 72;
  double bin_size_ = 0;
  double radius_ = 0;
  double tolerance_m_ = 0;
  bool any_heading_ = true;
  std::vector<SteeringCurve> primitives_;
  // Cells per side of a heuristic cell.
  static constexpr int kHeuristicDownsample = 2;
  int heuristic_width_ = 0;
  std::vector<PrimitiveSamples> primitive_samples_;
  int expansions_since_shot_ = 0;
  std::vector<float> obstacle_h_;
  std::vector<Node> nodes_;
  absl::flat_hash_map<uint64_t, int> index_;
  std::priority_queue<QueueEntry, std::vector<QueueEntry>, std::greater<QueueEntry>> open_;
};

}  // namespace

GridPath PlanHybridAStar(const CostMap& costs, const Pose2& start, const Pose2& goal, const HybridAStarOptions& options,
                         const SearchControl& control) {
  SearchDeadline deadline(control);
  if (!(options.min_turning_radius_m > 0) || !std::isfinite(options.min_turning_radius_m)) {
    GridPath path;
    path.message = "min_turning_radius_m must be a positive number of metres";
    FinishGridPath(costs, deadline, &path);
    return path;
  }
  HybridSearch search(costs, start, goal, options, &deadline);
  GridPath path = search.Run();
  FinishGridPath(costs, deadline, &path);
  return path;
}

}  // namespace sitenav::planner
