#include "services/mapping/mapping_service.h"

#include <cmath>
#include <sstream>

#include "common/geometry_proto.h"
#include "gmock/gmock.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "octomap/OcTree.h"
#include "prometheus/registry.h"
#include "prometheus/text_serializer.h"
#include "services/mapping/testing/depth_frames.h"
#include "sim/testing/scenes.h"
#include "tests/support/in_process_server.h"

namespace sitenav::mapping {
namespace {

using ::testing::HasSubstr;
using testing::CameraAt;
using testing::RenderDepth;

// A floor, a box 1.2 m ahead and a wall at 3 m, seen by a 320x240 camera 0.8 m up.
v1::CameraFrame Frame(bool u16 = false) {
  WorldMesh mesh = sim::testing::FloorMesh();
  sim::testing::AddBlock(&mesh, {1.2f, -0.3f, 0}, {1.5f, 0.3f, 0.6f}, sim::testing::kWall);
  sim::testing::AddBlock(&mesh, {3.0f, -5.0f, 0}, {3.2f, 5.0f, 2.5f}, sim::testing::kWall);
  const testing::DepthFrame depth = RenderDepth(mesh, CameraAt({0, 0}, 0.8, 0.0, 0.2), 320, 240);
  v1::CameraFrame frame;
  v1::CameraIntrinsics* k = frame.mutable_intrinsics();
  k->set_width_px(320);
  k->set_height_px(240);
  k->set_fx_px(depth.intrinsics.fx_px);
  k->set_fy_px(depth.intrinsics.fy_px);
  k->set_cx_px(depth.intrinsics.cx_px);
  k->set_cy_px(depth.intrinsics.cy_px);
  ToProto(depth.world_from_camera, frame.mutable_camera_pose());
  v1::Image* image = frame.mutable_depth();
  image->set_width_px(320);
  image->set_height_px(240);
  if (u16) {
    image->set_encoding(v1::IMAGE_ENCODING_DEPTH_U16_MM);
    std::string data(320 * 240 * 2, '\0');
    for (size_t i = 0; i < depth.depth_m.size(); ++i) {
      const uint16_t mm = static_cast<uint16_t>(std::lround(depth.depth_m[i] * 1000));
      data[2 * i] = static_cast<char>(mm & 0xff);
      data[2 * i + 1] = static_cast<char>(mm >> 8);
    }
    image->set_data(data);
  } else {
    image->set_encoding(v1::IMAGE_ENCODING_DEPTH_F32_M);
    image->set_data(std::string(reinterpret_cast<const char*>(depth.depth_m.data()), depth.depth_m.size() * 4));
  }
  return frame;
}

class MappingServiceTest : public ::testing::Test {
 protected:
  MappingServiceTest()
      : registry_(std::make_shared<prometheus::Registry>()),
        service_(MappingServiceOptions{2, 5'000'000}, registry_.get()),
        server_({&service_}),
        stub_(v1::MappingService::NewStub(server_.channel())) {}

  grpc::Status Create(const std::string& id, v1::MapConfig config = {}) {
    grpc::ClientContext context;
    v1::CreateMapSessionRequest request;
    request.set_session_id(id);
    *request.mutable_config() = config;
    v1::CreateMapSessionResponse response;
    return stub_->CreateMapSession(&context, request, &response);
  }

  grpc::Status Integrate(const v1::IntegrateDepthRequest& request, v1::IntegrateDepthResponse* response) {
    grpc::ClientContext context;
    return stub_->IntegrateDepth(&context, request, response);
  }

  v1::IntegrateDepthRequest FrameRequest(const std::string& id, bool u16 = false) {
    v1::IntegrateDepthRequest request;
    request.set_session_id(id);
    *request.mutable_frame() = Frame(u16);
    return request;
  }

  std::shared_ptr<prometheus::Registry> registry_;
  MappingServiceImpl service_;
  sitenav::testing::InProcessServer server_;
  std::unique_ptr<v1::MappingService::Stub> stub_;
};

TEST_F(MappingServiceTest, SessionsAreBoundedIdempotentAndListed) {
  ASSERT_TRUE(Create("ep-1").ok());
  ASSERT_TRUE(Create("ep-1").ok());  // same config: the existing session
  v1::MapConfig other;
  other.set_resolution_m(0.1);
  EXPECT_EQ(Create("ep-1", other).error_code(), grpc::StatusCode::ALREADY_EXISTS);
  ASSERT_TRUE(Create("ep-2", other).ok());
  const grpc::Status full = Create("ep-3");
  EXPECT_EQ(full.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);

  grpc::ClientContext get_context;
  v1::GetMapSessionRequest get;
  get.set_session_id("ep-1");
  v1::GetMapSessionResponse session;
  ASSERT_TRUE(stub_->GetMapSession(&get_context, get, &session).ok());
  // Defaults filled in: octomap_server's sensor model at 5 cm.
  EXPECT_DOUBLE_EQ(session.session().config().resolution_m(), 0.05);
  EXPECT_DOUBLE_EQ(session.session().config().sensor_model().prob_hit(), 0.7);
  EXPECT_DOUBLE_EQ(session.session().config().sensor_model().prob_miss(), 0.4);
  EXPECT_DOUBLE_EQ(session.session().config().sensor_model().clamp_min(), 0.12);
  EXPECT_DOUBLE_EQ(session.session().config().sensor_model().clamp_max(), 0.97);

  grpc::ClientContext list_context;
  v1::ListMapSessionsRequest list;
  list.set_page_size(1);
  v1::ListMapSessionsResponse page;
  ASSERT_TRUE(stub_->ListMapSessions(&list_context, list, &page).ok());
  ASSERT_EQ(page.sessions_size(), 1);
  EXPECT_EQ(page.sessions(0).session_id(), "ep-1");
  grpc::ClientContext next_context;
  list.set_page_token(page.next_page_token());
  ASSERT_TRUE(stub_->ListMapSessions(&next_context, list, &page).ok());
  ASSERT_EQ(page.sessions_size(), 1);
  EXPECT_EQ(page.sessions(0).session_id(), "ep-2");
  EXPECT_TRUE(page.next_page_token().empty());

  grpc::ClientContext delete_context;
  v1::DeleteMapSessionRequest del;
  del.set_session_id("ep-2");
  v1::DeleteMapSessionResponse deleted;
  ASSERT_TRUE(stub_->DeleteMapSession(&delete_context, del, &deleted).ok());
  EXPECT_TRUE(deleted.deleted());
  grpc::ClientContext again_context;
  EXPECT_EQ(stub_->DeleteMapSession(&again_context, del, &deleted).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(Create("ep-3").ok());  // room again
}

TEST_F(MappingServiceTest, IntegratesAndServesEveryProduct) {
  ASSERT_TRUE(Create("ep").ok());
  v1::IntegrateDepthResponse integrated;
  for (bool u16 : {false, true}) ASSERT_TRUE(Integrate(FrameRequest("ep", u16), &integrated).ok());
  EXPECT_GT(integrated.inserted_points(), 0u);
  EXPECT_GT(integrated.updated_voxels(), 1000u);
  EXPECT_GT(integrated.explored_area_m2(), 1.0);

  // Occupancy grid in the manipulator band: the box is lethal, the air in front of it free.
  grpc::ClientContext grid_context;
  v1::GetOccupancyGridRequest grid_request;
  grid_request.set_session_id("ep");
  grid_request.set_inflation_radius_m(0.2);
  grid_request.set_include_png(true);
  grid_request.set_include_obstacle_top_height(true);
  v1::GetOccupancyGridResponse grid;
  ASSERT_TRUE(stub_->GetOccupancyGrid(&grid_context, grid_request, &grid).ok());
  const v1::GridGeometry& g = grid.grid().geometry();
  ASSERT_EQ(grid.grid().costs().size(), size_t{g.width_cells()} * g.height_cells());
  auto cost_at = [&](double x, double y) {
    const int col = static_cast<int>(std::floor((x - g.top_left().x_m()) / g.resolution_m()));
    const int row = static_cast<int>(std::floor((g.top_left().y_m() - y) / g.resolution_m()));
    return static_cast<uint8_t>(grid.grid().costs()[row * g.width_cells() + col]);
  };
  EXPECT_EQ(cost_at(1.225, 0.0), 254);
  EXPECT_EQ(cost_at(1.1, 0.0), 253);  // within the inflation radius
  EXPECT_EQ(grid.png().encoding(), v1::IMAGE_ENCODING_PNG);
  EXPECT_EQ(grid.png().width_px(), g.width_cells());
  EXPECT_EQ(grid.obstacle_top_height_m().values_size(), static_cast<int>(g.width_cells() * g.height_cells()));

  grpc::ClientContext explored_context;
  v1::GetExploredAreaRequest explored_request;
  explored_request.set_session_id("ep");
  v1::GetExploredAreaResponse explored;
  ASSERT_TRUE(stub_->GetExploredArea(&explored_context, explored_request, &explored).ok());
  EXPECT_DOUBLE_EQ(explored.explored_area_m2(), integrated.explored_area_m2());

  // Value maps: a scene score and an object score, then frontiers ranked by the integrated map.
  for (v1::ValueLayer layer : {v1::VALUE_LAYER_SCENE_TARGET, v1::VALUE_LAYER_OBJECT_TARGET}) {
    grpc::ClientContext context;
    v1::UpdateValueMapRequest update;
    update.set_session_id("ep");
    update.set_layer(layer);
    update.set_object_id("box-1");
    update.set_score(0.6);
    update.set_object_sector_rad(0.3);
    *update.mutable_frame() = Frame();
    v1::UpdateValueMapResponse updated;
    ASSERT_TRUE(stub_->UpdateValueMap(&context, update, &updated).ok());
    EXPECT_GT(updated.updated_cells(), 100u);
  }
  grpc::ClientContext value_context;
  v1::GetValueMapRequest value_request;
  value_request.set_session_id("ep");
  value_request.set_layer(v1::VALUE_LAYER_INTEGRATED);
  value_request.set_include_png(true);
  value_request.set_include_confidence(true);
  v1::GetValueMapResponse value_map;
  ASSERT_TRUE(stub_->GetValueMap(&value_context, value_request, &value_map).ok());
  EXPECT_EQ(value_map.object_map_count(), 1u);
  EXPECT_GE(value_map.scene_weight(), 0.5);
  EXPECT_LE(value_map.scene_weight(), 1.0);
  EXPECT_EQ(value_map.values().values_size(), value_map.confidence().values_size());

  grpc::ClientContext frontier_context;
  v1::GetFrontiersRequest frontier_request;
  frontier_request.set_session_id("ep");
  frontier_request.set_value_source(v1::FRONTIER_VALUE_SOURCE_INTEGRATED);
  frontier_request.set_include_cells(true);
  v1::GetFrontiersResponse frontiers;
  ASSERT_TRUE(stub_->GetFrontiers(&frontier_context, frontier_request, &frontiers).ok());
  ASSERT_GT(frontiers.frontiers_size(), 0);
  for (int i = 1; i < frontiers.frontiers_size(); ++i) {
    EXPECT_GE(frontiers.frontiers(i - 1).value(), frontiers.frontiers(i).value());
  }
  EXPECT_EQ(frontiers.frontiers(0).cells_size(), static_cast<int>(frontiers.frontiers(0).cell_count()));

  // Export as .bt: the first message describes, the rest concatenate to a file OctoMap reads.
  grpc::ClientContext export_context;
  v1::ExportOctreeRequest export_request;
  export_request.set_session_id("ep");
  export_request.set_max_chunk_bytes(10000);
  auto reader = stub_->ExportOctree(&export_context, export_request);
  v1::ExportOctreeResponse part;
  ASSERT_TRUE(reader->Read(&part));
  const v1::OctreeInfo info = part.info();
  std::string bytes;
  int chunks = 0;
  while (reader->Read(&part)) {
    EXPECT_LE(part.data().size(), 10000u);
    bytes += part.data();
    ++chunks;
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_GT(chunks, 1);
  EXPECT_EQ(bytes.size(), info.size_bytes());
  std::istringstream in(bytes);
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(in));
  EXPECT_EQ(tree.getNumLeafNodes(), info.voxel_count());

  // Metrics follow the calls.
  const std::string text = prometheus::TextSerializer().Serialize(registry_->Collect());
  EXPECT_THAT(text, HasSubstr("sitenav_mapping_scans_total{method=\"fast\"} 2"));
  EXPECT_THAT(text, HasSubstr("sitenav_mapping_sessions 1"));
}

TEST_F(MappingServiceTest, TraversabilityFreesTheObstacleUntilRevoked) {
  ASSERT_TRUE(Create("ep").ok());
  v1::IntegrateDepthResponse integrated;
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(Integrate(FrameRequest("ep"), &integrated).ok());
  auto box_cost = [&]() {
    grpc::ClientContext context;
    v1::GetOccupancyGridRequest request;
    request.set_session_id("ep");
    request.mutable_region()->mutable_crop()->mutable_min()->set_x_m(1.2);
    request.mutable_region()->mutable_crop()->mutable_min()->set_y_m(-0.05);
    request.mutable_region()->mutable_crop()->mutable_max()->set_x_m(1.25);
    request.mutable_region()->mutable_crop()->mutable_max()->set_y_m(0.0);
    v1::GetOccupancyGridResponse response;
    EXPECT_TRUE(stub_->GetOccupancyGrid(&context, request, &response).ok());
    return response.grid().costs().empty() ? -1 : static_cast<int>(static_cast<uint8_t>(response.grid().costs()[0]));
  };
  ASSERT_EQ(box_cost(), 254);
  v1::ApplyTraversabilityRequest apply;
  apply.set_session_id("ep");
  apply.mutable_update()->set_update_id("trav-1");
  apply.mutable_update()->mutable_camera_position()->set_z_m(0.8);
  apply.mutable_update()->set_d_clear_m(1.8);
  v1::ApplyTraversabilityResponse applied;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->ApplyTraversability(&context, apply, &applied).ok());
  }
  EXPECT_GT(applied.cleared_voxels(), 0u);
  EXPECT_FALSE(applied.already_applied());
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->ApplyTraversability(&context, apply, &applied).ok());
    EXPECT_TRUE(applied.already_applied());
    EXPECT_EQ(applied.cleared_voxels(), 0u);
  }
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(Integrate(FrameRequest("ep"), &integrated).ok());
  EXPECT_EQ(box_cost(), 0);
  grpc::ClientContext revoke_context;
  v1::RevokeTraversabilityRequest revoke;
  revoke.set_session_id("ep");
  revoke.set_update_id("trav-1");
  v1::RevokeTraversabilityResponse revoked;
  ASSERT_TRUE(stub_->RevokeTraversability(&revoke_context, revoke, &revoked).ok());
  EXPECT_TRUE(revoked.revoked());
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(Integrate(FrameRequest("ep"), &integrated).ok());
  EXPECT_EQ(box_cost(), 254);
}

TEST_F(MappingServiceTest, BadInputsGetTheirCodesAndNameTheField) {
  ASSERT_TRUE(Create("ep").ok());
  v1::IntegrateDepthResponse response;
  auto expect_invalid = [&](const v1::IntegrateDepthRequest& request, const std::string& field) {
    const grpc::Status status = Integrate(request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << field;
    EXPECT_THAT(status.error_message(), HasSubstr(field));
  };
  v1::IntegrateDepthRequest request = FrameRequest("ep");
  request.mutable_frame()->mutable_depth()->mutable_data()->resize(1000);
  expect_invalid(request, "frame.depth");
  request = FrameRequest("ep");
  request.mutable_frame()->mutable_intrinsics()->set_width_px(640);
  expect_invalid(request, "frame.depth");  // 320x240 does not match 640x240
  request = FrameRequest("ep");
  request.mutable_frame()->mutable_camera_pose()->mutable_position()->set_y_m(std::nan(""));
  expect_invalid(request, "frame.camera_pose");
  request = FrameRequest("ep");
  request.mutable_frame()->mutable_depth()->set_encoding(v1::IMAGE_ENCODING_RGB8);
  expect_invalid(request, "frame.depth");
  request = FrameRequest("ep");
  request.mutable_frame()->mutable_depth()->set_encoding(static_cast<v1::ImageEncoding>(42));
  expect_invalid(request, "frame.depth");
  request = FrameRequest("ep");
  request.mutable_frame()->mutable_intrinsics()->set_fx_px(0);
  expect_invalid(request, "frame.intrinsics.fx_px");
  request = FrameRequest("ep");
  request.mutable_filter()->set_max_range_m(-1);
  expect_invalid(request, "filter.max_range_m");
  request = FrameRequest("ep");
  request.mutable_frame()->mutable_camera_pose()->mutable_position()->set_x_m(1e6);
  expect_invalid(request, "frame.camera_pose");
  request.clear_frame();
  expect_invalid(request, "scan");
  request.mutable_cloud()->add_xyz_m(1.0f);
  expect_invalid(request, "cloud.xyz_m");

  request = FrameRequest("nobody");
  EXPECT_EQ(Integrate(request, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  request = FrameRequest("bad id!");
  const grpc::Status bad_id = Integrate(request, &response);
  EXPECT_EQ(bad_id.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(bad_id.error_message(), HasSubstr("session_id"));

  v1::MapConfig config;
  config.mutable_sensor_model()->set_prob_hit(0.3);
  const grpc::Status bad_config = Create("ep-2", config);
  EXPECT_EQ(bad_config.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(bad_config.error_message(), HasSubstr("config.sensor_model.prob_hit"));

  grpc::ClientContext value_context;
  v1::GetValueMapRequest value;
  value.set_session_id("ep");
  value.set_layer(v1::VALUE_LAYER_OBJECT_TARGET);
  value.set_object_id("never-seen");
  v1::GetValueMapResponse value_map;
  EXPECT_EQ(stub_->GetValueMap(&value_context, value, &value_map).error_code(), grpc::StatusCode::NOT_FOUND);

  grpc::ClientContext update_context;
  v1::UpdateValueMapRequest update;
  update.set_session_id("ep");
  update.set_layer(v1::VALUE_LAYER_INTEGRATED);
  v1::UpdateValueMapResponse updated;
  const grpc::Status read_only = stub_->UpdateValueMap(&update_context, update, &updated);
  EXPECT_EQ(read_only.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(read_only.error_message(), HasSubstr("layer"));

  grpc::ClientContext trav_context;
  v1::ApplyTraversabilityRequest apply;
  apply.set_session_id("ep");
  apply.mutable_update()->set_update_id("t");
  v1::ApplyTraversabilityResponse applied;
  const grpc::Status no_clearance = stub_->ApplyTraversability(&trav_context, apply, &applied);
  EXPECT_EQ(no_clearance.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(no_clearance.error_message(), HasSubstr("update.d_clear_m"));
}

TEST_F(MappingServiceTest, MaxVoxelsRefusesFurtherScans) {
  v1::MapConfig config;
  config.set_max_voxels(1000);
  ASSERT_TRUE(Create("small", config).ok());
  v1::IntegrateDepthResponse response;
  ASSERT_TRUE(Integrate(FrameRequest("small"), &response).ok());  // the first fills it
  EXPECT_EQ(Integrate(FrameRequest("small"), &response).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

}  // namespace
}  // namespace sitenav::mapping
