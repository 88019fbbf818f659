// The simulator's collision world: a WorldMesh (common/world_mesh.h) as a static Bullet triangle mesh,
// plus boxes added later (clutter, door panels), each hit traced back to its semantic class and instance.
//
//   SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<World> world, World::Create(std::move(mesh)));
//   SITENAV_ASSIGN_OR_RETURN(BodyId cart, world->AddBox({.center = {3, 7, 0.5}, .half_extents = {0.4, 0.3, 0.5},
//                                                        .class_id = 20, .instance_id = 301}));
//   std::optional<WorldHit> hit = world->CastRay(eye, eye + 5.0 * direction);   // hit->instance_id ...
//
// World frame: Z up, metres. Queries take a filter: rigid bodies and the static mesh block, bodies added
// as passable (soft curtains and tarps, seed 002) are seen only by queries that ask for them.
// Bullet is given the mesh with its long triangles split (edges of at most 2 m: its convex casts miss
// triangles tens of metres long); hits still name the mesh's own triangle.
// Queries are const and safe to run from several threads at once; AddBox / MoveBox / RemoveBox need
// exclusive access. Results depend only on the world and the query (no hidden state), so a sequence of
// queries is deterministic.
#ifndef SITENAV_SIM_WORLD_H_
#define SITENAV_SIM_WORLD_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/world_mesh.h"

namespace sitenav::sim {

// A body added to the world; 0 is the static mesh.
using BodyId = uint32_t;
constexpr BodyId kStaticMeshBody = 0;

// What a query sees.
enum class HitFilter {
  kBlocking,  // the static mesh and rigid bodies
  kPassable,  // passable bodies only
  kAll,
};

// A contact found by a query.
struct WorldHit {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // on the surface hit
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit, facing the query (against the motion)
  double fraction = 0.0;       // of the way from `from` to `to` at the contact
  uint16_t class_id = 0;       // MeshClass::id of the triangle or body
  uint32_t instance_id = 0;    // 1-based instance of the triangle or body, 0 = none
  BodyId body = kStaticMeshBody;
  int triangle = -1;           // triangle index in mesh() for the static mesh, else -1
  bool passable = false;
};

// An upright cylinder (axis along world Z): the robot body in queries.
struct Cylinder {
  double radius_m = 0.0;
  double half_height_m = 0.0;
};

// A box added after the mesh: clutter, a door panel. Rigid boxes block; passable ones are reported by
// kPassable queries only.
struct BoxSpec {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;  // about world Z
  uint16_t class_id = 0;
  uint32_t instance_id = 0;
  bool passable = false;
};

class World {
 public:
  // The world of `mesh`; INVALID_ARGUMENT when the mesh has no triangles, non-finite vertices, an index
  // out of range or per-triangle arrays of the wrong length.
  static absl::StatusOr<std::unique_ptr<World>> Create(WorldMesh mesh);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  const WorldMesh& mesh() const;
  // Axis-aligned bounds (min, max) of the mesh and the bodies.
  std::pair<Eigen::Vector3d, Eigen::Vector3d> Bounds() const;
  // Heights of the horizontal upward-facing floor surfaces (the mesh's "floor" class, every class when
  // it has none) whose area adds up to at least `min_area_m2`, ascending; heights within 2 cm are one.
  // For a building: its storeys' floor levels (and the larger landings for a small min_area_m2).
  std::vector<double> FloorHeights(double min_area_m2 = 10.0) const;

  // Adds a box; INVALID_ARGUMENT for non-finite values or a half extent that is not positive.
  absl::StatusOr<BodyId> AddBox(const BoxSpec& box);
  // Moves a box (a door panel swinging open); NOT_FOUND for an unknown body.
  absl::Status MoveBox(BodyId body, const Eigen::Vector3d& center, double yaw_rad);
  absl::Status RemoveBox(BodyId body);
  // The box as added or last moved; nullopt for an unknown body.
  std::optional<BoxSpec> Box(BodyId body) const;

  // The first surface on the segment from -> to.
  std::optional<WorldHit> CastRay(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                  HitFilter filter = HitFilter::kBlocking) const;
  // The first contact of `body` moved without rotation from centre `from` to centre `to`. Contacts
  // whose normal does not oppose the motion (grazing, or the body moving away from what it touches)
  // are ignored, so a body resting against a wall can slide along it or leave it: the normal must make
  // a cosine of at least `min_opposing_cosine` with the reversed motion (the default ignores only
  // contacts within ~0.06 degrees of grazing).
  std::optional<WorldHit> SweepCylinder(const Cylinder& body, const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                        HitFilter filter = HitFilter::kBlocking,
                                        double min_opposing_cosine = 1e-3) const;
  // What `body` at `center` penetrates deeper than `tolerance_m` (touching is allowed): one hit per box
  // and per mesh instance, the mesh's by triangle index, then the boxes by id.
  std::vector<WorldHit> Overlaps(const Cylinder& body, const Eigen::Vector3d& center,
                                 HitFilter filter = HitFilter::kBlocking, double tolerance_m = 1e-3) const;
  // Whether `point` lies inside a rigid box or inside a closed solid of the mesh: the first mesh surface
  // in each of four horizontal directions (within reach_m) is a back face. A body that fits inside a
  // thick wall or a column touches no triangle, so Overlaps alone would miss it.
  bool InsideSolid(const Eigen::Vector3d& point, double reach_m = 100.0) const;

 private:
  struct Impl;
  explicit World(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_WORLD_H_
