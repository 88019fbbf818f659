#include "sim/navmesh.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numeric>
#include <random>
#include <set>
#include <tuple>
#include <utility>

#include "DetourNavMesh.h"
#include "DetourNavMeshBuilder.h"
#include "DetourNavMeshQuery.h"
#include "Recast.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/status.h"

namespace sitenav::sim {
namespace {

using Eigen::Vector3d;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

// Recast and Detour are Y-up: world (x, y, z) is Recast (x, z, -y), as in the GLB (common/world_mesh.h).
void ToRecast(const Vector3d& p, float* out) {
  out[0] = static_cast<float>(p.x());
  out[1] = static_cast<float>(p.z());
  out[2] = static_cast<float>(-p.y());
}
Vector3d ToWorld(const float* r) { return Vector3d(r[0], -r[2], r[1]); }

// Recast settings that are not the robot's: Recast's RecastDemo defaults (Sample_SoloMesh), which
// habitat-sim keeps too, expressed in cells of the configured size.
constexpr int kMaxVertsPerPoly = 6;
constexpr double kMaxEdgeLength_m = 12.0;
constexpr float kMaxSimplificationError_cells = 1.3f;  // contour error from the voxel outline
constexpr int kMergeRegionArea_cells = 20 * 20;        // smaller regions merge into a neighbour
constexpr double kDetailSampleDistance_cells = 6.0;
constexpr double kDetailMaxError_cells = 1.0;          // in cell heights
// Node pool of a query: Detour indexes nodes with 16 bits.
constexpr int kMaxSearchNodes = 65535;
// A heightfield larger than this (1e8 columns, ~500 m x 500 m at 5 cm) is a mistaken cell size.
constexpr double kMaxGridColumns = 1e8;
constexpr unsigned short kWalkableFlag = 1;  // Detour's default filter skips polygons without flags
// Area ids while rasterising. Where spans of two triangles meet within the climb, Recast keeps the larger
// area id: obstacles outrank floors, so a floor under a wall (the surfaces of a wall standing on a slab
// meet there) is not walkable.
constexpr unsigned char kFloorArea = 1;
constexpr unsigned char kObstacleArea = 2;
constexpr int kSampleTriesPerPoint = 100;

template <typename T, void (*Free)(T*)>
struct RecastFree {
  void operator()(T* p) const { Free(p); }
};
using Heightfield = std::unique_ptr<rcHeightfield, RecastFree<rcHeightfield, rcFreeHeightField>>;
using CompactHeightfield =
    std::unique_ptr<rcCompactHeightfield, RecastFree<rcCompactHeightfield, rcFreeCompactHeightfield>>;
using ContourSet = std::unique_ptr<rcContourSet, RecastFree<rcContourSet, rcFreeContourSet>>;
using PolyMesh = std::unique_ptr<rcPolyMesh, RecastFree<rcPolyMesh, rcFreePolyMesh>>;
using PolyMeshDetail = std::unique_ptr<rcPolyMeshDetail, RecastFree<rcPolyMeshDetail, rcFreePolyMeshDetail>>;
using DetourMesh = std::unique_ptr<dtNavMesh, RecastFree<dtNavMesh, dtFreeNavMesh>>;
using DetourQuery = std::unique_ptr<dtNavMeshQuery, RecastFree<dtNavMeshQuery, dtFreeNavMeshQuery>>;

// Collects Recast's error messages for the status of a failed build.
class BuildLog : public rcContext {
 public:
  BuildLog() : rcContext(/*state=*/true) {}
  const std::string& errors() const { return errors_; }

 protected:
  void doLog(const rcLogCategory category, const char* msg, const int len) override {
    if (category == RC_LOG_ERROR) absl::StrAppend(&errors_, errors_.empty() ? "" : "; ", std::string(msg, len));
  }

 private:
  std::string errors_;
};

absl::Status BuildFailed(const char* step, const BuildLog& log) {
  return absl::InternalError(absl::StrCat("navmesh build failed in ", step, ": ",
                                          log.errors().empty() ? "out of memory" : log.errors()));
}

absl::Status CheckConfig(const NavmeshConfig& c) {
  const std::pair<const char*, double> positive[] = {
      {"agent_height_m", c.agent_height_m}, {"cell_size_m", c.cell_size_m}, {"cell_height_m", c.cell_height_m}};
  for (const auto& [name, value] : positive) {
    if (!std::isfinite(value) || value <= 0) {
      return absl::InvalidArgumentError(absl::StrCat("NavmeshConfig.", name, " must be positive and finite, got ", value));
    }
  }
  const std::pair<const char*, double> non_negative[] = {{"agent_radius_m", c.agent_radius_m},
                                                         {"max_climb_m", c.max_climb_m},
                                                         {"min_island_area_m2", c.min_island_area_m2}};
  for (const auto& [name, value] : non_negative) {
    if (!std::isfinite(value) || value < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("NavmeshConfig.", name, " must be non-negative and finite, got ", value));
    }
  }
  if (!(c.max_slope_rad > 0 && c.max_slope_rad < kPi / 2)) {
    return absl::InvalidArgumentError(
        absl::StrCat("NavmeshConfig.max_slope_rad must lie in (0, pi/2), got ", c.max_slope_rad));
  }
  // Recast's limits in voxels: the erosion radius fits its 8-bit distance, heights its span bits.
  const std::tuple<const char*, double, double, double> in_cells[] = {
      {"agent_radius_m", c.agent_radius_m, c.cell_size_m, 254},
      {"agent_height_m", c.agent_height_m, c.cell_height_m, RC_SPAN_MAX_HEIGHT},
      {"max_climb_m", c.max_climb_m, c.cell_height_m, RC_SPAN_MAX_HEIGHT}};
  for (const auto& [name, value, cell, limit] : in_cells) {
    if (value / cell > limit) {
      return absl::InvalidArgumentError(absl::StrCat("NavmeshConfig.", name, " ", value, " is more than ", limit,
                                                     " voxels of ", cell, " m"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckMesh(const WorldMesh& mesh) {
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite()) return absl::InvalidArgumentError(absl::StrCat("mesh vertex ", i, " is not finite"));
  }
  const int n = static_cast<int>(mesh.vertices.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    if (tri.minCoeff() < 0 || tri.maxCoeff() >= n) {
      return absl::InvalidArgumentError(absl::StrCat("mesh triangle ", t, " indexes a vertex out of range (", n, " vertices)"));
    }
  }
  if (mesh.triangle_class.size() != mesh.triangles.size()) {
    return absl::InvalidArgumentError(absl::StrCat("mesh has ", mesh.triangle_class.size(), " triangle classes for ",
                                                   mesh.triangles.size(), " triangles"));
  }
  return absl::OkStatus();
}

absl::Status CheckPoint(const Vector3d& p, const std::string& name) {
  if (p.allFinite()) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(name, " (", p.x(), ", ", p.y(), ", ", p.z(), ") is not finite"));
}

absl::Status CheckSnapDistance(double d, const char* name) {
  if (std::isfinite(d) && d > 0) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(name, " must be positive and finite, got ", d));
}

// Plan area of a triangle given in Recast coordinates (their XZ plane is the world's XY).
double PlanArea(const float* a, const float* b, const float* c) {
  return std::abs((double(b[0]) - a[0]) * (double(c[2]) - a[2]) - (double(c[0]) - a[0]) * (double(b[2]) - a[2])) / 2;
}

}  // namespace

struct Navmesh::Detour {
  // One query object and its buffers, used by one call at a time.
  struct Search {
    DetourQuery query{dtAllocNavMeshQuery()};
    std::vector<dtPolyRef> corridor;
    std::vector<float> corners;
  };

  // Returns its search to the pool when the call ends.
  class Lease {
   public:
    Lease(const Detour& d, std::unique_ptr<Search> s) : detour_(d), search_(std::move(s)) {}
    Lease(Lease&&) = default;
    ~Lease() {
      if (search_ == nullptr) return;  // moved from
      std::lock_guard<std::mutex> lock(detour_.mutex);
      detour_.idle.push_back(std::move(search_));
    }
    Search& operator*() const { return *search_; }
    Search* operator->() const { return search_.get(); }

   private:
    const Detour& detour_;
    std::unique_ptr<Search> search_;
  };

  absl::StatusOr<Lease> Borrow() const {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (!idle.empty()) {
        std::unique_ptr<Search> s = std::move(idle.back());
        idle.pop_back();
        return Lease(*this, std::move(s));
      }
    }
    auto s = std::make_unique<Search>();
    if (s->query == nullptr || dtStatusFailed(s->query->init(navmesh.get(), kMaxSearchNodes))) {
      return absl::ResourceExhaustedError("navmesh: cannot allocate a Detour query");
    }
    s->corridor.resize(polygons.size());
    s->corners.resize(3 * (polygons.size() + 2));
    return Lease(*this, std::move(s));
  }

  struct Polygon {
    dtPolyRef ref = 0;
    int island = -1;
    double area_m2 = 0;     // plan area
    Vector3d min, max;      // bounds
  };

  int PolygonIndex(dtPolyRef ref) const { return static_cast<int>(navmesh->decodePolyIdPoly(ref)); }

  // The nearest navmesh point within `max_distance_m` of `p` (Recast frame in `at`), and its polygon.
  SnappedPoint Snap(const dtNavMeshQuery& query, const Vector3d& p, double max_distance_m, dtPolyRef* ref,
                    float* at) const {
    float centre[3];
    ToRecast(p, centre);
    const float e = static_cast<float>(max_distance_m);
    const float extents[3] = {e, e, e};
    *ref = 0;
    SnappedPoint snapped;
    if (dtStatusFailed(query.findNearestPoly(centre, extents, &filter, ref, at)) || *ref == 0) return snapped;
    const Vector3d point = ToWorld(at);
    const double d = (point - p).norm();
    if (d > max_distance_m) {  // the search box's corners reach farther than the radius
      *ref = 0;
      return snapped;
    }
    snapped.found = true;
    snapped.point = point;
    snapped.distance_m = d;
    snapped.island = polygons[PolygonIndex(*ref)].island;
    return snapped;
  }

  // The straight path between two snapped points on one island (Recast frame), into `path`.
  absl::Status FindPath(Search& s, dtPolyRef from_ref, const float* from, dtPolyRef to_ref, const float* to,
                        NavmeshPath* path) const {
    int polys = 0;
    const dtStatus found = s.query->findPath(from_ref, to_ref, from, to, &filter, s.corridor.data(), &polys,
                                             static_cast<int>(s.corridor.size()));
    if (dtStatusFailed(found)) return absl::InternalError("navmesh: Detour findPath failed");
    if (polys == 0 || s.corridor[polys - 1] != to_ref) {
      // Same island, so the search did not finish: only the node pool can run out.
      return absl::ResourceExhaustedError(absl::StrCat("navmesh: path search ran out of its ", kMaxSearchNodes, " nodes"));
    }
    int count = 0;
    const int max_corners = static_cast<int>(s.corners.size() / 3);
    if (dtStatusFailed(s.query->findStraightPath(from, to, s.corridor.data(), polys, s.corners.data(), nullptr,
                                                 nullptr, &count, max_corners))) {
      return absl::InternalError("navmesh: Detour findStraightPath failed");
    }
    path->points.clear();
    path->length_m = 0;
    for (int i = 0; i < count; ++i) {
      path->points.push_back(ToWorld(&s.corners[3 * i]));
      if (i > 0) path->length_m += (path->points[i] - path->points[i - 1]).norm();
    }
    return absl::OkStatus();
  }

  DetourMesh navmesh;
  dtQueryFilter filter;
  std::vector<Polygon> polygons;  // by polygon index in the single tile
  NavmeshInfo info;

  mutable std::mutex mutex;
  mutable std::vector<std::unique_ptr<Search>> idle;  // guarded by mutex
};

Navmesh::Navmesh(std::unique_ptr<Detour> detour) : detour_(std::move(detour)) {}
Navmesh::~Navmesh() = default;

const NavmeshInfo& Navmesh::Info() const { return detour_->info; }

absl::StatusOr<std::unique_ptr<Navmesh>> Navmesh::Build(const WorldMesh& mesh, const NavmeshConfig& config) {
  const auto start = std::chrono::steady_clock::now();
  SITENAV_RETURN_IF_ERROR(CheckConfig(config));
  SITENAV_RETURN_IF_ERROR(CheckMesh(mesh));
  if (mesh.triangles.empty()) return absl::FailedPreconditionError("navmesh: the mesh has no triangles");

  std::vector<float> verts(3 * mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) ToRecast(mesh.vertices[i].cast<double>(), &verts[3 * i]);
  std::vector<int> tris(3 * mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) tris[3 * t + k] = mesh.triangles[t][k];
  }
  const int nv = static_cast<int>(mesh.vertices.size());
  const int nt = static_cast<int>(mesh.triangles.size());

  // Conservative rounding to voxels (as RecastDemo does): clearance and radius up, climb down.
  rcConfig rc{};
  rc.cs = static_cast<float>(config.cell_size_m);
  rc.ch = static_cast<float>(config.cell_height_m);
  rc.walkableSlopeAngle = static_cast<float>(config.max_slope_rad * 180 / kPi);
  rc.walkableHeight = static_cast<int>(std::ceil(config.agent_height_m / config.cell_height_m));
  rc.walkableClimb = static_cast<int>(std::floor(config.max_climb_m / config.cell_height_m));
  rc.walkableRadius = static_cast<int>(std::ceil(config.agent_radius_m / config.cell_size_m));
  rc.maxEdgeLen = static_cast<int>(kMaxEdgeLength_m / config.cell_size_m);
  rc.maxSimplificationError = kMaxSimplificationError_cells;
  rc.minRegionArea = static_cast<int>(std::round(config.min_island_area_m2 / (config.cell_size_m * config.cell_size_m)));
  rc.mergeRegionArea = kMergeRegionArea_cells;
  rc.maxVertsPerPoly = kMaxVertsPerPoly;
  rc.detailSampleDist = static_cast<float>(kDetailSampleDistance_cells * config.cell_size_m);
  rc.detailSampleMaxError = static_cast<float>(kDetailMaxError_cells * config.cell_height_m);
  rcCalcBounds(verts.data(), nv, rc.bmin, rc.bmax);
  const double columns = (double(rc.bmax[0]) - rc.bmin[0]) / rc.cs * (double(rc.bmax[2]) - rc.bmin[2]) / rc.cs;
  if (columns > kMaxGridColumns) {
    return absl::FailedPreconditionError(absl::StrCat("navmesh: the mesh spans ", rc.bmax[0] - rc.bmin[0], " x ",
                                                      rc.bmax[2] - rc.bmin[2], " m, ", columns,
                                                      " cells of cell_size_m ", config.cell_size_m, "; raise it"));
  }
  rcCalcGridSize(rc.bmin, rc.bmax, rc.cs, &rc.width, &rc.height);
  if ((rc.bmax[1] - rc.bmin[1]) / rc.ch >= RC_SPAN_MAX_HEIGHT) {
    return absl::FailedPreconditionError(absl::StrCat("navmesh: the mesh is ", rc.bmax[1] - rc.bmin[1],
                                                      " m tall, more than ", RC_SPAN_MAX_HEIGHT,
                                                      " cells of cell_height_m ", config.cell_height_m, "; raise it"));
  }

  // Walkable by slope, except the classes that are never floors.
  std::vector<unsigned char> areas(nt, RC_NULL_AREA);
  BuildLog log;
  rcMarkWalkableTriangles(&log, rc.walkableSlopeAngle, verts.data(), nv, tris.data(), nt, areas.data());
  for (unsigned char& a : areas) a = a == RC_NULL_AREA ? RC_NULL_AREA : kFloorArea;
  std::set<uint32_t> blocked;
  for (const MeshClass& c : mesh.classes) {
    if (std::find(config.non_walkable_classes.begin(), config.non_walkable_classes.end(), c.name) !=
        config.non_walkable_classes.end()) {
      blocked.insert(c.id);
    }
  }
  for (int t = 0; t < nt; ++t) {
    if (blocked.count(mesh.triangle_class[t])) areas[t] = kObstacleArea;
  }

  // RecastDemo's Sample_SoloMesh pipeline: voxelise, filter what the robot cannot stand on, erode by its
  // radius, partition (watershed), trace contours, polygonise, add height detail.
  Heightfield solid(rcAllocHeightfield());
  if (!solid || !rcCreateHeightfield(&log, *solid, rc.width, rc.height, rc.bmin, rc.bmax, rc.cs, rc.ch)) {
    return BuildFailed("rcCreateHeightfield", log);
  }
  if (!rcRasterizeTriangles(&log, verts.data(), nv, tris.data(), areas.data(), nt, *solid, rc.walkableClimb)) {
    return BuildFailed("rcRasterizeTriangles", log);
  }
  for (int i = 0; i < solid->width * solid->height; ++i) {
    for (rcSpan* span = solid->spans[i]; span != nullptr; span = span->next) {
      span->area = span->area == kFloorArea ? RC_WALKABLE_AREA : RC_NULL_AREA;
    }
  }
  rcFilterLowHangingWalkableObstacles(&log, rc.walkableClimb, *solid);
  rcFilterLedgeSpans(&log, rc.walkableHeight, rc.walkableClimb, *solid);
  rcFilterWalkableLowHeightSpans(&log, rc.walkableHeight, *solid);
  CompactHeightfield chf(rcAllocCompactHeightfield());
  if (!chf || !rcBuildCompactHeightfield(&log, rc.walkableHeight, rc.walkableClimb, *solid, *chf)) {
    return BuildFailed("rcBuildCompactHeightfield", log);
  }
  solid.reset();
  if (!rcErodeWalkableArea(&log, rc.walkableRadius, *chf)) return BuildFailed("rcErodeWalkableArea", log);
  if (!rcBuildDistanceField(&log, *chf)) return BuildFailed("rcBuildDistanceField", log);
  if (!rcBuildRegions(&log, *chf, /*borderSize=*/0, rc.minRegionArea, rc.mergeRegionArea)) {
    return BuildFailed("rcBuildRegions", log);
  }
  ContourSet contours(rcAllocContourSet());
  if (!contours || !rcBuildContours(&log, *chf, rc.maxSimplificationError, rc.maxEdgeLen, *contours)) {
    return BuildFailed("rcBuildContours", log);
  }
  PolyMesh poly(rcAllocPolyMesh());
  if (!poly || !rcBuildPolyMesh(&log, *contours, rc.maxVertsPerPoly, *poly)) return BuildFailed("rcBuildPolyMesh", log);
  PolyMeshDetail detail(rcAllocPolyMeshDetail());
  if (!detail || !rcBuildPolyMeshDetail(&log, *poly, *chf, rc.detailSampleDist, rc.detailSampleMaxError, *detail)) {
    return BuildFailed("rcBuildPolyMeshDetail", log);
  }
  chf.reset();
  contours.reset();
  if (poly->npolys == 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "navmesh: nothing in the mesh is walkable for a robot of radius ", config.agent_radius_m, " m, height ",
        config.agent_height_m, " m, slope up to ", config.max_slope_rad, " rad"));
  }
  // Detour indexes a tile's vertices with 16 bits.
  if (poly->nverts >= 0xffff) {
    return absl::FailedPreconditionError(absl::StrCat("navmesh: ", poly->nverts,
                                                      " vertices exceed a Detour tile's 65535; raise cell_size_m"));
  }
  for (int i = 0; i < poly->npolys; ++i) poly->flags[i] = poly->areas[i] == RC_WALKABLE_AREA ? kWalkableFlag : 0;

  dtNavMeshCreateParams params{};
  params.verts = poly->verts;
  params.vertCount = poly->nverts;
  params.polys = poly->polys;
  params.polyAreas = poly->areas;
  params.polyFlags = poly->flags;
  params.polyCount = poly->npolys;
  params.nvp = poly->nvp;
  params.detailMeshes = detail->meshes;
  params.detailVerts = detail->verts;
  params.detailVertsCount = detail->nverts;
  params.detailTris = detail->tris;
  params.detailTriCount = detail->ntris;
  params.walkableHeight = static_cast<float>(config.agent_height_m);
  params.walkableRadius = static_cast<float>(config.agent_radius_m);
  params.walkableClimb = static_cast<float>(config.max_climb_m);
  rcVcopy(params.bmin, poly->bmin);
  rcVcopy(params.bmax, poly->bmax);
  params.cs = rc.cs;
  params.ch = rc.ch;
  params.buildBvTree = true;
  unsigned char* data = nullptr;
  int size = 0;
  if (!dtCreateNavMeshData(&params, &data, &size)) {
    return absl::FailedPreconditionError("navmesh: Detour cannot hold the polygon mesh (dtCreateNavMeshData)");
  }
  auto detour = std::make_unique<Detour>();
  detour->navmesh.reset(dtAllocNavMesh());
  if (!detour->navmesh || dtStatusFailed(detour->navmesh->init(data, size, DT_TILE_FREE_DATA))) {
    dtFree(data);  // init takes ownership only on success
    return absl::ResourceExhaustedError("navmesh: cannot allocate the Detour navmesh");
  }
  detour->filter.setIncludeFlags(kWalkableFlag);

  // Per-polygon tables, then islands by flood fill over the polygons' links.
  const dtNavMesh& nav = *detour->navmesh;
  const dtMeshTile* tile = nav.getTile(0);
  const dtPolyRef base = nav.getPolyRefBase(tile);
  const int n = tile->header->polyCount;
  detour->polygons.resize(n);
  NavmeshInfo& info = detour->info;
  info.config = config;
  info.polygon_count = n;
  info.min = Vector3d::Constant(kInf);
  info.max = Vector3d::Constant(-kInf);
  for (int i = 0; i < n; ++i) {
    const dtPoly& p = tile->polys[i];
    Detour::Polygon& polygon = detour->polygons[i];
    polygon.ref = base | static_cast<dtPolyRef>(i);
    polygon.min = Vector3d::Constant(kInf);
    polygon.max = Vector3d::Constant(-kInf);
    auto corner = [&](int k) { return &tile->verts[3 * p.verts[k]]; };
    for (int k = 0; k < p.vertCount; ++k) {
      const Vector3d w = ToWorld(corner(k));
      polygon.min = polygon.min.cwiseMin(w);
      polygon.max = polygon.max.cwiseMax(w);
      if (k >= 2) polygon.area_m2 += PlanArea(corner(0), corner(k - 1), corner(k));  // Detour's polygons are convex
    }
  }
  std::vector<NavmeshIsland> islands;
  std::vector<int> stack;
  for (int seed = 0; seed < n; ++seed) {
    if (detour->polygons[seed].island >= 0) continue;
    NavmeshIsland island;
    island.id = static_cast<int>(islands.size());
    island.min = Vector3d::Constant(kInf);
    island.max = Vector3d::Constant(-kInf);
    detour->polygons[seed].island = island.id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      const dtPoly& p = tile->polys[i];
      island.area_m2 += detour->polygons[i].area_m2;
      ++island.polygon_count;
      island.min = island.min.cwiseMin(detour->polygons[i].min);
      island.max = island.max.cwiseMax(detour->polygons[i].max);
      for (unsigned int l = p.firstLink; l != DT_NULL_LINK; l = tile->links[l].next) {
        const int j = detour->PolygonIndex(tile->links[l].ref);
        if (detour->polygons[j].island < 0) {
          detour->polygons[j].island = island.id;
          stack.push_back(j);
        }
      }
    }
    islands.push_back(island);
  }
  // Number the islands from the largest (ties by first polygon, so ids are stable for a mesh).
  std::vector<int> order(islands.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return islands[a].area_m2 > islands[b].area_m2; });
  std::vector<int> renumber(islands.size());
  for (size_t k = 0; k < order.size(); ++k) {
    renumber[order[k]] = static_cast<int>(k);
    info.islands.push_back(islands[order[k]]);
    info.islands.back().id = static_cast<int>(k);
    info.navigable_area_m2 += islands[order[k]].area_m2;
  }
  for (Detour::Polygon& p : detour->polygons) {
    p.island = renumber[p.island];
    info.min = info.min.cwiseMin(p.min);
    info.max = info.max.cwiseMax(p.max);
  }
  info.build_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return std::unique_ptr<Navmesh>(new Navmesh(std::move(detour)));
}

absl::StatusOr<SnappedPoint> Navmesh::Snap(const Vector3d& point, double max_distance_m) const {
  SITENAV_RETURN_IF_ERROR(CheckPoint(point, "point"));
  SITENAV_RETURN_IF_ERROR(CheckSnapDistance(max_distance_m, "max_distance_m"));
  SITENAV_ASSIGN_OR_RETURN(Detour::Lease search, detour_->Borrow());
  dtPolyRef ref;
  float at[3];
  return detour_->Snap(*search->query, point, max_distance_m, &ref, at);
}

absl::StatusOr<int> Navmesh::IslandOf(const Vector3d& point, double max_snap_distance_m) const {
  SITENAV_ASSIGN_OR_RETURN(SnappedPoint snapped, Snap(point, max_snap_distance_m));
  return snapped.island;
}

absl::StatusOr<NearestGoal> Navmesh::GeodesicDistance(const Vector3d& from, const std::vector<Vector3d>& goals,
                                                      double max_snap_distance_m) const {
  SITENAV_RETURN_IF_ERROR(CheckPoint(from, "from"));
  if (goals.empty()) return absl::InvalidArgumentError("goals is empty");
  for (size_t i = 0; i < goals.size(); ++i) {
    SITENAV_RETURN_IF_ERROR(CheckPoint(goals[i], absl::StrCat("goals[", i, "]")));
  }
  SITENAV_RETURN_IF_ERROR(CheckSnapDistance(max_snap_distance_m, "max_snap_distance_m"));
  SITENAV_ASSIGN_OR_RETURN(Detour::Lease search, detour_->Borrow());
  NearestGoal nearest;
  dtPolyRef from_ref;
  float from_at[3];
  const SnappedPoint start = detour_->Snap(*search->query, from, max_snap_distance_m, &from_ref, from_at);
  if (!start.found) return nearest;

  struct Candidate {
    int index;
    dtPolyRef ref;
    float at[3];
    double euclidean_m;
  };
  std::vector<Candidate> candidates;
  for (size_t i = 0; i < goals.size(); ++i) {
    Candidate c{static_cast<int>(i), 0, {}, 0};
    const SnappedPoint goal = detour_->Snap(*search->query, goals[i], max_snap_distance_m, &c.ref, c.at);
    if (!goal.found || goal.island != start.island) continue;  // no A* for goals on other islands
    c.euclidean_m = (goal.point - start.point).norm();
    candidates.push_back(c);
  }
  // The straight line bounds the geodesic from below: goals no nearer than the best path are skipped.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.euclidean_m < b.euclidean_m; });
  NavmeshPath path;
  for (const Candidate& c : candidates) {
    if (c.euclidean_m >= nearest.distance_m) break;
    SITENAV_RETURN_IF_ERROR(detour_->FindPath(*search, from_ref, from_at, c.ref, c.at, &path));
    if (path.length_m < nearest.distance_m) {
      nearest.distance_m = path.length_m;
      nearest.goal_index = c.index;
    }
  }
  return nearest;
}

absl::StatusOr<NavmeshPath> Navmesh::ShortestPath(const Vector3d& from, const Vector3d& to,
                                                  double max_snap_distance_m) const {
  SITENAV_RETURN_IF_ERROR(CheckPoint(from, "from"));
  SITENAV_RETURN_IF_ERROR(CheckPoint(to, "to"));
  SITENAV_RETURN_IF_ERROR(CheckSnapDistance(max_snap_distance_m, "max_snap_distance_m"));
  SITENAV_ASSIGN_OR_RETURN(Detour::Lease search, detour_->Borrow());
  dtPolyRef from_ref, to_ref;
  float from_at[3], to_at[3];
  const SnappedPoint start = detour_->Snap(*search->query, from, max_snap_distance_m, &from_ref, from_at);
  const SnappedPoint end = detour_->Snap(*search->query, to, max_snap_distance_m, &to_ref, to_at);
  NavmeshPath path;
  if (!start.found || !end.found || start.island != end.island) return path;
  SITENAV_RETURN_IF_ERROR(detour_->FindPath(*search, from_ref, from_at, to_ref, to_at, &path));
  return path;
}

absl::StatusOr<std::vector<SnappedPoint>> Navmesh::SampleNavigablePoints(int count, uint64_t seed,
                                                                         const SampleFilter& filter) const {
  if (count < 0) return absl::InvalidArgumentError(absl::StrCat("count must be non-negative, got ", count));
  const int island_count = static_cast<int>(detour_->info.islands.size());
  if (filter.island < -1 || filter.island >= island_count) {
    return absl::InvalidArgumentError(
        absl::StrCat("filter.island ", filter.island, " does not exist (", island_count, " islands)"));
  }
  const Vector3d lo(filter.xy_min.x(), filter.xy_min.y(), filter.z_min_m);
  const Vector3d hi(filter.xy_max.x(), filter.xy_max.y(), filter.z_max_m);
  for (int d = 0; d < 3; ++d) {
    if (!(lo[d] <= hi[d])) {  // also NaN
      return absl::InvalidArgumentError(absl::StrCat("filter ", d < 2 ? "xy box" : "z range", " [", lo[d], ", ",
                                                     hi[d], "] is not a range"));
    }
  }
  // Polygons the filter admits, by cumulative plan area.
  std::vector<int> candidates;
  std::vector<double> cumulative;
  double total = 0;
  for (size_t i = 0; i < detour_->polygons.size(); ++i) {
    const Detour::Polygon& p = detour_->polygons[i];
    if (filter.island >= 0 && p.island != filter.island) continue;
    if ((p.max.array() < lo.array()).any() || (p.min.array() > hi.array()).any() || p.area_m2 <= 0) continue;
    total += p.area_m2;
    candidates.push_back(static_cast<int>(i));
    cumulative.push_back(total);
  }
  if (candidates.empty()) return absl::NotFoundError("no navigable area passes the sample filter");

  SITENAV_ASSIGN_OR_RETURN(Detour::Lease search, detour_->Borrow());
  const dtMeshTile* tile = static_cast<const dtNavMesh&>(*detour_->navmesh).getTile(0);
  // mt19937_64's sequence is fixed by the standard, the <random> distributions are not: map bits by hand.
  std::mt19937_64 bits(seed);
  auto uniform = [&bits] { return static_cast<double>(bits() >> 11) * 0x1.0p-53; };
  std::vector<SnappedPoint> points;
  const int64_t max_tries = int64_t{kSampleTriesPerPoint} * std::max(count, 1);
  for (int64_t tries = 0; static_cast<int>(points.size()) < count && tries < max_tries; ++tries) {
    const size_t k = std::min<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), uniform() * total) -
                                          cumulative.begin(),
                                      candidates.size() - 1);
    const Detour::Polygon& polygon = detour_->polygons[candidates[k]];
    const dtPoly& p = tile->polys[candidates[k]];
    // A triangle of the polygon's fan by area, then a uniform point in it (Osada et al. 2002, eq. 1).
    auto corner = [&](int v) { return &tile->verts[3 * p.verts[v]]; };
    double pick = uniform() * polygon.area_m2;
    int fan = 1;
    for (; fan < p.vertCount - 2; ++fan) {
      pick -= PlanArea(corner(0), corner(fan), corner(fan + 1));
      if (pick <= 0) break;
    }
    const double r1 = std::sqrt(uniform()), r2 = uniform();
    float at[3];
    for (int d = 0; d < 3; ++d) {
      at[d] = static_cast<float>((1 - r1) * corner(0)[d] + r1 * (1 - r2) * corner(fan)[d] + r1 * r2 * corner(fan + 1)[d]);
    }
    float height;
    if (dtStatusSucceed(search->query->getPolyHeight(polygon.ref, at, &height))) at[1] = height;  // detail mesh
    SnappedPoint sample;
    sample.found = true;
    sample.point = ToWorld(at);
    sample.distance_m = 0;
    sample.island = polygon.island;
    if ((sample.point.array() < lo.array()).any() || (sample.point.array() > hi.array()).any()) continue;
    if (filter.accept && !filter.accept(sample.point)) continue;
    points.push_back(sample);
  }
  if (static_cast<int>(points.size()) < count) {
    return absl::NotFoundError(absl::StrCat("only ", points.size(), " of ", count, " points pass the sample filter in ",
                                            max_tries, " tries"));
  }
  return points;
}

}  // namespace sitenav::sim
