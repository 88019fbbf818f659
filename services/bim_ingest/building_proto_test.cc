// The proto and JSON forms of ingested buildings (IngestIfc end to end) on the sample building and the
// real exports: the counts agree with the model, codes are unique and every reference resolves, and the
// JSON reads back into the same message.
#include "services/bim_ingest/building_proto.h"

#include <filesystem>
#include <map>
#include <set>

#include "common/file.h"
#include "common/sha256.h"
#include "google/protobuf/util/json_util.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "services/bim_ingest/ingest.h"

namespace sitenav::bim {
namespace {

IngestedBuilding MustIngest(const std::string& path, const v1::IngestOptions& options = {}) {
  auto bytes = ReadFile(path);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  auto b = IngestIfc(*bytes, std::filesystem::path(path).filename().string(), options);
  EXPECT_TRUE(b.ok()) << path << ": " << b.status();
  return b.ok() ? *std::move(b) : IngestedBuilding{};
}

v1::IngestOptions NoImages() {
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  options.set_skip_world_mesh(true);
  return options;
}

// What every building's protos must hold, whatever the file.
void ExpectConsistent(const IngestedBuilding& b) {
  const v1::Building& building = b.building;
  std::set<std::string> codes;
  for (const v1::Space& s : building.spaces()) EXPECT_TRUE(codes.insert(s.place().code()).second) << s.place().code();
  std::set<std::string> door_codes;
  for (const v1::Door& d : building.doors()) {
    EXPECT_EQ(d.place().code()[0], 'D');
    EXPECT_TRUE(door_codes.insert(d.place().code()).second) << d.place().code();
    for (const std::string& space : d.space_codes()) EXPECT_TRUE(codes.count(space)) << d.place().code() << " " << space;
    EXPECT_LE(d.space_codes_size(), 3);
    if (d.is_exterior()) {
      EXPECT_EQ(d.space_codes_size(), 1) << d.place().code();
    }
  }
  for (const v1::Space& s : building.spaces()) {
    for (const std::string& door : s.door_codes()) EXPECT_TRUE(door_codes.count(door)) << s.place().code() << " " << door;
  }
  for (const v1::Window& w : building.windows()) {
    if (!w.space_code().empty()) {
      EXPECT_TRUE(codes.count(w.space_code())) << w.place().code();
    }
  }
  EXPECT_EQ(building.stats().door_count(), static_cast<uint32_t>(building.doors_size()));
  EXPECT_EQ(building.stats().room_count() + building.stats().hallway_count() + building.stats().staircase_count(),
            static_cast<uint32_t>(building.spaces_size()));

  std::set<std::string> node_codes;
  for (const v1::SceneNode& n : b.scene_graph.nodes()) EXPECT_TRUE(node_codes.insert(n.place().code()).second);
  uint32_t door_edges = 0;
  for (const v1::SceneEdge& e : b.scene_graph.edges()) {
    EXPECT_TRUE(node_codes.count(e.from_code())) << e.from_code();
    EXPECT_TRUE(node_codes.count(e.to_code())) << e.to_code();
    if (e.kind() != v1::SCENE_EDGE_KIND_ACCESSIBILITY) continue;
    if (e.access() == v1::ACCESS_TYPE_STAIR) {
      EXPECT_TRUE(e.door_code().empty());
      EXPECT_EQ(std::abs(e.floor_delta()), 1) << e.from_code() << "-" << e.to_code();
    } else {
      ++door_edges;
      EXPECT_TRUE(door_codes.count(e.door_code())) << e.from_code() << "-" << e.to_code() << " via '" << e.door_code() << "'";
      EXPECT_EQ(e.floor_delta(), 0);
    }
    EXPECT_GT(e.passage_width_m(), 0.0) << e.from_code() << "-" << e.to_code();
    // Centre -> door -> centre is no shorter than the straight line between the centres.
    const auto& a = e.from_code();
    const auto& c = e.to_code();
    const v1::SceneNode* from = nullptr;
    const v1::SceneNode* to = nullptr;
    for (const v1::SceneNode& n : b.scene_graph.nodes()) {
      if (n.place().code() == a) from = &n;
      if (n.place().code() == c) to = &n;
    }
    ASSERT_TRUE(from && to);
    const double straight = std::hypot(std::hypot(from->position().x_m() - to->position().x_m(),
                                                  from->position().y_m() - to->position().y_m()),
                                       from->position().z_m() - to->position().z_m());
    EXPECT_GE(e.length_m(), straight - 1e-9);
  }
  EXPECT_EQ(door_edges, building.stats().connection_count());

  // building.json and scene_graph.json read back into the same messages.
  v1::Building from_json;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(ProtoJson(building), &from_json).ok());
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::ApproximatelyEquals(from_json, building));
  v1::SceneGraph graph_from_json;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(ProtoJson(b.scene_graph), &graph_from_json).ok());
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::ApproximatelyEquals(graph_from_json, b.scene_graph));
}

TEST(BuildingProtoTest, SampleBuildingHasItsStatedStatistics) {
  auto bytes = ReadFile(SITENAV_SAMPLE_BUILDING);
  ASSERT_TRUE(bytes.ok());
  IngestedBuilding b = MustIngest(SITENAV_SAMPLE_BUILDING);
  ExpectConsistent(b);
  const v1::Building& building = b.building;
  EXPECT_EQ(building.building_id(), Sha256Hex(*bytes));
  EXPECT_EQ(building.schema(), v1::IFC_SCHEMA_IFC4);
  EXPECT_EQ(building.file_length_unit_m(), 1.0);
  // The generator writes nothing a reader has to work around.
  for (const v1::IngestWarning& w : building.warnings()) ADD_FAILURE() << w.message();
  const v1::BuildingStats& s = building.stats();
  EXPECT_EQ(s.storey_count(), 3u);
  EXPECT_EQ(s.hallway_count(), 7u);
  EXPECT_EQ(s.staircase_count(), 6u);
  EXPECT_EQ(s.room_count(), 16u);
  EXPECT_EQ(s.door_count(), 59u);  // 55 doors and 4 open passages
  EXPECT_EQ(s.window_count(), 39u);
  EXPECT_EQ(s.column_count(), 60u);
  EXPECT_EQ(s.stair_count(), 4u);
  EXPECT_EQ(s.exit_count(), 5u);
  EXPECT_NEAR(s.space_area_m2(), 3 * 930.0, 3 * 930.0 * 0.05);
  int passages = 0;
  for (const v1::Door& d : building.doors()) {
    if (!d.is_open_passage()) continue;
    ++passages;
    EXPECT_EQ(d.space_codes_size(), 2) << d.place().code();
    EXPECT_GE(d.width_m(), 0.6) << d.place().code();
    // The passage point lies on the storey's floor, inside the building's bounds.
    EXPECT_NEAR(d.position().z_m(), building.storeys(d.place().storey_index()).elevation_m(), 0.3);
  }
  EXPECT_EQ(passages, 4);
  ASSERT_EQ(building.stairs_size(), 4);
  for (const v1::Stair& stair : building.stairs()) {
    EXPECT_EQ(stair.space_codes_size(), 2) << stair.name();
    EXPECT_EQ(stair.flights_size(), 2) << stair.name();
    EXPECT_EQ(stair.top_storey_index(), stair.bottom_storey_index() + 1);
  }
  // Products: one plan per storey, a mesh with its hash.
  ASSERT_EQ(b.floor_plans.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(b.floor_plans[i].storey_index(), i);
    EXPECT_EQ(b.floor_plans[i].image().encoding(), v1::IMAGE_ENCODING_PNG);
    EXPECT_DOUBLE_EQ(b.floor_plans[i].geometry().resolution_m(), kDefaultFloorPlanResolutionM);
    EXPECT_EQ(b.floor_plans[i].image().data().substr(1, 3), "PNG");
  }
  EXPECT_FALSE(b.world_glb.empty());
  EXPECT_EQ(b.world_mesh.sha256_hex(), Sha256Hex(b.world_glb));
  EXPECT_EQ(b.world_mesh.size_bytes(), b.world_glb.size());
  EXPECT_GT(b.world_mesh.triangle_count(), 1000u);
}

TEST(BuildingProtoTest, IngestionIsDeterministic) {
  IngestedBuilding first = MustIngest(SITENAV_SAMPLE_BUILDING, NoImages());
  IngestedBuilding second = MustIngest(SITENAV_SAMPLE_BUILDING, NoImages());
  second.building.set_ingest_time_unix_s(first.building.ingest_time_unix_s());
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(first.building, second.building));
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(first.scene_graph, second.scene_graph));
}

TEST(BuildingProtoTest, RealExportsAreConsistent) {
  struct Expected {
    const char* file;
    v1::IfcSchema schema;
    const char* app_word;  // a word of the authoring application, "" when the file names none
  };
  for (const Expected& e : {Expected{"AC20-FZK-Haus.ifc", v1::IFC_SCHEMA_IFC4, "ARCHICAD"},
                            Expected{"Duplex_A_20110907.ifc", v1::IFC_SCHEMA_IFC2X3, "Revit"},
                            Expected{"House.ifc", v1::IFC_SCHEMA_IFC2X3, ""}}) {
    SCOPED_TRACE(e.file);
    IngestedBuilding b = MustIngest(std::string(SITENAV_IFC_DATA_DIR) + "/" + e.file, NoImages());
    ExpectConsistent(b);
    EXPECT_EQ(b.building.schema(), e.schema);
    EXPECT_NE(b.building.authoring_app().find(e.app_word), std::string::npos) << b.building.authoring_app();
    EXPECT_GT(b.building.spaces_size(), 0);
    EXPECT_FALSE(b.building.display_name().empty());
    // Warnings carry the line they refer to where the text names one.
    for (const v1::IngestWarning& w : b.building.warnings()) {
      if (w.message().rfind("line ", 0) == 0) {
        EXPECT_GT(w.line(), 0u) << w.message();
      }
    }
  }
}

TEST(BuildingProtoTest, BadInputIsInvalidArgument) {
  for (const std::string& bytes : {std::string(), std::string("garbage"), std::string("ISO-10303-21;\nHEADER;\n"),
                                   std::string(1 << 16, '\0')}) {
    auto b = IngestIfc(bytes, "bad.ifc", {});
    ASSERT_FALSE(b.ok());
    EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << b.status();
  }
  v1::IngestOptions options;
  options.set_floor_plan_resolution_m(0);
  auto bad_resolution = IngestIfc("x", "x.ifc", options);
  EXPECT_NE(bad_resolution.status().message().find("floor_plan_resolution_m"), std::string::npos);
}

}  // namespace
}  // namespace sitenav::bim
