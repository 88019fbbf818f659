// Topology of whole real buildings: the shared exports (Revit, ArchiCAD, Renga) and the sample building.
// Door connections are checked against each file's own IfcRelSpaceBoundary records, read here
// independently of the model (straight from the STEP records).
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "gtest/gtest.h"
#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"
#include "services/bim_ingest/step_reader.h"

namespace sitenav::bim {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

struct Loaded {
  StepFile step;
  BuildingModel model;
  SceneGraph graph;
};

Loaded Load(const std::string& path) {
  std::string bytes = ReadAll(path);
  EXPECT_FALSE(bytes.empty()) << path;
  auto step = StepFile::Parse(std::move(bytes));
  if (!step.ok()) {
    ADD_FAILURE() << step.status();
    std::abort();
  }
  auto model = ReadBuildingModel(*step);
  if (!model.ok()) {
    ADD_FAILURE() << model.status();
    std::abort();
  }
  SceneGraph graph = BuildSceneGraph(*model);
  return {std::move(*step), std::move(*model), std::move(graph)};
}

// Door GlobalId -> the GlobalIds of the spaces its IfcRelSpaceBoundary records name (args 4 and 5).
std::map<std::string, std::set<std::string>> BoundaryPairs(const StepFile& step) {
  auto global_id = [&step](const StepValue& ref) -> std::string {
    if (ref.kind != StepValue::Kind::kReference) return "";
    const StepRecord* record = step.Find(ref.reference);
    if (record == nullptr) return "";
    auto args = step.Arguments(*record);
    return args.ok() && !args->empty() ? (*args)[0].text : "";
  };
  std::map<std::string, std::set<std::string>> pairs;
  for (const char* type : {"IFCRELSPACEBOUNDARY", "IFCRELSPACEBOUNDARY1STLEVEL", "IFCRELSPACEBOUNDARY2NDLEVEL"}) {
    for (const StepRecord* record : step.OfType(type)) {
      auto args = step.Arguments(*record);
      if (!args.ok() || args->size() < 6) continue;
      const StepValue& element = (*args)[5];
      if (element.kind != StepValue::Kind::kReference) continue;
      const StepRecord* target = step.Find(element.reference);
      if (target == nullptr || step.TypeName(*target) != "IFCDOOR") continue;
      pairs[global_id(element)].insert(global_id((*args)[4]));
    }
  }
  return pairs;
}

// Door GlobalId -> GlobalIds of the spaces the scene graph joins through it ("" for outside).
std::map<std::string, std::set<std::string>> GraphPairs(const Loaded& b) {
  std::map<std::string, std::set<std::string>> pairs;
  for (const DoorConnection& c : b.graph.connections) {
    if (c.door < 0) continue;
    auto& spaces = pairs[b.model.doors[c.door].id.global_id];
    spaces.insert(b.model.spaces[c.space_a].id.global_id);
    if (c.space_b >= 0) spaces.insert(b.model.spaces[c.space_b].id.global_id);
  }
  return pairs;
}

class SharedFileTopologyTest : public ::testing::TestWithParam<const char*> {};

TEST_P(SharedFileTopologyTest, DoorsWithBoundariesJoinTheSpacesTheBoundariesName) {
  Loaded b = Load(std::string(SITENAV_IFC_DATA_DIR) + "/" + GetParam());
  std::map<std::string, std::set<std::string>> expected = BoundaryPairs(b.step);
  std::map<std::string, std::set<std::string>> actual = GraphPairs(b);
  for (const auto& [door, spaces] : expected) {
    // Doors of three bounded spaces are narrowed to the two their opening joins.
    if (spaces.size() > 2) {
      ASSERT_TRUE(actual.count(door)) << door;
      for (const std::string& s : actual[door]) EXPECT_TRUE(spaces.count(s)) << door << " joins " << s;
      continue;
    }
    EXPECT_EQ(actual[door], spaces) << "door " << door;
  }
  // Exterior doors (one bounded space) are kept as exits.
  int exits = 0;
  for (const DoorConnection& c : b.graph.connections) exits += c.space_b < 0 ? 1 : 0;
  int one_space = 0;
  for (const auto& [door, spaces] : expected) one_space += spaces.size() == 1 ? 1 : 0;
  EXPECT_GE(exits, one_space);
}

TEST_P(SharedFileTopologyTest, SpacesHaveFootprintsConnectionsAndUniqueCodes) {
  Loaded b = Load(std::string(SITENAV_IFC_DATA_DIR) + "/" + GetParam());
  std::vector<int> connections(b.model.spaces.size(), 0);
  for (const DoorConnection& c : b.graph.connections) {
    ++connections[c.space_a];
    if (c.space_b >= 0) ++connections[c.space_b];
  }
  for (const StairConnection& c : b.graph.stair_connections) {
    ++connections[c.space_lower];
    ++connections[c.space_upper];
  }
  // A space must be connected when its boundaries name a door or an open passage, and every space must be
  // when the file has no boundaries at all (House.ifc: geometry alone). A roof void bounded only by
  // walls and slabs (Duplex) has nothing to connect.
  std::vector<bool> passable(b.model.spaces.size(), b.model.space_boundaries.empty());
  for (const SpaceBoundary& boundary : b.model.space_boundaries) {
    if (boundary.is_virtual || boundary.element_type == "IFCDOOR") passable[boundary.space] = true;
  }
  std::set<std::string> codes;
  for (size_t i = 0; i < b.model.spaces.size(); ++i) {
    const Space& space = b.model.spaces[i];
    EXPECT_TRUE(space.solid.has_geometry) << space.id.name;
    EXPECT_GT(space.solid.footprint.Area(), 1.0) << space.id.name;
    if (passable[i]) {
      EXPECT_GT(connections[i], 0) << b.graph.space_codes[i] << " " << space.id.name << " " << space.id.long_name;
    }
    EXPECT_TRUE(codes.insert(b.graph.space_codes[i]).second) << b.graph.space_codes[i];
  }
}

INSTANTIATE_TEST_SUITE_P(SharedIfc, SharedFileTopologyTest,
                         ::testing::Values("AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"));

TEST(SampleBuildingTopologyTest, HasTheSeedsStatisticsAndIsConnected) {
  Loaded b = Load(SITENAV_SAMPLE_BUILDING);
  EXPECT_EQ(b.model.storeys.size(), 3u);
  EXPECT_EQ(b.model.spaces.size(), 29u);
  EXPECT_EQ(b.model.columns.size(), 60u);
  EXPECT_EQ(b.model.windows.size(), 39u);
  int passages = 0;
  std::set<int> doors;
  for (const DoorConnection& c : b.graph.connections) {
    if (c.door >= 0) doors.insert(c.door);
    if (c.is_virtual) ++passages;
  }
  EXPECT_EQ(static_cast<int>(doors.size()) + passages, 59);  // 55 doors and 4 open passages
  int h = 0, s = 0, r = 0;
  for (SpaceKind kind : b.graph.space_kinds) {
    h += kind == SpaceKind::kHallway;
    s += kind == SpaceKind::kStaircase;
    r += kind == SpaceKind::kRoom;
  }
  EXPECT_EQ(h, 7);
  EXPECT_EQ(s, 6);
  EXPECT_EQ(r, 16);
  EXPECT_EQ(b.graph.stair_connections.size(), 4u);
  std::vector<int> components = SpaceComponents(b.graph, static_cast<int>(b.model.spaces.size()));
  for (size_t i = 0; i < components.size(); ++i) EXPECT_EQ(components[i], 0) << b.graph.space_codes[i];
  for (int storey = 0; storey < 3; ++storey) {
    double area = 0;
    for (const Space& space : b.model.spaces) area += space.storey == storey ? space.solid.footprint.Area() : 0.0;
    EXPECT_NEAR(area, 930.0, 1.0) << "storey " << storey;
  }
  // Every window and column lies in a space.
  for (int space : b.graph.window_space) EXPECT_GE(space, 0);
  for (int space : b.graph.column_space) EXPECT_GE(space, 0);
}

// The sample building numbers its rooms as a site does ("105" on the ground floor): codes keep those
// numbers, so "H105" is the east corridor of floor 1 and "H205" the one above it (seed 000 figure 4c).
TEST(SampleBuildingTopologyTest, CodesKeepTheRoomNumbers) {
  Loaded b = Load(SITENAV_SAMPLE_BUILDING);
  std::map<std::string, std::string> long_names;
  for (size_t i = 0; i < b.model.spaces.size(); ++i) {
    const Space& space = b.model.spaces[i];
    const std::string& code = b.graph.space_codes[i];
    EXPECT_EQ(code.substr(1), space.id.name) << space.id.long_name;
    EXPECT_EQ(code[0], SpaceKindLetter(b.graph.space_kinds[i])) << code;
    long_names[code] = space.id.long_name;
  }
  EXPECT_EQ(long_names["H105"], "Corridor East");
  EXPECT_EQ(long_names["H205"], "Corridor East");
  EXPECT_EQ(long_names["R230"], "Lecture Hall");
}

}  // namespace
}  // namespace sitenav::bim
