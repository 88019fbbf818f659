#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "BulletCollision/CollisionShapes/btTriangleShape.h"
#include "BulletCollision/NarrowPhaseCollision/btGjkEpaPenetrationDepthSolver.h"
#include "BulletCollision/NarrowPhaseCollision/btGjkPairDetector.h"
#include "BulletCollision/NarrowPhaseCollision/btPointCollector.h"
#include "BulletCollision/NarrowPhaseCollision/btVoronoiSimplexSolver.h"
#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "btBulletCollisionCommon.h"

namespace sitenav::sim {
namespace {

// Margin of the swept cylinder. Bullet keeps a cylinder's outer size and rounds its edges by the margin;
// 1 cm keeps GJK robust and the rim close to a true cylinder.
constexpr btScalar kCylinderMargin = 0.01;
// Longest triangle edge Bullet is given. Its convex casts (GJK conservative advancement, single
// precision) miss triangles tens of metres long: a 0.28 m disc swept down onto the sample building's
// storey slabs, triangulated into 50 m slivers, fell through at a quarter to two fifths of the places
// probed around where the robot got stuck (edges up to 16 m were still hit everywhere). Splitting keeps
// the surface exactly where it is.
constexpr float kMaxCollisionEdgeM = 2.0f;

btVector3 Bt(const Eigen::Vector3d& v) { return btVector3(btScalar(v.x()), btScalar(v.y()), btScalar(v.z())); }
Eigen::Vector3d Eig(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

btTransform At(const Eigen::Vector3d& p, double yaw = 0) {
  return btTransform(btQuaternion(btVector3(0, 0, 1), btScalar(yaw)), Bt(p));
}

btCylinderShapeZ MakeCylinder(const Cylinder& c) {
  btCylinderShapeZ shape(btVector3(btScalar(c.radius_m), btScalar(c.radius_m), btScalar(c.half_height_m)));
  shape.setMargin(std::min<btScalar>(kCylinderMargin, btScalar(0.5 * std::min(c.radius_m, c.half_height_m))));
  return shape;
}

bool Wanted(HitFilter filter, bool passable) {
  switch (filter) {
    case HitFilter::kBlocking: return !passable;
    case HitFilter::kPassable: return passable;
    case HitFilter::kAll: return true;
  }
  return false;
}

// Closest hit whose normal opposes `direction`; the rest are ignored (see SweepCylinder).
struct OpposingSweepCallback : btCollisionWorld::ConvexResultCallback {
  OpposingSweepCallback(const btVector3& direction, double min_cosine) : direction(direction), min_cosine(min_cosine) {}
  btScalar addSingleResult(btCollisionWorld::LocalConvexResult& result, bool normal_in_world) override {
    btVector3 normal = normal_in_world ? result.m_hitNormalLocal
                                       : result.m_hitCollisionObject->getWorldTransform().getBasis() *
                                             result.m_hitNormalLocal;
    if (normal.length2() < 1e-12) return m_closestHitFraction;
    normal.normalize();
    if (normal.dot(direction) > -min_cosine) return m_closestHitFraction;
    m_closestHitFraction = result.m_hitFraction;
    hit_normal = normal;
    hit_point = result.m_hitPointLocal;  // world space for both the mesh and convex bodies
    triangle = result.m_localShapeInfo != nullptr ? result.m_localShapeInfo->m_triangleIndex : -1;
    object = result.m_hitCollisionObject;
    return result.m_hitFraction;
  }
  btVector3 direction;
  double min_cosine;
  btVector3 hit_normal{0, 0, 0}, hit_point{0, 0, 0};
  int triangle = -1;
  const btCollisionObject* object = nullptr;
};

struct ClosestRayCallback : btCollisionWorld::RayResultCallback {
  btScalar addSingleResult(btCollisionWorld::LocalRayResult& result, bool normal_in_world) override {
    m_closestHitFraction = result.m_hitFraction;
    m_collisionObject = result.m_collisionObject;
    normal = normal_in_world ? result.m_hitNormalLocal
                             : m_collisionObject->getWorldTransform().getBasis() * result.m_hitNormalLocal;
    triangle = result.m_localShapeInfo != nullptr ? result.m_localShapeInfo->m_triangleIndex : -1;
    return result.m_hitFraction;
  }
  btVector3 normal{0, 0, 0};
  int triangle = -1;
};

// The deepest penetration of a convex shape with the triangles of a mesh, below -tolerance.
struct TriangleOverlapCallback : btTriangleCallback {
  TriangleOverlapCallback(const btConvexShape* shape, const btTransform& pose, btScalar tolerance)
      : shape(shape), pose(pose), tolerance(tolerance) {}
  void processTriangle(btVector3* corners, int /*part*/, int index) override {
    btTriangleShape triangle(corners[0], corners[1], corners[2]);
    triangle.setMargin(0);
    btVoronoiSimplexSolver simplex;
    btGjkEpaPenetrationDepthSolver epa;
    btGjkPairDetector gjk(shape, &triangle, &simplex, &epa);
    btGjkPairDetector::ClosestPointInput input;
    input.m_transformA = pose;
    input.m_transformB.setIdentity();
    btPointCollector out;
    gjk.getClosestPoints(input, out, nullptr);
    if (out.m_hasResult && out.m_distance < -tolerance) hits.emplace_back(index, out);
  }
  const btConvexShape* shape;
  btTransform pose;
  btScalar tolerance;
  std::vector<std::pair<int, btPointCollector>> hits;
};

}  // namespace

// The triangles of `mesh` bisected across their longest edge until no edge is longer than
// kMaxCollisionEdgeM, in the mesh's order, with the same winding. An edge is split at its midpoint from
// either of its triangles, through a shared vertex, so the surface stays closed where it was.
struct CollisionMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> source;  // per triangle: its triangle in the WorldMesh

  explicit CollisionMesh(const WorldMesh& mesh) : vertices(mesh.vertices) {
    for (size_t t = 0; t < mesh.triangle_count(); ++t) Split(mesh.triangles[t], static_cast<int>(t));
  }

 private:
  void Split(const Eigen::Vector3i& tri, int from) {
    int longest = 0;
    float length = 0;
    for (int e = 0; e < 3; ++e) {
      const float l = (vertices[tri[(e + 1) % 3]] - vertices[tri[e]]).squaredNorm();
      if (l > length) {
        length = l;
        longest = e;
      }
    }
    if (length <= kMaxCollisionEdgeM * kMaxCollisionEdgeM) {
      triangles.push_back(tri);
      source.push_back(from);
      return;
    }
    const int a = tri[longest], b = tri[(longest + 1) % 3], c = tri[(longest + 2) % 3];
    const int m = Midpoint(a, b);
    Split(Eigen::Vector3i(a, m, c), from);
    Split(Eigen::Vector3i(m, b, c), from);
  }
  int Midpoint(int a, int b) {
    const std::pair<int, int> key = std::minmax(a, b);
    auto [it, added] = midpoints_.try_emplace(key, static_cast<int>(vertices.size()));
    if (added) vertices.push_back(0.5f * (vertices[key.first] + vertices[key.second]));
    return it->second;
  }
  std::map<std::pair<int, int>, int> midpoints_;
};

struct World::Impl {
  WorldMesh mesh;
  std::unique_ptr<CollisionMesh> collision;  // what Bullet reads; its triangle indices map to the mesh's
  std::unique_ptr<btTriangleIndexVertexArray> arrays;
  std::unique_ptr<btBvhTriangleMeshShape> mesh_shape;
  std::unique_ptr<btCollisionObject> mesh_object;
  struct Body {
    BoxSpec spec;
    std::unique_ptr<btBoxShape> shape;
    std::unique_ptr<btCollisionObject> object;
    btVector3 aabb_min, aabb_max;  // world frame, kept with the pose
  };
  std::map<BodyId, Body> bodies;  // ordered: queries visit bodies in id order, deterministically
  BodyId next_body = 1;
  Eigen::Vector3d mesh_min, mesh_max;  // Bounds of the mesh, computed once

  // The mesh triangle of a collision triangle (-1 for none).
  int SourceTriangle(int collision_triangle) const {
    return collision_triangle >= 0 && static_cast<size_t>(collision_triangle) < collision->source.size()
               ? collision->source[collision_triangle]
               : -1;
  }
  WorldHit MeshHit(int collision_triangle) const {
    WorldHit hit;
    hit.body = kStaticMeshBody;
    const int triangle = SourceTriangle(collision_triangle);
    hit.triangle = triangle;
    if (triangle >= 0 && static_cast<size_t>(triangle) < mesh.triangle_count()) {
      hit.class_id = mesh.triangle_class[triangle];
      hit.instance_id = mesh.triangle_instance[triangle];
    }
    return hit;
  }
  WorldHit HitOf(const btCollisionObject* object, int triangle) const {
    if (object == mesh_object.get()) return MeshHit(triangle);
    WorldHit hit;
    hit.body = static_cast<BodyId>(object->getUserIndex());
    const BoxSpec& spec = bodies.at(hit.body).spec;
    hit.class_id = spec.class_id;
    hit.instance_id = spec.instance_id;
    hit.passable = spec.passable;
    return hit;
  }
  // Calls visit(object) for the objects a query with `filter` sees whose bounds meet lo..hi (the mesh's
  // own BVH culls its triangles).
  template <typename Visit>
  void ForEachObject(HitFilter filter, const btVector3& lo, const btVector3& hi, const Visit& visit) const {
    if (Wanted(filter, false)) visit(mesh_object.get());
    for (const auto& [id, body] : bodies) {
      if (Wanted(filter, body.spec.passable) && TestAabbAgainstAabb2(lo, hi, body.aabb_min, body.aabb_max)) {
        visit(body.object.get());
      }
    }
  }
  static void UpdateAabb(Body* body) {
    body->shape->getAabb(body->object->getWorldTransform(), body->aabb_min, body->aabb_max);
  }
};

World::World(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
World::~World() = default;

absl::StatusOr<std::unique_ptr<World>> World::Create(WorldMesh mesh) {
  const size_t n = mesh.triangle_count();
  if (n == 0) return absl::InvalidArgumentError("world mesh has no triangles");
  if (mesh.triangle_class.size() != n || mesh.triangle_instance.size() != n) {
    return absl::InvalidArgumentError(absl::StrCat("world mesh has ", n, " triangles but ", mesh.triangle_class.size(),
                                                   " classes and ", mesh.triangle_instance.size(), " instances"));
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (!mesh.vertices[v].allFinite()) return absl::InvalidArgumentError(absl::StrCat("vertex ", v, " is not finite"));
  }
  for (size_t t = 0; t < n; ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    if ((tri.array() < 0).any() || (tri.array() >= static_cast<int>(mesh.vertices.size())).any()) {
      return absl::InvalidArgumentError(absl::StrCat("triangle ", t, " has a vertex index out of range"));
    }
  }
  auto impl = std::make_unique<Impl>();
  impl->mesh = std::move(mesh);
  impl->collision = std::make_unique<CollisionMesh>(impl->mesh);
  CollisionMesh& m = *impl->collision;
  // Bullet reads the collision mesh in place (float vertices, int indices: Bullet's own single-precision
  // types).
  static_assert(sizeof(btScalar) == sizeof(float), "Debian's Bullet is single precision");
  impl->arrays = std::make_unique<btTriangleIndexVertexArray>(
      static_cast<int>(m.triangles.size()), m.triangles[0].data(), static_cast<int>(sizeof(Eigen::Vector3i)),
      static_cast<int>(m.vertices.size()), m.vertices[0].data(), static_cast<int>(sizeof(Eigen::Vector3f)));
  impl->mesh_shape = std::make_unique<btBvhTriangleMeshShape>(impl->arrays.get(), /*useQuantizedAabbCompression=*/true);
  impl->mesh_shape->setMargin(0);
  impl->mesh_object = std::make_unique<btCollisionObject>();
  impl->mesh_object->setCollisionShape(impl->mesh_shape.get());
  impl->mesh_object->setUserIndex(static_cast<int>(kStaticMeshBody));
  const auto [lo, hi] = impl->mesh.Bounds();
  impl->mesh_min = lo.cast<double>();
  impl->mesh_max = hi.cast<double>();
  return std::unique_ptr<World>(new World(std::move(impl)));
}

const WorldMesh& World::mesh() const { return impl_->mesh; }

std::pair<Eigen::Vector3d, Eigen::Vector3d> World::Bounds() const {
  Eigen::Vector3d lo = impl_->mesh_min, hi = impl_->mesh_max;
  for (const auto& [id, body] : impl_->bodies) {
    lo = lo.cwiseMin(Eig(body.aabb_min));
    hi = hi.cwiseMax(Eig(body.aabb_max));
  }
  return {lo, hi};
}

std::vector<double> World::FloorHeights(double min_area_m2) const {
  const WorldMesh& m = impl_->mesh;
  int floor_class = -1;
  for (const MeshClass& c : m.classes) {
    if (c.name == "floor") floor_class = static_cast<int>(c.id);
  }
  std::vector<std::pair<double, double>> surfaces;  // (height, area)
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    if (floor_class >= 0 && m.triangle_class[t] != floor_class) continue;
    const Eigen::Vector3d a = m.vertices[m.triangles[t][0]].cast<double>();
    const Eigen::Vector3d cross =
        (m.vertices[m.triangles[t][1]].cast<double>() - a).cross(m.vertices[m.triangles[t][2]].cast<double>() - a);
    const double area = 0.5 * cross.norm();
    if (area <= 0 || cross.z() < 0.999 * cross.norm()) continue;  // not horizontal, or facing down
    surfaces.emplace_back(a.z(), area);
  }
  std::sort(surfaces.begin(), surfaces.end());
  std::vector<double> heights;
  for (size_t i = 0; i < surfaces.size();) {
    double area = 0, weighted = 0;
    size_t j = i;
    for (; j < surfaces.size() && surfaces[j].first - surfaces[i].first <= 0.02; ++j) {
      area += surfaces[j].second;
      weighted += surfaces[j].first * surfaces[j].second;
    }
    if (area >= min_area_m2) heights.push_back(weighted / area);
    i = j;
  }
  return heights;
}

absl::StatusOr<BodyId> World::AddBox(const BoxSpec& box) {
  if (!box.center.allFinite() || !box.half_extents.allFinite() || !std::isfinite(box.yaw_rad)) {
    return absl::InvalidArgumentError("box pose or size is not finite");
  }
  if ((box.half_extents.array() <= 0).any()) {
    return absl::InvalidArgumentError(absl::StrCat("box half extents (", box.half_extents.x(), ", ",
                                                   box.half_extents.y(), ", ", box.half_extents.z(),
                                                   ") are not all positive"));
  }
  const BodyId id = impl_->next_body++;
  Impl::Body& body = impl_->bodies[id];
  body.spec = box;
  body.shape = std::make_unique<btBoxShape>(Bt(box.half_extents));
  // Bullet keeps a box's outer size and rounds its edges by the margin; keep it small for thin panels.
  body.shape->setMargin(std::min<btScalar>(0.01, btScalar(0.5 * box.half_extents.minCoeff())));
  body.object = std::make_unique<btCollisionObject>();
  body.object->setCollisionShape(body.shape.get());
  body.object->setWorldTransform(At(box.center, box.yaw_rad));
  body.object->setUserIndex(static_cast<int>(id));
  Impl::UpdateAabb(&body);
  return id;
}

absl::Status World::MoveBox(BodyId id, const Eigen::Vector3d& center, double yaw_rad) {
  auto it = impl_->bodies.find(id);
  if (it == impl_->bodies.end()) return absl::NotFoundError(absl::StrCat("no body ", id));
  if (!center.allFinite() || !std::isfinite(yaw_rad)) return absl::InvalidArgumentError("box pose is not finite");
  it->second.spec.center = center;
  it->second.spec.yaw_rad = yaw_rad;
  it->second.object->setWorldTransform(At(center, yaw_rad));
  Impl::UpdateAabb(&it->second);
  return absl::OkStatus();
}

absl::Status World::RemoveBox(BodyId id) {
  if (impl_->bodies.erase(id) == 0) return absl::NotFoundError(absl::StrCat("no body ", id));
  return absl::OkStatus();
}

std::optional<BoxSpec> World::Box(BodyId id) const {
  auto it = impl_->bodies.find(id);
  if (it == impl_->bodies.end()) return std::nullopt;
  return it->second.spec;
}

std::optional<WorldHit> World::CastRay(const Eigen::Vector3d& from, const Eigen::Vector3d& to, HitFilter filter) const {
  const btTransform a = At(from), b = At(to);
  ClosestRayCallback callback;
  btVector3 lo = Bt(from), hi = Bt(from);
  lo.setMin(Bt(to));
  hi.setMax(Bt(to));
  impl_->ForEachObject(filter, lo, hi, [&](const btCollisionObject* object) {
    btCollisionWorld::rayTestSingle(a, b, const_cast<btCollisionObject*>(object), object->getCollisionShape(),
                                    object->getWorldTransform(), callback);
  });
  if (!callback.hasHit()) return std::nullopt;
  WorldHit hit = impl_->HitOf(callback.m_collisionObject, callback.triangle);
  hit.fraction = callback.m_closestHitFraction;
  hit.point = from + hit.fraction * (to - from);
  hit.normal = Eig(callback.normal).normalized();
  return hit;
}

std::optional<WorldHit> World::SweepCylinder(const Cylinder& body, const Eigen::Vector3d& from,
                                             const Eigen::Vector3d& to, HitFilter filter,
                                             double min_opposing_cosine) const {
  const Eigen::Vector3d motion = to - from;
  if (motion.squaredNorm() < 1e-18) return std::nullopt;
  const btCylinderShapeZ shape = MakeCylinder(body);
  const btTransform a = At(from), b = At(to);
  OpposingSweepCallback callback(Bt(motion.normalized()), min_opposing_cosine);
  btVector3 lo, hi, lo_to, hi_to;
  shape.getAabb(a, lo, hi);
  shape.getAabb(b, lo_to, hi_to);
  lo.setMin(lo_to);
  hi.setMax(hi_to);
  impl_->ForEachObject(filter, lo, hi, [&](const btCollisionObject* object) {
    btCollisionWorld::objectQuerySingle(&shape, a, b, const_cast<btCollisionObject*>(object),
                                        object->getCollisionShape(), object->getWorldTransform(), callback,
                                        /*allowedPenetration=*/0);
  });
  if (callback.object == nullptr) return std::nullopt;
  WorldHit hit = impl_->HitOf(callback.object, callback.triangle);
  hit.fraction = callback.m_closestHitFraction;
  hit.point = Eig(callback.hit_point);
  hit.normal = Eig(callback.hit_normal);
  return hit;
}

std::vector<WorldHit> World::Overlaps(const Cylinder& body, const Eigen::Vector3d& center, HitFilter filter,
                                      double tolerance_m) const {
  const btCylinderShapeZ shape = MakeCylinder(body);
  const btTransform pose = At(center);
  std::vector<WorldHit> out;
  std::set<std::pair<BodyId, uint32_t>> seen;  // (body, mesh instance): one hit each
  btVector3 lo, hi;
  shape.getAabb(pose, lo, hi);
  auto add = [&](WorldHit hit, const btPointCollector& contact) {
    if (!seen.insert({hit.body, hit.body == kStaticMeshBody ? hit.instance_id : 0}).second) return;
    hit.point = Eig(contact.m_pointInWorld);
    hit.normal = Eig(contact.m_normalOnBInWorld);
    out.push_back(hit);
  };
  impl_->ForEachObject(filter, lo, hi, [&](const btCollisionObject* object) {
    if (object == impl_->mesh_object.get()) {
      TriangleOverlapCallback callback(&shape, pose, btScalar(tolerance_m));
      impl_->mesh_shape->processAllTriangles(&callback, lo, hi);
      // Triangles arrive in BVH order; sort so the result does not depend on it.
      std::sort(callback.hits.begin(), callback.hits.end(),
                [](const auto& x, const auto& y) { return x.first < y.first; });
      for (const auto& [triangle, contact] : callback.hits) add(impl_->MeshHit(triangle), contact);
      return;
    }
    btVoronoiSimplexSolver simplex;
    btGjkEpaPenetrationDepthSolver epa;
    const auto* box = static_cast<const btConvexShape*>(object->getCollisionShape());
    btGjkPairDetector gjk(&shape, box, &simplex, &epa);
    btGjkPairDetector::ClosestPointInput input;
    input.m_transformA = pose;
    input.m_transformB = object->getWorldTransform();
    btPointCollector contact;
    gjk.getClosestPoints(input, contact, nullptr);
    if (contact.m_hasResult && contact.m_distance < -tolerance_m) add(impl_->HitOf(object, -1), contact);
  });
  return out;
}

bool World::InsideSolid(const Eigen::Vector3d& point, double reach_m) const {
  for (const auto& [id, body] : impl_->bodies) {
    if (body.spec.passable) continue;
    const Eigen::Vector3d local =
        Eigen::AngleAxisd(-body.spec.yaw_rad, Eigen::Vector3d::UnitZ()) * (point - body.spec.center);
    if ((local.cwiseAbs().array() < body.spec.half_extents.array()).all()) return true;
  }
  const WorldMesh& m = impl_->mesh;
  const btCollisionObject* object = impl_->mesh_object.get();
  static const Eigen::Vector3d kDirections[] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}};
  for (const Eigen::Vector3d& d : kDirections) {
    ClosestRayCallback callback;
    btCollisionWorld::rayTestSingle(At(point), At(point + reach_m * d), const_cast<btCollisionObject*>(object),
                                    object->getCollisionShape(), object->getWorldTransform(), callback);
    const int triangle = impl_->SourceTriangle(callback.triangle);
    if (!callback.hasHit() || triangle < 0) return false;
    const Eigen::Vector3i& t = m.triangles[triangle];
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>();
    const Eigen::Vector3d front = (m.vertices[t[1]].cast<double>() - a).cross(m.vertices[t[2]].cast<double>() - a);
    if (front.dot(d) <= 0) return false;  // the first surface faces the point: the point is outside it
  }
  return true;
}

}  // namespace sitenav::sim
