// The navigation mesh of a world for one robot (a vertical cylinder of a radius and a height that climbs
// steps up to a height and slopes up to an angle), built with Recast and queried with Detour: geodesic
// distance to the nearest of several goals, shortest paths, snapping, seeded navigable points, islands.
// It defines what is reachable for SPL and episode generation, as habitat-sim's PathFinder does.
//
//   NavmeshConfig config;                                    // the seed-000 quadruped by default
//   SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<Navmesh> navmesh, Navmesh::Build(world_mesh, config));
//   SITENAV_ASSIGN_OR_RETURN(NearestGoal nearest, navmesh->GeodesicDistance(start, {goal_a, goal_b}));
//   if (std::isinf(nearest.distance_m)) ...                  // no goal reachable from start
//
// All points are in the world frame (Z up, metres). A query point is first snapped to the nearest
// navmesh point within `max_snap_distance_m` (default 1 m, so a point at body height above the floor
// still snaps down); a point with no navmesh within that distance is off the mesh, which makes it
// unreachable (infinity), not an error. Distances are measured along the navmesh between the snapped
// points. Islands are the connected components of the navmesh, numbered 0, 1, ... from the largest.
// Only bad arguments are errors: INVALID_ARGUMENT naming the argument (a NaN or infinite coordinate, a
// search distance that is not positive). Navmesh heights lie up to one cell_height_m above the surface
// (Recast rounds span tops up).
//
// Recast voxelises surfaces, not volumes: the inside of a closed box of a walkable class (a thick
// block) is free space to it. Triangles of `non_walkable_classes` (walls, columns) outrank a floor they
// meet, so the slab under a wall is not navigable.
//
// A Navmesh is immutable once built and safe for concurrent queries from any number of threads: each
// query borrows a Detour query object (whose search state is not thread-safe) from a pool guarded by a
// mutex, and the pool grows to the number of concurrent callers.
#ifndef SITENAV_SIM_NAVMESH_H_
#define SITENAV_SIM_NAVMESH_H_

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "common/world_mesh.h"

namespace sitenav::sim {

// How to build a navmesh. Lengths are rounded to whole voxels the conservative way: the radius and the
// height up, the climb down.
struct NavmeshConfig {
  // Radius of the robot's footprint: the navmesh keeps this far from walls.
  double agent_radius_m = 0.28;
  // Clearance the robot needs under ceilings, stair soffits and tables.
  double agent_height_m = 0.55;
  // Highest step the robot climbs (the sample building's risers are 0.18 m).
  double max_climb_m = 0.2;
  // Steepest walkable slope, in radians (40 degrees).
  double max_slope_rad = 0.6981317007977318;
  // Horizontal voxel size: the precision of walls and door openings.
  double cell_size_m = 0.05;
  // Vertical voxel size: the precision of step heights and clearances.
  double cell_height_m = 0.02;
  // Islands smaller than this are dropped (tables tops, window sills).
  double min_island_area_m2 = 0.25;
  // Classes (MeshClass::name) whose triangles block the robot but are never walked on, whatever their
  // slope: the tops of walls and columns are not floors.
  std::vector<std::string> non_walkable_classes = {"wall", "window", "column"};
};

// A connected navigable region.
struct NavmeshIsland {
  int id = 0;               // index in NavmeshInfo::islands (0 = largest)
  double area_m2 = 0.0;     // plan (XY-projected) area of its polygons
  int polygon_count = 0;
  Eigen::Vector3d min = Eigen::Vector3d::Zero();  // bounds of its polygons
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
};

struct NavmeshInfo {
  NavmeshConfig config;
  int polygon_count = 0;
  double navigable_area_m2 = 0.0;       // plan area, sum over the islands
  std::vector<NavmeshIsland> islands;   // largest first
  Eigen::Vector3d min = Eigen::Vector3d::Zero();  // bounds of the navmesh
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  double build_time_s = 0.0;
};

// A point snapped to the navmesh.
struct SnappedPoint {
  bool found = false;                              // a navmesh point lies within the search distance
  Eigen::Vector3d point = Eigen::Vector3d::Zero(); // the nearest navmesh point when found
  double distance_m = std::numeric_limits<double>::infinity();  // from the query point
  int island = -1;                                 // -1 when not found
};

// The nearest of several goals.
struct NearestGoal {
  double distance_m = std::numeric_limits<double>::infinity();  // geodesic; +infinity when none reachable
  int goal_index = -1;                                           // into the goals; -1 when none reachable
};

struct NavmeshPath {
  // Corners of the shortest path from the snapped start to the snapped end (both included); empty when
  // the end is unreachable.
  std::vector<Eigen::Vector3d> points;
  double length_m = std::numeric_limits<double>::infinity();  // 3D length; +infinity when unreachable
  bool reachable() const { return !points.empty(); }
};

// Which navigable points SampleNavigablePoints may return.
struct SampleFilter {
  int island = -1;  // only on this island; -1 = any
  // Only points with z in [z_min_m, z_max_m] (a storey: its floor elevation to the next one's).
  double z_min_m = -std::numeric_limits<double>::infinity();
  double z_max_m = std::numeric_limits<double>::infinity();
  // Only points with (x, y) in this box (a space's bounds): polygons outside it are never drawn.
  Eigen::Vector2d xy_min = Eigen::Vector2d::Constant(-std::numeric_limits<double>::infinity());
  Eigen::Vector2d xy_max = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  // Only points it accepts (inside a space's footprint, say); empty = all. Draws it rejects are
  // repeated, so narrow the draws with the box first.
  std::function<bool(const Eigen::Vector3d&)> accept;
};

class Navmesh {
 public:
  // Builds the navmesh of `mesh` for `config` as one Recast tile: about 0.8 s for the 3-storey sample
  // building at the default voxel size, 0.17 s at cell_size_m 0.1 (tools/bench/sim_navmesh_bench).
  // INVALID_ARGUMENT for a non-finite or out-of-range setting or an inconsistent mesh;
  // FAILED_PRECONDITION when nothing is walkable for this robot or the navmesh would exceed Recast's or
  // Detour's limits (the message says which voxel size to raise); INTERNAL when a Recast step fails.
  static absl::StatusOr<std::unique_ptr<Navmesh>> Build(const WorldMesh& mesh, const NavmeshConfig& config);

  ~Navmesh();
  Navmesh(const Navmesh&) = delete;
  Navmesh& operator=(const Navmesh&) = delete;

  // The nearest navmesh point within `max_distance_m` of `point`, and its island.
  absl::StatusOr<SnappedPoint> Snap(const Eigen::Vector3d& point, double max_distance_m = 1.0) const;

  // The island of `point` snapped within `max_snap_distance_m`; -1 when it is off the mesh.
  absl::StatusOr<int> IslandOf(const Eigen::Vector3d& point, double max_snap_distance_m = 1.0) const;

  // Geodesic distance from `from` to the nearest of `goals` (at least one). Goals on other islands
  // than `from`, and off-mesh goals, are unreachable; an off-mesh `from` reaches nothing.
  absl::StatusOr<NearestGoal> GeodesicDistance(const Eigen::Vector3d& from, const std::vector<Eigen::Vector3d>& goals,
                                               double max_snap_distance_m = 1.0) const;

  // The shortest path from `from` to `to`.
  absl::StatusOr<NavmeshPath> ShortestPath(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                           double max_snap_distance_m = 1.0) const;

  // `count` navigable points, uniform over the plan area of the polygons that `filter` admits, the same
  // for the same seed, filter and navmesh. NOT_FOUND when the filter admits no area, or rejects so many
  // points that `count` of them are not found in 100 tries each.
  absl::StatusOr<std::vector<SnappedPoint>> SampleNavigablePoints(int count, uint64_t seed,
                                                                  const SampleFilter& filter = {}) const;

  const NavmeshInfo& Info() const;

 private:
  struct Detour;  // the Detour navmesh, per-polygon tables and the query pool
  explicit Navmesh(std::unique_ptr<Detour> detour);
  std::unique_ptr<Detour> detour_;
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_NAVMESH_H_
