#include "sim/sim_service.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <map>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/config.h"
#include "common/geometry_proto.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "common/upload.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "sim/clutter.h"
#include "sim/profile_proto.h"
#include "sim/session.h"
#include "sim/world_library.h"

ABSL_FLAG(int, max_sim_sessions, 16, "Simulation sessions open at once; more are refused with RESOURCE_EXHAUSTED");
ABSL_FLAG(int, render_threads, 1, "Threads of each camera render");

namespace sitenav::sim {
namespace {

// sim::ValidatePose (motion.h) checks a pose against the world; this one, a request's numbers.
using ::sitenav::ValidatePose;

double YawOf(const v1::Pose3& pose) {
  const Eigen::Matrix3d r = FromProto(pose).rotation();
  return std::atan2(r(1, 0), r(0, 0));
}

void SetPose(const Pose& pose, v1::Pose3* out) {
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.translation() = pose.position;
  iso.linear() = Eigen::AngleAxisd(pose.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  ToProto(iso, out);
}

absl::StatusOr<Pose> PoseFromProto(const v1::Pose3& pose, const char* field) {
  SITENAV_RETURN_IF_ERROR(ValidatePose(pose, field));
  return Pose{FromProto(pose.position()), YawOf(pose)};
}

v1::RobotState StateProto(const SessionState& s, const RobotProfile& profile) {
  v1::RobotState out;
  SetPose(s.robot.pose, out.mutable_pose());
  SetPose(s.odometry, out.mutable_odometry_pose());
  out.set_mode(static_cast<v1::LocomotionMode>(s.robot.mode));
  out.set_altitude_m(s.robot.altitude_m);
  out.set_step_count(s.robot.step_count);
  out.set_sim_time_s(s.robot.sim_time_s);
  out.set_path_length_m(s.robot.distance_m);
  out.set_collision_count(s.robot.collision_count);
  v1::EnergyAccount* energy = out.mutable_energy();
  if (s.robot.land_time_s > 0) {
    v1::ModeUsage* land = energy->add_modes();
    land->set_mode(v1::LOCOMOTION_MODE_LAND);
    land->set_time_s(s.robot.land_time_s);
    land->set_distance_m(s.robot.land_distance_m);
    land->set_energy_j(s.robot.land_energy_j);
  }
  if (s.robot.air_time_s > 0) {
    v1::ModeUsage* air = energy->add_modes();
    air->set_mode(v1::LOCOMOTION_MODE_AIR);
    air->set_time_s(s.robot.air_time_s);
    air->set_distance_m(s.robot.air_distance_m);
    air->set_energy_j(s.robot.air_energy_j);
  }
  energy->set_total_energy_j(s.robot.energy_j());
  energy->set_mode_switches(s.robot.mode_switches);
  const double battery_j = profile.energy.battery_capacity_wh * 3600.0;
  if (battery_j > 0) energy->set_battery_used_fraction(std::min(1.0, s.robot.energy_j() / battery_j));
  out.set_storey_index(s.storey);
  out.set_space_code(s.space_code);
  out.set_stopped(s.stopped);
  out.set_object_interactions(s.object_interactions);
  return out;
}

// `classes`: what a session's renders show (the world's and its objects'); null = the world's.
v1::WorldInfo WorldInfoProto(const LoadedWorld& world, const std::vector<MeshClass>* classes = nullptr) {
  v1::WorldInfo info;
  info.set_world_id(world.world_id);
  info.set_building_id(world.building_id);
  info.set_triangle_count(world.mesh.triangle_count());
  const auto [low, high] = world.mesh.Bounds();
  ToProto(Eigen::AlignedBox3d(low.cast<double>(), high.cast<double>()), info.mutable_bounds());
  for (const MeshClass& c : classes != nullptr ? *classes : world.mesh.classes) {
    v1::SemanticClass* out = info.add_classes();
    out->set_class_id(c.id);
    out->set_name(c.name);
  }
  return info;
}

ClutterConfig ClutterFromProto(const v1::ClutterConfig& c) {
  ClutterConfig out;
  out.enabled = c.enabled();
  out.layout_seed = c.layout_seed();
  out.categories.assign(c.categories().begin(), c.categories().end());
  if (c.has_density_per_m2()) out.density_per_m2 = c.density_per_m2();
  out.soft_obstacle_count = c.soft_obstacle_count();
  out.rigid_lookalike_count = c.rigid_lookalike_count();
  out.openable_container_count = c.openable_container_count();
  return out;
}

v1::ClutterConfig ClutterToProto(const ClutterConfig& c) {
  v1::ClutterConfig out;
  out.set_enabled(c.enabled);
  out.set_layout_seed(c.layout_seed);
  for (const std::string& name : c.categories) out.add_categories(name);
  out.set_density_per_m2(c.density_per_m2);
  out.set_soft_obstacle_count(c.soft_obstacle_count);
  out.set_rigid_lookalike_count(c.rigid_lookalike_count);
  out.set_openable_container_count(c.openable_container_count);
  return out;
}

// The library (PlaceObjects) checks categories and what each may be; here only the proto's numbers.
absl::StatusOr<std::vector<ObjectPlacement>> PlacementsFromProto(
    const google::protobuf::RepeatedPtrField<v1::ObjectPlacement>& placements) {
  constexpr int kMaxPlacements = 1000;
  if (placements.size() > kMaxPlacements) {
    return absl::InvalidArgumentError(absl::StrCat("placements: ", placements.size(), " is more than ", kMaxPlacements));
  }
  std::vector<ObjectPlacement> out;
  for (int i = 0; i < placements.size(); ++i) {
    const v1::ObjectPlacement& p = placements[i];
    ObjectPlacement o;
    o.category = p.category();
    SITENAV_ASSIGN_OR_RETURN(o.pose, PoseFromProto(p.pose(), absl::StrCat("placements[", i, "].pose").c_str()));
    if (p.has_scale()) o.scale = p.scale();
    o.soft = p.soft();
    o.openable = p.openable();
    o.contents.assign(p.contents().begin(), p.contents().end());
    out.push_back(std::move(o));
  }
  return out;
}

v1::SimSession SessionProto(const SimSession& session) {
  v1::SimSession out;
  const SessionConfig& config = session.config();
  out.set_session_id(config.session_id);
  *out.mutable_world() = WorldInfoProto(*config.world, &session.classes());
  *out.mutable_profile() = ProfileToProto(config.profile);
  out.set_seed(config.seed);
  out.mutable_motion()->set_disable_sliding(!config.motion.allow_sliding);
  out.mutable_motion()->set_odometry_position_noise_m(config.odometry_position_noise_m);
  out.mutable_motion()->set_odometry_yaw_noise_rad(config.odometry_yaw_noise_rad);
  out.mutable_motion()->set_video_buffer_frames(config.video_buffer_frames);
  *out.mutable_clutter() = ClutterToProto(config.clutter);
  const NavmeshInfo& nav = session.navmesh().Info();
  v1::NavmeshInfo* navmesh = out.mutable_navmesh();
  navmesh->set_agent_radius_m(nav.config.agent_radius_m);
  navmesh->set_agent_height_m(nav.config.agent_height_m);
  navmesh->set_max_climb_m(nav.config.max_climb_m);
  navmesh->set_max_slope_rad(nav.config.max_slope_rad);
  navmesh->set_navigable_area_m2(nav.navigable_area_m2);
  navmesh->set_build_time_s(nav.build_time_s);
  for (const NavmeshIsland& island : nav.islands) {
    v1::NavmeshIsland* i = navmesh->add_islands();
    i->set_island_id(island.id);
    i->set_area_m2(island.area_m2);
    ToProto(Eigen::AlignedBox3d(island.min, island.max), i->mutable_bounds());
  }
  *out.mutable_state() = StateProto(session.state(), config.profile);
  return out;
}

bool Wants(const google::protobuf::RepeatedField<int>& asked, const CameraSpec& camera, Modality modality) {
  const bool provided = std::find(camera.modalities.begin(), camera.modalities.end(), modality) != camera.modalities.end();
  if (!provided) return false;
  return asked.empty() || std::find(asked.begin(), asked.end(), static_cast<int>(modality)) != asked.end();
}

// One camera's images as the ObservationSpec asks for them.
absl::Status FrameProto(const CameraRender& render, const v1::ObservationSpec& spec, uint32_t step,
                        v1::CameraFrame* out) {
  const CameraSpec& camera = *render.camera;
  const RenderTargets& images = render.images;
  const int w = images.width_px;
  const int h = images.height_px;
  out->set_camera_name(camera.name);
  out->set_step_index(step);
  const double f = (w / 2.0) / std::tan(camera.hfov_rad / 2.0);
  v1::CameraIntrinsics* k = out->mutable_intrinsics();
  k->set_width_px(w);
  k->set_height_px(h);
  k->set_fx_px(f);
  k->set_fy_px(f);
  k->set_cx_px(w / 2.0);
  k->set_cy_px(h / 2.0);
  ToProto(render.world_from_camera, out->mutable_camera_pose());
  const int quality = spec.has_jpeg_quality() ? static_cast<int>(spec.jpeg_quality()) : 90;
  if (Wants(spec.modalities(), camera, Modality::kRgb)) {
    cv::Mat rgb(h, w, CV_8UC3, const_cast<uint8_t*>(images.rgb.data()));
    cv::Mat bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    const v1::ImageEncoding encoding =
        spec.rgb_encoding() == v1::IMAGE_ENCODING_UNSPECIFIED ? v1::IMAGE_ENCODING_JPEG : spec.rgb_encoding();
    SITENAV_ASSIGN_OR_RETURN(*out->mutable_rgb(), MatToImage(bgr, encoding, quality));
  }
  if (Wants(spec.modalities(), camera, Modality::kDepth)) {
    cv::Mat metres(h, w, CV_32FC1, const_cast<float*>(images.depth_m.data()));
    if (spec.depth_encoding() == v1::IMAGE_ENCODING_DEPTH_F32_M) {
      SITENAV_ASSIGN_OR_RETURN(*out->mutable_depth(), MatToImage(metres, v1::IMAGE_ENCODING_DEPTH_F32_M));
    } else {
      cv::Mat millimetres;
      metres.convertTo(millimetres, CV_16UC1, 1000.0);  // saturates past 65.535 m
      const v1::ImageEncoding encoding =
          spec.depth_encoding() == v1::IMAGE_ENCODING_PNG ? v1::IMAGE_ENCODING_PNG : v1::IMAGE_ENCODING_DEPTH_U16_MM;
      SITENAV_ASSIGN_OR_RETURN(*out->mutable_depth(), MatToImage(millimetres, encoding));
    }
  }
  const v1::ImageEncoding label = spec.label_encoding();
  if (Wants(spec.modalities(), camera, Modality::kSemantic)) {
    cv::Mat classes(h, w, CV_16UC1, const_cast<uint16_t*>(images.class_id.data()));
    SITENAV_ASSIGN_OR_RETURN(*out->mutable_semantic(),
                             MatToImage(classes, label == v1::IMAGE_ENCODING_PNG ? v1::IMAGE_ENCODING_PNG
                                                                                 : v1::IMAGE_ENCODING_LABEL_U16));
  }
  if (Wants(spec.modalities(), camera, Modality::kInstance)) {
    cv::Mat ids(h, w, CV_32SC1, const_cast<uint32_t*>(images.instance_id.data()));
    if (label == v1::IMAGE_ENCODING_LABEL_U16 || label == v1::IMAGE_ENCODING_PNG) {
      cv::Mat narrow;
      ids.convertTo(narrow, CV_16UC1);
      SITENAV_ASSIGN_OR_RETURN(*out->mutable_instance(), MatToImage(narrow, label));
    } else {
      SITENAV_ASSIGN_OR_RETURN(*out->mutable_instance(), MatToImage(ids, v1::IMAGE_ENCODING_LABEL_U32));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckObservationSpec(const v1::ObservationSpec& spec) {
  const auto rgb = spec.rgb_encoding();
  if (rgb != v1::IMAGE_ENCODING_UNSPECIFIED && rgb != v1::IMAGE_ENCODING_RGB8 && rgb != v1::IMAGE_ENCODING_PNG &&
      rgb != v1::IMAGE_ENCODING_JPEG) {
    return absl::InvalidArgumentError("observation.rgb_encoding: RGB8, PNG or JPEG");
  }
  const auto depth = spec.depth_encoding();
  if (depth != v1::IMAGE_ENCODING_UNSPECIFIED && depth != v1::IMAGE_ENCODING_DEPTH_U16_MM &&
      depth != v1::IMAGE_ENCODING_DEPTH_F32_M && depth != v1::IMAGE_ENCODING_PNG) {
    return absl::InvalidArgumentError("observation.depth_encoding: DEPTH_U16_MM, DEPTH_F32_M or PNG");
  }
  const auto label = spec.label_encoding();
  if (label != v1::IMAGE_ENCODING_UNSPECIFIED && label != v1::IMAGE_ENCODING_LABEL_U16 &&
      label != v1::IMAGE_ENCODING_LABEL_U32 && label != v1::IMAGE_ENCODING_PNG) {
    return absl::InvalidArgumentError("observation.label_encoding: LABEL_U16, LABEL_U32 or PNG");
  }
  if (spec.has_jpeg_quality() && (spec.jpeg_quality() < 1 || spec.jpeg_quality() > 100)) {
    return absl::InvalidArgumentError(absl::StrCat("observation.jpeg_quality: ", spec.jpeg_quality(), " is outside [1, 100]"));
  }
  for (int m : spec.modalities()) {
    if (m <= v1::MODALITY_UNSPECIFIED || m > v1::MODALITY_INSTANCE) {
      return absl::InvalidArgumentError(absl::StrCat("observation.modalities: ", m, " is not a modality"));
    }
  }
  return absl::OkStatus();
}

// Renders and converts: the observation and, when asked, the ground truth of each frame.
absl::Status Observe(SimSession& session, const v1::ObservationSpec& spec, const std::optional<Pose>& pose,
                     bool record, bool ground_truth, v1::Observation* observation,
                     google::protobuf::RepeatedPtrField<v1::FrameGroundTruth>* truths) {
  SITENAV_RETURN_IF_ERROR(CheckObservationSpec(spec));
  const auto start = absl::Now();
  std::vector<std::string> names(spec.camera_names().begin(), spec.camera_names().end());
  SITENAV_ASSIGN_OR_RETURN(std::vector<CameraRender> renders, session.Render(names, pose, record));
  const SessionState state = session.state();
  const std::vector<MeshClass>& classes = session.classes();
  for (const CameraRender& render : renders) {
    SITENAV_RETURN_IF_ERROR(FrameProto(render, spec, state.robot.step_count, observation->add_frames()));
    if (!ground_truth || truths == nullptr) continue;
    v1::FrameGroundTruth* truth = truths->Add();
    truth->set_camera_name(render.camera->name);
    for (const VisibleInstance& v : VisibleInstances(render.images)) {
      v1::VisibleInstance* out = truth->add_visible();
      out->set_instance_id(v.instance_id);
      out->set_class_id(v.class_id);
      for (const MeshClass& c : classes) {
        if (c.id == v.class_id) out->set_category(c.name);
      }
      out->set_pixel_count(v.pixel_count);
      out->mutable_box()->set_x_min_px(v.x_min);
      out->mutable_box()->set_y_min_px(v.y_min);
      out->mutable_box()->set_x_max_px(v.x_max);
      out->mutable_box()->set_y_max_px(v.y_max);
      out->set_min_depth_m(v.min_depth_m);
    }
  }
  observation->set_sim_time_s(state.robot.sim_time_s);
  observation->set_render_time_s(absl::ToDoubleSeconds(absl::Now() - start));
  return absl::OkStatus();
}

double SnapDistance(bool has, double value) { return has ? value : 1.0; }

absl::Status CheckSnapDistance(bool has, double value, const char* field) {
  if (has && (!std::isfinite(value) || value <= 0 || value > 100)) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", value, " is outside (0, 100] m"));
  }
  return absl::OkStatus();
}

}  // namespace

SimServiceOptions SimServiceOptions::FromFlags() {
  SimServiceOptions options;
  options.data_dir = DataDir("sim");
  options.max_sessions = absl::GetFlag(FLAGS_max_sim_sessions);
  options.render_threads = absl::GetFlag(FLAGS_render_threads);
  return options;
}

SimServiceImpl::SimServiceImpl(SimServiceOptions options, std::unique_ptr<WorldFetcher> bim)
    : options_(std::move(options)),
      worlds_(std::make_unique<WorldLibrary>(options_.data_dir, std::move(bim))),
      navmeshes_(std::make_unique<NavmeshCache>()),
      sessions_(std::make_unique<SessionRegistry>(static_cast<size_t>(std::max(1, options_.max_sessions)))) {}

SimServiceImpl::~SimServiceImpl() = default;

grpc::Status SimServiceImpl::ListRobotProfiles(grpc::ServerContext*, const v1::ListRobotProfilesRequest*,
                                               v1::ListRobotProfilesResponse* response) {
  for (const RobotProfile& profile : RobotProfiles()) *response->add_profiles() = ProfileToProto(profile);
  return grpc::Status::OK;
}

grpc::Status SimServiceImpl::UploadWorld(grpc::ServerContext* context, grpc::ServerReader<v1::UploadWorldRequest>* reader,
                                         v1::UploadWorldResponse* response) {
  auto run = [&]() -> absl::Status {
    v1::UploadWorldHeader header;
    std::string glb;
    SITENAV_RETURN_IF_ERROR(ReadUpload(reader, context, {options_.max_world_bytes, uint64_t{4} << 20}, &header, &glb));
    if (header.up_axis() != v1::UP_AXIS_UNSPECIFIED && header.up_axis() != v1::UP_AXIS_Y &&
        header.up_axis() != v1::UP_AXIS_Z) {
      return absl::InvalidArgumentError(absl::StrCat("header.up_axis: ", header.up_axis(), " is not an axis"));
    }
    bool existed = false;
    SITENAV_ASSIGN_OR_RETURN(auto world, worlds_->Put(glb, header.up_axis(),
                                                      header.has_length_unit_m() ? header.length_unit_m() : 1.0, &existed));
    *response->mutable_world() = WorldInfoProto(*world);
    response->set_already_existed(existed);
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::CreateSimSession(grpc::ServerContext*, const v1::CreateSimSessionRequest* request,
                                              v1::CreateSimSessionResponse* response) {
  auto run = [&]() -> absl::Status {
    if (!IsSessionId(request->session_id())) {
      return absl::InvalidArgumentError(absl::StrCat("session_id: '", request->session_id().substr(0, 130),
                                                     "' is not 1-128 characters of [A-Za-z0-9._-]"));
    }
    // An existing session with this id is the answer to a retried create.
    if (auto existing = sessions_->Get(request->session_id()); existing.ok()) {
      *response->mutable_session() = SessionProto(**existing);
      return absl::OkStatus();
    }
    SessionConfig config;
    config.session_id = request->session_id();
    switch (request->robot_case()) {
      case v1::CreateSimSessionRequest::kRobotProfileName: {
        const RobotProfile* profile = FindRobotProfile(request->robot_profile_name());
        if (profile == nullptr) {
          return absl::InvalidArgumentError(absl::StrCat("robot_profile_name: no built-in robot '",
                                                         request->robot_profile_name(), "' (see ListRobotProfiles)"));
        }
        config.profile = *profile;
        break;
      }
      case v1::CreateSimSessionRequest::kRobotProfile: {
        SITENAV_ASSIGN_OR_RETURN(config.profile, ProfileFromProto(request->robot_profile()));
        break;
      }
      case v1::CreateSimSessionRequest::ROBOT_NOT_SET:
        return absl::InvalidArgumentError("robot: robot_profile_name or robot_profile is required");
    }
    SITENAV_ASSIGN_OR_RETURN(config.world, worlds_->Get(request->world()));
    config.seed = request->seed();
    config.motion.allow_sliding = !request->motion().disable_sliding();
    config.odometry_position_noise_m = request->motion().odometry_position_noise_m();
    config.odometry_yaw_noise_rad = request->motion().odometry_yaw_noise_rad();
    if (request->motion().has_video_buffer_frames()) {
      config.video_buffer_frames = static_cast<int>(std::min<uint32_t>(request->motion().video_buffer_frames(), 100000));
    }
    config.render_threads = options_.render_threads;
    config.clutter = ClutterFromProto(request->clutter());
    SITENAV_ASSIGN_OR_RETURN(config.placements, PlacementsFromProto(request->placements()));
    SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<SimSession> created, SimSession::Create(std::move(config), navmeshes_.get()));
    std::shared_ptr<SimSession> session(std::move(created));
    absl::Status added = sessions_->Add(session);
    if (absl::IsAlreadyExists(added)) {  // created by a concurrent retry meanwhile
      SITENAV_ASSIGN_OR_RETURN(session, sessions_->Get(request->session_id()));
    } else {
      SITENAV_RETURN_IF_ERROR(added);
    }
    *response->mutable_session() = SessionProto(*session);
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::DeleteSimSession(grpc::ServerContext*, const v1::DeleteSimSessionRequest* request,
                                              v1::DeleteSimSessionResponse* response) {
  const bool deleted = sessions_->Remove(request->session_id());
  if (!deleted && !request->allow_missing()) {
    return ToGrpcStatus(absl::NotFoundError(absl::StrCat("session_id: no session '", request->session_id().substr(0, 130), "'")));
  }
  response->set_deleted(deleted);
  return grpc::Status::OK;
}

grpc::Status SimServiceImpl::GetSimSession(grpc::ServerContext*, const v1::GetSimSessionRequest* request,
                                           v1::GetSimSessionResponse* response) {
  auto session = sessions_->Get(request->session_id());
  if (!session.ok()) return ToGrpcStatus(session.status());
  *response->mutable_session() = SessionProto(**session);
  return grpc::Status::OK;
}

grpc::Status SimServiceImpl::ListSimSessions(grpc::ServerContext*, const v1::ListSimSessionsRequest* request,
                                             v1::ListSimSessionsResponse* response) {
  if (request->page_size() < 0) {
    return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("page_size: ", request->page_size(), " is negative")));
  }
  size_t offset = 0;
  if (!request->page_token().empty() && !absl::SimpleAtoi(request->page_token(), &offset)) {
    return ToGrpcStatus(absl::InvalidArgumentError("page_token: not a token of a previous ListSimSessions answer"));
  }
  const std::vector<std::shared_ptr<SimSession>> all = sessions_->List();
  const size_t size = request->page_size() == 0 ? all.size() : static_cast<size_t>(request->page_size());
  for (size_t i = offset; i < all.size() && i < offset + size; ++i) *response->add_sessions() = SessionProto(*all[i]);
  if (offset + size < all.size()) response->set_next_page_token(std::to_string(offset + size));
  return grpc::Status::OK;
}

grpc::Status SimServiceImpl::PlaceRobot(grpc::ServerContext*, const v1::PlaceRobotRequest* request,
                                        v1::PlaceRobotResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    PlaceRequest place;
    switch (request->placement_case()) {
      case v1::PlaceRobotRequest::kPose: {
        SITENAV_ASSIGN_OR_RETURN(place.pose, PoseFromProto(request->pose(), "pose"));
        break;
      }
      case v1::PlaceRobotRequest::kRandomSeed:
        place.random_seed = request->random_seed();
        break;
      case v1::PlaceRobotRequest::PLACEMENT_NOT_SET:
        return absl::InvalidArgumentError("placement: pose or random_seed is required");
    }
    if (request->mode() != v1::LOCOMOTION_MODE_UNSPECIFIED && request->mode() != v1::LOCOMOTION_MODE_LAND &&
        request->mode() != v1::LOCOMOTION_MODE_AIR) {
      return absl::InvalidArgumentError(absl::StrCat("mode: ", request->mode(), " is not a locomotion mode"));
    }
    place.mode = request->mode() == v1::LOCOMOTION_MODE_AIR ? LocomotionMode::kAir : LocomotionMode::kLand;
    place.snap_to_navmesh = request->snap_to_navmesh();
    place.reset_world = request->reset_world();
    SITENAV_ASSIGN_OR_RETURN(SessionState state, session->Place(place));
    *response->mutable_state() = StateProto(state, session->config().profile);
    if (request->has_observation()) {
      SITENAV_RETURN_IF_ERROR(Observe(*session, request->observation(), std::nullopt, /*record=*/true, false,
                                      response->mutable_observation(), nullptr));
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::Step(grpc::ServerContext*, const v1::StepRequest* request, v1::StepResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    if (request->actions_size() > 1000) {
      return absl::InvalidArgumentError(absl::StrCat("actions: ", request->actions_size(), " is more than 1000 a step"));
    }
    std::vector<Action> actions;
    for (int i = 0; i < request->actions_size(); ++i) {
      const int a = request->actions(i);
      if (a <= v1::ACTION_UNSPECIFIED || a > v1::ACTION_DESCEND) {
        return absl::InvalidArgumentError(absl::StrCat("actions[", i, "]: ", a, " is not an action"));
      }
      actions.push_back(static_cast<Action>(a));
    }
    StepOptions options;
    options.stop_on_collision = request->stop_on_collision();
    if (request->has_expected_step_count()) options.expected_step_count = request->expected_step_count();
    SITENAV_ASSIGN_OR_RETURN(StepOutcome step, session->Step(actions, options));
    for (const ActionOutcome& r : step.results) {
      v1::ActionResult* out = response->add_results();
      out->set_action(static_cast<v1::Action>(r.action));
      out->set_collided(r.collided);
      out->set_moved_m(r.moved_m);
      out->set_turned_rad(r.turned_rad);
      out->set_opened_instance_id(r.opened_instance_id);
      out->set_executed(r.executed);
      out->set_refusal_reason(r.refusal_reason);
    }
    *response->mutable_state() = StateProto(step.state, session->config().profile);
    response->set_physics_time_s(step.physics_time_s);
    if (request->has_observation()) {
      SITENAV_RETURN_IF_ERROR(Observe(*session, request->observation(), std::nullopt, /*record=*/true,
                                      request->include_ground_truth(), response->mutable_observation(),
                                      response->mutable_ground_truth()));
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::Render(grpc::ServerContext*, const v1::RenderRequest* request,
                                    v1::RenderResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    std::optional<Pose> pose;
    if (request->has_pose_override()) {
      SITENAV_ASSIGN_OR_RETURN(pose, PoseFromProto(request->pose_override(), "pose_override"));
    }
    return Observe(*session, request->observation(), pose, /*record=*/false, request->include_ground_truth(),
                   response->mutable_observation(), response->mutable_ground_truth());
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::GetVideoBuffer(grpc::ServerContext*, const v1::GetVideoBufferRequest* request,
                                            v1::GetVideoBufferResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    std::string camera = request->camera_name();
    if (camera.empty()) {
      for (const CameraSpec& c : session->config().profile.cameras) {
        if (!c.recording_only) {
          camera = c.name;
          break;
        }
      }
    }
    const v1::ImageEncoding encoding =
        request->encoding() == v1::IMAGE_ENCODING_UNSPECIFIED ? v1::IMAGE_ENCODING_JPEG : request->encoding();
    if (encoding != v1::IMAGE_ENCODING_RGB8 && encoding != v1::IMAGE_ENCODING_PNG && encoding != v1::IMAGE_ENCODING_JPEG) {
      return absl::InvalidArgumentError("encoding: RGB8, PNG or JPEG");
    }
    SITENAV_ASSIGN_OR_RETURN(auto frames, session->VideoBuffer(camera, request->max_frames()));
    for (const auto& [step, images] : frames) {
      cv::Mat rgb(images.height_px, images.width_px, CV_8UC3, const_cast<uint8_t*>(images.rgb.data()));
      cv::Mat bgr;
      cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
      SITENAV_ASSIGN_OR_RETURN(*response->add_frames(), MatToImage(bgr, encoding));
      response->add_step_indices(step);
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::GetGeodesicDistance(grpc::ServerContext*, const v1::GetGeodesicDistanceRequest* request,
                                                 v1::GetGeodesicDistanceResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    SITENAV_RETURN_IF_ERROR(ValidatePoint(request->start(), "start"));
    if (request->goals_size() == 0) return absl::InvalidArgumentError("goals: at least one is required");
    std::vector<Eigen::Vector3d> goals;
    for (int i = 0; i < request->goals_size(); ++i) {
      SITENAV_RETURN_IF_ERROR(ValidatePoint(request->goals(i), absl::StrCat("goals[", i, "]")));
      goals.push_back(FromProto(request->goals(i)));
    }
    SITENAV_RETURN_IF_ERROR(CheckSnapDistance(request->has_max_snap_distance_m(), request->max_snap_distance_m(),
                                              "max_snap_distance_m"));
    const Eigen::Vector3d start = FromProto(request->start());
    SITENAV_ASSIGN_OR_RETURN(NearestGoal nearest, session->navmesh().GeodesicDistance(
                                                      start, goals, SnapDistance(request->has_max_snap_distance_m(),
                                                                                 request->max_snap_distance_m())));
    response->set_distance_m(nearest.distance_m);
    response->set_reachable(nearest.goal_index >= 0);
    if (nearest.goal_index >= 0) {
      response->set_nearest_goal_index(nearest.goal_index);
      response->set_euclidean_distance_m((goals[nearest.goal_index] - start).norm());
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::GetShortestPath(grpc::ServerContext*, const v1::GetShortestPathRequest* request,
                                             v1::GetShortestPathResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    SITENAV_RETURN_IF_ERROR(ValidatePoint(request->start(), "start"));
    SITENAV_RETURN_IF_ERROR(ValidatePoint(request->end(), "end"));
    SITENAV_RETURN_IF_ERROR(CheckSnapDistance(request->has_max_snap_distance_m(), request->max_snap_distance_m(),
                                              "max_snap_distance_m"));
    SITENAV_ASSIGN_OR_RETURN(NavmeshPath path,
                             session->navmesh().ShortestPath(
                                 FromProto(request->start()), FromProto(request->end()),
                                 SnapDistance(request->has_max_snap_distance_m(), request->max_snap_distance_m())));
    response->set_reachable(path.reachable());
    response->set_distance_m(path.length_m);
    for (const Eigen::Vector3d& p : path.points) ToProto(p, response->mutable_path()->add_points());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::SnapToNavmesh(grpc::ServerContext*, const v1::SnapToNavmeshRequest* request,
                                           v1::SnapToNavmeshResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    SITENAV_RETURN_IF_ERROR(CheckSnapDistance(request->has_max_distance_m(), request->max_distance_m(), "max_distance_m"));
    if (request->points_size() > 100000) return absl::InvalidArgumentError("points: more than 100000");
    for (int i = 0; i < request->points_size(); ++i) {
      SITENAV_RETURN_IF_ERROR(ValidatePoint(request->points(i), absl::StrCat("points[", i, "]")));
      SITENAV_ASSIGN_OR_RETURN(SnappedPoint snapped,
                               session->navmesh().Snap(FromProto(request->points(i)),
                                                       SnapDistance(request->has_max_distance_m(), request->max_distance_m())));
      v1::SnappedPoint* out = response->add_points();
      out->set_found(snapped.found);
      if (snapped.found) {
        ToProto(snapped.point, out->mutable_point());
        out->set_distance_m(snapped.distance_m);
      }
      out->set_island_id(snapped.island);
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::SampleNavigablePoints(grpc::ServerContext*, const v1::SampleNavigablePointsRequest* request,
                                                   v1::SampleNavigablePointsResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    if (request->count() == 0 || request->count() > 100000) {
      return absl::InvalidArgumentError(absl::StrCat("count: ", request->count(), " is outside [1, 100000]"));
    }
    SampleFilter filter;
    if (request->space_codes_size() > 0) {
      const std::vector<SpaceArea>& spaces = session->config().world->spaces;
      std::set<std::string> codes;
      for (const std::string& code : request->space_codes()) {
        const bool known = std::any_of(spaces.begin(), spaces.end(), [&](const SpaceArea& a) { return a.code == code; });
        if (!known) {
          return absl::InvalidArgumentError(absl::StrCat("space_codes: the world has no space '", code.substr(0, 40), "'"));
        }
        codes.insert(code);
      }
      filter.accept = [&spaces, codes](const Eigen::Vector3d& p) {
        const SpaceArea* space = SpaceAt(spaces, p);
        return space != nullptr && codes.count(space->code) > 0;
      };
    }
    if (request->has_island_id()) filter.island = request->island_id();
    if (request->has_storey_index()) {
      // A storey's walkable surfaces lie between its floor and the next one's.
      const std::vector<double> floors = StoreyFloorHeights(session->world().mesh());
      const int storey = request->storey_index();
      if (storey < 0 || storey >= static_cast<int>(floors.size()) || !std::isfinite(floors[storey])) {
        return absl::InvalidArgumentError(absl::StrCat("storey_index: ", storey, " is outside [0, ", floors.size(), ")"));
      }
      filter.z_min_m = floors[storey] - 0.05;
      filter.z_max_m = storey + 1 < static_cast<int>(floors.size()) ? floors[storey + 1] - 0.05
                                                                    : std::numeric_limits<double>::infinity();
    }
    SITENAV_ASSIGN_OR_RETURN(std::vector<SnappedPoint> points,
                             session->navmesh().SampleNavigablePoints(static_cast<int>(request->count()),
                                                                      request->seed(), filter));
    for (const SnappedPoint& p : points) {
      v1::SnappedPoint* out = response->add_points();
      out->set_found(p.found);
      ToProto(p.point, out->mutable_point());
      out->set_island_id(p.island);
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status SimServiceImpl::ListObjectInstances(grpc::ServerContext*, const v1::ListObjectInstancesRequest* request,
                                                 v1::ListObjectInstancesResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<SimSession> session, sessions_->Get(request->session_id()));
    const std::vector<SpaceArea>& spaces = session->config().world->spaces;
    if (!request->space_code().empty() &&
        std::none_of(spaces.begin(), spaces.end(), [&](const SpaceArea& a) { return a.code == request->space_code(); })) {
      return absl::InvalidArgumentError(absl::StrCat("space_code: the world has no space '", request->space_code().substr(0, 40), "'"));
    }
    // The space an instance is in: where its centre stands, checked just above the bottom of its bounds.
    auto space_of = [&spaces](const Eigen::AlignedBox3d& box) {
      const SpaceArea* space = SpaceAt(spaces, {box.center().x(), box.center().y(), box.min().z() + 0.05});
      return space != nullptr ? space->code : std::string();
    };
    auto wanted = [&](const std::string& category) {
      return request->categories().empty() ||
             std::find(request->categories().begin(), request->categories().end(), category) != request->categories().end();
    };
    // The building's windows and columns, from their triangles (doors are holes in the mesh: a door
    // panel placed in one is an object).
    const WorldMesh& mesh = session->world().mesh();
    std::map<uint16_t, v1::ElementCategory> elements;
    for (const auto& [name, category] : {std::pair<const char*, v1::ElementCategory>{"window", v1::ELEMENT_CATEGORY_WINDOW},
                                         {"column", v1::ELEMENT_CATEGORY_COLUMN}}) {
      if (mesh.ClassId(name) != 0 && wanted(name)) elements[mesh.ClassId(name)] = category;
    }
    std::vector<Eigen::AlignedBox3d> bounds(mesh.instances.size());
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      const uint32_t instance = mesh.triangle_instance[t];
      if (instance == 0 || instance > mesh.instances.size()) continue;
      for (int k = 0; k < 3; ++k) bounds[instance - 1].extend(mesh.vertices[mesh.triangles[t][k]].cast<double>());
    }
    for (size_t i = 0; i < mesh.instances.size(); ++i) {
      const MeshInstance& m = mesh.instances[i];
      auto element = elements.find(static_cast<uint16_t>(m.class_id));
      if (element == elements.end() || bounds[i].isEmpty()) continue;
      const std::string space = space_of(bounds[i]);
      if (!request->space_code().empty() && space != request->space_code()) continue;
      v1::ObjectInstance* out = response->add_instances();
      out->set_space_code(space);
      out->set_instance_id(static_cast<uint32_t>(i + 1));
      out->set_class_id(m.class_id);
      out->set_category(element->second == v1::ELEMENT_CATEGORY_WINDOW ? "window" : "column");
      ToProto(bounds[i].center(), out->mutable_position());
      ToProto(bounds[i], out->mutable_bounds());
      out->set_storey_index(m.storey);
      v1::PlaceRef* ref = out->mutable_element();
      ref->set_code(m.code);
      ref->set_category(element->second);
      ref->set_name(m.name);
      ref->set_storey_index(m.storey);
      ref->set_ifc_global_id(m.global_id);
    }
    const std::vector<bool> open = session->OpenObjects();
    for (size_t i = 0; i < session->objects().size(); ++i) {
      const PlacedObject& o = session->objects()[i];
      if (!wanted(o.category)) continue;
      const Eigen::AlignedBox3d box = BoxBounds(o.boxes);  // as placed (closed)
      const std::string space = space_of(box);
      if (!request->space_code().empty() && space != request->space_code()) continue;
      v1::ObjectInstance* out = response->add_instances();
      out->set_space_code(space);
      out->set_instance_id(o.instance_id);
      out->set_class_id(o.class_id);
      out->set_category(o.category);
      ToProto(box.center(), out->mutable_position());
      ToProto(box, out->mutable_bounds());
      out->set_storey_index(o.storey);
      out->set_soft(o.soft);
      out->set_openable(o.openable);
      out->set_is_open(i < open.size() && open[i]);
      out->set_container_instance_id(o.container_id);
    }
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

}  // namespace sitenav::sim
