#include "services/route_planner/steering_curves.h"

#include <cmath>
#include <limits>
#include <string>

namespace sitenav::planner {
namespace {

constexpr double kPi = M_PI;
constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kHalfPi = 0.5 * M_PI;
// Slack of the sign tests of the Reeds-Shepp formulas (their lengths are exact up to rounding).
constexpr double kZero = 1e-9;

using Kind = CurveSegment::Kind;
constexpr Kind L = CurveSegment::kLeft;
constexpr Kind S = CurveSegment::kStraight;
constexpr Kind R = CurveSegment::kRight;

// [0, 2 pi).
double WrapPositive(double a) {
  double v = std::fmod(a, kTwoPi);
  if (v < 0) v += kTwoPi;
  if (v >= kTwoPi) v = 0;
  return v;
}

void Polar(double x, double y, double* r, double* theta) {
  *r = std::sqrt(x * x + y * y);
  *theta = std::atan2(y, x);
}

// The goal in the start's frame, in units of the radius.
struct Normalised {
  double x, y, phi;
};
Normalised Normalise(const Pose2& from, const Pose2& to, double radius) {
  const double dx = to.x - from.x, dy = to.y - from.y;
  const double c = std::cos(from.yaw), s = std::sin(from.yaw);
  return {(c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, WrapAngle(to.yaw - from.yaw)};
}

// Keeps the shortest of the candidate words offered.
class Shortest {
 public:
  explicit Shortest(double radius) { best_.radius_m = radius; }
  void Offer(std::initializer_list<Kind> kinds, std::initializer_list<double> lengths) {
    double total = 0;
    for (double l : lengths) total += std::abs(l);
    if (!(total < best_length_)) return;
    best_length_ = total;
    best_.count = 0;
    auto length = lengths.begin();
    for (Kind kind : kinds) best_.segments[best_.count++] = {kind, *length++};
  }
  SteeringCurve curve() const { return best_; }

 private:
  SteeringCurve best_;
  double best_length_ = std::numeric_limits<double>::infinity();
};

// L <-> R, for the reflected words.
constexpr Kind Flip(Kind k) { return k == L ? R : k == R ? L : S; }

// ---------------------------------------------------------------------------------------------------
// Dubins: the start at the origin facing +x, goal (x, y, phi), unit radius. Left circles are centred at
// (0, 1) and (x - sin phi, y + cos phi), right circles at (0, -1) and (x + sin phi, y - cos phi).
// ---------------------------------------------------------------------------------------------------

// L S L: the outer tangent of the two left circles, parallel to the line between their centres.
bool DubinsLSL(double x, double y, double phi, double* t, double* u, double* v) {
  double theta = 0;
  Polar(x - std::sin(phi), y - 1 + std::cos(phi), u, &theta);
  *t = WrapPositive(theta);
  *v = WrapPositive(phi - theta);
  return true;
}

// L S R: the inner tangent from the start's left circle to the goal's right circle.
bool DubinsLSR(double x, double y, double phi, double* t, double* u, double* v) {
  double rho = 0, theta = 0;
  Polar(x + std::sin(phi), y - 1 - std::cos(phi), &rho, &theta);
  if (rho < 2) return false;
  *u = std::sqrt(rho * rho - 4);
  const double heading = theta + std::atan2(2.0, *u);
  *t = WrapPositive(heading);
  *v = WrapPositive(heading - phi);
  return true;
}

// L R L: a right circle tangent to both left circles (their centres at most 4 apart). Two placements;
// `side` picks one.
bool DubinsLRL(double x, double y, double phi, int side, double* t, double* u, double* v) {
  const Eigen::Vector2d c1(0, 1), c2(x - std::sin(phi), y + std::cos(phi));
  const Eigen::Vector2d d = c2 - c1;
  const double rho = d.norm();
  if (rho > 4 || rho < 1e-12) return false;
  const double a = std::atan2(d.y(), d.x()) + side * std::acos(rho / 4);
  const Eigen::Vector2d c3 = c1 + 2 * Eigen::Vector2d(std::cos(a), std::sin(a));
  const Eigen::Vector2d e = c2 - c3;
  const double b = std::atan2(e.y(), e.x());
  *t = WrapPositive(a + kHalfPi);       // position angle on c1 from -pi/2 to a
  *u = WrapPositive(a + kPi - b);       // clockwise on c3 from a + pi to b
  *v = WrapPositive(phi - (b - kHalfPi));
  return true;
}

// ---------------------------------------------------------------------------------------------------
// Reeds-Shepp (Reeds & Shepp 1990, section 8; 'p' a forward piece, 'm' a reverse one, 'u' a piece of
// length u, 'mod' to (-pi, pi]). Each base formula serves four words through the time flip
// (x, y, phi) -> (-x, y, -phi), all lengths negated, and the reflection (x, y, phi) -> (x, -y, -phi),
// left and right swapped; the CCC and CCSC families also through the backwards word (the path read
// from the goal).
// ---------------------------------------------------------------------------------------------------

// Formula 8.1.
bool LpSpLp(double x, double y, double phi, double* t, double* u, double* v) {
  Polar(x - std::sin(phi), y - 1 + std::cos(phi), u, t);
  if (*t < -kZero) return false;
  *v = WrapAngle(phi - *t);
  return *v >= -kZero;
}

// Formula 8.2.
bool LpSpRp(double x, double y, double phi, double* t, double* u, double* v) {
  double rho = 0, theta = 0;
  Polar(x + std::sin(phi), y - 1 - std::cos(phi), &rho, &theta);
  const double rho2 = rho * rho;
  if (rho2 < 4) return false;
  *u = std::sqrt(rho2 - 4);
  *t = WrapAngle(theta + std::atan2(2.0, *u));
  *v = WrapAngle(*t - phi);
  return *t >= -kZero && *v >= -kZero;
}

// Formula 8.3 / 8.4: L+ R- L (the middle piece reversed).
bool LpRmL(double x, double y, double phi, double* t, double* u, double* v) {
  double rho = 0, theta = 0;
  Polar(x - std::sin(phi), y - 1 + std::cos(phi), &rho, &theta);
  if (rho > 4) return false;
  *u = -2 * std::asin(0.25 * rho);
  *t = WrapAngle(theta + 0.5 * *u + kPi);
  *v = WrapAngle(phi - *t + *u);
  return *t >= -kZero && *u <= kZero;
}

void TauOmega(double u, double v, double xi, double eta, double phi, double* tau, double* omega) {
  const double delta = WrapAngle(u - v);
  const double a = std::sin(u) - std::sin(delta);
  const double b = std::cos(u) - std::cos(delta) - 1;
  const double t1 = std::atan2(eta * a - xi * b, xi * a + eta * b);
  const double t2 = 2 * (std::cos(delta) - std::cos(v) - std::cos(u)) + 3;
  *tau = t2 < 0 ? WrapAngle(t1 + kPi) : WrapAngle(t1);
  *omega = WrapAngle(*tau - u + v - phi);
}

// Formula 8.7: L+ R+u L-u R-.
bool LpRupLumRm(double x, double y, double phi, double* t, double* u, double* v) {
  const double xi = x + std::sin(phi), eta = y - 1 - std::cos(phi);
  const double rho = 0.25 * (2 + std::sqrt(xi * xi + eta * eta));
  if (rho > 1) return false;
  *u = std::acos(rho);
  TauOmega(*u, -*u, xi, eta, phi, t, v);
  return *t >= -kZero && *v <= kZero;
}

// Formula 8.8: L+ R-u L-u R+.
bool LpRumLumRp(double x, double y, double phi, double* t, double* u, double* v) {
  const double xi = x + std::sin(phi), eta = y - 1 - std::cos(phi);
  const double rho = (20 - xi * xi - eta * eta) / 16;
  if (rho < 0 || rho > 1) return false;
  *u = -std::acos(rho);
  if (*u < -kHalfPi) return false;
  TauOmega(*u, *u, xi, eta, phi, t, v);
  return *t >= -kZero && *v >= -kZero;
}

// Formula 8.9: L+ R-pi/2 S- L-.
bool LpRmSmLm(double x, double y, double phi, double* t, double* u, double* v) {
  double rho = 0, theta = 0;
  Polar(x - std::sin(phi), y - 1 + std::cos(phi), &rho, &theta);
  if (rho < 2) return false;
  const double r = std::sqrt(rho * rho - 4);
  *u = 2 - r;
  *t = WrapAngle(theta + std::atan2(r, -2.0));
  *v = WrapAngle(phi - kHalfPi - *t);
  return *t >= -kZero && *u <= kZero && *v <= kZero;
}

// Formula 8.10: L+ R-pi/2 S- R-.
bool LpRmSmRm(double x, double y, double phi, double* t, double* u, double* v) {
  double rho = 0, theta = 0;
  Polar(-(y - 1 - std::cos(phi)), x + std::sin(phi), &rho, &theta);
  if (rho < 2) return false;
  *t = theta;
  *u = 2 - rho;
  *v = WrapAngle(*t + kHalfPi - phi);
  return *t >= -kZero && *u <= kZero && *v <= kZero;
}

// Formula 8.11: L+ R-pi/2 S- L-pi/2 R+.
bool LpRmSLmRp(double x, double y, double phi, double* t, double* u, double* v) {
  const double xi = x + std::sin(phi), eta = y - 1 - std::cos(phi);
  double rho = 0, theta = 0;
  Polar(xi, eta, &rho, &theta);
  if (rho < 2) return false;
  *u = 4 - std::sqrt(rho * rho - 4);
  if (*u > kZero) return false;
  *t = WrapAngle(std::atan2((4 - *u) * xi - 2 * eta, -2 * xi + (*u - 4) * eta));
  *v = WrapAngle(*t - phi);
  return *t >= -kZero && *v >= -kZero;
}

using Formula = bool (*)(double, double, double, double*, double*, double*);

// Offers the four symmetric words of a base formula: `kinds` is the base word; `lengths` maps the
// formula's (t, u, v) to the pieces' lengths.
template <typename Lengths>
void OfferFamily(Shortest* best, Formula formula, double x, double y, double phi, std::initializer_list<Kind> kinds,
                 Lengths lengths) {
  double t = 0, u = 0, v = 0;
  struct Variant {
    double x, y, phi;
    bool flip_time, reflect;
  };
  const Variant variants[4] = {{x, y, phi, false, false},
                               {-x, y, -phi, true, false},
                               {x, -y, -phi, false, true},
                               {-x, -y, phi, true, true}};
  for (const Variant& var : variants) {
    if (!formula(var.x, var.y, var.phi, &t, &u, &v)) continue;
    std::array<double, 5> l{};
    const int n = lengths(t, u, v, &l);
    std::array<Kind, 5> k{};
    int i = 0;
    for (Kind kind : kinds) k[i++] = var.reflect ? Flip(kind) : kind;
    if (var.flip_time) {
      for (int j = 0; j < n; ++j) l[j] = -l[j];
    }
    switch (n) {
      case 3: best->Offer({k[0], k[1], k[2]}, {l[0], l[1], l[2]}); break;
      case 4: best->Offer({k[0], k[1], k[2], k[3]}, {l[0], l[1], l[2], l[3]}); break;
      case 5: best->Offer({k[0], k[1], k[2], k[3], k[4]}, {l[0], l[1], l[2], l[3], l[4]}); break;
      default: break;
    }
  }
}

}  // namespace

double WrapAngle(double angle) {
  double v = std::fmod(angle, kTwoPi);
  if (v <= -kPi) v += kTwoPi;
  if (v > kPi) v -= kTwoPi;
  return v;
}

double SteeringCurve::length_m() const {
  double total = 0;
  for (int i = 0; i < count; ++i) total += std::abs(segments[i].length);
  return total * radius_m;
}

bool SteeringCurve::has_reverse() const {
  for (int i = 0; i < count; ++i) {
    if (segments[i].length < 0) return true;
  }
  return false;
}

std::string SteeringCurve::Word() const {
  std::string word;
  for (int i = 0; i < count; ++i) {
    word += static_cast<char>(segments[i].kind);
    word += segments[i].length < 0 ? '-' : '+';
  }
  return word;
}

SteeringCurve ShortestDubins(const Pose2& from, const Pose2& to, double radius_m) {
  const Normalised g = Normalise(from, to, radius_m);
  Shortest best(radius_m);
  double t = 0, u = 0, v = 0;
  // Each base word and its mirror image (reflection about the start's heading swaps L and R).
  for (int reflect = 0; reflect < 2; ++reflect) {
    const double y = reflect ? -g.y : g.y;
    const double phi = reflect ? -g.phi : g.phi;
    auto k = [&](Kind kind) { return reflect ? Flip(kind) : kind; };
    if (DubinsLSL(g.x, y, phi, &t, &u, &v)) best.Offer({k(L), S, k(L)}, {t, u, v});
    if (DubinsLSR(g.x, y, phi, &t, &u, &v)) best.Offer({k(L), S, k(R)}, {t, u, v});
    for (int side : {-1, 1}) {
      if (DubinsLRL(g.x, y, phi, side, &t, &u, &v)) best.Offer({k(L), k(R), k(L)}, {t, u, v});
    }
  }
  return best.curve();
}

SteeringCurve ShortestReedsShepp(const Pose2& from, const Pose2& to, double radius_m) {
  const Normalised g = Normalise(from, to, radius_m);
  const double x = g.x, y = g.y, phi = g.phi;
  Shortest best(radius_m);
  auto tuv = [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {t, u, v, 0, 0};
    return 3;
  };
  auto vut = [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {v, u, t, 0, 0};
    return 3;
  };
  // CSC.
  OfferFamily(&best, LpSpLp, x, y, phi, {L, S, L}, tuv);
  OfferFamily(&best, LpSpRp, x, y, phi, {L, S, R}, tuv);
  // CCC, forwards and read backwards.
  const double xb = x * std::cos(phi) + y * std::sin(phi);
  const double yb = x * std::sin(phi) - y * std::cos(phi);
  OfferFamily(&best, LpRmL, x, y, phi, {L, R, L}, tuv);
  OfferFamily(&best, LpRmL, xb, yb, phi, {L, R, L}, vut);
  // CCCC.
  OfferFamily(&best, LpRupLumRm, x, y, phi, {L, R, L, R}, [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {t, u, -u, v, 0};
    return 4;
  });
  OfferFamily(&best, LpRumLumRp, x, y, phi, {L, R, L, R}, [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {t, u, u, v, 0};
    return 4;
  });
  // CCSC, forwards and read backwards.
  auto ccsc = [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {t, -kHalfPi, u, v, 0};
    return 4;
  };
  auto cscc = [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {v, u, -kHalfPi, t, 0};
    return 4;
  };
  OfferFamily(&best, LpRmSmLm, x, y, phi, {L, R, S, L}, ccsc);
  OfferFamily(&best, LpRmSmRm, x, y, phi, {L, R, S, R}, ccsc);
  OfferFamily(&best, LpRmSmLm, xb, yb, phi, {L, S, R, L}, cscc);
  OfferFamily(&best, LpRmSmRm, xb, yb, phi, {R, S, R, L}, cscc);
  // CCSCC.
  OfferFamily(&best, LpRmSLmRp, x, y, phi, {L, R, S, L, R}, [](double t, double u, double v, std::array<double, 5>* l) {
    *l = {t, -kHalfPi, u, -kHalfPi, v};
    return 5;
  });
  return best.curve();
}

namespace {

// Moves `pose` along one piece by `length` (units of the radius, signed).
void Advance(CurveSegment::Kind kind, double length, double radius, Pose2* pose) {
  const double th = pose->yaw;
  switch (kind) {
    case CurveSegment::kLeft:
      pose->x += radius * (std::sin(th + length) - std::sin(th));
      pose->y += radius * (std::cos(th) - std::cos(th + length));
      pose->yaw = WrapAngle(th + length);
      break;
    case CurveSegment::kRight:
      pose->x += radius * (std::sin(th) - std::sin(th - length));
      pose->y += radius * (std::cos(th - length) - std::cos(th));
      pose->yaw = WrapAngle(th - length);
      break;
    case CurveSegment::kStraight:
      pose->x += radius * length * std::cos(th);
      pose->y += radius * length * std::sin(th);
      break;
  }
}

}  // namespace

Pose2 CurvePoseAt(const Pose2& from, const SteeringCurve& curve, double distance_m) {
  Pose2 pose = from;
  double left = distance_m / curve.radius_m;
  for (int i = 0; i < curve.count && left > 0; ++i) {
    const CurveSegment& seg = curve.segments[i];
    const double take = std::min(left, std::abs(seg.length));
    Advance(seg.kind, seg.length < 0 ? -take : take, curve.radius_m, &pose);
    left -= take;
  }
  return pose;
}

std::vector<Pose2> SampleCurve(const Pose2& from, const SteeringCurve& curve, double step_m) {
  std::vector<Pose2> poses{from};
  Pose2 pose = from;
  const double step = step_m / curve.radius_m;
  for (int i = 0; i < curve.count; ++i) {
    const CurveSegment& seg = curve.segments[i];
    const double total = std::abs(seg.length);
    if (total < 1e-12) continue;
    const int pieces = std::max(1, static_cast<int>(std::ceil(total / step)));
    const double piece = seg.length / pieces;
    for (int k = 0; k < pieces; ++k) {
      Advance(seg.kind, piece, curve.radius_m, &pose);
      poses.push_back(pose);
    }
  }
  return poses;
}

}  // namespace sitenav::planner
