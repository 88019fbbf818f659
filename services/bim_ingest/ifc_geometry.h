// Geometry helpers of the IFC model reader (internal to services/bim_ingest): IFC placement frames,
// planar rings and polygons, arcs, and the projection of extruded profiles and faceted shells onto the
// XY plane. Plain functions over Eigen types, no STEP knowledge; ifc_model.cc maps IFC entities onto them.
//
//   Eigen::Affine3d frame = AxisPlacement(origin, &axis, &ref_direction);   // IfcAxis2Placement3D
//   std::vector<Polygon2> plan = ProjectShell(faces, tolerance);             // an IfcFacetedBrep, in plan
//
// Lengths are in whatever unit the caller uses; `tolerance` is in that unit. Thread-compatible.
#ifndef SITENAV_SERVICES_BIM_INGEST_IFC_GEOMETRY_H_
#define SITENAV_SERVICES_BIM_INGEST_IFC_GEOMETRY_H_

#include <optional>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "services/bim_ingest/ifc_model.h"

namespace sitenav::bim::internal {

using Ring2 = std::vector<Eigen::Vector2d>;
using Ring3 = std::vector<Eigen::Vector3d>;

// One planar face of a shell: its outer loop and its holes, as written (any orientation).
struct Face3 {
  Ring3 outer;
  std::vector<Ring3> inner;
};

// The frame of an IfcAxis2Placement3D: Z is `axis` (default +Z), X is `ref_direction` made orthogonal
// to Z (default +X, or +Y when Z is along X), Y = Z x X. Degenerate or non-finite directions fall back
// to the defaults. IFC schema, IfcAxis2Placement3D.P and the BuildAxes function.
Eigen::Affine3d AxisPlacement(const Eigen::Vector3d& origin, const std::optional<Eigen::Vector3d>& axis,
                              const std::optional<Eigen::Vector3d>& ref_direction);

// The map of an IfcCartesianTransformationOperator3D (or 2D with axis3 = +Z): axes from the schema's
// BaseAxis function (axis3, then axis1 and axis2 made orthonormal to it), scaled by scale_x/y/z.
Eigen::Affine3d CartesianTransform(const Eigen::Vector3d& origin, const std::optional<Eigen::Vector3d>& axis1,
                                   const std::optional<Eigen::Vector3d>& axis2,
                                   const std::optional<Eigen::Vector3d>& axis3, double scale_x, double scale_y,
                                   double scale_z);

// Signed area of a ring (positive when counter-clockwise).
double SignedArea(const Ring2& ring);
// Whether `p` is inside `ring` (crossing rule; points on the boundary may go either way).
bool RingContains(const Ring2& ring, const Eigen::Vector2d& p);

// Drops non-finite vertices, repeated vertices (closer than `tolerance`) and the closing copy of the
// first vertex. False when fewer than three vertices or (almost) no area remain.
bool CleanRing(Ring2* ring, double tolerance);

// Cleans the rings of `polygon` and orients them (outer counter-clockwise, holes clockwise); holes that
// degenerate are dropped. False when the outer ring degenerates.
bool NormalizePolygon(Polygon2* polygon, double tolerance);

// Appends points of the circular arc around `center` from angle `start` to `end` (radians; the arc runs
// counter-clockwise when end > start), the start point included, at most `max_step` radians apart.
void AppendArc(const Eigen::Vector2d& center, double radius, double start, double end, Ring2* out,
               double max_step = 0.1745329251994330);

// The circle through three points, as centre and radius; nullopt when they are (nearly) collinear.
std::optional<std::pair<Eigen::Vector2d, double>> CircleThrough(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                                                const Eigen::Vector2d& c);

// The closed faces of the prism swept by `profile` (in its own XY plane, mapped by `to_world`) along the
// world vector `extrusion`.
std::vector<Face3> PrismFaces(const Polygon2& profile, const Eigen::Affine3d& to_world,
                              const Eigen::Vector3d& extrusion);

// The plan (XY projection) of a shell: its downward-facing faces (orientation found from the sign of the
// enclosed volume; for an open shell, the larger of the upward and downward sets), projected and merged
// where they share edges. Vertical faces contribute nothing.
std::vector<Polygon2> ProjectShell(const std::vector<Face3>& faces, double tolerance);

// Merges polygons that tile a region into its outline: shared edges (also across T-junctions) cancel,
// the rest is chained into outer rings and holes. Returns the input, normalised, when the edges do not
// chain into consistent rings.
std::vector<Polygon2> MergeTiles(std::vector<Polygon2> tiles, double tolerance);

// The extent along `across` of the part of `footprint` (outer rings) whose coordinate along `along`
// lies in [lo, hi]: how thick a wall is where a door goes through it. nullopt when nothing is there.
std::optional<std::pair<double, double>> ExtentInStrip(const Footprint& footprint, const Eigen::Vector2d& along,
                                                       double lo, double hi, const Eigen::Vector2d& across);

// The smallest width of the convex hull of `points` (the thickness of a straight wall's footprint).
double MinimumWidth(const std::vector<Eigen::Vector2d>& points);

}  // namespace sitenav::bim::internal

#endif  // SITENAV_SERVICES_BIM_INGEST_IFC_GEOMETRY_H_
