#include "common/world_mesh.h"

#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/status.h"
#include "tiny_gltf.h"

namespace sitenav {
namespace {

using tinygltf::Value;

constexpr char kClassAttribute[] = "_CLASS_ID";
constexpr char kInstanceAttribute[] = "_INSTANCE_ID";
constexpr char kClassesKey[] = "sitenav_classes";
constexpr char kInstancesKey[] = "sitenav_instances";
// _INSTANCE_ID is a float: whole numbers are exact up to 2^24.
constexpr uint32_t kMaxInstanceId = 1u << 24;

// glTF is Y-up: world (x, y, z) is stored as (x, z, -y).
Eigen::Vector3f ToGltf(const Eigen::Vector3f& p) { return {p.x(), p.z(), -p.y()}; }
Eigen::Vector3f FromGltf(const Eigen::Vector3f& p) { return {p.x(), -p.z(), p.y()}; }

// ---- encoding ----

// Appends `count` elements of `bytes_per_element` at the end of the buffer, 4-byte aligned, as a buffer
// view and an accessor; returns the accessor index.
int AddAccessor(tinygltf::Model* model, const void* data, size_t count, size_t bytes_per_element, int component_type,
                int type, int target) {
  std::vector<unsigned char>& buffer = model->buffers[0].data;
  buffer.resize((buffer.size() + 3) / 4 * 4, 0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buffer.size();
  view.byteLength = count * bytes_per_element;
  view.target = target;
  const auto* bytes = static_cast<const unsigned char*>(data);
  buffer.insert(buffer.end(), bytes, bytes + view.byteLength);
  model->bufferViews.push_back(view);
  tinygltf::Accessor accessor;
  accessor.bufferView = static_cast<int>(model->bufferViews.size()) - 1;
  accessor.componentType = component_type;
  accessor.type = type;
  accessor.count = count;
  model->accessors.push_back(accessor);
  return static_cast<int>(model->accessors.size()) - 1;
}

Value ClassesValue(const std::vector<MeshClass>& classes) {
  Value::Array out;
  for (const MeshClass& c : classes) {
    Value::Object o;
    o["id"] = Value(static_cast<int>(c.id));
    o["name"] = Value(c.name);
    o["code_letter"] = Value(c.code_letter == 0 ? std::string() : std::string(1, c.code_letter));
    out.emplace_back(std::move(o));
  }
  return Value(std::move(out));
}

Value InstancesValue(const std::vector<MeshInstance>& instances) {
  Value::Array out;
  for (const MeshInstance& m : instances) {
    Value::Object o;
    o["class_id"] = Value(static_cast<int>(m.class_id));
    o["code"] = Value(m.code);
    o["global_id"] = Value(m.global_id);
    o["name"] = Value(m.name);
    o["storey"] = Value(m.storey);
    out.emplace_back(std::move(o));
  }
  return Value(std::move(out));
}

absl::Status CheckMesh(const WorldMesh& mesh) {
  const size_t n = mesh.triangles.size();
  if (mesh.triangle_class.size() != n || mesh.triangle_instance.size() != n) {
    return absl::InvalidArgumentError(absl::StrCat("mesh has ", n, " triangles but ", mesh.triangle_class.size(),
                                                   " triangle classes and ", mesh.triangle_instance.size(),
                                                   " triangle instances"));
  }
  if (mesh.vertices.size() > std::numeric_limits<uint32_t>::max() / 2 ||
      mesh.instances.size() >= kMaxInstanceId) {
    return absl::InvalidArgumentError("mesh too large for a GLB");
  }
  std::map<uint32_t, const MeshClass*> classes;
  for (const MeshClass& c : mesh.classes) {
    if (c.id == 0 || c.id > std::numeric_limits<uint16_t>::max()) {
      return absl::InvalidArgumentError(absl::StrCat("class '", c.name, "' has id ", c.id, ", not in 1..65535"));
    }
    if (!classes.emplace(c.id, &c).second) return absl::InvalidArgumentError(absl::StrCat("class id ", c.id, " twice"));
  }
  for (size_t i = 0; i < mesh.instances.size(); ++i) {
    const uint32_t id = mesh.instances[i].class_id;
    if (id != 0 && classes.count(id) == 0) {
      return absl::InvalidArgumentError(absl::StrCat("instance ", i + 1, " has class ", id, ", not in classes"));
    }
  }
  for (size_t t = 0; t < n; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[t][k];
      if (v < 0 || static_cast<size_t>(v) >= mesh.vertices.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat("triangle ", t, " has vertex index ", v, " of ", mesh.vertices.size(), " vertices"));
      }
    }
    if (mesh.triangle_class[t] != 0 && classes.count(mesh.triangle_class[t]) == 0) {
      return absl::InvalidArgumentError(absl::StrCat("triangle ", t, " has class ", mesh.triangle_class[t],
                                                     ", not in classes"));
    }
    if (mesh.triangle_instance[t] > mesh.instances.size()) {
      return absl::InvalidArgumentError(absl::StrCat("triangle ", t, " has instance ", mesh.triangle_instance[t],
                                                     " of ", mesh.instances.size()));
    }
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (!mesh.vertices[v].allFinite()) return absl::InvalidArgumentError(absl::StrCat("vertex ", v, " is not finite"));
  }
  return absl::OkStatus();
}

// ---- decoding ----

// Checked access to accessor data: every offset is validated against its buffer view and buffer.
class AccessorReader {
 public:
  static absl::StatusOr<AccessorReader> Open(const tinygltf::Model& model, int index, const char* what, int type,
                                             std::initializer_list<int> component_types) {
    if (index < 0 || static_cast<size_t>(index) >= model.accessors.size()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": accessor ", index, " out of range"));
    }
    const tinygltf::Accessor& a = model.accessors[index];
    if (a.type != type) return absl::InvalidArgumentError(absl::StrCat(what, ": accessor ", index, " has type ", a.type));
    bool known = false;
    for (int c : component_types) known = known || a.componentType == c;
    if (!known) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": accessor ", index, " has component type ", a.componentType));
    }
    if (a.sparse.isSparse) return absl::InvalidArgumentError(absl::StrCat(what, ": sparse accessors are not supported"));
    if (a.bufferView < 0 || static_cast<size_t>(a.bufferView) >= model.bufferViews.size()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": buffer view ", a.bufferView, " out of range"));
    }
    const tinygltf::BufferView& view = model.bufferViews[a.bufferView];
    if (view.buffer < 0 || static_cast<size_t>(view.buffer) >= model.buffers.size()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": buffer ", view.buffer, " out of range"));
    }
    const std::vector<unsigned char>& buffer = model.buffers[view.buffer].data;
    if (view.byteOffset > buffer.size() || view.byteLength > buffer.size() - view.byteOffset) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": buffer view ", a.bufferView, " out of its buffer"));
    }
    const int components = tinygltf::GetNumComponentsInType(a.type);
    const int component_size = tinygltf::GetComponentSizeInBytes(a.componentType);
    const size_t element_size = static_cast<size_t>(components) * component_size;
    const size_t stride = view.byteStride == 0 ? element_size : view.byteStride;
    if (stride < element_size || stride > 252) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": byte stride ", view.byteStride));
    }
    // count <= byteLength first, so that the products below cannot overflow.
    if (a.count > 0 && (a.count > view.byteLength || a.byteOffset > view.byteLength ||
                        (a.count - 1) * stride + element_size > view.byteLength - a.byteOffset)) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": accessor ", index, " (", a.count,
                                                     " elements) reaches past its buffer view"));
    }
    AccessorReader r;
    r.data_ = buffer.data() + view.byteOffset + a.byteOffset;
    r.count_ = a.count;
    r.stride_ = stride;
    r.component_type_ = a.componentType;
    r.component_size_ = component_size;
    return r;
  }

  size_t count() const { return count_; }

  // Component `c` of element `i` (both in range: Open checked the extent).
  double Get(size_t i, int c) const {
    const unsigned char* p = data_ + i * stride_ + static_cast<size_t>(c) * component_size_;
    switch (component_type_) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return *p;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        return Load<uint16_t>(p);
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        return Load<uint32_t>(p);
      default:
        return Load<float>(p);
    }
  }

 private:
  template <typename T>
  static T Load(const unsigned char* p) {
    T v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }

  const unsigned char* data_ = nullptr;
  size_t count_ = 0;
  size_t stride_ = 0;
  int component_type_ = 0;
  int component_size_ = 0;
};

const Value* Member(const Value& object, const char* key) {
  if (!object.IsObject() || !object.Has(key)) return nullptr;
  return &object.Get(key);
}

absl::Status ReadString(const Value& object, const char* key, const std::string& where, std::string* out) {
  const Value* v = Member(object, key);
  if (v == nullptr || !v->IsString()) return absl::InvalidArgumentError(absl::StrCat(where, " has no string ", key));
  *out = v->Get<std::string>();
  return absl::OkStatus();
}

absl::Status ReadInt(const Value& object, const char* key, const std::string& where, int* out) {
  const Value* v = Member(object, key);
  if (v == nullptr || !v->IsInt()) return absl::InvalidArgumentError(absl::StrCat(where, " has no integer ", key));
  *out = v->Get<int>();
  return absl::OkStatus();
}

absl::Status ReadClassId(const Value& object, const char* key, const std::string& where, uint32_t* out) {
  int id = 0;
  SITENAV_RETURN_IF_ERROR(ReadInt(object, key, where, &id));
  if (id < 0 || id > std::numeric_limits<uint16_t>::max()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": class id ", id, " out of range"));
  }
  *out = static_cast<uint32_t>(id);
  return absl::OkStatus();
}

// Classes and instances from the asset's extras (absent: none).
absl::Status ReadExtras(const Value& extras, WorldMesh* mesh) {
  if (const Value* classes = Member(extras, kClassesKey)) {
    if (!classes->IsArray()) return absl::InvalidArgumentError("asset extras: sitenav_classes is not an array");
    for (size_t i = 0; i < classes->ArrayLen(); ++i) {
      const Value& c = classes->Get(static_cast<int>(i));
      const std::string where = absl::StrCat("asset extras: class ", i);
      MeshClass out;
      std::string letter;
      SITENAV_RETURN_IF_ERROR(ReadClassId(c, "id", where, &out.id));
      SITENAV_RETURN_IF_ERROR(ReadString(c, "name", where, &out.name));
      SITENAV_RETURN_IF_ERROR(ReadString(c, "code_letter", where, &letter));
      if (letter.size() > 1) return absl::InvalidArgumentError(absl::StrCat(where, ": code_letter '", letter, "'"));
      out.code_letter = letter.empty() ? 0 : letter[0];
      mesh->classes.push_back(std::move(out));
    }
  }
  if (const Value* instances = Member(extras, kInstancesKey)) {
    if (!instances->IsArray()) return absl::InvalidArgumentError("asset extras: sitenav_instances is not an array");
    for (size_t i = 0; i < instances->ArrayLen(); ++i) {
      const Value& m = instances->Get(static_cast<int>(i));
      const std::string where = absl::StrCat("asset extras: instance ", i + 1);
      MeshInstance out;
      SITENAV_RETURN_IF_ERROR(ReadClassId(m, "class_id", where, &out.class_id));
      SITENAV_RETURN_IF_ERROR(ReadString(m, "code", where, &out.code));
      SITENAV_RETURN_IF_ERROR(ReadString(m, "global_id", where, &out.global_id));
      SITENAV_RETURN_IF_ERROR(ReadString(m, "name", where, &out.name));
      SITENAV_RETURN_IF_ERROR(ReadInt(m, "storey", where, &out.storey));
      mesh->instances.push_back(std::move(out));
    }
  }
  return absl::OkStatus();
}

// Appends the triangles of one primitive to `mesh`.
absl::Status ReadPrimitive(const tinygltf::Model& model, const tinygltf::Primitive& primitive, GlbUpAxis up_axis,
                           WorldMesh* mesh) {
  // tinygltf reads an absent mode as -1; glTF's default is TRIANGLES.
  if (primitive.mode != TINYGLTF_MODE_TRIANGLES && primitive.mode != -1) {
    return absl::InvalidArgumentError(absl::StrCat("primitive mode ", primitive.mode, " is not TRIANGLES"));
  }
  auto position = primitive.attributes.find("POSITION");
  if (position == primitive.attributes.end()) return absl::InvalidArgumentError("primitive has no POSITION");
  if (primitive.indices < 0) return absl::InvalidArgumentError("primitive has no indices");
  SITENAV_ASSIGN_OR_RETURN(AccessorReader positions,
                           AccessorReader::Open(model, position->second, "POSITION", TINYGLTF_TYPE_VEC3,
                                                {TINYGLTF_COMPONENT_TYPE_FLOAT}));
  SITENAV_ASSIGN_OR_RETURN(
      AccessorReader indices,
      AccessorReader::Open(model, primitive.indices, "indices", TINYGLTF_TYPE_SCALAR,
                           {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                            TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT}));
  // Optional per-vertex ids: a reader and its name, or none.
  auto optional_attribute = [&](const char* name, std::initializer_list<int> types) -> absl::StatusOr<AccessorReader> {
    auto it = primitive.attributes.find(name);
    if (it == primitive.attributes.end()) return AccessorReader();
    SITENAV_ASSIGN_OR_RETURN(AccessorReader r, AccessorReader::Open(model, it->second, name, TINYGLTF_TYPE_SCALAR, types));
    if (r.count() != positions.count()) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, " has ", r.count(), " values for ", positions.count(), " vertices"));
    }
    return r;
  };
  SITENAV_ASSIGN_OR_RETURN(AccessorReader classes,
                           optional_attribute(kClassAttribute, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT}));
  SITENAV_ASSIGN_OR_RETURN(AccessorReader instances,
                           optional_attribute(kInstanceAttribute, {TINYGLTF_COMPONENT_TYPE_FLOAT}));
  if (indices.count() % 3 != 0) {
    return absl::InvalidArgumentError(absl::StrCat(indices.count(), " indices are not whole triangles"));
  }
  if (positions.count() > static_cast<size_t>(std::numeric_limits<int>::max()) - mesh->vertices.size()) {
    return absl::InvalidArgumentError("too many vertices");
  }

  const int base = static_cast<int>(mesh->vertices.size());
  for (size_t v = 0; v < positions.count(); ++v) {
    const Eigen::Vector3f p(positions.Get(v, 0), positions.Get(v, 1), positions.Get(v, 2));
    if (!p.allFinite()) return absl::InvalidArgumentError(absl::StrCat("POSITION ", v, " is not finite"));
    mesh->vertices.push_back(up_axis == GlbUpAxis::kY ? FromGltf(p) : p);
  }
  for (size_t t = 0; t < indices.count() / 3; ++t) {
    Eigen::Vector3i triangle;
    for (int k = 0; k < 3; ++k) {
      const double index = indices.Get(3 * t + k, 0);
      if (index >= static_cast<double>(positions.count())) {
        return absl::InvalidArgumentError(
            absl::StrCat("index ", index, " of triangle ", t, " out of range (", positions.count(), " vertices)"));
      }
      triangle[k] = static_cast<int>(index);
    }
    uint16_t class_id = 0;
    uint32_t instance_id = 0;
    for (int k = 0; k < 3; ++k) {
      const uint16_t c = classes.count() == 0 ? 0 : static_cast<uint16_t>(classes.Get(triangle[k], 0));
      const double m = instances.count() == 0 ? 0 : instances.Get(triangle[k], 0);
      if (!(m >= 0 && m <= kMaxInstanceId) || m != std::floor(m)) {
        return absl::InvalidArgumentError(absl::StrCat("triangle ", t, ": _INSTANCE_ID ", m, " is not an instance id"));
      }
      if (k > 0 && (c != class_id || static_cast<uint32_t>(m) != instance_id)) {
        return absl::InvalidArgumentError(
            absl::StrCat("triangle ", t, ": _CLASS_ID or _INSTANCE_ID differ between its vertices"));
      }
      class_id = c;
      instance_id = static_cast<uint32_t>(m);
    }
    mesh->triangles.push_back(triangle + Eigen::Vector3i::Constant(base));
    mesh->triangle_class.push_back(class_id);
    mesh->triangle_instance.push_back(instance_id);
  }
  return absl::OkStatus();
}

// Refuses every file access: a GLB is read from memory only, and a hostile one must not make us open
// paths named in its buffer or image URIs.
bool NoFileExists(const std::string&, void*) { return false; }
std::string NoExpand(const std::string& path, void*) { return path; }
bool NoRead(std::vector<unsigned char>*, std::string* err, const std::string& path, void*) {
  if (err != nullptr) *err += "external file '" + path + "' not allowed; ";
  return false;
}
bool NoWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err != nullptr) *err += "file writes not allowed; ";
  return false;
}
// Images are not decoded: the world mesh has none, and decoding hostile ones is needless risk.
bool SkipImage(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;
}

}  // namespace

uint16_t WorldMesh::ClassId(std::string_view name) const {
  for (const MeshClass& c : classes) {
    if (c.name == name) return static_cast<uint16_t>(c.id);
  }
  return 0;
}

std::pair<Eigen::Vector3f, Eigen::Vector3f> WorldMesh::Bounds() const {
  if (vertices.empty()) return {Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero()};
  Eigen::Vector3f lo = vertices[0], hi = vertices[0];
  for (const Eigen::Vector3f& v : vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return {lo, hi};
}

absl::StatusOr<std::string> EncodeGlb(const WorldMesh& mesh) {
  SITENAV_RETURN_IF_ERROR(CheckMesh(mesh));

  // The ids are vertex attributes: a vertex shared by triangles of different (class, instance) is
  // duplicated. The first (class, instance) a vertex meets keeps the vertex's index, so a mesh without
  // such sharing keeps its indices.
  const size_t n = mesh.vertices.size();
  std::vector<Eigen::Vector3f> positions(n);
  std::vector<uint16_t> vertex_class(n, 0);
  std::vector<float> vertex_instance(n, 0.0f);
  std::vector<bool> assigned(n, false);
  std::map<std::tuple<int, uint16_t, uint32_t>, uint32_t> copies;
  std::vector<uint32_t> indices;
  indices.reserve(mesh.triangles.size() * 3);
  for (size_t v = 0; v < n; ++v) positions[v] = ToGltf(mesh.vertices[v]);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint16_t c = mesh.triangle_class[t];
    const uint32_t m = mesh.triangle_instance[t];
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[t][k];
      if (!assigned[v]) {
        assigned[v] = true;
        vertex_class[v] = c;
        vertex_instance[v] = static_cast<float>(m);
      }
      if (vertex_class[v] == c && vertex_instance[v] == static_cast<float>(m)) {
        indices.push_back(static_cast<uint32_t>(v));
        continue;
      }
      auto [it, added] = copies.emplace(std::make_tuple(v, c, m), static_cast<uint32_t>(positions.size()));
      if (added) {
        positions.push_back(positions[v]);
        vertex_class.push_back(c);
        vertex_instance.push_back(static_cast<float>(m));
      }
      indices.push_back(it->second);
    }
  }

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "SiteNav";
  Value::Object extras;
  extras[kClassesKey] = ClassesValue(mesh.classes);
  extras[kInstancesKey] = InstancesValue(mesh.instances);
  model.asset.extras = Value(std::move(extras));
  model.buffers.emplace_back();

  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  primitive.attributes["POSITION"] =
      AddAccessor(&model, positions.data(), positions.size(), sizeof(float) * 3, TINYGLTF_COMPONENT_TYPE_FLOAT,
                  TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER);
  // glTF requires the bounds of POSITION.
  tinygltf::Accessor& position = model.accessors.back();
  if (!positions.empty()) {
    Eigen::Vector3f lo = positions[0], hi = positions[0];
    for (const Eigen::Vector3f& p : positions) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    position.minValues = {lo.x(), lo.y(), lo.z()};
    position.maxValues = {hi.x(), hi.y(), hi.z()};
  }
  primitive.attributes[kClassAttribute] =
      AddAccessor(&model, vertex_class.data(), vertex_class.size(), sizeof(uint16_t),
                  TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR, TINYGLTF_TARGET_ARRAY_BUFFER);
  primitive.attributes[kInstanceAttribute] =
      AddAccessor(&model, vertex_instance.data(), vertex_instance.size(), sizeof(float),
                  TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, TINYGLTF_TARGET_ARRAY_BUFFER);
  primitive.indices = AddAccessor(&model, indices.data(), indices.size(), sizeof(uint32_t),
                                  TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR,
                                  TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  model.buffers[0].data.resize((model.buffers[0].data.size() + 3) / 4 * 4, 0);

  tinygltf::Mesh gltf_mesh;
  gltf_mesh.name = "building";
  gltf_mesh.primitives.push_back(std::move(primitive));
  model.meshes.push_back(std::move(gltf_mesh));
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/false, /*writeBinary=*/true)) {
    return absl::InternalError("tinygltf could not write the GLB");
  }
  return out.str();
}

absl::StatusOr<WorldMesh> DecodeGlb(std::string_view glb, GlbUpAxis up_axis) {
  if (glb.size() < 20 || glb.substr(0, 4) != "glTF") return absl::InvalidArgumentError("not a GLB (no glTF header)");
  if (glb.size() > std::numeric_limits<unsigned int>::max()) return absl::InvalidArgumentError("GLB larger than 4 GB");

  tinygltf::TinyGLTF loader;
  loader.SetFsCallbacks({&NoFileExists, &NoExpand, &NoRead, &NoWrite, nullptr});
  loader.SetImageLoader(&SkipImage, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  bool loaded = false;
  try {
    loaded = loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(glb.data()),
                                         static_cast<unsigned int>(glb.size()));
  } catch (const std::exception& e) {
    // tinygltf's JSON layer may throw on malformed input; that is bad bytes, not a failure of ours.
    err = e.what();
  }
  if (!loaded) return absl::InvalidArgumentError(absl::StrCat("not a valid GLB: ", err));

  if (model.meshes.empty()) return absl::InvalidArgumentError("GLB has no mesh");
  WorldMesh mesh;
  SITENAV_RETURN_IF_ERROR(ReadExtras(model.asset.extras, &mesh));
  if (model.meshes[0].primitives.empty()) return absl::InvalidArgumentError("GLB mesh has no primitive");
  for (const tinygltf::Primitive& primitive : model.meshes[0].primitives) {
    SITENAV_RETURN_IF_ERROR(ReadPrimitive(model, primitive, up_axis, &mesh));
  }
  // What EncodeGlb accepts, DecodeGlb returns: ids that name a class and an instance.
  SITENAV_RETURN_IF_ERROR(CheckMesh(mesh));
  return mesh;
}

}  // namespace sitenav
