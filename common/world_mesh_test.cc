#include "common/world_mesh.h"

#include <cstring>
#include <functional>
#include <random>
#include <sstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tiny_gltf.h"

namespace sitenav {
namespace {

using ::testing::HasSubstr;

// A box from `lo` to `hi` (12 triangles, outward) of one class and instance, with its own vertices.
void AddBox(WorldMesh* mesh, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint16_t class_id,
            uint32_t instance) {
  const int base = static_cast<int>(mesh->vertices.size());
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
  }
  static const int kFaces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : kFaces) {
    mesh->triangles.emplace_back(base + f[0], base + f[1], base + f[2]);
    mesh->triangles.emplace_back(base + f[0], base + f[2], base + f[3]);
    for (int k = 0; k < 2; ++k) {
      mesh->triangle_class.push_back(class_id);
      mesh->triangle_instance.push_back(instance);
    }
  }
}

WorldMesh SampleMesh() {
  WorldMesh mesh;
  mesh.classes = {{1, "floor", 0}, {4, "column", 'C'}};
  mesh.instances = {{4, "C111", "2O2Fr$t4X7Zf8NOew3FLOH", "Column 1", 0},
                    {1, "", "0Zx$QrZ1r8jfM4F7kNHlCm", "Fu\xC3\x9F" "boden", -1}};
  AddBox(&mesh, {1, 2, 3}, {4, 6, 8}, 4, 1);
  // A floor quad, and a triangle of no class nor instance.
  const int base = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), {{-1.5f, -2.25f, 0.1f}, {10, -2.25f, 0.1f}, {10, 7, 0.1f}, {-1.5f, 7, 0.1f},
                                             {0, 0, 5}, {1, 0, 5}, {0, 1, 5.5f}});
  mesh.triangles.insert(mesh.triangles.end(), {{base, base + 1, base + 2}, {base, base + 2, base + 3},
                                               {base + 4, base + 5, base + 6}});
  mesh.triangle_class.insert(mesh.triangle_class.end(), {1, 1, 0});
  mesh.triangle_instance.insert(mesh.triangle_instance.end(), {2, 2, 0});
  return mesh;
}

void ExpectSameMeshData(const WorldMesh& a, const WorldMesh& b) {
  ASSERT_EQ(a.triangle_count(), b.triangle_count());
  for (size_t t = 0; t < a.triangle_count(); ++t) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(a.vertices[a.triangles[t][k]].isApprox(b.vertices[b.triangles[t][k]], 1e-6f)) << t;
    }
  }
  EXPECT_EQ(a.triangle_class, b.triangle_class);
  EXPECT_EQ(a.triangle_instance, b.triangle_instance);
  ASSERT_EQ(a.classes.size(), b.classes.size());
  for (size_t i = 0; i < a.classes.size(); ++i) {
    EXPECT_EQ(a.classes[i].id, b.classes[i].id);
    EXPECT_EQ(a.classes[i].name, b.classes[i].name);
    EXPECT_EQ(a.classes[i].code_letter, b.classes[i].code_letter);
  }
  ASSERT_EQ(a.instances.size(), b.instances.size());
  for (size_t i = 0; i < a.instances.size(); ++i) {
    EXPECT_EQ(a.instances[i].class_id, b.instances[i].class_id);
    EXPECT_EQ(a.instances[i].code, b.instances[i].code);
    EXPECT_EQ(a.instances[i].global_id, b.instances[i].global_id);
    EXPECT_EQ(a.instances[i].name, b.instances[i].name);
    EXPECT_EQ(a.instances[i].storey, b.instances[i].storey);
  }
}

tinygltf::Model LoadWithTinygltf(const std::string& glb) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(glb.data()),
                                          static_cast<unsigned int>(glb.size())))
      << err;
  return model;
}

// `glb` loaded by tinygltf, changed by `edit`, written back.
std::string Tamper(const std::string& glb, const std::function<void(tinygltf::Model&)>& edit) {
  tinygltf::Model model = LoadWithTinygltf(glb);
  edit(model);
  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  EXPECT_TRUE(writer.WriteGltfSceneToStream(&model, out, false, true));
  return out.str();
}

std::string SampleGlb() {
  auto glb = EncodeGlb(SampleMesh());
  EXPECT_TRUE(glb.ok()) << glb.status();
  return glb.ok() ? *glb : std::string();
}

TEST(WorldMeshTest, RoundTripKeepsTrianglesIdsClassesAndInstances) {
  const WorldMesh mesh = SampleMesh();
  const std::string glb = SampleGlb();
  auto back = DecodeGlb(glb);
  ASSERT_TRUE(back.ok()) << back.status();
  // No vertex is shared between ids: indices and vertices come back as they were.
  ASSERT_EQ(back->vertices.size(), mesh.vertices.size());
  for (size_t v = 0; v < mesh.vertices.size(); ++v) EXPECT_TRUE(back->vertices[v].isApprox(mesh.vertices[v], 1e-6f));
  EXPECT_EQ(back->triangles, mesh.triangles);
  ExpectSameMeshData(mesh, *back);
}

TEST(WorldMeshTest, VerticesSharedBetweenInstancesAreSplit) {
  WorldMesh mesh = SampleMesh();
  // The last floor triangle reuses a column vertex.
  mesh.triangles.back()[0] = 0;
  auto glb = EncodeGlb(mesh);
  ASSERT_TRUE(glb.ok()) << glb.status();
  auto back = DecodeGlb(*glb);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->vertices.size(), mesh.vertices.size() + 1);
  ExpectSameMeshData(mesh, *back);
}

TEST(WorldMeshTest, BoundsOfVertices) {
  const auto [lo, hi] = SampleMesh().Bounds();
  EXPECT_TRUE(lo.isApprox(Eigen::Vector3f(-1.5f, -2.25f, 0.1f)));
  EXPECT_TRUE(hi.isApprox(Eigen::Vector3f(10, 7, 8)));
  const auto [elo, ehi] = WorldMesh().Bounds();
  EXPECT_EQ(elo, Eigen::Vector3f::Zero());
  EXPECT_EQ(ehi, Eigen::Vector3f::Zero());
}

TEST(WorldMeshTest, GlbIsYUpWithIdsAsVertexAttributes) {
  const tinygltf::Model model = LoadWithTinygltf(SampleGlb());
  ASSERT_EQ(model.meshes.size(), 1u);
  ASSERT_EQ(model.meshes[0].primitives.size(), 1u);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  EXPECT_EQ(primitive.mode, TINYGLTF_MODE_TRIANGLES);
  const tinygltf::Accessor& position = model.accessors[primitive.attributes.at("POSITION")];
  // World z in 0.1 .. 8 is glTF y; world y in -2.25 .. 7 is glTF -z.
  ASSERT_EQ(position.minValues.size(), 3u);
  EXPECT_NEAR(position.minValues[0], -1.5, 1e-6);
  EXPECT_NEAR(position.minValues[1], 0.1, 1e-6);
  EXPECT_NEAR(position.minValues[2], -7, 1e-6);
  EXPECT_NEAR(position.maxValues[1], 8, 1e-6);
  EXPECT_NEAR(position.maxValues[2], 2.25, 1e-6);
  // Vertex 0 is world (1, 2, 3): glTF (1, 3, -2).
  const tinygltf::BufferView& view = model.bufferViews[position.bufferView];
  float first[3];
  std::memcpy(first, model.buffers[view.buffer].data.data() + view.byteOffset + position.byteOffset, sizeof first);
  EXPECT_FLOAT_EQ(first[0], 1);
  EXPECT_FLOAT_EQ(first[1], 3);
  EXPECT_FLOAT_EQ(first[2], -2);
  const tinygltf::Accessor& classes = model.accessors[primitive.attributes.at("_CLASS_ID")];
  EXPECT_EQ(classes.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  EXPECT_EQ(model.accessors[primitive.attributes.at("_INSTANCE_ID")].componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  ASSERT_TRUE(model.asset.extras.Has("sitenav_classes"));
  EXPECT_EQ(model.asset.extras.Get("sitenav_classes").ArrayLen(), 2u);
}

// A Z-up GLB (positions already in the world frame) keeps its coordinates; read as Y-up it would not.
TEST(WorldMeshTest, ZUpGlbKeepsItsCoordinates) {
  const std::string z_up = Tamper(SampleGlb(), [](tinygltf::Model& model) {
    const tinygltf::Accessor& position = model.accessors[model.meshes[0].primitives[0].attributes.at("POSITION")];
    const tinygltf::BufferView& view = model.bufferViews[position.bufferView];
    unsigned char* data = model.buffers[view.buffer].data.data() + view.byteOffset + position.byteOffset;
    for (size_t v = 0; v < position.count; ++v) {
      float p[3];
      std::memcpy(p, data + 12 * v, sizeof p);
      const float world[3] = {p[0], -p[2], p[1]};  // glTF (x, y, z) is world (x, -z, y)
      std::memcpy(data + 12 * v, world, sizeof world);
    }
  });
  auto mesh = DecodeGlb(z_up, GlbUpAxis::kZ);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ExpectSameMeshData(SampleMesh(), *mesh);
  auto as_y_up = DecodeGlb(z_up);
  ASSERT_TRUE(as_y_up.ok()) << as_y_up.status();
  EXPECT_FALSE(as_y_up->vertices[0].isApprox(SampleMesh().vertices[0], 1e-3f));
}

TEST(WorldMeshTest, EncodeRejectsInconsistentMeshes) {
  const std::pair<const char*, std::function<void(WorldMesh&)>> cases[] = {
      {"vertex index", [](WorldMesh& m) { m.triangles[3][1] = 999; }},
      {"vertex index", [](WorldMesh& m) { m.triangles[0][0] = -1; }},
      {"triangle classes", [](WorldMesh& m) { m.triangle_class.pop_back(); }},
      {"triangle instances", [](WorldMesh& m) { m.triangle_instance.push_back(0); }},
      {"not in classes", [](WorldMesh& m) { m.triangle_class[0] = 7; }},
      {"instance 3 of 2", [](WorldMesh& m) { m.triangle_instance[0] = 3; }},
      {"not finite", [](WorldMesh& m) { m.vertices[2].y() = std::nanf(""); }},
      {"twice", [](WorldMesh& m) { m.classes.push_back(m.classes[0]); }},
  };
  for (const auto& [message, edit] : cases) {
    WorldMesh mesh = SampleMesh();
    edit(mesh);
    auto glb = EncodeGlb(mesh);
    ASSERT_FALSE(glb.ok()) << message;
    EXPECT_EQ(glb.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(glb.status().message()), HasSubstr(message));
  }
}

TEST(WorldMeshTest, DecodeRejectsBadGlbsNamingTheProblem) {
  const std::string glb = SampleGlb();
  auto indices_view = [](tinygltf::Model& m) -> std::pair<unsigned char*, size_t> {
    const tinygltf::Accessor& a = m.accessors[m.meshes[0].primitives[0].indices];
    const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
    return {m.buffers[v.buffer].data.data() + v.byteOffset + a.byteOffset, a.count};
  };
  const std::pair<const char*, std::string> cases[] = {
      {"not a GLB", "hello, world: definitely not binary glTF"},
      {"not a valid GLB", glb.substr(0, glb.size() / 2)},
      {"no mesh", Tamper(glb, [](tinygltf::Model& m) {
         m.meshes.clear();
         m.nodes.clear();
         m.scenes.clear();
         m.defaultScene = -1;
       })},
      {"not TRIANGLES", Tamper(glb, [](tinygltf::Model& m) { m.meshes[0].primitives[0].mode = TINYGLTF_MODE_LINE; })},
      // tinygltf checks this one itself; the decoder checks it again.
      {"accessor", Tamper(glb, [](tinygltf::Model& m) { m.meshes[0].primitives[0].indices = 99; })},
      {"reaches past its buffer view",
       Tamper(glb, [](tinygltf::Model& m) { m.accessors[m.meshes[0].primitives[0].indices].count += 3; })},
      {"out of range (15 vertices)", Tamper(glb, [&](tinygltf::Model& m) {
         const uint32_t bad = 15;
         std::memcpy(indices_view(m).first + 4 * 7, &bad, 4);
       })},
      {"_CLASS_ID has 14 values for 15 vertices",
       Tamper(glb, [](tinygltf::Model& m) { m.accessors[m.meshes[0].primitives[0].attributes["_CLASS_ID"]].count -= 1; })},
      {"not whole triangles",
       Tamper(glb, [](tinygltf::Model& m) { m.accessors[m.meshes[0].primitives[0].indices].count -= 1; })},
      {"differ between its vertices", Tamper(glb, [&](tinygltf::Model& m) {
         // Triangle 0 of the column gets a floor vertex.
         const uint32_t floor_vertex = 8;
         std::memcpy(indices_view(m).first, &floor_vertex, 4);
       })},
      {"no string name", Tamper(glb, [](tinygltf::Model& m) {
         auto classes = m.asset.extras.Get("sitenav_classes");
         tinygltf::Value::Object first = classes.Get(0).Get<tinygltf::Value::Object>();
         first.erase("name");
         tinygltf::Value::Object extras = m.asset.extras.Get<tinygltf::Value::Object>();
         extras["sitenav_classes"] = tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(first)});
         m.asset.extras = tinygltf::Value(extras);
       })},
  };
  for (const auto& [message, bytes] : cases) {
    auto mesh = DecodeGlb(bytes);
    ASSERT_FALSE(mesh.ok()) << message;
    EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument) << message;
    EXPECT_THAT(std::string(mesh.status().message()), HasSubstr(message));
  }
}

// Truncated and bit-flipped GLBs give an error or a mesh that encodes again, never a crash.
TEST(WorldMeshTest, FuzzedGlbsNeverCrash) {
  const std::string glb = SampleGlb();
  std::mt19937 rng(2024);
  int decoded = 0;
  int rejected = 0;
  auto check = [&](const std::string& bytes) {
    auto mesh = DecodeGlb(bytes);
    if (!mesh.ok()) {
      EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument) << mesh.status();
      ++rejected;
      return;
    }
    ++decoded;
    EXPECT_TRUE(EncodeGlb(*mesh).ok());
  };
  for (size_t length = 0; length < glb.size(); ++length) check(glb.substr(0, length));
  std::uniform_int_distribution<size_t> position(0, glb.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255), flips(1, 6);
  for (int i = 0; i < 20000; ++i) {
    std::string bytes = glb;
    for (int k = flips(rng); k > 0; --k) bytes[position(rng)] = static_cast<char>(byte(rng));
    check(bytes);
  }
  EXPECT_GT(rejected, static_cast<int>(glb.size()));  // every truncation, and more
  EXPECT_GT(decoded, 100);                            // flips in vertex data still decode
}

}  // namespace
}  // namespace sitenav
