#include "services/bim_ingest/ifc_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "absl/container/flat_hash_map.h"

namespace sitenav::bim {

using Eigen::Vector2d;
using Eigen::Vector3d;

bool Footprint::Contains(const Vector2d& p) const {
  for (const Polygon2& polygon : polygons) {
    if (!internal::RingContains(polygon.outer, p)) continue;
    bool in_hole = false;
    for (const auto& hole : polygon.holes) in_hole = in_hole || internal::RingContains(hole, p);
    if (!in_hole) return true;
  }
  return false;
}

double Footprint::Area() const {
  double area = 0.0;
  for (const Polygon2& polygon : polygons) {
    area += std::abs(internal::SignedArea(polygon.outer));
    for (const auto& hole : polygon.holes) area -= std::abs(internal::SignedArea(hole));
  }
  return area;
}

std::pair<double, double> Footprint::Extent(const Vector2d& u) const {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (const Polygon2& polygon : polygons) {
    for (const Vector2d& v : polygon.outer) {
      lo = std::min(lo, v.dot(u));
      hi = std::max(hi, v.dot(u));
    }
  }
  return {lo, hi};
}

namespace {

// Signed area and the area-weighted centroid sum (centroid * area) of a ring.
std::pair<double, Vector2d> RingMoments(const internal::Ring2& ring) {
  double area2 = 0.0;
  Vector2d sum = Vector2d::Zero();
  if (ring.size() < 3) return {0.0, sum};
  const Vector2d origin = ring[0];  // shifted for precision far from the world origin
  for (size_t i = 0; i < ring.size(); ++i) {
    const Vector2d a = ring[i] - origin;
    const Vector2d b = ring[(i + 1) % ring.size()] - origin;
    const double cross = a.x() * b.y() - b.x() * a.y();
    area2 += cross;
    sum += (a + b) * cross;
  }
  const double area = area2 / 2.0;
  return {area, sum / 6.0 + origin * area};
}

}  // namespace

Vector2d Footprint::Centroid() const {
  double weight = 0.0;
  Vector2d sum = Vector2d::Zero();
  Vector2d vertex_sum = Vector2d::Zero();
  size_t vertices = 0;
  for (const Polygon2& polygon : polygons) {
    auto [area, moment] = RingMoments(polygon.outer);
    double sign = area < 0 ? -1.0 : 1.0;
    weight += area * sign;
    sum += moment * sign;
    for (const auto& hole : polygon.holes) {
      auto [hole_area, hole_moment] = RingMoments(hole);
      double hole_sign = hole_area < 0 ? 1.0 : -1.0;  // holes subtract whatever their orientation
      weight += hole_area * hole_sign;
      sum += hole_moment * hole_sign;
    }
    for (const Vector2d& v : polygon.outer) vertex_sum += v;
    vertices += polygon.outer.size();
  }
  if (std::abs(weight) > 1e-12) return sum / weight;
  return vertices > 0 ? Vector2d(vertex_sum / static_cast<double>(vertices)) : Vector2d::Zero();
}

namespace internal {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool Finite(const Vector3d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }
bool Finite(const Vector2d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()); }

// A unit vector from `v`, or nullopt when it is absent, non-finite or (almost) zero.
std::optional<Vector3d> Unit(const std::optional<Vector3d>& v) {
  if (!v || !Finite(*v)) return std::nullopt;
  const double n = v->norm();
  if (!(n > 1e-12) || !std::isfinite(n)) return std::nullopt;
  return *v / n;
}

// IFC FirstProjAxis: `arg` (default +X, or +Y when z is +X) made orthogonal to z and unit.
Vector3d FirstProjAxis(const Vector3d& z, const std::optional<Vector3d>& arg) {
  auto project = [&](const Vector3d& v) -> std::optional<Vector3d> {
    Vector3d x = v - v.dot(z) * z;
    return Unit(x);
  };
  if (auto a = Unit(arg)) {
    if (auto x = project(*a)) return *x;
  }
  for (const Vector3d& fallback : {Vector3d::UnitX().eval(), Vector3d::UnitY().eval(), Vector3d::UnitZ().eval()}) {
    if (auto x = project(fallback)) return *x;
  }
  return Vector3d::UnitX();
}

}  // namespace

Eigen::Affine3d AxisPlacement(const Vector3d& origin, const std::optional<Vector3d>& axis,
                              const std::optional<Vector3d>& ref_direction) {
  const Vector3d z = Unit(axis).value_or(Vector3d::UnitZ());
  const Vector3d x = FirstProjAxis(z, ref_direction);
  const Vector3d y = z.cross(x);
  Eigen::Affine3d frame = Eigen::Affine3d::Identity();
  frame.linear().col(0) = x;
  frame.linear().col(1) = y;
  frame.linear().col(2) = z;
  frame.translation() = Finite(origin) ? origin : Vector3d::Zero();
  return frame;
}

Eigen::Affine3d CartesianTransform(const Vector3d& origin, const std::optional<Vector3d>& axis1,
                                   const std::optional<Vector3d>& axis2, const std::optional<Vector3d>& axis3,
                                   double scale_x, double scale_y, double scale_z) {
  // IFC BaseAxis (3D): D3 from axis3, D1 = FirstProjAxis(D3, axis1), D2 = SecondProjAxis(D3, D1, axis2).
  const Vector3d d3 = Unit(axis3).value_or(Vector3d::UnitZ());
  const Vector3d d1 = FirstProjAxis(d3, axis1);
  Vector3d d2 = d3.cross(d1);
  if (auto a2 = Unit(axis2)) {
    Vector3d v = *a2 - a2->dot(d3) * d3 - a2->dot(d1) * d1;
    if (auto u = Unit(v)) d2 = *u;  // may point against d3 x d1: a mirroring operator
  }
  auto scale = [](double s) { return std::isfinite(s) && s != 0.0 ? s : 1.0; };
  Eigen::Affine3d map = Eigen::Affine3d::Identity();
  map.linear().col(0) = d1 * scale(scale_x);
  map.linear().col(1) = d2 * scale(scale_y);
  map.linear().col(2) = d3 * scale(scale_z);
  map.translation() = Finite(origin) ? origin : Vector3d::Zero();
  return map;
}

double SignedArea(const Ring2& ring) { return RingMoments(ring).first; }

bool RingContains(const Ring2& ring, const Vector2d& p) {
  bool inside = false;
  const size_t n = ring.size();
  if (n < 3) return false;
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Vector2d& a = ring[i];
    const Vector2d& b = ring[j];
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (p.x() < x) inside = !inside;
    }
  }
  return inside;
}

bool CleanRing(Ring2* ring, double tolerance) {
  Ring2 out;
  out.reserve(ring->size());
  for (const Vector2d& v : *ring) {
    if (!Finite(v)) continue;
    if (!out.empty() && (out.back() - v).norm() <= tolerance) continue;
    out.push_back(v);
  }
  while (out.size() > 1 && (out.back() - out.front()).norm() <= tolerance) out.pop_back();
  *ring = std::move(out);
  if (ring->size() < 3) return false;
  const double area = std::abs(SignedArea(*ring));
  return std::isfinite(area) && area > tolerance * tolerance;
}

bool NormalizePolygon(Polygon2* polygon, double tolerance) {
  if (!CleanRing(&polygon->outer, tolerance)) return false;
  if (SignedArea(polygon->outer) < 0) std::reverse(polygon->outer.begin(), polygon->outer.end());
  std::vector<Ring2> holes;
  for (Ring2& hole : polygon->holes) {
    if (!CleanRing(&hole, tolerance)) continue;
    if (SignedArea(hole) > 0) std::reverse(hole.begin(), hole.end());
    holes.push_back(std::move(hole));
  }
  polygon->holes = std::move(holes);
  return true;
}

void AppendArc(const Vector2d& center, double radius, double start, double end, Ring2* out, double max_step) {
  if (!std::isfinite(start) || !std::isfinite(end) || !std::isfinite(radius) || !Finite(center)) return;
  double sweep = std::clamp(end - start, -2 * kPi, 2 * kPi);
  if (!(max_step > 1e-3)) max_step = 1e-3;
  const int steps = std::clamp(static_cast<int>(std::ceil(std::abs(sweep) / max_step)), 1, 4096);
  for (int i = 0; i <= steps; ++i) {
    const double a = start + sweep * i / steps;
    out->push_back(center + radius * Vector2d(std::cos(a), std::sin(a)));
  }
}

std::optional<std::pair<Vector2d, double>> CircleThrough(const Vector2d& a, const Vector2d& b, const Vector2d& c) {
  const Vector2d ab = b - a;
  const Vector2d ac = c - a;
  const double d = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  const double scale = std::max(ab.squaredNorm(), ac.squaredNorm());
  if (!(std::abs(d) > 1e-12 * scale) || !std::isfinite(d)) return std::nullopt;
  const Vector2d center(a.x() + (ac.y() * ab.squaredNorm() - ab.y() * ac.squaredNorm()) / d,
                        a.y() + (ab.x() * ac.squaredNorm() - ac.x() * ab.squaredNorm()) / d);
  if (!Finite(center)) return std::nullopt;
  return std::make_pair(center, (a - center).norm());
}

std::vector<Face3> PrismFaces(const Polygon2& profile, const Eigen::Affine3d& to_world, const Vector3d& extrusion) {
  std::vector<Face3> faces;
  auto lift = [&](const Ring2& ring) {
    Ring3 out;
    out.reserve(ring.size());
    for (const Vector2d& p : ring) out.push_back(to_world * Vector3d(p.x(), p.y(), 0.0));
    return out;
  };
  std::vector<Ring3> rings = {lift(profile.outer)};
  for (const Ring2& hole : profile.holes) rings.push_back(lift(hole));
  // Bottom reversed, top as is, sides (a, b, b+e, a+e): one consistent orientation whatever the sign of
  // the extrusion against the profile's normal (ProjectShell finds which from the volume).
  Face3 bottom;
  Face3 top;
  for (size_t r = 0; r < rings.size(); ++r) {
    Ring3 reversed(rings[r].rbegin(), rings[r].rend());
    Ring3 lifted;
    for (const Vector3d& p : rings[r]) lifted.push_back(p + extrusion);
    if (r == 0) {
      bottom.outer = std::move(reversed);
      top.outer = std::move(lifted);
    } else {
      bottom.inner.push_back(std::move(reversed));
      top.inner.push_back(std::move(lifted));
    }
    const Ring3& ring = rings[r];
    for (size_t i = 0; i < ring.size(); ++i) {
      const Vector3d& a = ring[i];
      const Vector3d& b = ring[(i + 1) % ring.size()];
      faces.push_back({{a, b, b + extrusion, a + extrusion}, {}});
    }
  }
  faces.push_back(std::move(bottom));
  faces.push_back(std::move(top));
  return faces;
}

namespace {

// Newell's normal of a loop (its length is twice the loop's area).
Vector3d Newell(const Ring3& loop) {
  Vector3d n = Vector3d::Zero();
  for (size_t i = 0; i < loop.size(); ++i) {
    const Vector3d& a = loop[i];
    const Vector3d& b = loop[(i + 1) % loop.size()];
    n += Vector3d((a.y() - b.y()) * (a.z() + b.z()), (a.z() - b.z()) * (a.x() + b.x()),
                  (a.x() - b.x()) * (a.y() + b.y()));
  }
  return n;
}

// Six times the signed volume of the cone from `apex` over a loop (fan triangulation).
double ConeVolume6(const Ring3& loop, const Vector3d& apex) {
  double v = 0.0;
  for (size_t i = 1; i + 1 < loop.size(); ++i) {
    v += (loop[0] - apex).dot((loop[i] - apex).cross(loop[i + 1] - apex));
  }
  return v;
}

Ring2 Flatten(const Ring3& ring) {
  Ring2 out;
  out.reserve(ring.size());
  for (const Vector3d& p : ring) out.emplace_back(p.x(), p.y());
  return out;
}

}  // namespace

namespace {

// Vertices within `tolerance` of each other become one (a hash grid of cells `tolerance` wide; each cell
// heads a chain of its vertices).
template <int kDim>
class VertexWelder {
 public:
  using Point = Eigen::Matrix<double, kDim, 1>;
  VertexWelder(double tolerance, size_t expected) : tolerance_(tolerance > 0 ? tolerance : 1e-9) {
    vertices_.reserve(expected);
    next_.reserve(expected);
    grid_.reserve(expected);
  }

  int Add(const Point& p) {
    int64_t cell[3] = {0, 0, 0};
    for (int d = 0; d < kDim; ++d) cell[d] = Cell(p[d]);
    // The point's own cell first: most repeats are exact.
    if (int found = Search(Key(cell[0], cell[1], cell[2]), p); found >= 0) return found;
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        for (int64_t dz = kDim == 3 ? -1 : 0; dz <= (kDim == 3 ? 1 : 0); ++dz) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          if (int found = Search(Key(cell[0] + dx, cell[1] + dy, cell[2] + dz), p); found >= 0) return found;
        }
      }
    }
    const int index = static_cast<int>(vertices_.size());
    vertices_.push_back(p);
    auto [it, inserted] = grid_.emplace(Key(cell[0], cell[1], cell[2]), index);
    next_.push_back(inserted ? -1 : it->second);
    if (!inserted) it->second = index;
    return index;
  }

  const std::vector<Point>& vertices() const { return vertices_; }

 private:
  int Search(uint64_t key, const Point& p) const {
    auto it = grid_.find(key);
    if (it == grid_.end()) return -1;
    for (int index = it->second; index >= 0; index = next_[index]) {
      if ((vertices_[index] - p).squaredNorm() <= tolerance_ * tolerance_) return index;
    }
    return -1;
  }
  int64_t Cell(double v) const {
    const double c = std::floor(v / tolerance_);
    return static_cast<int64_t>(std::isfinite(c) ? std::clamp(c, -1e15, 1e15) : 0.0);
  }
  static uint64_t Key(int64_t x, int64_t y, int64_t z) {
    return static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull ^ (static_cast<uint64_t>(y) + 0x632BE59BD9B4E019ull) * 31 ^
           static_cast<uint64_t>(z) * 0xC2B2AE3D27D4EB4Full;
  }

  double tolerance_;
  std::vector<Point> vertices_;
  std::vector<int> next_;
  absl::flat_hash_map<uint64_t, int> grid_;
};

}  // namespace

std::vector<Polygon2> ProjectShell(const std::vector<Face3>& faces, double tolerance) {
  // Loops of each usable face: the outer one first, holes turned against it.
  struct Loops {
    std::vector<Ring3> rings;
    Vector3d normal;                    // Newell normal of the outer loop as written
  };
  std::vector<Loops> loops;
  loops.reserve(faces.size());
  Eigen::AlignedBox3d box;
  auto finite = [](const Ring3& ring) {
    for (const Vector3d& p : ring) {
      if (!Finite(p)) return false;
    }
    return true;
  };
  for (const Face3& face : faces) {
    if (face.outer.size() < 3 || !finite(face.outer)) continue;
    const Vector3d n = Newell(face.outer);
    if (!(n.norm() > tolerance * tolerance)) continue;
    Loops l;
    l.normal = n;
    l.rings.push_back(face.outer);
    for (const Ring3& inner : face.inner) {
      if (inner.size() < 3 || !finite(inner)) continue;
      Ring3 ring = inner;
      if (Newell(ring).dot(n) > 0) std::reverse(ring.begin(), ring.end());
      l.rings.push_back(std::move(ring));
    }
    for (const Vector3d& p : face.outer) box.extend(p);
    loops.push_back(std::move(l));
  }
  if (loops.empty()) return {};

  // Faces of real exports are not always oriented alike (Revit surface models): turn them so that
  // neighbours run their shared edges in opposite directions, one connected piece at a time.
  size_t corners = 0;
  for (const Loops& l : loops) {
    for (const Ring3& ring : l.rings) corners += ring.size();
  }
  VertexWelder<3> welder(tolerance, corners);
  struct EdgeUse {
    uint64_t edge;  // undirected: smaller vertex id first
    int face;
    bool forward;   // runs from the smaller id to the larger
    bool operator<(const EdgeUse& o) const { return edge < o.edge || (edge == o.edge && face < o.face); }
  };
  std::vector<EdgeUse> uses;
  uses.reserve(corners);
  std::vector<int> ids;
  for (size_t f = 0; f < loops.size(); ++f) {
    for (const Ring3& ring : loops[f].rings) {
      ids.clear();
      for (const Vector3d& p : ring) ids.push_back(welder.Add(p));
      for (size_t i = 0; i < ids.size(); ++i) {
        const int a = ids[i];
        const int b = ids[(i + 1) % ids.size()];
        if (a == b) continue;
        const uint64_t key = static_cast<uint64_t>(std::min(a, b)) << 32 | static_cast<uint32_t>(std::max(a, b));
        uses.push_back({key, static_cast<int>(f), a < b});
      }
    }
  }
  std::sort(uses.begin(), uses.end());
  std::vector<std::vector<std::pair<int, bool>>> neighbours(loops.size());  // (face, same direction on an edge)
  for (size_t i = 0; i < uses.size();) {
    size_t j = i + 1;
    while (j < uses.size() && uses[j].edge == uses[i].edge) ++j;
    for (size_t k = i + 1; k < j; ++k) {
      const bool same = uses[i].forward == uses[k].forward;
      neighbours[uses[i].face].emplace_back(uses[k].face, same);
      neighbours[uses[k].face].emplace_back(uses[i].face, same);
    }
    i = j;
  }
  for (auto& list : neighbours) std::sort(list.begin(), list.end());
  std::vector<int> flip(loops.size(), -1);  // -1 unvisited, 0 as written, 1 reversed
  std::vector<int> component(loops.size(), -1);
  int components = 0;
  for (size_t seed = 0; seed < loops.size(); ++seed) {
    if (flip[seed] >= 0) continue;
    std::vector<int> stack = {static_cast<int>(seed)};
    flip[seed] = 0;
    component[seed] = components;
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      for (const auto& [g, same] : neighbours[f]) {
        if (flip[g] >= 0) continue;
        flip[g] = same ? 1 - flip[f] : flip[f];
        component[g] = components;
        stack.push_back(g);
      }
    }
    ++components;
  }

  // Per piece: outward when its volume is positive; an open piece keeps whichever side covers more plan.
  const Vector3d apex = box.min();
  std::vector<double> volume6(components, 0.0);
  std::vector<double> up(components, 0.0);
  std::vector<double> down(components, 0.0);
  auto slope = [](const Vector3d& n) { return n.z() / n.norm(); };
  for (size_t f = 0; f < loops.size(); ++f) {
    const double sign = flip[f] == 1 ? -1.0 : 1.0;
    double v = 0.0;
    for (const Ring3& ring : loops[f].rings) v += ConeVolume6(ring, apex);
    volume6[component[f]] += sign * v;
    const double s = sign * slope(loops[f].normal);
    if (s > 1e-3) up[component[f]] += sign * loops[f].normal.z();
    if (s < -1e-3) down[component[f]] -= sign * loops[f].normal.z();
  }
  const Vector3d size = box.sizes();
  const double box_volume = std::max(size.x(), tolerance) * std::max(size.y(), tolerance) * std::max(size.z(), tolerance);
  std::vector<double> sense(components, 1.0);
  for (int c = 0; c < components; ++c) {
    if (std::isfinite(volume6[c]) && std::abs(volume6[c]) / 6.0 > 1e-6 * box_volume) {
      sense[c] = volume6[c] > 0 ? 1.0 : -1.0;
    } else {
      sense[c] = down[c] >= up[c] ? 1.0 : -1.0;
    }
  }

  std::vector<Polygon2> tiles;
  for (size_t f = 0; f < loops.size(); ++f) {
    const double sign = (flip[f] == 1 ? -1.0 : 1.0) * sense[component[f]];
    if (sign * slope(loops[f].normal) >= -1e-3) continue;  // keep the faces looking down, out of the solid
    Polygon2 tile;
    tile.outer = Flatten(loops[f].rings[0]);
    for (size_t r = 1; r < loops[f].rings.size(); ++r) tile.holes.push_back(Flatten(loops[f].rings[r]));
    if (NormalizePolygon(&tile, tolerance)) tiles.push_back(std::move(tile));
  }
  return MergeTiles(std::move(tiles), tolerance);
}

namespace {

uint64_t EdgeKey(int from, int to) { return static_cast<uint64_t>(static_cast<uint32_t>(from)) << 32 | static_cast<uint32_t>(to); }

}  // namespace

std::vector<Polygon2> MergeTiles(std::vector<Polygon2> tiles, double tolerance) {
  std::vector<Polygon2> normalized;
  for (Polygon2& tile : tiles) {
    if (NormalizePolygon(&tile, tolerance)) normalized.push_back(std::move(tile));
  }
  if (normalized.size() <= 1) return normalized;
  size_t corners = 0;
  for (const Polygon2& tile : normalized) {
    corners += tile.outer.size();
    for (const Ring2& hole : tile.holes) corners += hole.size();
  }
  if (corners > 200000) return normalized;  // beyond any real room or element: left as tiles

  VertexWelder<2> welder(tolerance, corners);
  std::vector<std::pair<int, int>> edges;
  edges.reserve(corners);
  auto add_ring = [&](const Ring2& ring) {
    int previous = -1;
    int start = -1;
    for (const Vector2d& p : ring) {
      const int id = welder.Add(p);
      if (start < 0) start = id;
      if (previous >= 0 && previous != id) edges.emplace_back(previous, id);
      previous = id;
    }
    if (previous >= 0 && previous != start) edges.emplace_back(previous, start);
  };
  for (const Polygon2& tile : normalized) {
    add_ring(tile.outer);
    for (const Ring2& hole : tile.holes) add_ring(hole);
  }
  const std::vector<Vector2d>& vertices = welder.vertices();

  // Edges shared by two tiles run in opposite directions and cancel.
  auto cancel = [](const std::vector<std::pair<int, int>>& in) {
    absl::flat_hash_map<uint64_t, int> count;
    count.reserve(in.size());
    for (const auto& [a, b] : in) {
      auto reverse = count.find(EdgeKey(b, a));
      if (reverse != count.end() && reverse->second > 0) {
        --reverse->second;
      } else {
        ++count[EdgeKey(a, b)];
      }
    }
    std::vector<std::pair<int, int>> out;
    for (const auto& [key, n] : count) {
      for (int i = 0; i < n; ++i) out.emplace_back(static_cast<int>(key >> 32), static_cast<int>(key & 0xFFFFFFFFu));
    }
    std::sort(out.begin(), out.end());  // deterministic whatever the hash order
    return out;
  };
  std::vector<std::pair<int, int>> left = cancel(edges);

  // T-junctions: an edge of one tile running along two edges of another meets a vertex inside it; split
  // the edges that are left at such vertices (also left over) and cancel again.
  std::vector<int> candidates;
  for (const auto& [a, b] : left) {
    candidates.push_back(a);
    candidates.push_back(b);
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  // Sorted by x, so that each edge looks only at the vertices within its x range.
  std::sort(candidates.begin(), candidates.end(), [&](int a, int b) { return vertices[a].x() < vertices[b].x(); });
  std::vector<double> candidate_x;
  for (int w : candidates) candidate_x.push_back(vertices[w].x());
  {
    std::vector<std::pair<int, int>> split;
    bool any = false;
    size_t budget = 20'000'000;  // distance tests, against hostile inputs
    for (const auto& [a, b] : left) {
      const Vector2d pa = vertices[a];
      const Vector2d d = vertices[b] - pa;
      const double length2 = d.squaredNorm();
      std::vector<std::pair<double, int>> inside;
      const double x0 = std::min(pa.x(), vertices[b].x()) - tolerance;
      const double x1 = std::max(pa.x(), vertices[b].x()) + tolerance;
      const double y0 = std::min(pa.y(), vertices[b].y()) - tolerance;
      const double y1 = std::max(pa.y(), vertices[b].y()) + tolerance;
      for (size_t k = std::lower_bound(candidate_x.begin(), candidate_x.end(), x0) - candidate_x.begin();
           k < candidates.size() && candidate_x[k] <= x1 && budget > 0; ++k, --budget) {
        const int w = candidates[k];
        if (w == a || w == b || vertices[w].y() < y0 || vertices[w].y() > y1) continue;
        const double t = (vertices[w] - pa).dot(d) / length2;
        if (t <= 0.0 || t >= 1.0) continue;
        if ((pa + t * d - vertices[w]).norm() <= tolerance) inside.emplace_back(t, w);
      }
      std::sort(inside.begin(), inside.end());
      int from = a;
      for (const auto& [t, w] : inside) {
        split.emplace_back(from, w);
        from = w;
      }
      split.emplace_back(from, b);
      any = any || !inside.empty();
    }
    if (any) left = cancel(split);
  }
  const size_t remaining = left.size();
  std::vector<std::vector<int>> outgoing(vertices.size());
  for (const auto& [a, b] : left) {
    outgoing[a].push_back(b);
    if (outgoing[a].size() > 64) return normalized;  // a vertex shared by that many tiles: not a tiling
  }

  // Chain the remaining edges; at a vertex with several ways on, take the first clockwise from the way
  // back, which keeps the region on the left as small as possible (touching regions stay apart).
  std::vector<Ring2> rings;
  for (size_t start = 0; start < vertices.size(); ++start) {
    while (!outgoing[start].empty()) {
      std::vector<int> ids = {static_cast<int>(start)};
      int current = outgoing[start].back();
      outgoing[start].pop_back();
      int previous = static_cast<int>(start);
      size_t guard = 0;
      while (current != static_cast<int>(start)) {
        if (++guard > remaining || outgoing[current].empty()) return normalized;  // not consistent rings
        ids.push_back(current);
        const Vector2d back = vertices[previous] - vertices[current];
        const double back_angle = std::atan2(back.y(), back.x());
        size_t best = 0;
        double best_turn = 1e9;
        for (size_t k = 0; k < outgoing[current].size(); ++k) {
          const Vector2d way = vertices[outgoing[current][k]] - vertices[current];
          double turn = back_angle - std::atan2(way.y(), way.x());
          while (turn <= 1e-12) turn += 2 * kPi;
          while (turn > 2 * kPi + 1e-12) turn -= 2 * kPi;
          if (turn < best_turn) {
            best_turn = turn;
            best = k;
          }
        }
        previous = current;
        current = outgoing[current][best];
        outgoing[previous].erase(outgoing[previous].begin() + static_cast<std::ptrdiff_t>(best));
      }
      Ring2 ring;
      for (int id : ids) ring.push_back(vertices[id]);
      rings.push_back(std::move(ring));
    }
  }

  std::vector<Polygon2> merged;
  std::vector<Ring2> holes;
  for (Ring2& ring : rings) {
    if (!CleanRing(&ring, tolerance)) continue;
    if (SignedArea(ring) > 0) {
      merged.push_back({std::move(ring), {}});
    } else {
      holes.push_back(std::move(ring));
    }
  }
  for (Ring2& hole : holes) {
    // The smallest outer ring around the hole holds it; test edge midpoints nudged into the hole's
    // side, since a hole may touch its outer ring at vertices.
    int owner = -1;
    double owner_area = 0.0;
    for (size_t i = 0; i < hole.size() && owner < 0; ++i) {
      const Vector2d a = hole[i];
      const Vector2d b = hole[(i + 1) % hole.size()];
      const Vector2d d = b - a;
      // Hole rings run clockwise: the hole (outside the region) is on the right; probe on the left.
      const Vector2d probe = (a + b) / 2 + Vector2d(-d.y(), d.x()).normalized() * tolerance * 4;
      for (size_t m = 0; m < merged.size(); ++m) {
        if (!RingContains(merged[m].outer, probe)) continue;
        const double area = SignedArea(merged[m].outer);
        if (owner < 0 || area < owner_area) {
          owner = static_cast<int>(m);
          owner_area = area;
        }
      }
    }
    if (owner < 0) return normalized;
    merged[owner].holes.push_back(std::move(hole));
  }
  return merged.empty() ? normalized : merged;
}

std::optional<std::pair<double, double>> ExtentInStrip(const Footprint& footprint, const Vector2d& along, double lo,
                                                       double hi, const Vector2d& across) {
  double low = std::numeric_limits<double>::infinity();
  double high = -low;
  // Sutherland-Hodgman against the two sides of the strip.
  auto clip = [&](const Ring2& ring, double bound, double sign) {
    Ring2 out;
    for (size_t i = 0; i < ring.size(); ++i) {
      const Vector2d& a = ring[i];
      const Vector2d& b = ring[(i + 1) % ring.size()];
      const double da = sign * (a.dot(along) - bound);
      const double db = sign * (b.dot(along) - bound);
      if (da >= 0) out.push_back(a);
      if ((da >= 0) != (db >= 0)) out.push_back(a + (b - a) * (da / (da - db)));
    }
    return out;
  };
  for (const Polygon2& polygon : footprint.polygons) {
    for (const Vector2d& v : clip(clip(polygon.outer, lo, 1.0), hi, -1.0)) {
      if (!Finite(v)) continue;
      low = std::min(low, v.dot(across));
      high = std::max(high, v.dot(across));
    }
  }
  if (!(low <= high)) return std::nullopt;
  return std::make_pair(low, high);
}

double MinimumWidth(const std::vector<Vector2d>& input) {
  std::vector<Vector2d> points;
  for (const Vector2d& p : input) {
    if (Finite(p)) points.push_back(p);
  }
  if (points.size() < 3) return 0.0;
  std::sort(points.begin(), points.end(),
            [](const Vector2d& a, const Vector2d& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  auto cross = [](const Vector2d& o, const Vector2d& a, const Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  // Andrew's monotone chain, counter-clockwise.
  std::vector<Vector2d> hull(2 * points.size());
  size_t k = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  for (size_t i = points.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  hull.resize(k > 1 ? k - 1 : k);
  const size_t n = hull.size();
  if (n < 3) return 0.0;
  // Rotating calipers: for each edge the farthest vertex moves forward monotonically.
  double best = std::numeric_limits<double>::infinity();
  size_t far = 1;
  for (size_t i = 0; i < n; ++i) {
    const Vector2d& a = hull[i];
    const Vector2d& b = hull[(i + 1) % n];
    const double length = (b - a).norm();
    if (!(length > 0)) continue;
    auto distance = [&](size_t j) { return cross(a, b, hull[j % n]) / length; };
    size_t steps = 0;
    while (steps++ < n && distance(far + 1) >= distance(far)) ++far;
    best = std::min(best, distance(far));
  }
  return std::isfinite(best) ? best : 0.0;
}

}  // namespace internal
}  // namespace sitenav::bim
