// BimService over real gRPC on loopback: uploads in chunks, idempotent re-ingestion, every product
// served, persistence across a restart, and bad input refused with INVALID_ARGUMENT naming the problem.
#include "services/bim_ingest/bim_service.h"

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <set>

#include "absl/time/time.h"
#include "common/client.h"
#include "common/file.h"
#include "common/sha256.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "prometheus/registry.h"
#include "tests/support/in_process_server.h"

namespace sitenav::bim {
namespace {

namespace fs = std::filesystem;

// One service instance on a free loopback port over `data_dir`.
class Server {
 public:
  Server(const fs::path& data_dir, uint64_t max_file_bytes = uint64_t{64} << 20) {
    BimServiceOptions options;
    options.data_dir = data_dir;
    options.max_file_bytes = max_file_bytes;
    options.max_chunk_bytes = 256 << 10;
    service_ = std::make_unique<BimServiceImpl>(options, &registry_);
    EXPECT_TRUE(service_->Open().ok());
    server_ = std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{service_.get()});
    stub_ = v1::BimService::NewStub(server_->channel());
  }

  v1::BimService::Stub& stub() { return *stub_; }

 private:
  prometheus::Registry registry_;
  std::unique_ptr<BimServiceImpl> service_;
  std::unique_ptr<sitenav::testing::InProcessServer> server_;
  std::unique_ptr<v1::BimService::Stub> stub_;
};

fs::path FreshFolder(const std::string& name) {
  fs::path folder = fs::path(::testing::TempDir()) / ("bim_service_" + name);
  fs::remove_all(folder);
  fs::create_directories(folder);
  return folder;
}

const std::string& SampleBytes() {
  static const std::string* bytes = new std::string(*ReadFile(SITENAV_SAMPLE_BUILDING));
  return *bytes;
}

void Deadline(grpc::ClientContext& context) { SetDeadline(context, absl::Seconds(60)); }

// Sends `messages` as one upload.
grpc::Status Upload(v1::BimService::Stub& stub, const std::vector<v1::IfcChunk>& messages,
                    v1::UploadIfcResponse* response) {
  grpc::ClientContext context;
  Deadline(context);
  auto writer = stub.UploadIfc(&context, response);
  for (const v1::IfcChunk& message : messages) {
    if (!writer->Write(message)) break;
  }
  writer->WritesDone();
  return writer->Finish();
}

// A well-formed upload of `bytes` in chunks of `chunk` bytes.
std::vector<v1::IfcChunk> Chunks(const std::string& bytes, size_t chunk, bool declare_size = true,
                                 const v1::IngestOptions& options = {}) {
  std::vector<v1::IfcChunk> messages;
  for (size_t at = 0; at == 0 || at < bytes.size(); at += chunk) {
    v1::IfcChunk message;
    message.set_data(bytes.substr(at, chunk));
    messages.push_back(message);
  }
  v1::UploadIfcHeader* header = messages[0].mutable_header();
  header->mutable_file()->set_file_name("sample_building.ifc");
  if (declare_size) header->mutable_file()->set_size_bytes(bytes.size());
  *header->mutable_options() = options;
  return messages;
}

std::string UploadSample(v1::BimService::Stub& stub, bool* already_existed = nullptr) {
  v1::UploadIfcResponse response;
  grpc::Status status = Upload(stub, Chunks(SampleBytes(), 64 << 10), &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  if (already_existed) *already_existed = response.result().already_existed();
  return response.result().building().building_id();
}

std::string Mesh(v1::BimService::Stub& stub, const std::string& id, uint32_t max_chunk, v1::WorldMeshInfo* info,
                 grpc::Status* status, int* messages = nullptr) {
  grpc::ClientContext context;
  Deadline(context);
  v1::GetWorldMeshRequest request;
  request.set_building_id(id);
  request.set_max_chunk_bytes(max_chunk);
  auto reader = stub.GetWorldMesh(&context, request);
  v1::GetWorldMeshResponse message;
  std::string glb;
  int count = 0;
  while (reader->Read(&message)) {
    if (count == 0) *info = message.info();
    EXPECT_EQ(message.has_info(), count == 0);
    if (max_chunk > 0) {
      EXPECT_LE(message.data().size(), max_chunk);
    }
    glb += message.data();
    ++count;
  }
  *status = reader->Finish();
  if (messages) *messages = count;
  return glb;
}

TEST(BimServiceTest, UploadedBuildingIsServedWholeAndIdempotent) {
  Server server(FreshFolder("upload"));
  bool existed = true;
  const std::string id = UploadSample(server.stub(), &existed);
  EXPECT_EQ(id, Sha256Hex(SampleBytes()));
  EXPECT_FALSE(existed);
  EXPECT_EQ(UploadSample(server.stub(), &existed), id);
  EXPECT_TRUE(existed) << "the same file again is the same building";

  {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetBuildingRequest request;
    request.set_building_id(id);
    v1::GetBuildingResponse response;
    ASSERT_TRUE(server.stub().GetBuilding(&context, request, &response).ok());
    EXPECT_EQ(response.building().spaces_size(), 29);  // view FULL by default
    EXPECT_EQ(response.building().doors_size(), 59);
    EXPECT_EQ(response.building().source_file().file_name(), "sample_building.ifc");
  }
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetSceneGraphRequest request;
    request.set_building_id(id);
    request.set_spatial_only(true);
    v1::GetSceneGraphResponse response;
    ASSERT_TRUE(server.stub().GetSceneGraph(&context, request, &response).ok());
    EXPECT_EQ(response.scene_graph().nodes_size(), 29);
    for (const v1::SceneEdge& e : response.scene_graph().edges()) EXPECT_EQ(e.kind(), v1::SCENE_EDGE_KIND_ACCESSIBILITY);
    EXPECT_GE(response.scene_graph().edges_size(), 29 - 1);
  }
  auto plan = [&](int storey, std::optional<double> resolution, bool hide_codes, grpc::Status* status) {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetFloorPlanRequest request;
    request.set_building_id(id);
    request.set_storey_index(storey);
    if (resolution) request.set_resolution_m(*resolution);
    request.set_hide_codes(hide_codes);
    v1::GetFloorPlanResponse response;
    *status = server.stub().GetFloorPlan(&context, request, &response);
    return response.floor_plan();
  };
  grpc::Status status;
  v1::TopDownImage stored = plan(1, std::nullopt, false, &status);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(stored.storey_index(), 1);
  EXPECT_EQ(stored.image().data().substr(1, 3), "PNG");
  EXPECT_DOUBLE_EQ(stored.geometry().resolution_m(), 0.025);
  v1::TopDownImage coarse = plan(1, 0.05, false, &status);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_NEAR(coarse.image().width_px(), stored.image().width_px() / 2.0, 30);
  v1::TopDownImage plain = plan(1, std::nullopt, true, &status);
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(plain.image().width_px(), stored.image().width_px());
  EXPECT_NE(plain.image().data(), stored.image().data()) << "hide_codes draws no codes";

  v1::WorldMeshInfo info;
  int messages = 0;
  const std::string glb = Mesh(server.stub(), id, 100000, &info, &status, &messages);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(glb.size(), info.size_bytes());
  EXPECT_EQ(Sha256Hex(glb), info.sha256_hex());
  EXPECT_EQ(messages, 1 + static_cast<int>((glb.size() + 99999) / 100000));
  EXPECT_EQ(glb.substr(0, 4), "glTF");
  EXPECT_GT(info.triangle_count(), 0u);
  EXPECT_GT(info.classes_size(), 0);
}

TEST(BimServiceTest, BuildingsSurviveARestartAndCanBeDeleted) {
  const fs::path data = FreshFolder("restart");
  std::string id;
  {
    Server server(data);
    id = UploadSample(server.stub());
  }
  Server server(data);
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::ListBuildingsRequest request;
    v1::ListBuildingsResponse response;
    ASSERT_TRUE(server.stub().ListBuildings(&context, request, &response).ok());
    ASSERT_EQ(response.buildings_size(), 1);
    EXPECT_EQ(response.buildings(0).building_id(), id);
    EXPECT_EQ(response.buildings(0).spaces_size(), 0) << "lists are view BASIC";
  }
  bool existed = false;
  EXPECT_EQ(UploadSample(server.stub(), &existed), id);
  EXPECT_TRUE(existed);
  auto remove = [&](bool allow_missing, v1::DeleteBuildingResponse* response) {
    grpc::ClientContext context;
    Deadline(context);
    v1::DeleteBuildingRequest request;
    request.set_building_id(id);
    request.set_allow_missing(allow_missing);
    return server.stub().DeleteBuilding(&context, request, response);
  };
  v1::DeleteBuildingResponse response;
  ASSERT_TRUE(remove(false, &response).ok());
  EXPECT_TRUE(response.deleted());
  EXPECT_EQ(remove(false, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  ASSERT_TRUE(remove(true, &response).ok());
  EXPECT_FALSE(response.deleted());
  grpc::ClientContext context;
  Deadline(context);
  v1::GetBuildingRequest request;
  request.set_building_id(id);
  v1::GetBuildingResponse building;
  EXPECT_EQ(server.stub().GetBuilding(&context, request, &building).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(BimServiceTest, BadUploadsAreRefusedWithTheProblemNamed) {
  Server server(FreshFolder("bad_uploads"), /*max_file_bytes=*/1 << 20);
  const std::string& sample = SampleBytes();
  struct Case {
    std::string name;
    std::vector<v1::IfcChunk> messages;
    std::string expected;  // part of the message
  };
  std::vector<Case> cases;
  cases.push_back({"no message", {}, "no message"});
  {
    auto m = Chunks(sample, 64 << 10);
    m[0].clear_header();
    cases.push_back({"no header", m, "header"});
  }
  {
    auto m = Chunks(sample, 64 << 10);
    *m[2].mutable_header() = m[0].header();
    cases.push_back({"second header", m, "message 2"});
  }
  {
    auto m = Chunks(sample, 64 << 10);
    m[0].mutable_header()->mutable_file()->set_size_bytes(uint64_t{5} << 30);
    cases.push_back({"declared too big", m, "size_bytes"});
  }
  cases.push_back({"chunk too big", Chunks(sample, 300 << 10), "chunk limit"});
  cases.push_back({"larger than the limit", Chunks(std::string(3 << 20, 'x'), 200 << 10, false), "limit"});
  {
    auto m = Chunks(sample, 64 << 10);
    m[0].mutable_header()->mutable_file()->set_size_bytes(sample.size() - 10);
    cases.push_back({"more than declared", m, "size_bytes"});
  }
  {
    auto m = Chunks(sample, 64 << 10);
    m[0].mutable_header()->mutable_file()->set_size_bytes(sample.size() + 10);
    cases.push_back({"less than declared", m, "ended after"});
  }
  {
    auto m = Chunks(sample, 64 << 10);
    m[0].mutable_header()->mutable_file()->set_sha256_hex(std::string(64, '0'));
    cases.push_back({"wrong hash", m, "sha256_hex"});
  }
  cases.push_back({"empty file", Chunks("", 64 << 10), "empty"});
  cases.push_back({"garbage", Chunks("this is not an IFC file at all", 64 << 10), "line 1"});
  cases.push_back({"truncated", Chunks(sample.substr(0, sample.size() / 2), 64 << 10), "line"});
  {
    std::string binary(200000, '\0');
    for (size_t i = 0; i < binary.size(); ++i) binary[i] = static_cast<char>((i * 2654435761u) >> 13);
    cases.push_back({"binary", Chunks(binary, 64 << 10), "line"});
  }
  {
    v1::IngestOptions options;
    options.set_floor_plan_resolution_m(-1);
    cases.push_back({"bad option", Chunks(sample, 64 << 10, true, options), "floor_plan_resolution_m"});
  }
  for (const Case& c : cases) {
    v1::UploadIfcResponse response;
    grpc::Status status = Upload(server.stub(), c.messages, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.name << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(c.expected), std::string::npos) << c.name << ": " << status.error_message();
  }
  // Nothing was stored, and the service still works.
  grpc::ClientContext context;
  Deadline(context);
  v1::ListBuildingsResponse list;
  ASSERT_TRUE(server.stub().ListBuildings(&context, v1::ListBuildingsRequest(), &list).ok());
  EXPECT_EQ(list.buildings_size(), 0);
  EXPECT_FALSE(UploadSample(server.stub()).empty());
}

TEST(BimServiceTest, RequestsAreValidated) {
  const fs::path data = FreshFolder("validate");
  Server server(data);
  v1::BimService::Stub& stub = server.stub();
  auto code_of = [](const grpc::Status& status) { return status.error_code(); };
  {
    for (const std::string& id : {std::string(), std::string("../../etc"), std::string(64, 'A')}) {
      grpc::ClientContext context;
      Deadline(context);
      v1::GetBuildingRequest request;
      request.set_building_id(id);
      v1::GetBuildingResponse response;
      grpc::Status status = stub.GetBuilding(&context, request, &response);
      EXPECT_EQ(code_of(status), grpc::StatusCode::INVALID_ARGUMENT) << id;
      EXPECT_NE(status.error_message().find("building_id"), std::string::npos);
    }
    grpc::ClientContext context;
    Deadline(context);
    v1::GetBuildingRequest request;
    request.set_building_id(std::string(64, 'a'));
    v1::GetBuildingResponse response;
    EXPECT_EQ(code_of(stub.GetBuilding(&context, request, &response)), grpc::StatusCode::NOT_FOUND);
  }
  for (int page_size : {-1, 1001}) {
    grpc::ClientContext context;
    Deadline(context);
    v1::ListBuildingsRequest request;
    request.set_page_size(page_size);
    v1::ListBuildingsResponse response;
    grpc::Status status = stub.ListBuildings(&context, request, &response);
    EXPECT_EQ(code_of(status), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("page_size"), std::string::npos);
  }
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::ListBuildingsRequest request;
    request.set_page_token("not a token");
    v1::ListBuildingsResponse response;
    EXPECT_EQ(code_of(stub.ListBuildings(&context, request, &response)), grpc::StatusCode::INVALID_ARGUMENT);
  }

  // IngestIfc reads only inside the data folder.
  ASSERT_TRUE(WriteFileAtomically(data / "inbox.ifc", SampleBytes()).ok());
  fs::create_symlink("/etc/hostname", data / "escape.ifc");
  for (const char* path : {"", "../inbox.ifc", "/etc/hostname", "a/../../inbox.ifc", "escape.ifc"}) {
    grpc::ClientContext context;
    Deadline(context);
    v1::IngestIfcRequest request;
    request.set_path(path);
    v1::IngestIfcResponse response;
    grpc::Status status = stub.IngestIfc(&context, request, &response);
    EXPECT_EQ(code_of(status), grpc::StatusCode::INVALID_ARGUMENT) << path << ": " << status.error_message();
    EXPECT_NE(status.error_message().find("path"), std::string::npos) << path;
  }
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::IngestIfcRequest request;
    request.set_path("missing.ifc");
    v1::IngestIfcResponse response;
    EXPECT_EQ(code_of(stub.IngestIfc(&context, request, &response)), grpc::StatusCode::NOT_FOUND);
  }
  std::string id;
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::IngestIfcRequest request;
    request.set_path("inbox.ifc");
    request.mutable_options()->set_skip_world_mesh(true);
    request.mutable_options()->set_skip_floor_plans(true);
    v1::IngestIfcResponse response;
    grpc::Status status = stub.IngestIfc(&context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    id = response.result().building().building_id();
    EXPECT_EQ(id, Sha256Hex(SampleBytes()));
  }
  // Skipped products are made on demand.
  v1::WorldMeshInfo info;
  grpc::Status status;
  const std::string glb = Mesh(stub, id, 0, &info, &status);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(Sha256Hex(glb), info.sha256_hex());
  EXPECT_GT(info.triangle_count(), 0u);
  Mesh(stub, id, 5 << 20, &info, &status);
  EXPECT_EQ(code_of(status), grpc::StatusCode::INVALID_ARGUMENT);
  for (int storey : {-1, 3}) {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetFloorPlanRequest request;
    request.set_building_id(id);
    request.set_storey_index(storey);
    v1::GetFloorPlanResponse response;
    grpc::Status plan_status = stub.GetFloorPlan(&context, request, &response);
    EXPECT_EQ(code_of(plan_status), grpc::StatusCode::INVALID_ARGUMENT) << storey;
    EXPECT_NE(plan_status.error_message().find("storey_index"), std::string::npos);
  }
  for (double resolution : {0.0, -1.0, std::nan(""), 5.0}) {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetFloorPlanRequest request;
    request.set_building_id(id);
    request.set_resolution_m(resolution);
    v1::GetFloorPlanResponse response;
    EXPECT_EQ(code_of(stub.GetFloorPlan(&context, request, &response)), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::GetFloorPlanRequest request;
    request.set_building_id(id);
    request.set_storey_index(2);
    v1::GetFloorPlanResponse response;
    grpc::Status plan_status = stub.GetFloorPlan(&context, request, &response);
    ASSERT_TRUE(plan_status.ok()) << plan_status.error_message();
    EXPECT_EQ(response.floor_plan().image().data().substr(1, 3), "PNG");
    EXPECT_DOUBLE_EQ(response.floor_plan().geometry().resolution_m(), 0.025);
  }
  // Pages: two buildings, one a page.
  ASSERT_TRUE(WriteFileAtomically(data / "second.ifc", SampleBytes() + "/* another file */\n").ok());
  {
    grpc::ClientContext context;
    Deadline(context);
    v1::IngestIfcRequest request;
    request.set_path("second.ifc");
    request.mutable_options()->set_skip_world_mesh(true);
    v1::IngestIfcResponse response;
    ASSERT_TRUE(stub.IngestIfc(&context, request, &response).ok());
  }
  std::set<std::string> seen;
  v1::ListBuildingsRequest request;
  request.set_page_size(1);
  int pages = 0;
  do {
    grpc::ClientContext context;
    Deadline(context);
    v1::ListBuildingsResponse response;
    ASSERT_TRUE(stub.ListBuildings(&context, request, &response).ok());
    for (const v1::Building& b : response.buildings()) seen.insert(b.building_id());
    request.set_page_token(response.next_page_token());
    ++pages;
  } while (!request.page_token().empty() && pages < 10);
  EXPECT_EQ(pages, 2);
  EXPECT_EQ(seen.size(), 2u);
}

}  // namespace
}  // namespace sitenav::bim
