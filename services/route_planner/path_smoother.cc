#include "services/route_planner/path_smoother.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "services/route_planner/steering_curves.h"

namespace sitenav::planner {
namespace {

// True when the heading points against the direction of travel from `a` to `b` (a reverse piece).
bool Reversing(const Pose2& a, const Pose2& b) {
  const Eigen::Vector2d d = b.xy() - a.xy();
  return d.squaredNorm() > 0 && d.dot(Eigen::Vector2d(std::cos(a.yaw), std::sin(a.yaw))) < 0;
}

class Smoother {
 public:
  Smoother(const CostMap& costs, const SmootherOptions& options) : costs_(costs), options_(options) {}

  // Smooths path[begin..end] in place, ends fixed.
  void SmoothPiece(std::vector<Eigen::Vector2d>* points, const std::vector<double>& floor_m, size_t begin,
                   size_t end) const {
    if (end < begin + 2) return;
    std::vector<Eigen::Vector2d>& p = *points;
    const std::vector<Eigen::Vector2d> original(p.begin() + begin, p.begin() + end + 1);
    for (int it = 0; it < options_.max_iterations; ++it) {
      double change = 0;
      for (size_t i = begin + 1; i < end; ++i) {
        const Eigen::Vector2d& data = original[i - begin];
        const Eigen::Vector2d candidate =
            p[i] + options_.w_data * (data - p[i]) + options_.w_smooth * (p[i - 1] + p[i + 1] - 2 * p[i]);
        if (!Acceptable(candidate, floor_m[i]) || !SegmentAcceptable(p[i - 1], candidate, floor_m[i]) ||
            !SegmentAcceptable(candidate, p[i + 1], floor_m[i])) {
          continue;
        }
        change += (candidate - p[i]).norm();
        p[i] = candidate;
      }
      if (change < options_.tolerance_m) break;
    }
  }

  // The clearance a vertex must keep.
  double Floor(const Eigen::Vector2d& point) const {
    return std::min(costs_.ObstacleDistanceM(point), options_.keep_clearance_m);
  }

 private:
  bool Acceptable(const Eigen::Vector2d& point, double floor_m) const {
    if (!IsTraversable(costs_.CostAt(point), options_.allow_unknown)) return false;
    return costs_.ObstacleDistanceM(point) >= floor_m;
  }

  // Every cell the segment a-b crosses is traversable (a grid traversal after Amanatides & Woo, both
  // cells at a corner), and samples every quarter cell keep the clearance floor.
  bool SegmentAcceptable(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double floor_m) const {
    const GridFrame& frame = costs_.frame();
    const Eigen::Vector2d g0 = frame.WorldToGrid(a), g1 = frame.WorldToGrid(b), d = g1 - g0;
    int c = static_cast<int>(std::floor(g0.x())), r = static_cast<int>(std::floor(g0.y()));
    const int ce = static_cast<int>(std::floor(g1.x())), re = static_cast<int>(std::floor(g1.y()));
    const int sx = d.x() > 0 ? 1 : -1, sy = d.y() > 0 ? 1 : -1;
    const double inf = std::numeric_limits<double>::infinity();
    double tx = d.x() != 0 ? ((sx > 0 ? c + 1 : c) - g0.x()) / d.x() : inf;
    double ty = d.y() != 0 ? ((sy > 0 ? r + 1 : r) - g0.y()) / d.y() : inf;
    const double dtx = d.x() != 0 ? sx / d.x() : inf, dty = d.y() != 0 ? sy / d.y() : inf;
    auto free = [&](int col, int row) {
      return frame.Contains(col, row) && IsTraversable(costs_.cost(col, row), options_.allow_unknown);
    };
    for (int guard = std::abs(ce - c) + std::abs(re - r) + 2; guard > 0; --guard) {
      if (!free(c, r)) return false;
      if (c == ce && r == re) break;
      if (std::abs(tx - ty) < 1e-12) {
        if (!free(c + sx, r) || !free(c, r + sy)) return false;
        c += sx, r += sy, tx += dtx, ty += dty;
      } else if (tx < ty) {
        c += sx, tx += dtx;
      } else {
        r += sy, ty += dty;
      }
    }
    const int n = static_cast<int>(std::ceil((b - a).norm() / (0.25 * frame.resolution_m)));
    for (int k = 1; k < n; ++k) {
      if (costs_.ObstacleDistanceM(a + (b - a) * (static_cast<double>(k) / n)) < floor_m) return false;
    }
    return true;
  }

  const CostMap& costs_;
  const SmootherOptions& options_;
};

}  // namespace

std::vector<Pose2> SmoothPath(const CostMap& costs, const std::vector<Pose2>& path, const SmootherOptions& options) {
  if (path.size() < 3) return path;
  Smoother smoother(costs, options);
  std::vector<Eigen::Vector2d> points;
  std::vector<double> floor_m;
  std::vector<bool> reverse;  // of the piece leaving each pose
  std::vector<double> clearance;
  for (size_t i = 0; i < path.size(); ++i) {
    points.push_back(path[i].xy());
    clearance.push_back(smoother.Floor(path[i].xy()));
    reverse.push_back(i + 1 < path.size() && Reversing(path[i], path[i + 1]));
  }
  const int window = std::max(0, options.clearance_window);
  for (size_t i = 0; i < path.size(); ++i) {
    const size_t lo = i >= static_cast<size_t>(window) ? i - window : 0;
    const size_t hi = std::min(path.size() - 1, i + window);
    floor_m.push_back(*std::min_element(clearance.begin() + lo, clearance.begin() + hi + 1));
  }
  reverse.back() = reverse[reverse.size() - 2];
  size_t begin = 0;
  for (size_t i = 1; i < path.size(); ++i) {
    const bool cusp = i + 1 < path.size() && reverse[i] != reverse[i - 1];
    if (cusp || i + 1 == path.size()) {
      smoother.SmoothPiece(&points, floor_m, begin, i);
      begin = i;
    }
  }
  std::vector<Pose2> out = path;
  for (size_t i = 1; i + 1 < out.size(); ++i) {
    out[i].x = points[i].x();
    out[i].y = points[i].y();
    const Eigen::Vector2d d = points[i + 1] - points[i];
    if (d.squaredNorm() > 0) out[i].yaw = WrapAngle(std::atan2(d.y(), d.x()) + (reverse[i] ? M_PI : 0.0));
  }
  return out;
}

}  // namespace sitenav::planner
