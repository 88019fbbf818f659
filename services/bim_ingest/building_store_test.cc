#include "services/bim_ingest/building_store.h"

#include <filesystem>

#include "common/file.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"

namespace sitenav::bim {
namespace {

namespace fs = std::filesystem;
using google::protobuf::util::MessageDifferencer;

fs::path FreshFolder(const std::string& name) {
  fs::path folder = fs::path(::testing::TempDir()) / ("building_store_" + name);
  fs::remove_all(folder);
  return folder;
}

struct Sample {
  std::string bytes;
  IngestedBuilding building;
};

const Sample& SampleBuilding() {
  static const Sample* sample = [] {
    auto* s = new Sample;
    s->bytes = *ReadFile(SITENAV_SAMPLE_BUILDING);
    s->building = *IngestIfc(s->bytes, "sample_building.ifc", {});
    return s;
  }();
  return *sample;
}

// A second, different building: the sample with a comment appended (another hash, same content).
Sample OtherBuilding(const std::string& suffix) {
  Sample s;
  s.bytes = SampleBuilding().bytes + "/* " + suffix + " */\n";
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  options.set_skip_world_mesh(true);
  s.building = *IngestIfc(s.bytes, "other.ifc", options);
  return s;
}

TEST(BuildingStoreTest, KeepsEverythingAcrossReopen) {
  const fs::path root = FreshFolder("reopen");
  const Sample& sample = SampleBuilding();
  const std::string id = sample.building.building.building_id();
  {
    auto store = BuildingStore::Open(root);
    ASSERT_TRUE(store.ok()) << store.status();
    EXPECT_EQ((*store)->size(), 0u);
    ASSERT_TRUE((*store)->Put(sample.building, sample.bytes).ok());
    EXPECT_TRUE((*store)->Contains(id));
    EXPECT_EQ((*store)->Put(sample.building, sample.bytes).code(), absl::StatusCode::kAlreadyExists);
  }
  auto store = BuildingStore::Open(root);
  ASSERT_TRUE(store.ok());
  EXPECT_TRUE((*store)->warnings().empty());
  ASSERT_TRUE((*store)->Contains(id));
  auto full = (*store)->Get(id, v1::RESOURCE_VIEW_FULL);
  ASSERT_TRUE(full.ok());
  EXPECT_TRUE(MessageDifferencer::Equals(*full, sample.building.building));
  auto basic = (*store)->Get(id, v1::RESOURCE_VIEW_BASIC);
  ASSERT_TRUE(basic.ok());
  EXPECT_EQ(basic->spaces_size(), 0);
  EXPECT_EQ(basic->stats().column_count(), 60u);
  auto graph = (*store)->GetSceneGraph(id);
  ASSERT_TRUE(graph.ok());
  EXPECT_TRUE(MessageDifferencer::Equals(*graph, sample.building.scene_graph));
  for (const v1::TopDownImage& plan : sample.building.floor_plans) {
    auto stored = (*store)->GetFloorPlan(id, plan.storey_index());
    ASSERT_TRUE(stored.ok()) << stored.status();
    EXPECT_TRUE(MessageDifferencer::Equals(*stored, plan));
  }
  EXPECT_EQ((*store)->GetFloorPlan(id, 7).status().code(), absl::StatusCode::kNotFound);
  auto mesh = (*store)->GetWorldMesh(id);
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->first, sample.building.world_glb);
  EXPECT_TRUE(MessageDifferencer::Equals(mesh->second, sample.building.world_mesh));
  EXPECT_EQ(*(*store)->GetSource(id), sample.bytes);
  // The documented products are there for people and tools.
  for (const char* file : {"building.json", "scene_graph.json", "floor_0.png", "floor_2.png", "world.glb", "source.ifc"}) {
    EXPECT_TRUE(fs::exists(root / "buildings" / id / file)) << file;
  }
}

TEST(BuildingStoreTest, ListsNewestFirstAndDeletes) {
  const fs::path root = FreshFolder("list");
  auto store = BuildingStore::Open(root);
  ASSERT_TRUE(store.ok());
  Sample a = OtherBuilding("a");
  Sample b = OtherBuilding("b");
  a.building.building.set_ingest_time_unix_s(1000);
  b.building.building.set_ingest_time_unix_s(2000);
  ASSERT_TRUE((*store)->Put(a.building, a.bytes).ok());
  ASSERT_TRUE((*store)->Put(b.building, b.bytes).ok());
  std::vector<v1::Building> list = (*store)->List();
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0].building_id(), b.building.building.building_id());
  EXPECT_EQ(list[1].building_id(), a.building.building.building_id());
  // Skipped products are NOT_FOUND until made; a mesh added later is kept.
  const std::string id = a.building.building.building_id();
  EXPECT_EQ((*store)->GetWorldMesh(id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ((*store)->GetFloorPlan(id, 0).status().code(), absl::StatusCode::kNotFound);
  v1::WorldMeshInfo info;
  info.set_size_bytes(3);
  ASSERT_TRUE((*store)->PutWorldMesh(id, "glb", info).ok());
  EXPECT_EQ((*store)->GetWorldMesh(id)->first, "glb");

  EXPECT_TRUE(*(*store)->Delete(id));
  EXPECT_FALSE(*(*store)->Delete(id));
  EXPECT_FALSE((*store)->Contains(id));
  EXPECT_EQ((*store)->Get(id, v1::RESOURCE_VIEW_FULL).status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(fs::exists(root / "buildings" / id));
  auto reopened = BuildingStore::Open(root);
  ASSERT_TRUE(reopened.ok());
  EXPECT_EQ((*reopened)->size(), 1u);
}

TEST(BuildingStoreTest, InterruptedWritesVanishAndCorruptFoldersAreSkipped) {
  const fs::path root = FreshFolder("crash");
  Sample a = OtherBuilding("crash");
  const std::string id = a.building.building.building_id();
  {
    auto store = BuildingStore::Open(root);
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE((*store)->Put(a.building, a.bytes).ok());
  }
  // A write cut short by a crash, and a building whose record was damaged on disk.
  fs::create_directories(root / "buildings" / (std::string(64, 'b') + ".writing-123"));
  ASSERT_TRUE(WriteFileAtomically(root / "buildings" / (std::string(64, 'b') + ".writing-123") / "source.ifc", "x").ok());
  const fs::path damaged = root / "buildings" / std::string(64, 'c');
  fs::create_directories(damaged);
  ASSERT_TRUE(WriteFileAtomically(damaged / "building.binpb", "\xff\xff\xff not a proto").ok());
  auto store = BuildingStore::Open(root);
  ASSERT_TRUE(store.ok());
  EXPECT_EQ((*store)->size(), 1u);
  EXPECT_TRUE((*store)->Contains(id));
  ASSERT_EQ((*store)->warnings().size(), 1u);
  EXPECT_NE((*store)->warnings()[0].find(std::string(64, 'c')), std::string::npos);
  EXPECT_TRUE(fs::exists(damaged)) << "a damaged building is reported, never deleted";
  EXPECT_FALSE(fs::exists(root / "buildings" / (std::string(64, 'b') + ".writing-123")));
}

TEST(BuildingStoreTest, RefusesAnUnusableFolder) {
  const fs::path root = FreshFolder("file");
  fs::create_directories(root.parent_path());
  ASSERT_TRUE(WriteFileAtomically(root, "a file, not a folder").ok());
  auto store = BuildingStore::Open(root);
  EXPECT_FALSE(store.ok());
  EXPECT_NE(store.status().message().find(root.string()), std::string::npos) << store.status();
}

}  // namespace
}  // namespace sitenav::bim
