// The simulator on a building it gets from the BIM service, both as the real binaries on loopback: the
// sample building is uploaded to sitenav-bim, sitenav-sim (pointed at it with --bim_addr) fetches its
// world mesh for a session, the quadruped walks the corridor and knows which space it is in, and the
// world stays cached when the BIM service is gone.
#include <csignal>
#include <string>

#include "absl/time/time.h"
#include "common/bim_client.h"
#include "common/client.h"
#include "common/file.h"
#include "grpcpp/client_context.h"
#include "grpcpp/create_channel.h"
#include "gtest/gtest.h"
#include "sitenav/v1/bim.grpc.pb.h"
#include "sitenav/v1/sim.grpc.pb.h"
#include "tests/support/service_process.h"

namespace sitenav {
namespace {

using testing::ServiceProcess;

struct Context {
  explicit Context(absl::Duration timeout = absl::Seconds(60)) { SetDeadline(context, timeout); }
  grpc::ClientContext context;
};

std::shared_ptr<grpc::Channel> Connect(const ServiceProcess& process) {
  return grpc::CreateChannel(process.grpc_address(), grpc::InsecureChannelCredentials());
}

// Uploads the sample building in 1 MiB chunks; returns its building id.
std::string UploadSample(v1::BimService::Stub& bim) {
  auto bytes = ReadFile(SITENAV_SAMPLE_BUILDING);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  if (!bytes.ok()) return "";
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  auto result = UploadIfc(bim, *bytes, "sample_building.ifc", options, 1 << 20, absl::Seconds(60));
  EXPECT_TRUE(result.ok()) << result.status();
  return result.ok() ? result->building().building_id() : "";
}

grpc::Status CreateSession(v1::SimService::Stub& sim, const std::string& session_id, const std::string& building_id,
                           const std::string& profile, v1::CreateSimSessionResponse* response) {
  Context c(absl::Seconds(120));
  v1::CreateSimSessionRequest request;
  request.set_session_id(session_id);
  request.mutable_world()->set_building_id(building_id);
  request.set_robot_profile_name(profile);
  request.set_seed(7);
  return sim.CreateSimSession(&c.context, request, response);
}

TEST(BimSimProcessesTest, SessionOnAnIngestedBuilding) {
  ServiceProcess bim;
  ASSERT_TRUE(bim.Start("sitenav-bim").ok()) << bim.Stderr();
  auto bim_stub = v1::BimService::NewStub(Connect(bim));
  const std::string building_id = UploadSample(*bim_stub);
  ASSERT_FALSE(building_id.empty());

  ServiceProcess sim;
  ASSERT_TRUE(sim.Start("sitenav-sim", {"--bim_addr=" + bim.grpc_address()}).ok()) << sim.Stderr();
  auto sim_stub = v1::SimService::NewStub(Connect(sim));

  v1::CreateSimSessionResponse created;
  grpc::Status status = CreateSession(*sim_stub, "walk", building_id, "quadruped", &created);
  ASSERT_TRUE(status.ok()) << status.error_message() << "\n" << sim.Stderr();
  EXPECT_EQ(created.session().world().building_id(), building_id);
  EXPECT_GT(created.session().world().triangle_count(), 1000u);
  EXPECT_GT(created.session().navmesh().navigable_area_m2(), 1000);

  // The west end of the ground floor corridor, facing east along it.
  {
    Context c;
    v1::PlaceRobotRequest request;
    request.set_session_id("walk");
    request.mutable_pose()->mutable_position()->set_x_m(4.0);
    request.mutable_pose()->mutable_position()->set_y_m(7.5);
    request.mutable_pose()->mutable_orientation()->set_w(1.0);
    v1::PlaceRobotResponse response;
    status = sim_stub->PlaceRobot(&c.context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.state().storey_index(), 0);
    EXPECT_EQ(response.state().space_code().substr(0, 2), "H1") << response.state().space_code();
  }
  v1::StepResponse stepped;
  {
    Context c;
    v1::StepRequest request;
    request.set_session_id("walk");
    for (int i = 0; i < 8; ++i) request.add_actions(v1::ACTION_MOVE_FORWARD);
    request.mutable_observation()->set_rgb_encoding(v1::IMAGE_ENCODING_JPEG);
    request.set_include_ground_truth(true);
    status = sim_stub->Step(&c.context, request, &stepped);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  ASSERT_EQ(stepped.results_size(), 8);
  for (const v1::ActionResult& result : stepped.results()) EXPECT_FALSE(result.collided());
  const double step_m = created.session().profile().action_space().forward_step_m();
  EXPECT_NEAR(stepped.state().pose().position().x_m(), 4.0 + 8 * step_m, 0.02);
  EXPECT_EQ(stepped.state().space_code().substr(0, 2), "H1");
  ASSERT_GT(stepped.observation().frames_size(), 0);
  EXPECT_TRUE(stepped.observation().frames(0).has_rgb());  // seed 000's quadruped sees RGB only
  ASSERT_GT(stepped.ground_truth_size(), 0);
  EXPECT_GT(stepped.ground_truth(0).visible_size(), 0);

  // An id the BIM service does not know is NOT_FOUND, passed through with the building id.
  {
    v1::CreateSimSessionResponse response;
    status = CreateSession(*sim_stub, "unknown", std::string(64, 'a'), "quadruped", &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND) << status.error_message();
    EXPECT_NE(status.error_message().find(std::string(64, 'a')), std::string::npos) << status.error_message();
  }

  // With the BIM service gone, the fetched world is still there for another session.
  bim.Signal(SIGTERM);
  ASSERT_EQ(bim.WaitForExit(absl::Seconds(10)), 0);
  v1::CreateSimSessionResponse second;
  status = CreateSession(*sim_stub, "again", building_id, "objectnav_agent", &second);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(second.session().world().world_id(), created.session().world().world_id());

  // Another building cannot be fetched now: UNAVAILABLE at once, not a wait for the download deadline.
  {
    v1::CreateSimSessionResponse response;
    const absl::Time start = absl::Now();
    status = CreateSession(*sim_stub, "offline", std::string(64, 'b'), "quadruped", &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
    EXPECT_LT(absl::Now() - start, absl::Seconds(10));
  }
  sim.Signal(SIGTERM);
  EXPECT_EQ(sim.WaitForExit(absl::Seconds(10)), 0);
}

}  // namespace
}  // namespace sitenav
