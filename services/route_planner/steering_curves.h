// Shortest paths of a car-like robot with a minimum turning radius and no obstacles: Dubins curves
// (forward only: the six words LSL, RSR, LSR, RSL, RLR, LRL) and Reeds-Shepp curves (forward and reverse:
// the 48 words of the families CSC, CCC, CCCC, CCSC, CCSCC with cusps). They are Hybrid-A*'s analytic
// expansions and part of its heuristic.
//
//   SteeringCurve curve = ShortestReedsShepp(from, to, /*radius_m=*/0.4);
//   curve.length_m() ...
//   for (const Pose2& pose : SampleCurve(from, curve, 0.05)) ...   // ends at `to`
//
// Written from the geometry of Dubins (1957), Shkel & Lumelsky (2001) and Reeds & Shepp (1990).
// Pure functions, thread-safe.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_STEERING_CURVES_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_STEERING_CURVES_H_

#include <array>
#include <vector>

#include "services/route_planner/grid_astar.h"

namespace sitenav::planner {

// One piece of a curve: an arc turning left or right at the minimum radius, or a straight line.
struct CurveSegment {
  enum Kind : char { kLeft = 'L', kStraight = 'S', kRight = 'R' };
  Kind kind = kStraight;
  // Signed length in units of the radius (for arcs: the angle turned, in radians); negative = reverse.
  double length = 0.0;
};

struct SteeringCurve {
  std::array<CurveSegment, 5> segments{};
  int count = 0;        // segments used; 0 = no curve
  double radius_m = 0.0;

  bool valid() const { return count > 0; }
  // Length in metres (sum of |segment| * radius).
  double length_m() const;
  // True when some segment drives in reverse.
  bool has_reverse() const;
  // Letters and directions, e.g. "L+S+R+" or "L+R-L+".
  std::string Word() const;
};

// The shortest forward-only path from `from` to `to` (always exists for radius_m > 0).
SteeringCurve ShortestDubins(const Pose2& from, const Pose2& to, double radius_m);

// The shortest path that may reverse (always exists for radius_m > 0).
SteeringCurve ShortestReedsShepp(const Pose2& from, const Pose2& to, double radius_m);

// The pose reached from `from` after the first `distance_m` metres of `curve` (clamped to its length).
Pose2 CurvePoseAt(const Pose2& from, const SteeringCurve& curve, double distance_m);

// Poses along `curve` every `step_m` metres or less, from `from` (included) to the end (included). The
// yaw is the robot's heading (it points backwards along the direction of travel on reverse pieces).
std::vector<Pose2> SampleCurve(const Pose2& from, const SteeringCurve& curve, double step_m);

// Normalises an angle to (-pi, pi].
double WrapAngle(double angle);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_STEERING_CURVES_H_
