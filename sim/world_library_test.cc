#include "sim/world_library.h"

#include <atomic>
#include <filesystem>

#include "common/client.h"
#include "common/file.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "services/bim_ingest/bim_service.h"
#include "tests/support/in_process_server.h"

namespace sitenav::sim {
namespace {

namespace fs = std::filesystem;

fs::path FreshFolder(const std::string& name) {
  fs::path folder = fs::path(::testing::TempDir()) / ("world_library_" + name);
  fs::remove_all(folder);
  fs::create_directories(folder);
  return folder;
}

// A floor quad and a wall quad, world frame.
WorldMesh Room() {
  WorldMesh mesh;
  mesh.classes = {{1, "floor", 0}, {2, "wall", 0}};
  mesh.instances = {{1, "", "floor-gid", "Floor", 0}, {2, "", "wall-gid", "Wall", 0}};
  mesh.vertices = {{0, 0, 0}, {4, 0, 0}, {4, 3, 0}, {0, 3, 0}, {0, 3, 0}, {4, 3, 0}, {4, 3, 2.5f}, {0, 3, 2.5f}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  mesh.triangle_class = {1, 1, 2, 2};
  mesh.triangle_instance = {1, 1, 2, 2};
  return mesh;
}

void ExpectSameVertices(const WorldMesh& a, const WorldMesh& b, float scale = 1) {
  ASSERT_EQ(a.triangle_count(), b.triangle_count());
  const auto [a_low, a_high] = a.Bounds();
  const auto [b_low, b_high] = b.Bounds();
  EXPECT_LT((a_low * scale - b_low).norm(), 1e-5) << b_low.transpose();
  EXPECT_LT((a_high * scale - b_high).norm(), 1e-5) << b_high.transpose();
}

TEST(WorldLibraryTest, UploadedWorldsAreKeptAndSurviveARestart) {
  const fs::path data = FreshFolder("upload");
  const std::string glb = *EncodeGlb(Room());
  std::string id;
  {
    WorldLibrary library(data, nullptr);
    bool existed = true;
    auto world = library.Put(glb, v1::UP_AXIS_Y, 1.0, &existed);
    ASSERT_TRUE(world.ok()) << world.status();
    EXPECT_FALSE(existed);
    id = (*world)->world_id;
    EXPECT_EQ(id.size(), 64u);
    ExpectSameVertices(Room(), (*world)->mesh);
    auto again = library.Put(glb, v1::UP_AXIS_Y, 1.0, &existed);
    ASSERT_TRUE(again.ok());
    EXPECT_TRUE(existed);
    EXPECT_EQ(again->get(), world->get()) << "one decoded world, shared";
  }
  WorldLibrary library(data, nullptr);
  v1::WorldSource source;
  source.set_world_id(id);
  auto world = library.Get(source);
  ASSERT_TRUE(world.ok()) << world.status();
  EXPECT_EQ((*world)->world_id, id);
  ExpectSameVertices(Room(), (*world)->mesh);
  EXPECT_EQ((*world)->mesh.triangle_class, Room().triangle_class);
  source.set_world_id(std::string(64, 'e'));
  EXPECT_EQ(library.Get(source).status().code(), absl::StatusCode::kNotFound);
}

TEST(WorldLibraryTest, UpAxisAndUnitsBecomeTheWorldFrame) {
  WorldLibrary library(FreshFolder("axes"), nullptr);
  // A Z-up file stores world points as they are: make one by pre-turning the room so that EncodeGlb's
  // Y-up turn lands on the world coordinates.
  WorldMesh turned = Room();
  for (Eigen::Vector3f& v : turned.vertices) v = Eigen::Vector3f(v.x(), -v.z(), v.y());
  bool existed = false;
  auto z_up = library.Put(*EncodeGlb(turned), v1::UP_AXIS_Z, 1.0, &existed);
  ASSERT_TRUE(z_up.ok()) << z_up.status();
  ExpectSameVertices(Room(), (*z_up)->mesh);
  // Millimetres.
  WorldMesh millimetres = Room();
  for (Eigen::Vector3f& v : millimetres.vertices) v *= 1000;
  auto scaled = library.Put(*EncodeGlb(millimetres), v1::UP_AXIS_Y, 0.001, &existed);
  ASSERT_TRUE(scaled.ok());
  ExpectSameVertices(Room(), (*scaled)->mesh);
  EXPECT_EQ(library.Put(*EncodeGlb(Room()), v1::UP_AXIS_Y, 0, &existed).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(library.Put("not a glb", v1::UP_AXIS_Y, 1, &existed).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WorldLibraryTest, GlbPathsStayInsideTheDataFolder) {
  const fs::path data = FreshFolder("paths");
  ASSERT_TRUE(WriteFileAtomically(data / "room.glb", *EncodeGlb(Room())).ok());
  WorldLibrary library(data, nullptr);
  v1::WorldSource source;
  source.set_glb_path("room.glb");
  auto world = library.Get(source);
  ASSERT_TRUE(world.ok()) << world.status();
  ExpectSameVertices(Room(), (*world)->mesh);
  for (const char* bad : {"", "../room.glb", "/etc/hostname", "a/../../room.glb"}) {
    source.set_glb_path(bad);
    auto status = library.Get(source).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(status.message().find("world.glb_path"), std::string::npos) << status;
  }
  source.set_glb_path("missing.glb");
  EXPECT_EQ(library.Get(source).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(library.Get(v1::WorldSource()).status().code(), absl::StatusCode::kInvalidArgument);
  source.set_world_id("../../x");
  EXPECT_EQ(library.Get(source).status().code(), absl::StatusCode::kInvalidArgument);
}

// The real BIM service on loopback, with a counter of the fetches that reach it.
class CountingFetcher final : public WorldFetcher {
 public:
  explicit CountingFetcher(std::shared_ptr<grpc::Channel> channel) : real_(std::move(channel)) {}
  absl::StatusOr<std::string> FetchBuildingMesh(const std::string& id) override {
    ++fetches;
    return real_.FetchBuildingMesh(id);
  }
  absl::StatusOr<std::vector<SpaceArea>> FetchBuildingSpaces(const std::string& id) override {
    return real_.FetchBuildingSpaces(id);
  }
  std::atomic<int> fetches{0};

 private:
  BimWorldFetcher real_;
};

TEST(WorldLibraryTest, BuildingWorldsComeFromTheBimServiceOnce) {
  const fs::path bim_data = FreshFolder("bim");
  ASSERT_TRUE(WriteFileAtomically(bim_data / "sample.ifc", *ReadFile(SITENAV_SAMPLE_BUILDING)).ok());
  bim::BimServiceOptions options;
  options.data_dir = bim_data;
  bim::BimServiceImpl bim(options, nullptr);
  ASSERT_TRUE(bim.Open().ok());
  sitenav::testing::InProcessServer server({&bim});
  auto channel = server.channel();
  std::string building_id;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(60));
    v1::IngestIfcRequest request;
    request.set_path("sample.ifc");
    v1::IngestIfcResponse response;
    ASSERT_TRUE(v1::BimService::NewStub(channel)->IngestIfc(&context, request, &response).ok());
    building_id = response.result().building().building_id();
  }
  auto fetcher = std::make_unique<CountingFetcher>(channel);
  CountingFetcher* counter = fetcher.get();
  WorldLibrary library(FreshFolder("sim"), std::move(fetcher));
  v1::WorldSource source;
  source.set_building_id(building_id);
  auto world = library.Get(source);
  ASSERT_TRUE(world.ok()) << world.status();
  EXPECT_EQ((*world)->building_id, building_id);
  EXPECT_GT((*world)->mesh.triangle_count(), 1000u);
  // The sample building is 50 m x 27 m with three 3.6 m storeys.
  const auto [low, high] = (*world)->mesh.Bounds();
  EXPECT_NEAR(high.x() - low.x(), 50, 1);
  EXPECT_NEAR(high.y() - low.y(), 27, 1);
  EXPECT_GT(high.z(), 10);
  // The building's spaces come along: the ground-floor corridor H102 holds (6, 7.5) on storey 0, and
  // nothing holds a point outside the building.
  ASSERT_EQ((*world)->spaces.size(), 29u);
  const SpaceArea* corridor = SpaceAt((*world)->spaces, {6, 7.5, 0});
  ASSERT_NE(corridor, nullptr);
  EXPECT_EQ(corridor->kind, 'H');
  EXPECT_EQ(corridor->storey, 0);
  EXPECT_EQ(corridor->long_name, "Corridor West");
  const SpaceArea* above = SpaceAt((*world)->spaces, {6, 7.5, 3.6});
  ASSERT_NE(above, nullptr);
  EXPECT_EQ(above->storey, 1);
  EXPECT_EQ(SpaceAt((*world)->spaces, {-5, 7.5, 0}), nullptr);
  ASSERT_TRUE(library.Get(source).ok());
  EXPECT_EQ(counter->fetches.load(), 1);
  source.set_building_id(std::string(64, 'd'));
  EXPECT_EQ(library.Get(source).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace sitenav::sim
