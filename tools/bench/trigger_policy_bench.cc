// The trigger policies of seed 002's ablation (table I) on a scripted land-air run, through the real
// services: TriggerService over gRPC asks VlmService over gRPC, whose OpenAI-compatible backend is the
// loopback fake server answering after 3 s (seed 002's cloud latency, "e.g., 3 s").
//
//   build/bin/trigger_policy_bench [--latency_s=3]
//
// The scene: a straight corridor, start at x = 0, goal at x = 12 m, a curtain across it at x = 6 m. The
// robot (seed 002's land-air robot, table II powers) drives at 1 m/s; the local planner replans every 4 m
// (at x = 0, 4, 8) over a 5 m horizon in which its depth map sees the curtain as an obstacle until a
// traversable verdict clears it (eq. 4: within d_clear of the camera). A planned flight keeps 1.5 m from
// the obstacle: take-off 1.2 m up in 2 s, cruise 3 m at 0.6 m/s, landing in 2 s. The fake VLM says "soft"
// (C_k >= 0.9) in every frame that shows the curtain, "unknown" in the others. The robot reports its
// progress to the trigger, which keeps the time, energy and distance per mode printed below.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "absl/time/clock.h"
#include "common/client.h"
#include "common/image_proto.h"
#include "grpcpp/client_context.h"
#include "opencv2/core.hpp"
#include "services/mode_decision/trigger_service.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/vlm_service.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/in_process_server.h"

namespace {

using namespace sitenav;  // NOLINT: a benchmark's main file

// The scripted scene and robot.
constexpr double kGoalX = 12.0;
constexpr double kCurtainX = 6.0;
constexpr double kReplanEveryM = 4.0;
constexpr double kHorizonM = 5.0;
constexpr double kLandSpeed = 1.0;
constexpr double kClearanceM = 1.5;  // flight starts / ends this far from the obstacle
constexpr double kFlightAltitudeM = 1.2;
constexpr double kClimbTimeS = 2.0;
constexpr double kAirSpeed = 0.6;
constexpr double kCameraHeightM = 0.3;
constexpr double kDClearM = 3.5;

struct Outcome {
  std::string policy;
  v1::TriggerSession session;
  double episode_time_s = 0;
};

// What the robot's world knows: whether the curtain is still an obstacle in the map.
struct Scene {
  bool curtain_in_map = true;

  // The curtain is within the planning horizon ahead: the camera sees it.
  static bool InView(double x) { return x < kCurtainX && kCurtainX - x <= kHorizonM; }
  // ... and the map still holds it as an obstacle: the planner goes over it.
  bool CurtainAhead(double x) const { return curtain_in_map && InView(x); }

  // The local planner's candidate from x over the horizon: on the ground, or climbing over the curtain.
  v1::Trajectory Candidate(double x) const {
    v1::Trajectory t;
    v1::TrajectorySegment* segment = t.add_segments();
    const double up = kCurtainX - kClearanceM, down = kCurtainX + kClearanceM;
    for (double s = x; s <= std::min(x + kHorizonM, kGoalX) + 1e-9; s += 0.25) {
      double altitude = 0;
      if (CurtainAhead(x) && s > up && s < down) altitude = kFlightAltitudeM * std::min(1.0, std::min(s - up, down - s) / 0.5);
      v1::TrajectorySample* sample = segment->add_samples();
      sample->mutable_position()->set_x_m(s);
      sample->mutable_position()->set_z_m(altitude);
      sample->set_altitude_m(altitude);
      sample->set_time_s(s - x);
    }
    return t;
  }
};

class Robot {
 public:
  Robot(v1::TriggerService::Stub* stub, std::string session) : stub_(stub), session_(std::move(session)) {}

  void Drive(double to_x) {
    if (to_x <= x_) return;
    Advance(v1::LOCOMOTION_MODE_LAND, (to_x - x_) / kLandSpeed, to_x - x_);
    x_ = to_x;
  }
  // Take-off at x, cruise to `to_x`, land there.
  void FlyTo(double to_x) {
    Advance(v1::LOCOMOTION_MODE_AIR, kClimbTimeS, kFlightAltitudeM);
    Advance(v1::LOCOMOTION_MODE_AIR, (to_x - x_) / kAirSpeed, to_x - x_);
    Advance(v1::LOCOMOTION_MODE_LAND, kClimbTimeS, kFlightAltitudeM);
    x_ = to_x;
  }
  void Brake(double seconds) { t_ += seconds; }

  double x() const { return x_; }
  double t() const { return t_; }

  v1::TriggerSession Report(v1::LocomotionMode mode, double distance_m) {
    v1::ReportProgressRequest r;
    r.set_session_id(session_);
    r.set_step_index(++step_);
    r.set_episode_time_s(t_);
    r.set_mode(mode);
    r.set_distance_m(distance_m);
    r.set_resumed_driving(true);
    r.mutable_pose()->mutable_position()->set_x_m(x_);
    for (int i = 0; i < 3; ++i) *r.add_frames() = Frame(step_ * 3 + i);
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    v1::ReportProgressResponse response;
    grpc::Status status = stub_->ReportProgress(&context, r, &response);
    if (!status.ok()) Fail("ReportProgress", status);
    return response.session();
  }

  static void Fail(const char* what, const grpc::Status& status) {
    std::fprintf(stderr, "%s: %s\n", what, status.error_message().c_str());
    std::exit(1);
  }

 private:
  void Advance(v1::LocomotionMode mode, double seconds, double distance_m) {
    t_ += seconds;
    Report(mode, distance_m);
  }

  // A small camera frame, different each time (the model sees a sequence).
  static v1::Image Frame(int index) {
    cv::Mat bgr(96, 128, CV_8UC3, cv::Scalar(40 + index % 50, 90, 140));
    return *MatToImage(bgr, v1::IMAGE_ENCODING_JPEG, 85);
  }

  v1::TriggerService::Stub* stub_;
  std::string session_;
  double x_ = 0;
  double t_ = 0;
  uint32_t step_ = 0;
};

Outcome Run(v1::TriggerService::Stub* stub, v1::TriggerPolicy policy, std::atomic<bool>* curtain_in_view) {
  const std::string id = v1::TriggerPolicy_Name(policy).substr(std::strlen("TRIGGER_POLICY_"));
  v1::CreateTriggerSessionRequest create;
  create.set_session_id(id);
  create.mutable_config()->set_policy(policy);
  create.mutable_config()->mutable_oitt()->set_d_clear_m(kDClearM);
  v1::CreateTriggerSessionResponse created;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(10));
    grpc::Status status = stub->CreateTriggerSession(&context, create, &created);
    if (!status.ok()) Robot::Fail("CreateTriggerSession", status);
  }

  Scene scene;
  Robot robot(stub, id);
  robot.Report(v1::LOCOMOTION_MODE_LAND, 0);
  auto evaluate = [&](const v1::Trajectory& candidate) {
    v1::EvaluateTrajectoryRequest r;
    r.set_session_id(id);
    *r.mutable_candidate() = candidate;
    r.mutable_camera_position()->set_x_m(robot.x());
    r.mutable_camera_position()->set_z_m(kCameraHeightM);
    r.set_episode_time_s(robot.t());
    curtain_in_view->store(Scene::InView(robot.x()));
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(60));
    v1::EvaluateTrajectoryResponse d;
    grpc::Status status = stub->EvaluateTrajectory(&context, r, &d);
    if (!status.ok()) Robot::Fail("EvaluateTrajectory", status);
    robot.Brake(d.braked_time_s());  // the robot stood still while the VLM worked
    return d;
  };

  while (robot.x() < kGoalX - 1e-9) {
    v1::EvaluateTrajectoryResponse d = evaluate(scene.Candidate(robot.x()));
    if (d.replan_required()) {
      // What MappingService.ApplyTraversability does to the curtain: free within d_clear of the camera.
      const v1::Point3& cam = d.map_update().camera_position();
      if (std::hypot(kCurtainX - cam.x_m(), kCameraHeightM - cam.z_m()) <= d.map_update().d_clear_m()) {
        scene.curtain_in_map = false;
      }
      d = evaluate(scene.Candidate(robot.x()));
    }
    const double next = std::min(robot.x() + kReplanEveryM, kGoalX);
    if (d.decided_mode() == v1::LOCOMOTION_MODE_AIR && scene.CurtainAhead(robot.x())) {
      robot.Drive(kCurtainX - kClearanceM);
      robot.FlyTo(kCurtainX + kClearanceM);
      scene.curtain_in_map = false;  // behind the robot now
    }
    robot.Drive(std::max(next, robot.x()));
  }
  return {id, robot.Report(v1::LOCOMOTION_MODE_LAND, 0), robot.t()};
}

double ModeDistance(const v1::TriggerSession& s, v1::LocomotionMode mode) {
  for (const v1::ModeUsage& m : s.energy().modes()) {
    if (m.mode() == mode) return m.distance_m();
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  double latency_s = 3.0;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--latency_s=", 12) == 0) latency_s = std::atof(argv[i] + 12);
  }

  // The model: after `latency_s`, "soft" in every frame when the curtain is in view, else "unknown".
  auto fake = testing::FakeOpenAiServer::Start();
  if (!fake.ok()) {
    std::fprintf(stderr, "fake server: %s\n", fake.status().ToString().c_str());
    return 1;
  }
  std::atomic<bool> curtain_in_view{false};
  (*fake)->SetHandler([&](const testing::RecordedRequest&) {
    testing::FakeReply reply = testing::FakeReply::Completion(
        curtain_in_view.load()
            ? R"({"frames": [{"frame": 0, "obstacle": "soft", "confidence": 0.92, "note": "fabric curtain"},
                 {"frame": 1, "obstacle": "soft", "confidence": 0.95}, {"frame": 2, "obstacle": "soft", "confidence": 0.9}]})"
            : R"({"frames": [{"frame": 0, "obstacle": "unknown", "confidence": 0.8},
                 {"frame": 1, "obstacle": "unknown", "confidence": 0.8}, {"frame": 2, "obstacle": "unknown", "confidence": 0.7}]})");
    reply.delay = absl::Seconds(latency_s);
    return reply;
  });

  vlm::VlmServiceOptions vlm_options;
  vlm_options.prompt_dir = vlm::DefaultPromptDir();
  vlm_options.base_url = (*fake)->base_url();
  vlm_options.model = "align-ds-v";
  vlm::VlmServiceImpl vlm_service(vlm_options);
  if (absl::Status open = vlm_service.Open(); !open.ok()) {
    std::fprintf(stderr, "VLM proxy: %s\n", open.ToString().c_str());
    return 1;
  }
  testing::InProcessServer vlm_server({&vlm_service});
  trigger::TriggerServiceImpl trigger_service(
      {}, std::make_unique<trigger::VlmTraversabilityJudge>(*NewChannel(vlm_server.address())), nullptr);
  testing::InProcessServer trigger_server({&trigger_service});
  auto stub = v1::TriggerService::NewStub(trigger_server.channel());

  std::printf("trigger_policy_bench: corridor %.0f m, curtain at %.0f m, replanning every %.0f m, VLM latency %.1f s\n",
              kGoalX, kCurtainX, kReplanEveryM, latency_s);
  std::vector<Outcome> runs;
  for (v1::TriggerPolicy p :
       {v1::TRIGGER_POLICY_GEOMETRIC, v1::TRIGGER_POLICY_CONTINUOUS, v1::TRIGGER_POLICY_EVENT_TRIGGERED}) {
    runs.push_back(Run(stub.get(), p, &curtain_in_view));
  }

  std::printf("\n%-16s %8s %10s %8s %9s %9s %8s %9s\n", "policy", "time_s", "energy_J", "land_m", "flight_m",
              "vlm_calls", "switches", "braked_s");
  for (const Outcome& o : runs) {
    const v1::TriggerSession& s = o.session;
    double braked = 0;
    for (const v1::StateDuration& d : s.state_durations()) {
      if (d.state() == v1::TRIGGER_STATE_BRAKING || d.state() == v1::TRIGGER_STATE_AWAITING_VERDICT) braked += d.duration_s();
    }
    std::printf("%-16s %8.1f %10.1f %8.1f %9.1f %9llu %8u %9.1f\n", o.policy.c_str(), s.episode_time_s(),
                s.energy().total_energy_j(), ModeDistance(s, v1::LOCOMOTION_MODE_LAND),
                ModeDistance(s, v1::LOCOMOTION_MODE_AIR), static_cast<unsigned long long>(s.counters().vlm_calls()),
                s.energy().mode_switches(), braked);
  }
  const v1::TriggerSession& geometric = runs[0].session;
  const v1::TriggerSession& continuous = runs[1].session;
  const v1::TriggerSession& event = runs[2].session;
  std::printf("\nseed 002 table I:  geometric 14.2 s 5797 J | continuous 20.4 s 865 J | DS-LABRNav 12.9 s 808 J\n");
  std::printf("time continuous / event-triggered: %.2fx (seed 002: 20.4 / 12.9 = 1.58x)\n",
              continuous.episode_time_s() / event.episode_time_s());
  std::printf("energy event-triggered / geometric: %.2f (seed 002: 0.14), continuous / event: %.2f (seed: 1.07)\n",
              event.energy().total_energy_j() / geometric.energy().total_energy_j(),
              continuous.energy().total_energy_j() / event.energy().total_energy_j());
  const bool direction = event.counters().vlm_calls() < continuous.counters().vlm_calls() &&
                         event.energy().total_energy_j() < continuous.energy().total_energy_j() &&
                         event.energy().total_energy_j() < geometric.energy().total_energy_j() &&
                         event.episode_time_s() < continuous.episode_time_s() &&
                         event.episode_time_s() < geometric.episode_time_s();
  std::printf("direction of table I (event-triggered: fewer VLM calls than continuous, least energy, fastest): %s\n",
              direction ? "yes" : "NO");
  return direction ? 0 : 2;
}
