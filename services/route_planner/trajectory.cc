#include "services/route_planner/trajectory.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <memory>

#include "absl/strings/str_cat.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav::planner {

const char* TrajectoryStatusName(TrajectoryStatus status) {
  switch (status) {
    case TrajectoryStatus::kSucceeded: return "SUCCEEDED";
    case TrajectoryStatus::kEndpointOccupied: return "ENDPOINT_OCCUPIED";
    case TrajectoryStatus::kNoValidTrajectory: return "NO_VALID_TRAJECTORY";
    case TrajectoryStatus::kTimeout: return "TIMEOUT";
  }
  return "UNKNOWN";
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Vertical resolution of the obstacle-height levels of the 3-D distance, in metres.
constexpr double kLevelStepM = 0.05;
// Altitude above which an endpoint counts as in the air, in metres.
constexpr double kAirborneM = 0.05;

// Obstacles as columns from the floor to their top: per-cell heights, the altitude needed to fly over
// each cell, and a conservative 3-D distance from stacked 2-D distance transforms.
class ObstacleColumns {
 public:
  ObstacleColumns(const TrajectoryProblem& problem, const TrajectoryOptions& options)
      : ground_(*problem.ground), frame_(problem.ground->frame()) {
    const size_t n = frame_.cell_count();
    std::vector<float> top(n, -std::numeric_limits<float>::infinity());
    float highest = 0;
    for (size_t i = 0; i < n; ++i) {
      if (ground_.cost(static_cast<int>(i)) != kLethalCost) continue;
      const float h = i < problem.obstacle_top_m.size() ? problem.obstacle_top_m[i] : NAN;
      top[i] = std::isfinite(h) ? std::max(h, 0.0f) : std::numeric_limits<float>::infinity();
      if (std::isfinite(top[i])) highest = std::max(highest, top[i]);
    }
    // Altitude needed over each cell: the highest top within the robot's radius plus the air clearance.
    required_m_ = top;
    const int r = static_cast<int>(std::ceil(options.robot_radius_m / frame_.resolution_m));
    if (r > 0 && n > 0) {
      cv::Mat src(frame_.height, frame_.width, CV_32FC1, top.data());
      cv::Mat dst(frame_.height, frame_.width, CV_32FC1, required_m_.data());
      cv::dilate(src, dst, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
    }
    // Over the top by the air clearance, and never less than the body needs (the 3-D distance below
    // rounds obstacle tops up by one level).
    const float above = static_cast<float>(std::max(options.air_clearance_m, options.robot_radius_m + kLevelStepM));
    for (float& a : required_m_) a = std::isfinite(a) ? a + above : a;
    // Levels: walls (infinite tops), then finite tops >= k * step.
    std::vector<uint8_t> mask(n);
    for (size_t i = 0; i < n; ++i) mask[i] = std::isinf(top[i]) && top[i] > 0 ? kLethalCost : kFreeCost;
    walls_ = std::make_unique<CostMap>(frame_, mask);
    const int levels = static_cast<int>(std::ceil(highest / kLevelStepM)) + 1;
    size_t previous = 0;
    for (int k = 0; k < levels; ++k) {
      size_t count = 0;
      for (size_t i = 0; i < n; ++i) {
        const bool in = std::isfinite(top[i]) && top[i] >= k * kLevelStepM;
        mask[i] = in ? kLethalCost : kFreeCost;
        count += in;
      }
      if (count == 0) break;
      if (k > 0 && count == previous) {
        levels_.back().top_m = (k + 1) * kLevelStepM;  // the same cells: widen the level
        continue;
      }
      levels_.push_back({std::make_shared<CostMap>(frame_, mask), (k + 1) * kLevelStepM});
      previous = count;
    }
  }

  double RequiredAltitudeM(int index) const { return required_m_[index]; }
  // The same at a point; 0 outside the grid or where nothing is below.
  double RequiredAltitudeM(const Eigen::Vector2d& xy) const {
    int col = 0, row = 0;
    if (!frame_.WorldToCell(xy, &col, &row)) return 0.0;
    const double a = required_m_[frame_.Index(col, row)];
    return a > 0 ? a : 0.0;
  }

  // Distance from `p` (x, y, altitude above the floor) to the nearest obstacle, never more than the
  // true distance; `gradient` with respect to p.
  double Distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const {
    Eigen::Vector2d g2;
    double best = walls_->ObstacleDistanceM(p.head<2>(), &g2);
    *gradient << g2, 0.0;
    for (const Level& level : levels_) {
      const double d2 = level.distance->ObstacleDistanceM(p.head<2>(), &g2);
      const double gap = std::max(0.0, p.z() - level.top_m);
      const double d = std::hypot(d2, gap);
      if (d < best) {
        best = d;
        if (d > 1e-12) {
          *gradient << g2 * (d2 / d), gap / d;
        } else {
          gradient->setZero();
        }
      }
    }
    return best;
  }

 private:
  struct Level {
    std::shared_ptr<CostMap> distance;  // to cells whose top reaches this level
    double top_m;                       // the level's cells are below this height or taller
  };
  const CostMap& ground_;
  const GridFrame frame_;
  std::vector<float> required_m_;
  std::unique_ptr<CostMap> walls_;
  std::vector<Level> levels_;
};

// A point of the guide: x, y and altitude, and whether it is flown.
struct GuidePoint {
  Eigen::Vector3d p;  // z = altitude above the floor
  bool air = false;
};

// A uniform B-spline of degree p over control points with z = altitude above the floor.
Eigen::Vector3d DeBoor(const std::vector<Eigen::Vector3d>& points, int degree, int span, double t) {
  Eigen::Vector3d d[8];
  for (int k = 0; k <= degree; ++k) d[k] = points[span + k];
  const double x = span + degree + t;
  for (int r = 1; r <= degree; ++r) {
    for (int k = degree; k >= r; --k) {
      const double alpha = (x - (span + k)) / (degree + 1 - r);
      d[k] = (1 - alpha) * d[k - 1] + alpha * d[k];
    }
  }
  return d[degree];
}

double Excess(double value, double limit) { return value > limit ? (value - limit) * (value - limit) : 0.0; }

class SplineObjective {
 public:
  SplineObjective(const ObstacleColumns& columns, const TrajectoryOptions& options, std::vector<bool> air)
      : columns_(columns), options_(options), air_(std::move(air)) {}

  double knot_interval_s = 0.25;
  double collision_weight = 10.0;

  // The lowest a flown control point may be: the altitude needed over every control point of the spans
  // it shapes (so that the curve, in their convex hull, clears what lies below).
  double AltitudeFloor(const std::vector<Eigen::Vector3d>& p, int i) const {
    double floor = 0;
    const int n = static_cast<int>(p.size());
    for (int j = std::max(0, i - options_.degree); j <= std::min(n - 1, i + options_.degree); ++j) {
      const double need = columns_.RequiredAltitudeM(p[j].head<2>());
      if (std::isfinite(need)) floor = std::max(floor, need);
    }
    return floor;
  }
  bool air(int i) const { return air_[i]; }

  // f_total and its gradient over all control points (the caller masks fixed coordinates).
  double Evaluate(const std::vector<Eigen::Vector3d>& p, std::vector<Eigen::Vector3d>* grad,
                  TrajectoryCostTerms* terms) const {
    const int n = static_cast<int>(p.size());
    const int deg = options_.degree;
    grad->assign(n, Eigen::Vector3d::Zero());
    TrajectoryCostTerms t;
    // Smoothness: squared jerk of the control points.
    for (int i = 0; i + 3 < n; ++i) {
      const Eigen::Vector3d j = p[i + 3] - 3 * p[i + 2] + 3 * p[i + 1] - p[i];
      t.smoothness += j.squaredNorm();
      const Eigen::Vector3d g = 2 * options_.smoothness_weight * j;
      (*grad)[i + 3] += g;
      (*grad)[i + 2] -= 3 * g;
      (*grad)[i + 1] += 3 * g;
      (*grad)[i] -= g;
    }
    // Collision, eq. 7-8, over the free control points.
    for (int i = deg; i <= n - 1 - deg; ++i) {
      Eigen::Vector3d dg;
      const double clearance = columns_.Distance(p[i], &dg) - options_.robot_radius_m;
      if (clearance <= options_.clearance_threshold_m) {
        const double e = clearance - options_.clearance_threshold_m;
        t.collision += e * e;
        (*grad)[i] += collision_weight * 2 * e * dg;
      }
      // Eq. 8 has no gradient inside an obstacle (the distance is 0 there): a flown control point is
      // also held above the tops below it, so the smoothness term cannot pull it down through them.
      if (!air_[i]) continue;
      const double need = AltitudeFloor(p, i);
      if (p[i].z() < need) {
        const double e = need - p[i].z();
        t.collision += e * e;
        (*grad)[i].z() -= collision_weight * 2 * e;
      }
    }
    // Feasibility: velocity and acceleration control points within the limits.
    const double dt = knot_interval_s;
    const double v2 = options_.max_speed_mps * options_.max_speed_mps;
    const double a2 = options_.max_accel_mps2 * options_.max_accel_mps2;
    for (int i = 0; i + 1 < n; ++i) {
      const Eigen::Vector3d v = (p[i + 1] - p[i]) / dt;
      const double s = v.squaredNorm();
      if (s <= v2) continue;
      t.feasibility += Excess(s, v2);
      const Eigen::Vector3d g = options_.feasibility_weight * 2 * (s - v2) * 2 * v / dt;
      (*grad)[i + 1] += g;
      (*grad)[i] -= g;
    }
    for (int i = 0; i + 2 < n; ++i) {
      const Eigen::Vector3d a = (p[i + 2] - 2 * p[i + 1] + p[i]) / (dt * dt);
      const double s = a.squaredNorm();
      if (s <= a2) continue;
      t.feasibility += Excess(s, a2);
      const Eigen::Vector3d g = options_.feasibility_weight * 2 * (s - a2) * 2 * a / (dt * dt);
      (*grad)[i + 2] += g;
      (*grad)[i + 1] -= 2 * g;
      (*grad)[i] += g;
    }
    // Ground curvature, with a local central-difference gradient.
    for (int i = 1; i + 1 < n; ++i) {
      if (air_[i - 1] || air_[i] || air_[i + 1]) continue;
      const double c = Curvature(p[i - 1], p[i], p[i + 1]);
      if (c <= 0) continue;
      t.curvature += c;
      const double h = 1e-6;
      for (int k = -1; k <= 1; ++k) {
        for (int axis = 0; axis < 2; ++axis) {
          Eigen::Vector3d q[3] = {p[i - 1], p[i], p[i + 1]};
          q[k + 1][axis] += h;
          const double up = Curvature(q[0], q[1], q[2]);
          q[k + 1][axis] -= 2 * h;
          const double down = Curvature(q[0], q[1], q[2]);
          (*grad)[i + k][axis] += options_.curvature_weight * (up - down) / (2 * h);
        }
      }
    }
    t.total = options_.smoothness_weight * t.smoothness + collision_weight * t.collision +
              options_.feasibility_weight * t.feasibility + options_.curvature_weight * t.curvature;
    if (terms != nullptr) *terms = t;
    return t.total;
  }

 private:
  // Squared excess of the discrete curvature at b over the limit.
  double Curvature(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) const {
    const Eigen::Vector2d chord = (c - a).head<2>() / 2;
    const double l2 = chord.squaredNorm();
    if (l2 < 1e-8) return 0;
    const double k = (a - 2 * b + c).head<2>().norm() / l2;
    return Excess(k, options_.max_ground_curvature_per_m);
  }

  const ObstacleColumns& columns_;
  const TrajectoryOptions& options_;
  std::vector<bool> air_;
};

// L-BFGS over the free coordinates; false when the deadline cut it short.
bool MinimiseLbfgs(const SplineObjective& objective, const std::vector<std::array<bool, 3>>& free, int max_iterations,
                   SearchDeadline* deadline, std::vector<Eigen::Vector3d>* points) {
  const int n = static_cast<int>(points->size());
  auto pack = [&](const std::vector<Eigen::Vector3d>& v) {
    std::vector<double> x;
    for (int i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) {
        if (free[i][a]) x.push_back(v[i][a]);
      }
    }
    return Eigen::Map<Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size())).eval();
  };
  auto unpack = [&](const Eigen::VectorXd& x, std::vector<Eigen::Vector3d>* v) {
    int k = 0;
    for (int i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) {
        if (free[i][a]) (*v)[i][a] = x[k++];
      }
    }
  };
  std::vector<Eigen::Vector3d> grad_points;
  std::vector<Eigen::Vector3d> trial = *points;
  auto f_and_g = [&](const Eigen::VectorXd& x, Eigen::VectorXd* g) {
    unpack(x, &trial);
    const double f = objective.Evaluate(trial, &grad_points, nullptr);
    *g = pack(grad_points);
    return f;
  };
  Eigen::VectorXd x = pack(*points);
  if (x.size() == 0) return true;
  Eigen::VectorXd g;
  double f = f_and_g(x, &g);
  constexpr int kMemory = 8;
  std::deque<Eigen::VectorXd> s_hist, y_hist;
  for (int it = 0; it < max_iterations; ++it) {
    if (deadline->Check() != PlanStatus::kSucceeded) {
      unpack(x, points);
      return false;
    }
    if (g.norm() < 1e-7) break;
    // Two-loop recursion for the search direction.
    Eigen::VectorXd q = g;
    std::vector<double> alpha(s_hist.size());
    for (int k = static_cast<int>(s_hist.size()) - 1; k >= 0; --k) {
      alpha[k] = s_hist[k].dot(q) / y_hist[k].dot(s_hist[k]);
      q -= alpha[k] * y_hist[k];
    }
    if (!s_hist.empty()) q *= s_hist.back().dot(y_hist.back()) / y_hist.back().squaredNorm();
    for (size_t k = 0; k < s_hist.size(); ++k) {
      const double beta = y_hist[k].dot(q) / y_hist[k].dot(s_hist[k]);
      q += s_hist[k] * (alpha[k] - beta);
    }
    Eigen::VectorXd direction = -q;
    if (direction.dot(g) >= 0) direction = -g;  // not a descent direction: fall back to the gradient
    // Backtracking (Armijo).
    double step = s_hist.empty() ? std::min(1.0, 0.1 / std::max(1e-12, g.norm())) : 1.0;
    Eigen::VectorXd x_new, g_new;
    double f_new = kInf;
    bool accepted = false;
    for (int k = 0; k < 40; ++k) {
      x_new = x + step * direction;
      f_new = f_and_g(x_new, &g_new);
      if (f_new <= f + 1e-4 * step * direction.dot(g)) {
        accepted = true;
        break;
      }
      step *= 0.5;
    }
    if (!accepted) break;
    const Eigen::VectorXd s = x_new - x, y = g_new - g;
    const double improvement = f - f_new;
    x = x_new;
    g = g_new;
    f = f_new;
    if (s.dot(y) > 1e-12) {
      s_hist.push_back(s);
      y_hist.push_back(y);
      if (static_cast<int>(s_hist.size()) > kMemory) s_hist.pop_front(), y_hist.pop_front();
    }
    if (improvement < 1e-10 * std::max(1.0, std::abs(f))) break;
  }
  unpack(x, points);
  return true;
}

// Resamples the guide every `spacing` metres of plan length; a sample is flown when a guide point flown
// lies between it and its neighbours, at the highest altitude among them.
std::vector<GuidePoint> Resample(const std::vector<GuidePoint>& guide, double spacing) {
  std::vector<double> along{0};
  for (size_t i = 1; i < guide.size(); ++i) {
    along.push_back(along.back() + (guide[i].p.head<2>() - guide[i - 1].p.head<2>()).norm());
  }
  const double total = along.back();
  const int count = std::max(2, static_cast<int>(std::ceil(total / spacing)) + 1);
  std::vector<GuidePoint> out;
  size_t j = 0;
  for (int k = 0; k < count; ++k) {
    const double s = total * k / (count - 1);
    while (j + 2 < guide.size() && along[j + 1] < s) ++j;
    const double span = std::max(1e-12, along[j + 1] - along[j]);
    const double f = std::clamp((s - along[j]) / span, 0.0, 1.0);
    GuidePoint g;
    g.p = guide[j].p + f * (guide[j + 1].p - guide[j].p);
    // Flown when any guide point within half a spacing is flown.
    double altitude = 0;
    for (size_t i = 0; i < guide.size(); ++i) {
      if (guide[i].air && std::abs(along[i] - s) <= 0.5 * spacing + 1e-9) {
        g.air = true;
        altitude = std::max(altitude, guide[i].p.z());
      }
    }
    g.p.z() = g.air ? altitude : 0.0;
    out.push_back(g);
  }
  out.front() = guide.front();
  out.back() = guide.back();
  return out;
}

}  // namespace

LandAirTrajectory OptimizeLandAirTrajectory(const TrajectoryProblem& problem, const TrajectoryOptions& options,
                                            const SearchControl& control) {
  SearchDeadline deadline(control);
  LandAirTrajectory result;
  auto done = [&](TrajectoryStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.planning_time_s = deadline.Elapsed();
    return result;
  };
  const CostMap& ground = *problem.ground;
  const GridFrame& frame = ground.frame();
  const int deg = std::clamp(options.degree, 3, 5);
  const double max_altitude =
      options.max_altitude_m >= 0 ? options.max_altitude_m : problem.band_top_m > 0 ? problem.band_top_m : 3.0;
  ObstacleColumns columns(problem, options);

  // Endpoints.
  const Eigen::Vector3d start(problem.start.x(), problem.start.y(),
                              problem.start_in_air ? std::max(0.0, problem.start.z() - problem.floor_z_m) : 0.0);
  const double goal_alt = problem.goal.z() - problem.floor_z_m;
  const Eigen::Vector3d goal(problem.goal.x(), problem.goal.y(), goal_alt > kAirborneM ? goal_alt : 0.0);
  for (const auto& [name, p] : {std::pair<const char*, Eigen::Vector3d>{"start", start}, {"goal", goal}}) {
    int col = 0, row = 0;
    if (!frame.WorldToCell(p.head<2>(), &col, &row)) {
      return done(TrajectoryStatus::kEndpointOccupied, absl::StrCat(name, " lies outside the grid"));
    }
    Eigen::Vector3d unused;
    const bool occupied = p.z() > 0 ? columns.Distance(p, &unused) < options.robot_radius_m
                                    : !IsTraversable(ground.cost(col, row), false);
    if (occupied) {
      return done(TrajectoryStatus::kEndpointOccupied,
                  absl::StrCat(name, " (", p.x(), ", ", p.y(), ") at altitude ", p.z(), " m lies in an obstacle"));
    }
  }

  // The guide: ground where the inflated map is free, flight over obstacles that can be flown over.
  StepCostGrid steps;
  steps.frame = frame;
  steps.per_m.resize(frame.cell_count());
  for (size_t i = 0; i < steps.per_m.size(); ++i) {
    const uint8_t c = ground.cost(static_cast<int>(i));
    const double need = columns.RequiredAltitudeM(static_cast<int>(i));
    if (c < kInscribedCost) {
      steps.per_m[i] = static_cast<float>(1.0 + options.cost_penalty * c / kMaxNonObstacleCost);
    } else if (std::isfinite(need) && need <= max_altitude) {
      steps.per_m[i] = static_cast<float>(options.air_cost_ratio);
    } else {
      steps.per_m[i] = std::numeric_limits<float>::infinity();
    }
  }
  std::vector<Eigen::Vector3d> stops{start};
  std::vector<const TrajectoryKeypoint*> stop_keys{nullptr};
  for (const TrajectoryKeypoint& k : problem.keypoints) {
    stops.push_back({k.position.x(), k.position.y(), std::max(0.0, k.position.z() - problem.floor_z_m)});
    stop_keys.push_back(&k);
  }
  stops.push_back(goal);
  stop_keys.push_back(nullptr);
  std::vector<GuidePoint> guide;
  auto guide_point = [&](const Eigen::Vector2d& xy, double min_altitude, bool force_air) {
    int col = 0, row = 0;
    frame.WorldToCell(xy, &col, &row);
    const int index = frame.Index(col, row);
    GuidePoint g;
    g.air = force_air || ground.cost(index) >= kInscribedCost;
    const double need = columns.RequiredAltitudeM(index);
    g.p << xy, g.air ? std::max({min_altitude, std::isfinite(need) ? need : 0.0, options.air_clearance_m}) : 0.0;
    return g;
  };
  guide.push_back(guide_point(start.head<2>(), start.z(), start.z() > 0));
  for (size_t leg = 0; leg + 1 < stops.size(); ++leg) {
    SearchControl leg_control = control;
    leg_control.time_budget_s = std::max(0.0, control.time_budget_s - deadline.Elapsed());
    const Pose2 a{stops[leg].x(), stops[leg].y(), 0}, b{stops[leg + 1].x(), stops[leg + 1].y(), 0};
    const GridPath path = PlanOnStepCosts(steps, a, b, -1.0, leg_control);
    if (path.status == PlanStatus::kTimeout || path.status == PlanStatus::kCancelled) {
      return done(TrajectoryStatus::kTimeout, absl::StrCat("guide search: ", path.message));
    }
    if (path.status != PlanStatus::kSucceeded) {
      return done(path.status == PlanStatus::kStartOccupied || path.status == PlanStatus::kGoalOccupied
                      ? TrajectoryStatus::kEndpointOccupied
                      : TrajectoryStatus::kNoValidTrajectory,
                  absl::StrCat("no way on the ground or by air between stop ", leg, " and stop ", leg + 1, " (",
                               PlanStatusName(path.status), ")"));
    }
    for (size_t i = 1; i < path.poses.size(); ++i) guide.push_back(guide_point(path.poses[i].xy(), 0.0, false));
    const TrajectoryKeypoint* key = stop_keys[leg + 1];
    GuidePoint end = guide_point(stops[leg + 1].head<2>(), stops[leg + 1].z(),
                                 stops[leg + 1].z() > kAirborneM || (key != nullptr && key->force_air));
    if (key != nullptr && key->force_land && !end.air) end.p.z() = 0;
    if (path.poses.size() > 1) {
      guide.back() = end;
    } else {
      guide.push_back(end);
    }
  }
  for (const GuidePoint& g : guide) result.guide.push_back(g.p);

  // Initial control points: the resampled guide, flights flattened at their highest altitude and
  // started p control points early and ended p late (so the spans over the obstacle are level), the ends
  // repeated p times (position at the start and goal, zero velocity and acceleration there).
  std::vector<GuidePoint> samples = Resample(guide, options.control_point_spacing_m);
  std::vector<bool> flown(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) flown[i] = samples[i].air;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!flown[i]) continue;
    size_t j = i;
    double cruise = 0;
    while (j < samples.size() && flown[j]) cruise = std::max(cruise, samples[j].p.z()), ++j;
    const size_t lo = i >= static_cast<size_t>(deg) ? i - deg : 0;
    const size_t hi = std::min(j - 1 + deg, samples.size() - 1);
    for (size_t k = lo; k <= hi; ++k) {
      const bool endpoint = k == 0 || k + 1 == samples.size();
      if (endpoint && !samples[k].air) continue;  // a land start or goal stays on the floor
      samples[k].air = true;
      samples[k].p.z() = endpoint ? samples[k].p.z() : cruise;
    }
    i = j;
  }
  std::vector<Eigen::Vector3d> points;
  std::vector<bool> air;
  for (int k = 1; k < deg; ++k) points.push_back(samples.front().p), air.push_back(samples.front().air);
  for (const GuidePoint& g : samples) points.push_back(g.p), air.push_back(g.air);
  for (int k = 1; k < deg; ++k) points.push_back(samples.back().p), air.push_back(samples.back().air);
  const int n = static_cast<int>(points.size());
  std::vector<std::array<bool, 3>> free(n, {false, false, false});
  for (int i = deg; i <= n - 1 - deg; ++i) free[i] = {true, true, static_cast<bool>(air[i])};

  SplineObjective objective(columns, options, air);
  objective.knot_interval_s = options.control_point_spacing_m / options.max_speed_mps;
  objective.collision_weight = options.collision_weight;
  bool in_time = true;
  double min_clearance = -kInf;
  std::vector<Eigen::Vector3d> best = points;
  // Rounds of optimisation, each with a stiffer collision term, until the sampled curve is clear.
  auto clearance_of = [&](const std::vector<Eigen::Vector3d>& p) {
    double least = kInf;
    const int spans = static_cast<int>(p.size()) - deg;
    const int per_span = std::max(4, static_cast<int>(std::ceil(options.control_point_spacing_m / (0.5 * frame.resolution_m))));
    for (int s = 0; s < spans; ++s) {
      for (int k = 0; k <= per_span; ++k) {
        Eigen::Vector3d unused;
        const Eigen::Vector3d q = DeBoor(p, deg, s, static_cast<double>(k) / per_span);
        least = std::min(least, columns.Distance(q, &unused) - options.robot_radius_m);
      }
    }
    return least;
  };
  for (int round = 0; round < 4 && in_time; ++round) {
    in_time = MinimiseLbfgs(objective, free, options.max_iterations, &deadline, &points);
    for (int i = 0; i < n; ++i) {
      if (!air[i]) {
        points[i].z() = 0.0;
      } else if (free[i][2]) {
        points[i].z() = std::clamp(points[i].z(), objective.AltitudeFloor(points, i), max_altitude);
      }
    }
    const double clearance = clearance_of(points);
    if (clearance > min_clearance) min_clearance = clearance, best = points;
    if (clearance >= 0) break;
    objective.collision_weight *= 5;
  }
  points = best;
  std::vector<Eigen::Vector3d> unused_gradient;
  objective.Evaluate(points, &unused_gradient, &result.costs);

  // Stretch time until the derivative control points honour the limits.
  double dt = objective.knot_interval_s;
  double worst_v = 0, worst_a = 0;
  for (int i = 0; i + 1 < n; ++i) worst_v = std::max(worst_v, (points[i + 1] - points[i]).norm() / dt);
  for (int i = 0; i + 2 < n; ++i) {
    worst_a = std::max(worst_a, (points[i + 2] - 2 * points[i + 1] + points[i]).norm() / (dt * dt));
  }
  dt *= std::max({1.0, worst_v / options.max_speed_mps, std::sqrt(worst_a / options.max_accel_mps2)}) * (1 + 1e-9);

  // Segments: a span is flown when any of its control points is.
  const int spans = n - deg;
  const int per_span = std::max(4, static_cast<int>(std::ceil(options.control_point_spacing_m / frame.resolution_m)));
  std::vector<Eigen::Vector3d> velocity(n - 1);
  for (int i = 0; i + 1 < n; ++i) velocity[i] = (points[i + 1] - points[i]) / dt;
  auto span_air = [&](int s) {
    for (int k = 0; k <= deg; ++k) {
      if (air[s + k]) return true;
    }
    return false;
  };
  for (int s = 0; s < spans;) {
    const bool flying = span_air(s);
    int e = s;
    while (e + 1 < spans && span_air(e + 1) == flying) ++e;
    TrajectoryPiece piece;
    piece.mode = flying ? LocomotionMode::kAir : LocomotionMode::kLand;
    piece.degree = deg;
    piece.knot_interval_s = dt;
    for (int i = s; i <= e + deg; ++i) {
      piece.control_points.push_back({points[i].x(), points[i].y(), points[i].z() + problem.floor_z_m});
    }
    for (int span = s; span <= e; ++span) {
      for (int k = span == s ? 0 : 1; k <= per_span; ++k) {
        const double t = static_cast<double>(k) / per_span;
        const Eigen::Vector3d q = DeBoor(points, deg, span, t);
        TrajectoryPoint sample;
        sample.time_s = (span + t) * dt;
        sample.position = {q.x(), q.y(), q.z() + problem.floor_z_m};
        sample.altitude_m = q.z();
        sample.speed_mps = DeBoor(velocity, deg - 1, span, t).norm();
        if (!piece.samples.empty()) piece.length_m += (sample.position - piece.samples.back().position).norm();
        piece.samples.push_back(sample);
        result.max_altitude_m = std::max(result.max_altitude_m, q.z());
      }
    }
    const double time = (e - s + 1) * dt;
    (flying ? result.air_length_m : result.land_length_m) += piece.length_m;
    (flying ? result.air_time_s : result.land_time_s) += time;
    if (!result.segments.empty()) ++result.mode_switches;
    result.segments.push_back(std::move(piece));
    s = e + 1;
  }
  result.length_m = result.land_length_m + result.air_length_m;
  result.duration_s = result.land_time_s + result.air_time_s;
  result.predicted_energy_j = options.land_power_w * result.land_time_s + options.air_power_w * result.air_time_s +
                              options.mode_switch_energy_j * result.mode_switches;
  result.min_clearance_m = min_clearance;
  if (!in_time) {
    return done(TrajectoryStatus::kTimeout, absl::StrCat("time budget ran out; best trajectory so far (clearance ",
                                                         min_clearance, " m)"));
  }
  if (min_clearance < 0) {
    return done(TrajectoryStatus::kNoValidTrajectory,
                absl::StrCat("the optimised spline still touches an obstacle (clearance ", min_clearance, " m)"));
  }
  return done(TrajectoryStatus::kSucceeded,
              absl::StrCat(result.segments.size(), " segments, ", result.land_length_m, " m on land, ",
                           result.air_length_m, " m in the air, clearance ", min_clearance, " m"));
}

}  // namespace sitenav::planner
