// SimService over real gRPC on loopback: upload the sample building's world, open sessions, place,
// step and render with the contract's encodings, query the navmesh, and refuse bad input with the
// status codes the contract names.
#include "sim/sim_service.h"

#include <cmath>
#include <filesystem>
#include <limits>

#include "absl/time/time.h"
#include "common/client.h"
#include "common/file.h"
#include "common/image_proto.h"
#include "grpcpp/client_context.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "services/bim_ingest/ingest.h"
#include "sim/world_library.h"
#include "tests/support/in_process_server.h"

namespace sitenav::sim {
namespace {

namespace fs = std::filesystem;

class Server {
 public:
  explicit Server(int max_sessions = 3) {
    SimServiceOptions options;
    options.data_dir = fs::path(::testing::TempDir()) / "sim_service_test";
    fs::remove_all(options.data_dir);
    options.max_sessions = max_sessions;
    service_ = std::make_unique<SimServiceImpl>(options, nullptr);
    server_ = std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{service_.get()});
    stub_ = v1::SimService::NewStub(server_->channel());
  }
  v1::SimService::Stub& stub() { return *stub_; }

 private:
  std::unique_ptr<SimServiceImpl> service_;
  std::unique_ptr<sitenav::testing::InProcessServer> server_;
  std::unique_ptr<v1::SimService::Stub> stub_;
};

struct Context {
  Context() { SetDeadline(context, absl::Seconds(60)); }
  grpc::ClientContext context;
};

const std::string& SampleGlb() {
  static const std::string* glb = [] {
    v1::IngestOptions options;
    options.set_skip_floor_plans(true);
    auto b = bim::IngestIfc(*ReadFile(SITENAV_SAMPLE_BUILDING), "sample_building.ifc", options);
    EXPECT_TRUE(b.ok()) << b.status();
    return new std::string(b->world_glb);
  }();
  return *glb;
}

std::string UploadSample(v1::SimService::Stub& stub, bool* existed = nullptr) {
  Context c;
  v1::UploadWorldResponse response;
  auto writer = stub.UploadWorld(&c.context, &response);
  const std::string& glb = SampleGlb();
  for (size_t at = 0; at < glb.size(); at += 100000) {
    v1::UploadWorldRequest message;
    if (at == 0) {
      message.mutable_header()->mutable_file()->set_file_name("sample.glb");
      message.mutable_header()->mutable_file()->set_size_bytes(glb.size());
    }
    message.set_data(glb.substr(at, 100000));
    EXPECT_TRUE(writer->Write(message));
  }
  writer->WritesDone();
  grpc::Status status = writer->Finish();
  EXPECT_TRUE(status.ok()) << status.error_message();
  if (existed) *existed = response.already_existed();
  return response.world().world_id();
}

grpc::Status Create(v1::SimService::Stub& stub, const std::string& id, const std::string& world_id,
                    v1::CreateSimSessionResponse* response, const std::string& profile = "objectnav_agent") {
  Context c;
  v1::CreateSimSessionRequest request;
  request.set_session_id(id);
  request.mutable_world()->set_world_id(world_id);
  request.set_robot_profile_name(profile);
  request.set_seed(3);
  return stub.CreateSimSession(&c.context, request, response);
}

v1::Pose3 Corridor() {
  v1::Pose3 pose;
  pose.mutable_position()->set_x_m(6.0);
  pose.mutable_position()->set_y_m(7.5);
  pose.mutable_orientation()->set_w(1.0);
  return pose;
}

TEST(SimServiceTest, AnEpisodeOverGrpc) {
  Server server;
  bool existed = true;
  const std::string world = UploadSample(server.stub(), &existed);
  EXPECT_FALSE(existed);
  EXPECT_EQ(UploadSample(server.stub(), &existed), world);
  EXPECT_TRUE(existed);
  {
    Context c;
    v1::ListRobotProfilesResponse profiles;
    ASSERT_TRUE(server.stub().ListRobotProfiles(&c.context, {}, &profiles).ok());
    EXPECT_EQ(profiles.profiles_size(), 4);
  }
  v1::CreateSimSessionResponse created;
  grpc::Status status = Create(server.stub(), "episode-1", world, &created);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(created.session().profile().name(), "objectnav_agent");
  EXPECT_GT(created.session().navmesh().navigable_area_m2(), 1000);
  EXPECT_GT(created.session().world().triangle_count(), 1000u);
  // A retried create answers the same session.
  v1::CreateSimSessionResponse again;
  ASSERT_TRUE(Create(server.stub(), "episode-1", world, &again).ok());
  EXPECT_EQ(again.session().session_id(), "episode-1");

  {
    Context c;
    v1::PlaceRobotRequest request;
    request.set_session_id("episode-1");
    *request.mutable_pose() = Corridor();
    v1::PlaceRobotResponse response;
    status = server.stub().PlaceRobot(&c.context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_NEAR(response.state().pose().position().x_m(), 6.0, 1e-6);
    EXPECT_EQ(response.state().storey_index(), 0);
  }
  v1::StepResponse stepped;
  {
    Context c;
    v1::StepRequest request;
    request.set_session_id("episode-1");
    for (int i = 0; i < 4; ++i) request.add_actions(v1::ACTION_MOVE_FORWARD);
    request.set_expected_step_count(0);
    request.mutable_observation()->set_rgb_encoding(v1::IMAGE_ENCODING_PNG);
    request.set_include_ground_truth(true);
    status = server.stub().Step(&c.context, request, &stepped);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  ASSERT_EQ(stepped.results_size(), 4);
  for (const v1::ActionResult& r : stepped.results()) EXPECT_TRUE(r.executed());
  EXPECT_NEAR(stepped.state().pose().position().x_m(), 7.0, 0.01) << "4 x 0.25 m along +x";
  EXPECT_EQ(stepped.state().step_count(), 4u);
  ASSERT_EQ(stepped.observation().frames_size(), 1);
  const v1::CameraFrame& frame = stepped.observation().frames(0);
  EXPECT_EQ(frame.intrinsics().width_px(), 640u);
  EXPECT_EQ(frame.step_index(), 4u);
  auto rgb = ImageToMat(frame.rgb());
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  EXPECT_EQ(rgb->cols, 640);
  auto depth = DepthToMetres(frame.depth());
  ASSERT_TRUE(depth.ok()) << depth.status();
  // Looking east down the corridor: the centre sees farther than the 5 m range (0), the bottom row
  // sees the floor where the camera's 0.88 m height and half vertical field of view put it.
  EXPECT_EQ(depth->at<float>(240, 320), 0.0f);
  const double half_vfov = std::atan(std::tan(79.0 / 2 * M_PI / 180) * 480.0 / 640.0);
  const double floor_z = 0.88 / std::tan(half_vfov - 0.5 / 240 * half_vfov);  // centre of the last row
  EXPECT_NEAR(depth->at<float>(479, 320), floor_z, 0.05);
  ASSERT_TRUE(frame.has_semantic());
  ASSERT_EQ(stepped.ground_truth_size(), 1);
  EXPECT_GT(stepped.ground_truth(0).visible_size(), 0);
  // The same request again is refused: the step count moved on.
  {
    Context c;
    v1::StepRequest request;
    request.set_session_id("episode-1");
    request.add_actions(v1::ACTION_MOVE_FORWARD);
    request.set_expected_step_count(0);
    v1::StepResponse response;
    EXPECT_EQ(server.stub().Step(&c.context, request, &response).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  }
  // Navmesh: geodesic >= Euclidean; the other storey is reachable through the stairs only.
  {
    Context c;
    v1::GetGeodesicDistanceRequest request;
    request.set_session_id("episode-1");
    request.mutable_start()->set_x_m(6);
    request.mutable_start()->set_y_m(7.5);
    v1::Point3* goal = request.add_goals();
    goal->set_x_m(40);
    goal->set_y_m(7.5);
    goal->set_z_m(3.6);
    v1::GetGeodesicDistanceResponse response;
    status = server.stub().GetGeodesicDistance(&c.context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_TRUE(response.reachable());
    EXPECT_GT(response.distance_m(), response.euclidean_distance_m() + 1.0);
  }
  {
    Context c;
    v1::SampleNavigablePointsRequest request;
    request.set_session_id("episode-1");
    request.set_count(5);
    request.set_seed(11);
    request.set_storey_index(1);
    v1::SampleNavigablePointsResponse response;
    status = server.stub().SampleNavigablePoints(&c.context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    ASSERT_EQ(response.points_size(), 5);
    // Storey 1: from its floor (3.6 m) up to the next (7.2 m), stairs included.
    for (const v1::SnappedPoint& p : response.points()) {
      EXPECT_GE(p.point().z_m(), 3.5);
      EXPECT_LT(p.point().z_m(), 7.15);
    }
  }
  {
    Context c;
    v1::GetVideoBufferRequest request;
    request.set_session_id("episode-1");
    v1::GetVideoBufferResponse response;
    ASSERT_TRUE(server.stub().GetVideoBuffer(&c.context, request, &response).ok());
    ASSERT_EQ(response.frames_size(), 1);
    EXPECT_EQ(response.step_indices(0), 4u);
  }
  {
    Context c;
    v1::DeleteSimSessionRequest request;
    request.set_session_id("episode-1");
    v1::DeleteSimSessionResponse response;
    ASSERT_TRUE(server.stub().DeleteSimSession(&c.context, request, &response).ok());
    EXPECT_TRUE(response.deleted());
  }
}

TEST(SimServiceTest, BadRequestsGetTheContractsCodes) {
  Server server(/*max_sessions=*/2);
  const std::string world = UploadSample(server.stub());
  v1::CreateSimSessionResponse created;
  EXPECT_EQ(Create(server.stub(), "bad id!", world, &created).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Create(server.stub(), "x", std::string(64, 'f'), &created).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Create(server.stub(), "x", world, &created, "submarine").error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_TRUE(Create(server.stub(), "a", world, &created).ok());
  ASSERT_TRUE(Create(server.stub(), "b", world, &created).ok());
  EXPECT_EQ(Create(server.stub(), "c", world, &created).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);

  auto place = [&](const std::string& id, const v1::Pose3& pose) {
    Context c;
    v1::PlaceRobotRequest request;
    request.set_session_id(id);
    *request.mutable_pose() = pose;
    v1::PlaceRobotResponse response;
    return server.stub().PlaceRobot(&c.context, request, &response);
  };
  EXPECT_EQ(place("nobody", Corridor()).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::Pose3 nan = Corridor();
  nan.mutable_position()->set_x_m(std::nan(""));
  grpc::Status status = place("a", nan);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("pose"), std::string::npos) << status.error_message();
  v1::Pose3 in_wall = Corridor();
  in_wall.mutable_position()->set_y_m(0.15);
  EXPECT_EQ(place("a", in_wall).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  {
    Context c;
    v1::StepRequest request;
    request.set_session_id("a");
    request.add_actions(v1::ACTION_MOVE_FORWARD);
    v1::StepResponse response;
    EXPECT_EQ(server.stub().Step(&c.context, request, &response).error_code(), grpc::StatusCode::FAILED_PRECONDITION)
        << "not placed yet";
  }
  ASSERT_TRUE(place("a", Corridor()).ok());
  {
    Context c;
    v1::StepRequest request;
    request.set_session_id("a");
    request.add_actions(static_cast<v1::Action>(42));
    v1::StepResponse response;
    status = server.stub().Step(&c.context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("actions[0]"), std::string::npos);
  }
  {
    // Not in the ObjectNav agent's action space: refused in the result, not an error.
    Context c;
    v1::StepRequest request;
    request.set_session_id("a");
    request.add_actions(v1::ACTION_TAKE_OFF);
    v1::StepResponse response;
    ASSERT_TRUE(server.stub().Step(&c.context, request, &response).ok());
    EXPECT_FALSE(response.results(0).executed());
    EXPECT_FALSE(response.results(0).refusal_reason().empty());
  }
  {
    Context c;
    v1::RenderRequest request;
    request.set_session_id("a");
    request.mutable_observation()->add_camera_names("periscope");
    v1::RenderResponse response;
    EXPECT_EQ(server.stub().Render(&c.context, request, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  {
    Context c;
    v1::RenderRequest request;
    request.set_session_id("a");
    request.mutable_observation()->set_rgb_encoding(v1::IMAGE_ENCODING_DEPTH_F32_M);
    v1::RenderResponse response;
    EXPECT_EQ(server.stub().Render(&c.context, request, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    Context c;
    v1::GetShortestPathRequest request;
    request.set_session_id("a");
    request.mutable_start()->set_x_m(std::numeric_limits<double>::infinity());
    v1::GetShortestPathResponse response;
    EXPECT_EQ(server.stub().GetShortestPath(&c.context, request, &response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    // An uploaded GLB names no spaces: a space filter is a bad argument, not an empty answer.
    Context c;
    v1::SampleNavigablePointsRequest request;
    request.set_session_id("a");
    request.set_count(3);
    request.add_space_codes("R101");
    v1::SampleNavigablePointsResponse response;
    status = server.stub().SampleNavigablePoints(&c.context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("R101"), std::string::npos) << status.error_message();
  }
  {
    // An upload that is not a GLB.
    Context c;
    v1::UploadWorldResponse response;
    auto writer = server.stub().UploadWorld(&c.context, &response);
    v1::UploadWorldRequest message;
    message.mutable_header()->mutable_file()->set_file_name("junk.glb");
    message.set_data("glTF but not really");
    writer->Write(message);
    writer->WritesDone();
    EXPECT_EQ(writer->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
}

TEST(SimServiceTest, ClutterAndPlacedObjectsAreListed) {
  Server server;
  const std::string world = UploadSample(server.stub());
  v1::CreateSimSessionRequest request;
  request.set_session_id("clutter");
  request.mutable_world()->set_world_id(world);
  request.set_robot_profile_name("quadruped");
  request.mutable_clutter()->set_enabled(true);
  request.mutable_clutter()->set_layout_seed(4);
  request.mutable_clutter()->set_soft_obstacle_count(1);
  v1::ObjectPlacement* extinguisher = request.add_placements();
  extinguisher->set_category("fire extinguisher");
  *extinguisher->mutable_pose() = Corridor();
  extinguisher->mutable_pose()->mutable_position()->set_x_m(8.5);
  {
    Context c;
    v1::CreateSimSessionResponse response;
    grpc::Status status = server.stub().CreateSimSession(&c.context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.session().clutter().layout_seed(), 4u);
    bool named = false;
    for (const v1::SemanticClass& c : response.session().world().classes()) named |= c.name() == "fire extinguisher";
    EXPECT_TRUE(named) << "object classes are the world's classes";
  }
  v1::ListObjectInstancesResponse all;
  {
    Context c;
    v1::ListObjectInstancesRequest list;
    list.set_session_id("clutter");
    ASSERT_TRUE(server.stub().ListObjectInstances(&c.context, list, &all).ok());
  }
  int windows = 0, columns = 0, soft = 0, generated = 0;
  const v1::ObjectInstance* placed = nullptr;
  for (const v1::ObjectInstance& o : all.instances()) {
    windows += o.category() == "window";
    columns += o.category() == "column";
    soft += o.soft();
    if (o.category() == "window") {
      EXPECT_EQ(o.element().code().substr(0, 1), "W");
    }
    if (o.category() == "fire extinguisher" && std::abs(o.position().x_m() - 8.5) < 0.01) placed = &o;
    generated += o.category() != "window" && o.category() != "column";
  }
  EXPECT_EQ(windows, 39);
  EXPECT_EQ(columns, 60);
  EXPECT_EQ(soft, 1);
  EXPECT_GT(generated, 20);
  ASSERT_NE(placed, nullptr);
  EXPECT_NEAR(placed->position().y_m(), 7.5, 0.01);
  EXPECT_NEAR(placed->bounds().max().z_m(), 0.6, 0.01);
  EXPECT_EQ(placed->storey_index(), 0);
  {
    Context c;
    v1::ListObjectInstancesRequest list;
    list.set_session_id("clutter");
    list.add_categories("fire extinguisher");
    v1::ListObjectInstancesResponse some;
    ASSERT_TRUE(server.stub().ListObjectInstances(&c.context, list, &some).ok());
    ASSERT_GE(some.instances_size(), 1);
    for (const v1::ObjectInstance& o : some.instances()) EXPECT_EQ(o.category(), "fire extinguisher");
  }
  // An unknown category is named.
  request.set_session_id("bad-category");
  request.mutable_clutter()->add_categories("unicorn");
  {
    Context c;
    v1::CreateSimSessionResponse response;
    grpc::Status status = server.stub().CreateSimSession(&c.context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("unicorn"), std::string::npos) << status.error_message();
  }
  request.mutable_clutter()->clear_categories();
  request.mutable_placements(0)->mutable_pose()->mutable_position()->set_x_m(std::nan(""));
  {
    Context c;
    v1::CreateSimSessionResponse response;
    grpc::Status status = server.stub().CreateSimSession(&c.context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("placements[0].pose"), std::string::npos) << status.error_message();
  }
}

}  // namespace
}  // namespace sitenav::sim
