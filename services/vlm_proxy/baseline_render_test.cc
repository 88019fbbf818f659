// The baseline backend on frames the simulator renders of the sample building (issue 5): a robot in a
// classroom, close to the wall whose doorway lies to one side, turns toward the doorway.
#include <cmath>

#include "common/file.h"
#include "gtest/gtest.h"
#include "services/bim_ingest/ingest.h"
#include "services/vlm_proxy/baseline.h"
#include "sim/session.h"

namespace sitenav::vlm {
namespace {

TEST(BaselineOnRenderedFramesTest, TurnsTowardTheDoorway) {
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  auto building = bim::IngestIfc(*ReadFile(SITENAV_SAMPLE_BUILDING), "sample_building.ifc", options);
  ASSERT_TRUE(building.ok()) << building.status();
  auto world = std::make_shared<sim::LoadedWorld>();
  world->world_id = building->world_mesh.sha256_hex();
  world->mesh = *DecodeGlb(building->world_glb);
  sim::SessionConfig config;
  config.session_id = "baseline";
  config.world = world;
  // The quadruped: its camera has no minimum range, so the wall close ahead shows in depth.
  config.profile = *sim::FindRobotProfile("quadruped");
  sim::NavmeshCache navmeshes;
  auto session = sim::SimSession::Create(std::move(config), &navmeshes);
  ASSERT_TRUE(session.ok()) << session.status();

  // Ground-floor doors in the wall between the classrooms (y < 6) and the west corridor (6 < y < 9).
  int tried = 0;
  for (const v1::Door& door : building->building.doors()) {
    if (door.is_open_passage() || door.place().storey_index() != 0) continue;
    const double x = door.position().x_m();
    const double y = door.position().y_m();
    if (std::abs(y - 6.0) > 0.2 || x < 2.0 || x > 18.0) continue;
    for (double side : {-1.0, 1.0}) {
      // In the room, half a metre from the wall (its face at y = 5.9), facing it (north), 0.9 m beside
      // the doorway.
      sim::PlaceRequest place;
      place.pose = sim::Pose{{x + side * 0.9, 5.4, 0.0}, M_PI / 2};
      auto state = (*session)->Place(place);
      if (!state.ok()) continue;  // a column or desk in the way: try the other side
      auto frames = (*session)->Render({}, std::nullopt);
      ASSERT_TRUE(frames.ok()) << frames.status();
      const sim::RenderTargets& images = frames->front().images;
      DepthView depth{images.width_px, images.height_px, images.depth_m, frames->front().camera->hfov_rad};
      DecideActionsInput input;
      input.forward_step_m = 0.3;
      input.turn_angle_deg = 15;
      input.max_actions = 1;
      BaselineContext context;
      context.goal_in_body = Eigen::Vector2d(4.0, 0.0);  // straight ahead, beyond the wall
      context.body_radius_m = 0.28;
      // Without the frame the goal straight ahead says walk; the frame shows the wall.
      ASSERT_EQ(BaselineDecideActions(input, context).actions, std::vector<NavAction>{NavAction::kMoveForward});
      context.depth = depth;
      const DecideActionsAnswer seen = BaselineDecideActions(input, context);
      ASSERT_EQ(seen.actions.size(), 1u) << seen.rationale;
      // Facing north the robot's left is -x: a doorway at smaller x than the robot is on its left.
      const NavAction expected = side > 0 ? NavAction::kTurnLeft : NavAction::kTurnRight;
      EXPECT_EQ(seen.actions[0], expected) << door.place().code() << " side " << side << ": " << seen.rationale;
      ++tried;
    }
  }
  EXPECT_GE(tried, 2) << "no usable pose beside a classroom door";
}

}  // namespace
}  // namespace sitenav::vlm
