#include "services/orchestrator/object_search_policy.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/call_queue.h"
#include "services/orchestrator/detector.h"
#include "services/orchestrator/expert_agent.h"

namespace sitenav::orchestrator {
namespace {

constexpr double kPi = 3.14159265358979323846;
// A waypoint closer than this (XY) counts as reached, in metres.
constexpr double kReachedM = 0.5;
// A frontier within this of the pursued one is the same frontier, moved as the map grew, in metres.
constexpr double kSameFrontierM = 1.0;
// The value-map agent switches frontiers only for one this much more valuable (VLFM-like hysteresis).
constexpr double kSwitchMargin = 0.1;
// Steps spent on one waypoint before it is given up (blocked by clutter the navmesh does not know).
constexpr uint32_t kWaypointStepLimit = 80;
// Steps spent approaching a detection before stopping where the robot is.
constexpr uint32_t kApproachStepLimit = 120;
// The approach stops this fraction of the success distance from the detected point.
constexpr double kStopFraction = 0.6;
// Candidates tried for a path per waypoint choice.
constexpr int kPathAttempts = 6;
// While a frontier is pursued, the frontiers are recomputed every this many steps (GetFrontiers rebuilds
// the floor's grid: the costliest call of a step); a reached or dropped waypoint recomputes them at once.
constexpr uint32_t kFrontierRefreshSteps = 4;
// Largest pixel stride of the depth frames given to the map.
constexpr uint32_t kMaxDepthStride = 4;
// Frames whose map writes may wait behind the running one: how far the control loop may run ahead of the
// mapping between two reads of the map.
constexpr size_t kMaxQueuedFrames = 2;

using PolicyActions = std::vector<v1::Action>;

// The depth pixel stride whose rays still land at most one voxel apart at `max_range_m` (pixel footprint
// there: range / fx): finer rays than the map's cells only cost integration time.
uint32_t DepthStride(const v1::CameraIntrinsics& k, double voxel_m, double max_range_m) {
  if (k.fx_px() <= 0 || voxel_m <= 0 || max_range_m <= 0) return 1;
  const double footprint_m = max_range_m / std::max(k.fx_px(), k.fy_px());
  return static_cast<uint32_t>(std::clamp(std::floor(voxel_m / footprint_m), 1.0, double(kMaxDepthStride)));
}

// Every `stride`-th pixel of a DEPTH_U16_MM frame (others are passed as they are), intrinsics scaled to
// match the mapping's convention: pixel index u looks along (u - cx) / fx.
void DecimateDepth(uint32_t stride, v1::CameraFrame* frame) {
  const v1::Image& depth = frame->depth();
  const uint32_t w = depth.width_px(), h = depth.height_px();
  if (stride <= 1 || depth.encoding() != v1::IMAGE_ENCODING_DEPTH_U16_MM || depth.data().size() != 2ull * w * h) {
    return;
  }
  const uint32_t w2 = (w + stride - 1) / stride, h2 = (h + stride - 1) / stride;
  std::string data(2ull * w2 * h2, '\0');
  for (uint32_t r = 0; r < h2; ++r) {
    for (uint32_t c = 0; c < w2; ++c) {
      std::memcpy(&data[2ull * (r * w2 + c)], &depth.data()[2ull * (r * stride * w + c * stride)], 2);
    }
  }
  v1::Image* out = frame->mutable_depth();
  out->set_width_px(w2);
  out->set_height_px(h2);
  out->set_data(std::move(data));
  v1::CameraIntrinsics* k = frame->mutable_intrinsics();
  k->set_width_px(w2);
  k->set_height_px(h2);
  k->set_fx_px(k->fx_px() / stride);
  k->set_fy_px(k->fy_px() / stride);
  k->set_cx_px(k->cx_px() / stride);
  k->set_cy_px(k->cy_px() / stride);
}

double Heading(const v1::Pose3& pose) {
  const Eigen::Vector3d forward = FromProto(pose.orientation()) * Eigen::Vector3d::UnitX();
  return std::atan2(forward.y(), forward.x());
}

double DistanceXy(const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return (a - b).head<2>().norm(); }

// expert_agent.h's DiscreteAction in declaration order.
v1::Action ToAction(DiscreteAction action) {
  constexpr v1::Action kActions[] = {v1::ACTION_MOVE_FORWARD, v1::ACTION_TURN_LEFT, v1::ACTION_TURN_RIGHT,
                                     v1::ACTION_STOP};
  return kActions[static_cast<int>(action)];
}

// Something the agent may head for: a frontier midpoint or a closed openable object.
struct Waypoint {
  Eigen::Vector3d point;
  double value = 0.0;
  double distance_m = 0.0;
  uint32_t object_id = 0;  // 0 = a frontier
  uint32_t steps = 0;      // spent on it so far
};

class ObjectSearchPolicy final : public Policy {
 public:
  ObjectSearchPolicy(const v1::AgentSpec& agent, v1::TaskKind task) : agent_(agent), task_(task) {
    value_source_ = agent.exploration().value_source();
    if (agent.kind() == v1::AGENT_KIND_FRONTIER) {
      value_source_ = v1::FRONTIER_VALUE_SOURCE_NONE;
    } else if (value_source_ == v1::FRONTIER_VALUE_SOURCE_UNSPECIFIED) {
      value_source_ = Interactive() ? v1::FRONTIER_VALUE_SOURCE_INTEGRATED : v1::FRONTIER_VALUE_SOURCE_SCENE_TARGET;
    }
  }

  ~ObjectSearchPolicy() override { CloseMap(); }

  absl::Status Start(EpisodeContext& episode) override {
    target_ = episode.spec().object_category();
    if (target_.empty()) {
      return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                            "spec.object_category: required by the frontier and value-map agents");
    }
    if (!episode.services().mapping) {
      return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                            "the frontier and value-map agents need the mapping service");
    }
    SITENAV_RETURN_IF_ERROR(ReadSession(episode));
    SITENAV_RETURN_IF_ERROR(OpenMap(episode));
    const double turn = episode.profile().action_space().turn_angle_rad();
    if (!agent_.exploration().skip_initial_turn() && turn > 0) {
      turns_left_ = static_cast<uint32_t>(std::ceil(2 * kPi / turn - 1e-6));
    }
    v1::RenderRequest request;
    request.set_session_id(episode.episode_id());
    *request.mutable_observation() = observe_;
    request.set_include_ground_truth(true);
    v1::RenderResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("sim", "Render", *episode.services().sim, &v1::SimService::StubInterface::Render,
                                         request, &response, episode.services().call_timeout));
    return Observe(episode, response.observation(), response.ground_truth());
  }

  absl::StatusOr<PolicyActions> Next(EpisodeContext& episode) override {
    absl::StatusOr<PolicyActions> actions = Decide(episode);
    if (!actions.ok() || episode.cancelled()) {
      // The episode ends FAILED or CANCELLED: no task failure mode.
      episode.result()->set_failure_mode(v1::FAILURE_MODE_UNSPECIFIED);
    }
    return actions;
  }

 private:
  bool Interactive() const { return task_ == v1::TASK_KIND_INTERACTIVE_OBJECT_NAV; }
  bool Ranked() const { return value_source_ != v1::FRONTIER_VALUE_SOURCE_NONE; }
  double FloorZ(const EpisodeContext& episode) const { return episode.state().pose().position().z_m(); }
  Eigen::Vector3d Here(const EpisodeContext& episode) const { return FromProto(episode.state().pose().position()); }

  // The world's object categories, the navigation camera and (interactive) which instances open.
  absl::Status ReadSession(EpisodeContext& episode) {
    v1::GetSimSessionRequest request;
    request.set_session_id(episode.episode_id());
    v1::GetSimSessionResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("sim", "GetSimSession", *episode.services().sim,
                                         &v1::SimService::StubInterface::GetSimSession, request, &response,
                                         episode.services().call_timeout));
    for (const v1::SemanticClass& c : response.session().world().classes()) {
      if (c.is_object_category()) object_categories_.push_back(c.name());
    }
    const v1::CameraSpec* camera = nullptr;
    for (const v1::CameraSpec& c : episode.profile().cameras()) {
      const bool depth = std::find(c.modalities().begin(), c.modalities().end(), v1::MODALITY_DEPTH) != c.modalities().end();
      if (!c.recording_only() && depth) {
        camera = &c;
        break;
      }
    }
    if (camera == nullptr) {
      return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE,
                            absl::StrCat("robot profile ", episode.profile().name(), ": no depth camera to map with"));
    }
    camera_ = *camera;
    observe_.add_camera_names(camera_.name());
    observe_.add_modalities(v1::MODALITY_DEPTH);
    observe_.set_depth_encoding(v1::IMAGE_ENCODING_DEPTH_U16_MM);  // DecimateDepth's input
    use_vlm_ = Ranked() && episode.services().vlm != nullptr;
    if (use_vlm_) {
      observe_.add_modalities(v1::MODALITY_RGB);
      observe_.set_rgb_encoding(v1::IMAGE_ENCODING_JPEG);
    }
    const auto& classes = response.session().world().classes();
    absl::StatusOr<std::unique_ptr<TargetDetector>> detector =
        MakeTargetDetector(agent_.detector(), target_, episode.spec().seed(), {classes.begin(), classes.end()},
                           episode.services().vlm ? VlmDetectCall(episode) : DetectTargetCall());
    if (!detector.ok()) {
      return episode.Failed(v1::EPISODE_ERROR_REASON_INVALID_EPISODE, std::string(detector.status().message()));
    }
    detector_ = std::move(*detector);
    AddDetectorModalities();
    if (Interactive()) {
      v1::ListObjectInstancesRequest list;
      list.set_session_id(episode.episode_id());
      v1::ListObjectInstancesResponse instances;
      SITENAV_RETURN_IF_ERROR(episode.Call("sim", "ListObjectInstances", *episode.services().sim,
                                           &v1::SimService::StubInterface::ListObjectInstances, list, &instances,
                                           episode.services().call_timeout));
      for (const v1::ObjectInstance& i : instances.instances()) {
        if (i.openable() && !i.is_open()) closed_.insert(i.instance_id());
      }
    }
    return absl::OkStatus();
  }

  // DetectTarget through the episode (deadline, cancellation, call record) with agent.vlm's backend.
  DetectTargetCall VlmDetectCall(EpisodeContext& episode) {
    return [this, &episode](v1::DetectTargetRequest& request) -> absl::StatusOr<v1::DetectTargetResponse> {
      v1::VlmCallOptions* options = request.mutable_options();
      options->set_backend(agent_.vlm().backend());
      if (agent_.vlm().has_temperature()) options->set_temperature(agent_.vlm().temperature());
      options->set_episode_id(episode.episode_id());
      options->set_step_index(episode.steps_done());
      v1::DetectTargetResponse response;
      SITENAV_RETURN_IF_ERROR(episode.Call("vlm", "DetectTarget", *episode.services().vlm,
                                           &v1::VlmService::StubInterface::DetectTarget, request, &response,
                                           episode.services().vlm_timeout));
      episode.RecordVlmCall(response.call());
      return response;
    };
  }

  // The images the detector reads, rendered with every step.
  void AddDetectorModalities() {
    for (const v1::Modality m : detector_->Modalities()) {
      if (std::find(observe_.modalities().begin(), observe_.modalities().end(), m) == observe_.modalities().end()) {
        observe_.add_modalities(m);
      }
      if (m == v1::MODALITY_RGB) observe_.set_rgb_encoding(v1::IMAGE_ENCODING_JPEG);
    }
  }

  absl::Status OpenMap(EpisodeContext& episode) {
    v1::CreateMapSessionRequest request;
    request.set_session_id(episode.episode_id());
    *request.mutable_config() = agent_.exploration().map();
    v1::CreateMapSessionResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("mapping", "CreateMapSession", *episode.services().mapping,
                                         &v1::MappingService::StubInterface::CreateMapSession, request, &response,
                                         episode.services().call_timeout));
    mapping_ = episode.services().mapping;
    map_id_ = episode.episode_id();
    map_timeout_ = episode.services().call_timeout;
    return absl::OkStatus();
  }

  void CloseMap() {
    map_writes_.Abandon();  // their outcome no longer matters
    if (!mapping_) return;
    grpc::ClientContext context;
    SetDeadline(context, map_timeout_);
    v1::DeleteMapSessionRequest request;
    request.set_session_id(map_id_);
    request.set_allow_missing(true);
    v1::DeleteMapSessionResponse response;
    // An outage here leaves the session to the mapping service's own bound; the result stands.
    (void)mapping_->DeleteMapSession(&context, request, &response);
    mapping_.reset();
  }

  // ---------------------------------------------------------------------------------------------------
  // Perception: map, detector, value map.

  absl::Status Observe(EpisodeContext& episode, const v1::Observation& observation,
                       const google::protobuf::RepeatedPtrField<v1::FrameGroundTruth>& ground_truth) {
    const v1::CameraFrame* frame = nullptr;
    for (const v1::CameraFrame& f : observation.frames()) {
      if (f.camera_name() == camera_.name()) frame = &f;
    }
    if (frame == nullptr) {
      return episode.Failed(v1::EPISODE_ERROR_REASON_DOWNSTREAM_ERROR,
                            absl::StrCat("sim observation: no frame of camera ", camera_.name()));
    }
    v1::CameraFrame depth_only = *frame;
    depth_only.clear_rgb();
    depth_only.clear_semantic();  // the detector's
    depth_only.clear_instance();
    const double voxel_m = agent_.exploration().map().has_resolution_m() ? agent_.exploration().map().resolution_m() : 0.05;
    DecimateDepth(DepthStride(frame->intrinsics(), voxel_m, camera_.max_depth_m() > 0 ? camera_.max_depth_m() : 5.0),
                  &depth_only);
    v1::FrameGroundTruth truth;
    for (const v1::FrameGroundTruth& g : ground_truth) {
      if (g.camera_name() == camera_.name()) truth = g;
    }
    for (const v1::VisibleInstance& v : truth.visible()) {
      if (detector_->Detectable(v)) episode.result()->mutable_metrics()->set_target_seen(true);
    }
    SITENAV_ASSIGN_OR_RETURN(const std::vector<TargetDetection> detections, detector_->Detect(*frame, truth));
    episode.pending_step()->set_target_detected(!detections.empty());
    for (const TargetDetection& d : detections) {
      // Goal navigation (seed 001 3.2.2): lock on the largest detection; refresh it when seen again. A
      // detection beyond the depth range cannot be placed (its depth is clipped): it only raises relevance.
      if (!InDepthRange(d.instance)) continue;
      if (!locked_ || locked_->instance.instance_id() == d.instance.instance_id()) {
        if (!locked_ || d.instance.pixel_count() >= locked_->instance.pixel_count()) {
          locked_ = d;
          goal_ = Localize(episode, *frame, d.instance);
        }
      }
    }
    if (Ranked()) {
      SITENAV_ASSIGN_OR_RETURN(const double score, Relevance(episode, *frame, truth));
      SITENAV_RETURN_IF_ERROR(
          UpdateValue(episode, depth_only, frame->intrinsics(), v1::VALUE_LAYER_SCENE_TARGET, score, nullptr));
      for (const v1::VisibleInstance& v : truth.visible()) {
        if (!closed_.count(v.instance_id()) || v.pixel_count() < detector_->min_pixel_count()) continue;
        // VLION's object-target layer: the proxy has no patch scores yet, so the frame's score is used.
        SITENAV_RETURN_IF_ERROR(
            UpdateValue(episode, depth_only, frame->intrinsics(), v1::VALUE_LAYER_OBJECT_TARGET, score, &v));
      }
    }
    for (const v1::VisibleInstance& v : truth.visible()) {
      if (closed_.count(v.instance_id()) && v.pixel_count() >= detector_->min_pixel_count() && InDepthRange(v)) {
        objects_[v.instance_id()] = Localize(episode, *frame, v);
      }
    }
    // Provisional failure mode, kept right if the step budget ends the episode before the next step.
    episode.result()->set_failure_mode(ProvisionalFailure(episode));
    // Last, and in the background (map_writes_): the frame's value updates, then its integration (the
    // value layers read the frame only, not the occupancy). The control loop goes on (the next decision,
    // the next simulator step) and waits for the writes only when it reads the map.
    auto writes = std::make_shared<FrameWrites>();
    writes->value_updates = std::move(value_updates_);
    value_updates_.clear();
    for (size_t i = 0; i < writes->value_updates.size(); ++i) {
      writes->value_contexts.push_back(std::make_unique<grpc::ClientContext>());
      episode.Prepare(*writes->value_contexts.back(), episode.services().call_timeout);
    }
    writes->request.set_session_id(map_id_);
    *writes->request.mutable_frame() = std::move(depth_only);
    writes->request.set_floor_z_m(FloorZ(episode));
    writes->request.set_episode_time_s(observation.sim_time_s());
    episode.Prepare(writes->context, episode.services().call_timeout);
    return Checked(episode, map_writes_.Push([writes, mapping = episode.services().mapping]() -> CallOutcome {
      for (size_t i = 0; i < writes->value_updates.size(); ++i) {
        v1::UpdateValueMapResponse response;
        grpc::Status status = mapping->UpdateValueMap(writes->value_contexts[i].get(), writes->value_updates[i], &response);
        if (!status.ok()) return {"UpdateValueMap", std::move(status)};
      }
      v1::IntegrateDepthResponse response;
      return {"IntegrateDepth", mapping->IntegrateDepth(&writes->context, writes->request, &response)};
    }));
  }

  // One frame's map writes, queued on map_writes_.
  struct FrameWrites {
    std::vector<v1::UpdateValueMapRequest> value_updates;
    std::vector<std::unique_ptr<grpc::ClientContext>> value_contexts;
    grpc::ClientContext context;
    v1::IntegrateDepthRequest request;
  };

  // A failed map write is the episode's error.
  absl::Status Checked(EpisodeContext& episode, const std::optional<CallOutcome>& failed) {
    if (failed) return episode.CallFailed("mapping", failed->what, failed->status);
    return absl::OkStatus();
  }

  // Waits for the queued map writes (before reading the map).
  absl::Status AwaitIntegration(EpisodeContext& episode) { return Checked(episode, map_writes_.Drain()); }

  v1::FailureMode ProvisionalFailure(EpisodeContext& episode) const {
    if (locked_) return locked_->false_positive ? v1::FAILURE_MODE_FALSE_POSITIVE : v1::FAILURE_MODE_UNSPECIFIED;
    return episode.result()->metrics().target_seen() ? v1::FAILURE_MODE_FALSE_NEGATIVE
                                                     : v1::FAILURE_MODE_NOT_ENCOUNTERED;
  }

  bool InDepthRange(const v1::VisibleInstance& v) const {
    return v.min_depth_m() > 0 && (camera_.max_depth_m() <= 0 || v.min_depth_m() < camera_.max_depth_m() - 0.05);
  }

  // The instance's box centre at its nearest depth, in the world at floor height.
  Eigen::Vector3d Localize(const EpisodeContext& episode, const v1::CameraFrame& frame,
                           const v1::VisibleInstance& v) const {
    const v1::CameraIntrinsics& k = frame.intrinsics();
    const double u = 0.5 * (v.box().x_min_px() + v.box().x_max_px());
    const double r = 0.5 * (v.box().y_min_px() + v.box().y_max_px());
    const double depth = v.min_depth_m();  // InDepthRange
    const Eigen::Vector3d in_camera((u - k.cx_px()) / k.fx_px() * depth, (r - k.cy_px()) / k.fy_px() * depth, depth);
    Eigen::Vector3d world = FromProto(frame.camera_pose()) * in_camera;
    world.z() = FloorZ(episode);
    return world;
  }

  absl::StatusOr<double> Relevance(EpisodeContext& episode, const v1::CameraFrame& frame,
                                   const v1::FrameGroundTruth& truth) {
    const double pixels = std::max(1.0, double(frame.intrinsics().width_px()) * frame.intrinsics().height_px());
    if (!use_vlm_ || !frame.has_rgb()) return SemanticRelevance(truth, target_, object_categories_, pixels);
    v1::ScoreRelevanceRequest request;
    *request.mutable_image() = frame.rgb();
    request.set_target(target_);
    request.set_prompt(v1::RELEVANCE_PROMPT_SCENE_TARGET);
    v1::ScoreRelevanceResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("vlm", "ScoreRelevance", *episode.services().vlm,
                                         &v1::VlmService::StubInterface::ScoreRelevance, request, &response,
                                         episode.services().vlm_timeout));
    episode.RecordVlmCall(response.call());
    if (response.call().backend_kind() == v1::VLM_BACKEND_KIND_BASELINE) {
      // No image-text model behind the proxy: it would answer 0 every time. Stop asking and rendering RGB.
      use_vlm_ = false;
      observe_.clear_modalities();
      observe_.add_modalities(v1::MODALITY_DEPTH);
      AddDetectorModalities();
    } else if (response.call().outcome() != v1::VLM_OUTCOME_FALLBACK) {
      return std::clamp(response.score(), 0.0, 1.0);
    }
    return SemanticRelevance(truth, target_, object_categories_, pixels);
  }

  // Queues one value update of the frame, sent with its integration. `pixels`: the intrinsics of the full
  // frame the object's box was found in.
  absl::Status UpdateValue(EpisodeContext& episode, const v1::CameraFrame& frame, const v1::CameraIntrinsics& pixels,
                           v1::ValueLayer layer, double score, const v1::VisibleInstance* object) {
    v1::UpdateValueMapRequest request;
    request.set_session_id(map_id_);
    request.set_layer(layer);
    request.set_score(score);
    *request.mutable_frame() = frame;
    request.set_floor_z_m(FloorZ(episode));
    if (camera_.max_depth_m() > 0) request.set_max_range_m(camera_.max_depth_m());
    if (object != nullptr) {
      const double fx = pixels.fx_px(), cx = pixels.cx_px();
      const double left = std::atan((object->box().x_min_px() - cx) / fx);
      const double right = std::atan((object->box().x_max_px() - cx) / fx);
      request.set_object_id(absl::StrCat(object->instance_id()));
      // Image x grows to the right, azimuth counter-clockwise: the sign flips.
      request.set_object_azimuth_rad(-0.5 * (left + right));
      request.set_object_sector_rad(std::max(0.0, right - left));
    }
    value_updates_.push_back(std::move(request));
    return absl::OkStatus();
  }

  // ---------------------------------------------------------------------------------------------------
  // Decisions.

  absl::StatusOr<PolicyActions> Decide(EpisodeContext& episode) {
    v1::Action action = v1::ACTION_TURN_LEFT;
    if (locked_) {
      SITENAV_ASSIGN_OR_RETURN(action, Approach(episode));
    } else if (turns_left_ > 0) {
      --turns_left_;
    } else {
      SITENAV_ASSIGN_OR_RETURN(action, Explore(episode));
    }
    if (action == v1::ACTION_STOP) return Finish(episode);
    v1::StepResponse response;
    SITENAV_ASSIGN_OR_RETURN(response, episode.Step({action}, &observe_, true));
    for (const v1::ActionResult& r : response.results()) {
      if (r.action() != v1::ACTION_OPEN) continue;
      // Tried once: opened or not, the object is no candidate any more.
      closed_.erase(waypoint_ ? waypoint_->object_id : 0);
      closed_.erase(r.opened_instance_id());
      if (waypoint_ && waypoint_->object_id) objects_.erase(waypoint_->object_id);
      objects_.erase(r.opened_instance_id());
      waypoint_.reset();
    }
    SITENAV_RETURN_IF_ERROR(Observe(episode, response.observation(), response.ground_truth()));
    return PolicyActions{};
  }

  absl::StatusOr<v1::Action> Approach(EpisodeContext& episode) {
    *episode.pending_step()->mutable_waypoint() = ToPoint(goal_);
    const Eigen::Vector3d here = Here(episode);
    if (DistanceXy(here, goal_) <= kStopFraction * episode.success_distance_m() || ++approach_steps_ > kApproachStepLimit) {
      return v1::ACTION_STOP;
    }
    SITENAV_ASSIGN_OR_RETURN(const std::vector<Eigen::Vector3d> path, PathTowards(episode, goal_));
    // Unreachable, or as near as the navmesh gets: stop where it is (VLFM stops at the object too).
    if (path.size() < 2 || DistanceXy(path.back(), here) < 0.15) return v1::ACTION_STOP;
    return Follow(episode, path);
  }

  // A path to `point`, or to the navigable point nearest it along the line from the robot.
  absl::StatusOr<std::vector<Eigen::Vector3d>> PathTowards(EpisodeContext& episode, const Eigen::Vector3d& point) {
    const Eigen::Vector3d here = Here(episode);
    const double length = DistanceXy(here, point);
    for (double back = 0.0; back <= 1.5 && back < length; back += 0.5) {
      const Eigen::Vector3d p = point + (here - point).normalized() * back;
      SITENAV_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3d> path,
                               episode.ShortestPath(episode.state().pose().position(), ToPoint(p)));
      if (!path.empty()) return path;
    }
    return std::vector<Eigen::Vector3d>{};
  }

  v1::Action Follow(const EpisodeContext& episode, const std::vector<Eigen::Vector3d>& path) {
    ExpertParams params;
    const double step_m = episode.profile().action_space().forward_step_m();
    params.point_spacing_m = step_m > 0 ? step_m : 0.25;
    const Eigen::Vector3d here = Here(episode);
    const double heading = Heading(episode.state().pose());
    DiscreteAction a = ExpertAction(path, here, heading, params);
    // The rule never stops on a non-empty path; an empty one means we are there.
    if (a == DiscreteAction::kStop) a = DiscreteAction::kTurnLeft;
    // A forward step the body cannot take (the navmesh grazes clutter) is turned away from, as the
    // expert does.
    double bearing = 0.0;
    if (path.size() >= 2) {
      const Eigen::Vector2d d = (path[1] - here).head<2>().norm() > 1e-3 ? (path[1] - here).head<2>() : (path.back() - here).head<2>();
      bearing = std::remainder(std::atan2(d.y(), d.x()) - heading, 2 * kPi);
    }
    const uint32_t collisions = episode.state().collision_count();
    if (const std::optional<DiscreteAction> r = recovery_.Override(here, collisions, bearing, params.point_spacing_m)) a = *r;
    recovery_.Took(a, here, collisions);
    return ToAction(a);
  }

  absl::StatusOr<v1::Action> Explore(EpisodeContext& episode) {
    const Eigen::Vector3d here = Here(episode);
    if (waypoint_ && waypoint_->object_id == 0 && ++since_frontiers_ < kFrontierRefreshSteps &&
        waypoint_->steps < kWaypointStepLimit && DistanceXy(here, waypoint_->point) >= kReachedM) {
      // Keep heading for the pursued frontier; the next refresh re-checks it against the grown map.
      ++waypoint_->steps;
      episode.pending_step()->set_frontier_count(frontier_count_);
      SITENAV_ASSIGN_OR_RETURN(const std::vector<Eigen::Vector3d> path, PathTowards(episode, waypoint_->point));
      if (path.size() >= 2) {
        *episode.pending_step()->mutable_waypoint() = ToPoint(waypoint_->point);
        return Follow(episode, path);
      }
    }
    since_frontiers_ = 0;
    SITENAV_ASSIGN_OR_RETURN(std::vector<Waypoint> candidates, Candidates(episode));
    if (waypoint_) {
      ++waypoint_->steps;
      bool keep = waypoint_->steps <= kWaypointStepLimit;
      if (waypoint_->object_id == 0) {
        // Follow the pursued frontier as it moves; drop it once reached or gone.
        const Waypoint* same = nullptr;
        for (const Waypoint& c : candidates) {
          if (c.object_id == 0 && DistanceXy(c.point, waypoint_->point) < kSameFrontierM &&
              (same == nullptr || DistanceXy(c.point, waypoint_->point) < DistanceXy(same->point, waypoint_->point))) {
            same = &c;
          }
        }
        if (same == nullptr) {
          keep = false;
        } else {
          waypoint_->point = same->point;
          waypoint_->value = same->value;
        }
        if (DistanceXy(here, waypoint_->point) < kReachedM) keep = false;
      } else if (!closed_.count(waypoint_->object_id)) {
        keep = false;
      }
      if (!keep) {
        Drop(*waypoint_);  // reached, gone or unreachable in practice
        waypoint_.reset();
      } else if (Ranked() && !candidates.empty() && Best(candidates).value > waypoint_->value + kSwitchMargin) {
        waypoint_.reset();  // a much better one: switch, but this one stays a candidate
      }
    }
    if (waypoint_ && waypoint_->object_id != 0) {
      const Eigen::Vector3d object = waypoint_->point;
      if (DistanceXy(here, object) <= 0.9 * episode.profile().action_space().open_reach_m()) {
        // In reach: face it, then OPEN (seed 003).
        const Eigen::Vector2d to = (object - here).head<2>();
        double bearing = std::atan2(to.y(), to.x()) - Heading(episode.state().pose());
        bearing = std::atan2(std::sin(bearing), std::cos(bearing));
        *episode.pending_step()->mutable_waypoint() = ToPoint(object);
        if (std::abs(bearing) > 0.5 * episode.profile().action_space().turn_angle_rad() + 0.1) {
          return bearing > 0 ? v1::ACTION_TURN_LEFT : v1::ACTION_TURN_RIGHT;
        }
        return v1::ACTION_OPEN;
      }
    }
    std::vector<Eigen::Vector3d> path;
    if (waypoint_) {
      SITENAV_ASSIGN_OR_RETURN(path, PathTowards(episode, waypoint_->point));
      if (path.size() < 2) {
        Drop(*waypoint_);
        waypoint_.reset();
      }
    }
    for (int attempt = 0; !waypoint_ && attempt < kPathAttempts && !candidates.empty(); ++attempt) {
      const Waypoint choice = Best(candidates);
      candidates.erase(std::find_if(candidates.begin(), candidates.end(), [&](const Waypoint& c) {
        return c.point == choice.point && c.object_id == choice.object_id;
      }));
      SITENAV_ASSIGN_OR_RETURN(path, PathTowards(episode, choice.point));
      if (path.size() < 2) {
        Drop(choice);
        continue;
      }
      waypoint_ = choice;
    }
    if (!waypoint_) return v1::ACTION_STOP;  // nothing left to explore
    *episode.pending_step()->mutable_waypoint() = ToPoint(waypoint_->point);
    return Follow(episode, path);
  }

  void Drop(const Waypoint& w) {
    if (w.object_id == 0) {
      visited_.push_back(w.point);
    } else {
      closed_.erase(w.object_id);
      objects_.erase(w.object_id);
    }
  }

  // Frontiers not yet visited and, on interactive search, the closed objects seen, with their values. The
  // map may lag the last frames, whose writes are still queued: a refresh every few steps need not wait
  // for them (and keeps the mapping busy). Only "nothing left" is concluded on the complete map.
  absl::StatusOr<std::vector<Waypoint>> Candidates(EpisodeContext& episode) {
    SITENAV_ASSIGN_OR_RETURN(std::vector<Waypoint> out, CandidatesOnMap(episode));
    if (!out.empty()) return out;
    SITENAV_RETURN_IF_ERROR(AwaitIntegration(episode));
    return CandidatesOnMap(episode);
  }

  // Candidates on the map as integrated so far.
  absl::StatusOr<std::vector<Waypoint>> CandidatesOnMap(EpisodeContext& episode) {
    v1::GetFrontiersRequest request;
    request.set_session_id(map_id_);
    request.mutable_region()->set_floor_z_m(FloorZ(episode));
    *request.mutable_robot_position() = episode.state().pose().position();
    request.set_value_source(value_source_);
    *request.mutable_fusion() = agent_.exploration().fusion();
    v1::GetFrontiersResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("mapping", "GetFrontiers", *episode.services().mapping,
                                         &v1::MappingService::StubInterface::GetFrontiers, request, &response,
                                         episode.services().call_timeout));
    frontier_count_ = static_cast<uint32_t>(response.frontiers_size());
    episode.pending_step()->set_frontier_count(frontier_count_);
    std::vector<Waypoint> out;
    for (const v1::FrontierCluster& f : response.frontiers()) {
      const Eigen::Vector3d p = FromProto(f.midpoint());
      const bool visited = std::any_of(visited_.begin(), visited_.end(),
                                       [&](const Eigen::Vector3d& v) { return DistanceXy(v, p) < kReachedM; });
      if (!visited) out.push_back({p, f.value(), f.distance_m()});
    }
    const Eigen::Vector3d here = Here(episode);
    for (const auto& [id, point] : objects_) {
      if (!closed_.count(id)) continue;
      Waypoint w{point, 0.0, DistanceXy(here, point), id};
      if (Ranked()) {
        SITENAV_ASSIGN_OR_RETURN(w.value, ValueAt(episode, point));
      }
      out.push_back(w);
    }
    return out;
  }

  // The highest value of the exploration's value map within 0.5 m of `point` (0 where unobserved).
  absl::StatusOr<double> ValueAt(EpisodeContext& episode, const Eigen::Vector3d& point) {
    v1::GetValueMapRequest request;
    request.set_session_id(map_id_);
    request.set_layer(value_source_ == v1::FRONTIER_VALUE_SOURCE_INTEGRATED ? v1::VALUE_LAYER_INTEGRATED
                                                                            : v1::VALUE_LAYER_SCENE_TARGET);
    request.mutable_region()->set_floor_z_m(FloorZ(episode));
    const Eigen::Vector3d half(0.5, 0.5, 0.0);
    ToProto(Eigen::AlignedBox3d(point - half, point + half), request.mutable_region()->mutable_crop());
    *request.mutable_robot_position() = episode.state().pose().position();
    *request.mutable_fusion() = agent_.exploration().fusion();
    v1::GetValueMapResponse response;
    SITENAV_RETURN_IF_ERROR(episode.Call("mapping", "GetValueMap", *episode.services().mapping,
                                         &v1::MappingService::StubInterface::GetValueMap, request, &response,
                                         episode.services().call_timeout));
    double best = 0.0;
    for (const float v : response.values().values()) {
      if (std::isfinite(v)) best = std::max(best, static_cast<double>(v));
    }
    return best;
  }

  // Nearest first for the frontier agent (VLION's Greedy on interactive search); highest value first,
  // then nearest, for the value-map agent.
  Waypoint Best(const std::vector<Waypoint>& candidates) const {
    return *std::min_element(candidates.begin(), candidates.end(), [&](const Waypoint& a, const Waypoint& b) {
      if (Ranked() && a.value != b.value) return a.value > b.value;
      return a.distance_m < b.distance_m;
    });
  }

  // STOP: the failure mode this ending would have (seed 001), and the map session closed.
  absl::StatusOr<PolicyActions> Finish(EpisodeContext& episode) {
    v1::FailureMode mode = ProvisionalFailure(episode);
    if (!locked_) {
      // Nothing left to explore. Ground truth only decides the label: stopping by luck inside the
      // success distance is a success, not a failure.
      SITENAV_ASSIGN_OR_RETURN(const double d, episode.GeodesicDistance(episode.state().pose().position()));
      if (d < episode.success_distance_m()) mode = v1::FAILURE_MODE_UNSPECIFIED;
    }
    episode.result()->set_failure_mode(mode);
    SITENAV_RETURN_IF_ERROR(AwaitIntegration(episode));
    CloseMap();
    return PolicyActions{v1::ACTION_STOP};
  }

  static v1::Point3 ToPoint(const Eigen::Vector3d& p) {
    v1::Point3 out;
    ToProto(p, &out);
    return out;
  }

  const v1::AgentSpec agent_;
  const v1::TaskKind task_;
  v1::FrontierValueSource value_source_;
  std::string target_;
  std::vector<std::string> object_categories_;
  v1::CameraSpec camera_;
  v1::ObservationSpec observe_;
  bool use_vlm_ = false;
  std::unique_ptr<TargetDetector> detector_;
  uint32_t turns_left_ = 0;
  // The detection being approached and its estimated position.
  std::optional<TargetDetection> locked_;
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
  uint32_t approach_steps_ = 0;
  std::optional<Waypoint> waypoint_;
  CollisionRecovery recovery_;  // of the motion towards waypoints
  // Steps since the frontiers were last computed, and how many there were.
  uint32_t since_frontiers_ = 0;
  uint32_t frontier_count_ = 0;
  // The frames' value updates and integrations, in order, running while the policy goes on (at most
  // kMaxQueuedFrames waiting).
  CallQueue map_writes_{kMaxQueuedFrames};
  // This frame's value updates, not sent yet (they go with its integration).
  std::vector<v1::UpdateValueMapRequest> value_updates_;
  std::vector<Eigen::Vector3d> visited_;
  // Interactive: closed openable instances, and those seen with their estimated positions.
  std::set<uint32_t> closed_;
  std::map<uint32_t, Eigen::Vector3d> objects_;
  // The mapping session, deleted at STOP or when the policy goes away.
  std::shared_ptr<v1::MappingService::StubInterface> mapping_;
  std::string map_id_;
  absl::Duration map_timeout_ = absl::Seconds(30);
};

}  // namespace

double SemanticRelevance(const v1::FrameGroundTruth& frame, const std::string& target,
                         const std::vector<std::string>& object_categories, double image_pixels) {
  double target_px = 0.0, object_px = 0.0;
  for (const v1::VisibleInstance& v : frame.visible()) {
    if (SameCategory(v.category(), target)) {
      target_px += v.pixel_count();
    } else if (std::any_of(object_categories.begin(), object_categories.end(),
                           [&](const std::string& c) { return SameCategory(c, v.category()); })) {
      object_px += v.pixel_count();
    }
  }
  const double pixels = std::max(1.0, image_pixels);
  if (target_px > 0) return 0.5 + 0.5 * std::min(1.0, std::sqrt(target_px / pixels / 0.01));
  return 0.4 * std::min(1.0, object_px / pixels / 0.25);
}

absl::StatusOr<std::unique_ptr<Policy>> MakeObjectSearchPolicy(const v1::AgentSpec& agent, v1::TaskKind task) {
  if (agent.kind() != v1::AGENT_KIND_FRONTIER && agent.kind() != v1::AGENT_KIND_VALUE_MAP &&
      agent.kind() != v1::AGENT_KIND_VLM) {
    return absl::InvalidArgumentError(
        absl::StrCat("agent.kind: ", v1::AgentKind_Name(agent.kind()), " is not an object-search agent"));
  }
  if (task != v1::TASK_KIND_OBJECT_NAV && task != v1::TASK_KIND_INTERACTIVE_OBJECT_NAV) {
    return absl::InvalidArgumentError(absl::StrCat("agent.kind: ", v1::AgentKind_Name(agent.kind()), " does not run ",
                                                   v1::TaskKind_Name(task), " episodes"));
  }
  SITENAV_RETURN_IF_ERROR(ValidateDetectorConfig(agent.detector()));
  if (agent.kind() != v1::AGENT_KIND_FRONTIER && agent.exploration().value_source() == v1::FRONTIER_VALUE_SOURCE_NONE) {
    return absl::InvalidArgumentError(
        "agent.exploration.value_source: NONE leaves the value-map agent without values (use AGENT_KIND_FRONTIER)");
  }
  if (agent.kind() == v1::AGENT_KIND_VLM && agent.detector().kind() == v1::DETECTOR_KIND_UNSPECIFIED) {
    // The VLM agent: the value-map search with the VLM as its detector too.
    v1::AgentSpec vlm = agent;
    vlm.mutable_detector()->set_kind(v1::DETECTOR_KIND_VLM);
    return std::make_unique<ObjectSearchPolicy>(vlm, task);
  }
  return std::make_unique<ObjectSearchPolicy>(agent, task);
}

}  // namespace sitenav::orchestrator
