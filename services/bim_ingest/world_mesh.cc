#include "services/bim_ingest/world_mesh.h"

#include <GL/glu.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Eigenvalues"
#include "services/bim_ingest/ifc_geometry.h"

namespace sitenav::bim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using internal::Ring2;

// Welding distance of polygon vertices (as the model reader's), metres.
constexpr double kToleranceM = 1e-4;
// Window panes and the floors standing in for missing slabs are this thick.
constexpr double kPaneThicknessM = 0.02;
constexpr double kSpaceFloorThicknessM = 0.02;
// The riser height assumed when a flight does not give its number of risers (building codes: 0.15 to
// 0.19 m), and a bound on steps per flight against hostile files.
constexpr double kDefaultRiserM = 0.175;
constexpr int kMaxSteps = 100;
// A flight's placement X axis "runs along" its footprint's long axis within 30 degrees.
constexpr double kAlongCosine = 0.866;

// ---- polygons ----

// The half-plane a . p <= c.
struct HalfPlane {
  Vector2d a;
  double c;
};

// Sutherland-Hodgman: the part of `ring` in `h`. A non-convex ring cut into several pieces comes back
// as one ring joined by zero-width bridges along the cut line, which the ODD rule tessellates away.
Ring2 ClipRing(const Ring2& ring, const HalfPlane& h) {
  Ring2 out;
  for (size_t i = 0; i < ring.size(); ++i) {
    const Vector2d& p = ring[i];
    const Vector2d& q = ring[(i + 1) % ring.size()];
    const double dp = h.a.dot(p) - h.c;
    const double dq = h.a.dot(q) - h.c;
    if (dp <= 0) out.push_back(p);
    if ((dp < 0 && dq > 0) || (dp > 0 && dq < 0)) out.push_back(p + (q - p) * (dp / (dp - dq)));
  }
  return out;
}

// The part of `polygon` inside every half-plane, outer CCW and holes CW; nullopt when (almost) empty.
std::optional<Polygon2> Clip(Polygon2 polygon, std::initializer_list<HalfPlane> planes) {
  for (const HalfPlane& h : planes) {
    polygon.outer = ClipRing(polygon.outer, h);
    for (Ring2& hole : polygon.holes) hole = ClipRing(hole, h);
  }
  if (!internal::NormalizePolygon(&polygon, kToleranceM)) return std::nullopt;
  return polygon;
}

// The axis of the largest second moment of area of `footprint` (its long axis), and whether it is
// clearly longer than the other (a square has no long axis).
std::pair<Vector2d, bool> LongAxis(const Footprint& footprint) {
  // Area moments from the ring edges (Green's theorem); holes are clockwise and subtract.
  // Moments about a vertex of the footprint, for precision far from the world origin.
  const Vector2d origin = footprint.polygons.empty() || footprint.polygons[0].outer.empty()
                              ? Vector2d::Zero()
                              : footprint.polygons[0].outer[0];
  double area = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  auto add_ring = [&](const Ring2& ring) {
    for (size_t i = 0; i < ring.size(); ++i) {
      const Vector2d p = ring[i] - origin;
      const Vector2d q = ring[(i + 1) % ring.size()] - origin;
      const double cross = p.x() * q.y() - q.x() * p.y();
      area += cross / 2;
      sx += (p.x() + q.x()) * cross / 6;
      sy += (p.y() + q.y()) * cross / 6;
      sxx += (p.x() * p.x() + p.x() * q.x() + q.x() * q.x()) * cross / 12;
      syy += (p.y() * p.y() + p.y() * q.y() + q.y() * q.y()) * cross / 12;
      sxy += (p.x() * q.y() + 2 * p.x() * p.y() + 2 * q.x() * q.y() + q.x() * p.y()) * cross / 24;
    }
  };
  for (const Polygon2& p : footprint.polygons) {
    add_ring(p.outer);
    for (const Ring2& hole : p.holes) add_ring(hole);
  }
  if (!(area > 1e-9)) return {Vector2d::UnitX(), false};
  const Vector2d c(sx / area, sy / area);
  Eigen::Matrix2d covariance;
  covariance << sxx / area - c.x() * c.x(), sxy / area - c.x() * c.y(), sxy / area - c.x() * c.y(),
      syy / area - c.y() * c.y();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(covariance);
  const Eigen::Vector2d values = solver.eigenvalues();  // ascending
  return {solver.eigenvectors().col(1).normalized(), values(1) > 1.2 * values(0)};
}

// ---- triangulation ----

// Triangles of a polygon with holes by the GLU tessellator (ODD winding rule), counter-clockwise seen
// from above, over `points`: the polygon's vertices followed by any the tessellator added where rings
// touch. GLU needs no GL context.
class Tessellator {
 public:
  struct Result {
    std::vector<Vector2d> points;
    std::vector<Eigen::Vector3i> triangles;
  };

  Tessellator() : tess_(gluNewTess(), &gluDeleteTess) {
    gluTessProperty(tess_.get(), GLU_TESS_WINDING_RULE, GLU_TESS_WINDING_ODD);
    gluTessNormal(tess_.get(), 0, 0, 1);
    gluTessCallback(tess_.get(), GLU_TESS_BEGIN_DATA, reinterpret_cast<_GLUfuncptr>(&Begin));
    // An edge-flag callback makes GLU emit separate triangles, never fans or strips.
    gluTessCallback(tess_.get(), GLU_TESS_EDGE_FLAG_DATA, reinterpret_cast<_GLUfuncptr>(&EdgeFlag));
    gluTessCallback(tess_.get(), GLU_TESS_VERTEX_DATA, reinterpret_cast<_GLUfuncptr>(&Vertex));
    gluTessCallback(tess_.get(), GLU_TESS_COMBINE_DATA, reinterpret_cast<_GLUfuncptr>(&Combine));
    gluTessCallback(tess_.get(), GLU_TESS_ERROR_DATA, reinterpret_cast<_GLUfuncptr>(&Error));
  }

  Result Triangulate(const Polygon2& polygon) {
    State state;
    gluTessBeginPolygon(tess_.get(), &state);
    auto contour = [&](const Ring2& ring) {
      gluTessBeginContour(tess_.get());
      for (const Vector2d& p : ring) {
        state.vertices.push_back({{p.x(), p.y(), 0.0}, static_cast<int>(state.vertices.size())});
        gluTessVertex(tess_.get(), state.vertices.back().xyz, &state.vertices.back());
      }
      gluTessEndContour(tess_.get());
    };
    contour(polygon.outer);
    for (const Ring2& hole : polygon.holes) contour(hole);
    gluTessEndPolygon(tess_.get());

    Result result;
    if (state.failed) return result;
    for (const TessVertex& v : state.vertices) result.points.emplace_back(v.xyz[0], v.xyz[1]);
    for (size_t i = 0; i + 2 < state.corners.size(); i += 3) {
      Eigen::Vector3i t(state.corners[i], state.corners[i + 1], state.corners[i + 2]);
      const Vector2d& a = result.points[t[0]];
      const double twice_area = (result.points[t[1]] - a).x() * (result.points[t[2]] - a).y() -
                                (result.points[t[1]] - a).y() * (result.points[t[2]] - a).x();
      if (twice_area == 0) continue;
      if (twice_area < 0) std::swap(t[1], t[2]);
      result.triangles.push_back(t);
    }
    return result;
  }

 private:
  struct TessVertex {
    GLdouble xyz[3];
    int index;
  };
  struct State {
    std::deque<TessVertex> vertices;  // a deque: GLU keeps pointers to its elements
    std::vector<int> corners;
    bool failed = false;
  };

  static void Begin(GLenum, void*) {}
  static void EdgeFlag(GLboolean, void*) {}
  static void Vertex(void* vertex, void* state) {
    static_cast<State*>(state)->corners.push_back(static_cast<TessVertex*>(vertex)->index);
  }
  static void Combine(GLdouble coords[3], void*[4], GLfloat[4], void** out, void* state) {
    auto* s = static_cast<State*>(state);
    s->vertices.push_back({{coords[0], coords[1], coords[2]}, static_cast<int>(s->vertices.size())});
    *out = &s->vertices.back();
  }
  static void Error(GLenum, void* state) { static_cast<State*>(state)->failed = true; }

  std::unique_ptr<GLUtesselator, void (*)(GLUtesselator*)> tess_;
};

// ---- the mesh ----

// The classes of the faces of a prism.
struct FaceClasses {
  uint16_t top;
  uint16_t side;
  uint16_t bottom;
};
FaceClasses AllFaces(uint16_t c) { return {c, c, c}; }

class MeshBuilder {
 public:
  MeshBuilder() {
    mesh_.classes = {{kMeshClassFloor, "floor", 0},   {kMeshClassWall, "wall", 0},
                     {kMeshClassWindow, "window", 'W'}, {kMeshClassColumn, "column", 'C'},
                     {kMeshClassStair, "stair", 0},   {kMeshClassSlab, "slab", 0}};
  }

  uint32_t AddInstance(uint16_t class_id, const std::string& code, const IfcIdentity& id, int storey) {
    mesh_.instances.push_back({class_id, code, id.global_id, id.name, storey});
    return static_cast<uint32_t>(mesh_.instances.size());
  }

  // The closed prism of `polygon` from z0 up to z1: top cap counter-clockwise from above, bottom cap
  // reversed, a quad per ring edge facing out of the solid.
  void AddPrism(Polygon2 polygon, double z0, double z1, FaceClasses classes, uint32_t instance) {
    if (!(z1 - z0 > 1e-6) || !internal::NormalizePolygon(&polygon, kToleranceM)) return;
    const Tessellator::Result cap = tessellator_.Triangulate(polygon);
    AddCap(cap, z1, true, classes.top, instance);
    AddCap(cap, z0, false, classes.bottom, instance);
    AddSides(polygon.outer, z0, z1, classes.side, instance);
    for (const Ring2& hole : polygon.holes) AddSides(hole, z0, z1, classes.side, instance);
  }

  void AddFootprint(const Footprint& footprint, double z0, double z1, FaceClasses classes, uint32_t instance) {
    for (const Polygon2& polygon : footprint.polygons) AddPrism(polygon, z0, z1, classes, instance);
  }

  WorldMesh Finish() { return std::move(mesh_); }

 private:
  int AddVertex(const Vector2d& p, double z) {
    mesh_.vertices.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(z));
    return static_cast<int>(mesh_.vertices.size()) - 1;
  }

  void AddTriangle(int a, int b, int c, uint16_t class_id, uint32_t instance) {
    mesh_.triangles.emplace_back(a, b, c);
    mesh_.triangle_class.push_back(class_id);
    mesh_.triangle_instance.push_back(instance);
  }

  void AddCap(const Tessellator::Result& cap, double z, bool up, uint16_t class_id, uint32_t instance) {
    const int base = static_cast<int>(mesh_.vertices.size());
    for (const Vector2d& p : cap.points) AddVertex(p, z);
    for (const Eigen::Vector3i& t : cap.triangles) {
      if (up) {
        AddTriangle(base + t[0], base + t[1], base + t[2], class_id, instance);
      } else {
        AddTriangle(base + t[0], base + t[2], base + t[1], class_id, instance);
      }
    }
  }

  // Outer rings run counter-clockwise and holes clockwise, so the solid is on the left of each edge and
  // (edge x up) points out of it.
  void AddSides(const Ring2& ring, double z0, double z1, uint16_t class_id, uint32_t instance) {
    const int base = static_cast<int>(mesh_.vertices.size());
    const int n = static_cast<int>(ring.size());
    for (const Vector2d& p : ring) {
      AddVertex(p, z0);
      AddVertex(p, z1);
    }
    for (int i = 0; i < n; ++i) {
      const int a0 = base + 2 * i, a1 = a0 + 1;
      const int b0 = base + 2 * ((i + 1) % n), b1 = b0 + 1;
      AddTriangle(a0, b0, b1, class_id, instance);
      AddTriangle(a0, b1, a1, class_id, instance);
    }
  }

  WorldMesh mesh_;
  Tessellator tessellator_;
};

// ---- walls and their openings ----

// A part of a wall standing from z0 to z1.
struct WallPiece {
  Polygon2 polygon;
  double z0;
  double z1;
};

// Cuts `opening` out of the pieces it goes through. Its box is the opening's width along the wall and
// `depth` either side of its centre across; a piece meeting the box splits into bands by half-planes:
// beside the opening (full height), in front of and behind it (full height, for walls that bend), and
// under it, which keeps the part below the sill and above the opening's top.
void CutOpening(const Opening& opening, double depth, std::vector<WallPiece>* pieces) {
  const Vector2d n = opening.normal.normalized();
  const Vector2d t(-n.y(), n.x());
  const Vector2d centre = opening.position.head<2>();
  const double u0 = t.dot(centre) - opening.width_m / 2, u1 = t.dot(centre) + opening.width_m / 2;
  const double v0 = n.dot(centre) - depth, v1 = n.dot(centre) + depth;
  const double sill = opening.position.z(), top = sill + opening.height_m;
  const HalfPlane after_u0{-t, -u0}, before_u1{t, u1}, after_v0{-n, -v0}, before_v1{n, v1};

  std::vector<WallPiece> out;
  for (WallPiece& piece : *pieces) {
    std::optional<Polygon2> box;
    if (piece.z0 < top && piece.z1 > sill) box = Clip(piece.polygon, {after_u0, before_u1, after_v0, before_v1});
    if (!box) {
      out.push_back(std::move(piece));
      continue;
    }
    auto keep = [&](std::optional<Polygon2> part, double z0, double z1) {
      if (part && z1 - z0 > 1e-6) out.push_back({std::move(*part), z0, z1});
    };
    keep(Clip(piece.polygon, {{t, u0}}), piece.z0, piece.z1);
    keep(Clip(piece.polygon, {{-t, -u1}}), piece.z0, piece.z1);
    keep(Clip(piece.polygon, {after_u0, before_u1, {n, v0}}), piece.z0, piece.z1);
    keep(Clip(piece.polygon, {after_u0, before_u1, {-n, -v1}}), piece.z0, piece.z1);
    keep(box, piece.z0, std::min(piece.z1, sill));
    keep(std::move(box), std::max(piece.z0, top), piece.z1);
  }
  *pieces = std::move(out);
}

// The wall each door or window goes through: its host, else the wall of its storey whose footprint
// holds its position; -1 for none.
int WallOf(const BuildingModel& model, const Opening& opening) {
  if (opening.host_wall >= 0) return opening.host_wall;
  for (size_t w = 0; w < model.walls.size(); ++w) {
    const Element& wall = model.walls[w];
    if (wall.storey == opening.storey && wall.solid.has_geometry &&
        wall.solid.footprint.Contains(opening.position.head<2>())) {
      return static_cast<int>(w);
    }
  }
  return -1;
}

void AddWalls(const BuildingModel& model, MeshBuilder* builder) {
  std::vector<std::vector<const Opening*>> openings(model.walls.size());
  for (const auto* list : {&model.doors, &model.windows}) {
    for (const Opening& o : *list) {
      if (!o.has_geometry || !(o.width_m > 0) || !(o.height_m > 0)) continue;
      const int wall = WallOf(model, o);
      if (wall >= 0 && wall < static_cast<int>(model.walls.size())) openings[wall].push_back(&o);
    }
  }
  for (size_t w = 0; w < model.walls.size(); ++w) {
    const Element& wall = model.walls[w];
    if (!wall.solid.has_geometry) continue;
    std::vector<WallPiece> pieces;
    for (const Polygon2& p : wall.solid.footprint.polygons) pieces.push_back({p, wall.solid.z_min_m, wall.solid.z_max_m});
    // The box reaches a whole thickness either side of the opening's centre: through the wall even
    // where the opening's centre is off the wall's middle.
    const double depth = wall.thickness_m > 0 ? wall.thickness_m : 0.5;
    for (const Opening* o : openings[w]) CutOpening(*o, depth, &pieces);
    const uint32_t instance = builder->AddInstance(kMeshClassWall, "", wall.id, wall.storey);
    for (WallPiece& piece : pieces) {
      builder->AddPrism(std::move(piece.polygon), piece.z0, piece.z1, AllFaces(kMeshClassWall), instance);
    }
  }
}

void AddWindowPanes(const BuildingModel& model, const SceneGraph& graph, MeshBuilder* builder) {
  for (size_t i = 0; i < model.windows.size(); ++i) {
    const Opening& window = model.windows[i];
    if (!window.has_geometry || !(window.width_m > 0) || !(window.height_m > 0)) continue;
    const Vector2d n = window.normal.normalized();
    const Vector2d t(-n.y(), n.x());
    const Vector2d c = window.position.head<2>();
    const Vector2d half_t = t * (window.width_m / 2), half_n = n * (kPaneThicknessM / 2);
    Polygon2 pane;
    pane.outer = {c - half_t - half_n, c + half_t - half_n, c + half_t + half_n, c - half_t + half_n};
    const std::string code = i < graph.window_codes.size() ? graph.window_codes[i] : "";
    const uint32_t instance = builder->AddInstance(kMeshClassWindow, code, window.id, window.storey);
    builder->AddPrism(std::move(pane), window.position.z(), window.position.z() + window.height_m,
                      AllFaces(kMeshClassWindow), instance);
  }
}

// ---- floors ----

void AddFloors(const BuildingModel& model, const SceneGraph& graph, MeshBuilder* builder) {
  std::vector<bool> has_slab(model.storeys.size(), false);
  for (const Element& slab : model.slabs) {
    if (!slab.solid.has_geometry) continue;
    if (slab.storey >= 0 && slab.storey < static_cast<int>(has_slab.size())) has_slab[slab.storey] = true;
    const uint32_t instance = builder->AddInstance(kMeshClassSlab, "", slab.id, slab.storey);
    builder->AddFootprint(slab.solid.footprint, slab.solid.z_min_m, slab.solid.z_max_m,
                          {kMeshClassFloor, kMeshClassSlab, kMeshClassSlab}, instance);
  }
  for (size_t i = 0; i < model.spaces.size(); ++i) {
    const Space& space = model.spaces[i];
    if (!space.solid.has_geometry || space.storey < 0 || space.storey >= static_cast<int>(has_slab.size()) ||
        has_slab[space.storey]) {
      continue;
    }
    const std::string code = i < graph.space_codes.size() ? graph.space_codes[i] : "";
    const uint32_t instance = builder->AddInstance(kMeshClassFloor, code, space.id, space.storey);
    builder->AddFootprint(space.solid.footprint, space.solid.z_min_m - kSpaceFloorThicknessM, space.solid.z_min_m,
                          AllFaces(kMeshClassFloor), instance);
  }
}

// ---- columns and stairs ----

void AddColumns(const BuildingModel& model, const SceneGraph& graph, MeshBuilder* builder) {
  for (size_t i = 0; i < model.columns.size(); ++i) {
    const Element& column = model.columns[i];
    if (!column.solid.has_geometry) continue;
    const std::string code = i < graph.column_codes.size() ? graph.column_codes[i] : "";
    const uint32_t instance = builder->AddInstance(kMeshClassColumn, code, column.id, column.storey);
    builder->AddFootprint(column.solid.footprint, column.solid.z_min_m, column.solid.z_max_m,
                          AllFaces(kMeshClassColumn), instance);
  }
}

// The walking direction of a flight in plan, from its lower end towards its upper end. The placement's
// X axis when it runs along the footprint's long axis (IFC: a flight's X axis runs up the flight);
// otherwise the long axis, pointing away from the placement origin (a flight is placed at its
// bottom); without any placement, the long axis towards +X (+Y when it runs along Y), as nothing in a
// bare footprint tells which end is up.
Vector2d WalkingDirection(const Footprint& footprint, const Vector2d& axis_x, const Vector2d& origin) {
  const auto [long_axis, elongated] = LongAxis(footprint);
  const bool has_axis = axis_x.norm() > 0.5;
  if (has_axis && (!elongated || std::abs(axis_x.dot(long_axis)) >= kAlongCosine)) return axis_x;
  Vector2d d = long_axis;
  if (has_axis) {
    if ((origin - footprint.Centroid()).dot(d) > 0) d = -d;
  } else if (d.x() < -1e-9 || (std::abs(d.x()) <= 1e-9 && d.y() < 0)) {
    d = -d;
  }
  return d;
}

// Steps of one flight: `risers` slices of the footprint along `direction`, slice k a block from the
// flight's bottom up to (k + 1) risers.
void AddSteps(const Solid& solid, const Vector2d& direction, int risers, uint32_t instance, MeshBuilder* builder) {
  const double height = solid.z_max_m - solid.z_min_m;
  if (!(height > 1e-6)) return;
  if (risers <= 0) risers = std::max(1, static_cast<int>(std::lround(height / kDefaultRiserM)));
  risers = std::min(risers, kMaxSteps);
  const auto [s0, s1] = solid.footprint.Extent(direction);
  const double run = (s1 - s0) / risers;
  const double rise = height / risers;
  for (int k = 0; k < risers; ++k) {
    const HalfPlane from{-direction, -(s0 + k * run)}, to{direction, s0 + (k + 1) * run};
    for (const Polygon2& polygon : solid.footprint.polygons) {
      if (std::optional<Polygon2> step = Clip(polygon, {from, to})) {
        builder->AddPrism(std::move(*step), solid.z_min_m, solid.z_min_m + (k + 1) * rise,
                          AllFaces(kMeshClassStair), instance);
      }
    }
  }
}

void AddStairs(const BuildingModel& model, MeshBuilder* builder) {
  for (const Stair& stair : model.stairs) {
    bool any_flight = false;
    for (const Element& flight : stair.flights) any_flight = any_flight || flight.solid.has_geometry;
    if (!any_flight && !stair.solid.has_geometry) continue;
    const uint32_t instance = builder->AddInstance(kMeshClassStair, "", stair.id, stair.storey);
    if (!any_flight) {
      const Vector2d d = WalkingDirection(stair.solid.footprint, Vector2d::Zero(), Vector2d::Zero());
      AddSteps(stair.solid, d, 0, instance, builder);
      continue;
    }
    for (const Element& flight : stair.flights) {
      if (!flight.solid.has_geometry) continue;
      const Vector2d d = WalkingDirection(flight.solid.footprint, flight.axis_x, flight.placement_origin);
      AddSteps(flight.solid, d, flight.riser_count, instance, builder);
    }
  }
}

}  // namespace

WorldMesh BuildWorldMesh(const BuildingModel& model, const SceneGraph& graph) {
  MeshBuilder builder;
  AddFloors(model, graph, &builder);
  AddWalls(model, &builder);
  AddWindowPanes(model, graph, &builder);
  AddColumns(model, graph, &builder);
  AddStairs(model, &builder);
  return builder.Finish();
}

}  // namespace sitenav::bim
