// A triangle mesh of a building with a semantic class and an instance id on every triangle, and its
// GLB (binary glTF 2.0) form: what the BIM service builds and the simulator loads.
//
//   WorldMesh mesh = ...;                                  // world frame: Z up, metres
//   SITENAV_ASSIGN_OR_RETURN(std::string glb, EncodeGlb(mesh));
//   SITENAV_ASSIGN_OR_RETURN(WorldMesh back, DecodeGlb(glb));   // same triangles, classes, instances
//
// The GLB is Y-up as glTF requires: a world point (x, y, z) is stored as (x, z, -y), and DecodeGlb turns
// it back. One mesh, one primitive, indexed triangles; the vertex attributes _CLASS_ID (UNSIGNED_SHORT)
// and _INSTANCE_ID (FLOAT holding a whole number; glTF allows UNSIGNED_INT for indices only) are equal
// on the three vertices of a triangle, so EncodeGlb duplicates a vertex shared by triangles of
// different ids (a mesh without such sharing keeps its vertex indices through a round trip). Classes and
// instances travel in the asset's `extras` (sitenav_classes, sitenav_instances).
// Plain data, thread-compatible.
#ifndef SITENAV_COMMON_WORLD_MESH_H_
#define SITENAV_COMMON_WORLD_MESH_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"

namespace sitenav {

// What a class id means (sitenav.v1.SemanticClass); id 0 is "none".
struct MeshClass {
  uint32_t id = 0;
  std::string name;     // "floor", "wall", "window", "column", "stair", "slab" ...
  char code_letter = 0; // Type-Floor-ID letter of elements of the class ('W', 'C', 'S' ...), 0 when none
};

// One element that owns triangles: instance id i + 1 is instances[i].
struct MeshInstance {
  uint32_t class_id = 0;
  std::string code;       // Type-Floor-ID code when the element has one ("W105", "C111"), else empty
  std::string global_id;  // IFC GlobalId
  std::string name;       // IFC Name
  int storey = -1;        // storey index, -1 when none
};

struct WorldMesh {
  std::vector<Eigen::Vector3f> vertices;   // world frame, Z up, metres
  std::vector<Eigen::Vector3i> triangles;  // counter-clockwise seen from outside (front face)
  std::vector<uint16_t> triangle_class;    // per triangle: MeshClass::id
  std::vector<uint32_t> triangle_instance; // per triangle: 1-based index into `instances`, 0 = none
  std::vector<MeshClass> classes;
  std::vector<MeshInstance> instances;

  size_t triangle_count() const { return triangles.size(); }
  // Axis-aligned bounds of the vertices (min, max); both zero for an empty mesh.
  std::pair<Eigen::Vector3f, Eigen::Vector3f> Bounds() const;
  // The id of the class named `name` ("floor", "wall" ...), 0 when there is none.
  uint16_t ClassId(std::string_view name) const;
};

// GLB bytes of `mesh`. INVALID_ARGUMENT when the mesh is inconsistent (an index out of range, per-
// triangle arrays of the wrong length, a class id not in `classes`).
absl::StatusOr<std::string> EncodeGlb(const WorldMesh& mesh);

// Which axis of a GLB's positions points up. glTF says Y (EncodeGlb, Habitat scenes); some tools write
// Z-up files regardless.
enum class GlbUpAxis { kY, kZ };

// The mesh of a GLB written by EncodeGlb (or any GLB with indexed triangles; missing _CLASS_ID /
// _INSTANCE_ID read as 0): the triangle primitives of its first mesh, node transforms not applied, in
// the world frame (Z up): a Y-up position (x, y, z) becomes (x, -z, y), a Z-up one is kept as it is.
// INVALID_ARGUMENT naming what is wrong for bytes that are not such a GLB; it never reads files named
// by URIs in the GLB.
absl::StatusOr<WorldMesh> DecodeGlb(std::string_view glb, GlbUpAxis up_axis = GlbUpAxis::kY);

}  // namespace sitenav

#endif  // SITENAV_COMMON_WORLD_MESH_H_
