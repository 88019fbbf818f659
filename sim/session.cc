#include "sim/session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/sha256.h"
#include "common/status.h"

namespace sitenav::sim {
namespace {

bool Finite(const Pose& pose) { return pose.position.allFinite() && std::isfinite(pose.yaw_rad); }

double WrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

std::string NavmeshKey(const std::string& world_id, const NavmeshConfig& config) {
  return absl::StrFormat("%s/%.4f/%.4f/%.4f/%.4f", world_id, config.agent_radius_m, config.agent_height_m,
                         config.max_climb_m, config.max_slope_rad);
}

// Whether `object` stands in the way of `profile` (what the navmesh must go around).
bool Blocks(const PlacedObject& object, const RobotProfile& profile) {
  return !object.soft || !profile.passes_soft_obstacles;
}

}  // namespace

struct SimSession::Content {
  std::vector<PlacedObject> objects;
  std::vector<std::vector<BodyId>> bodies;
  WorldMesh render_mesh;  // empty without objects: the world's mesh is rendered
  std::vector<size_t> first_vertex;
  std::vector<MeshClass> classes;
};

NavmeshConfig NavmeshConfigFor(const RobotProfile& profile) {
  NavmeshConfig config;
  config.agent_radius_m = profile.body_radius_m;
  config.agent_height_m = profile.body_height_m;
  config.max_climb_m = profile.max_step_height_m;
  if (profile.max_slope_rad > 0) config.max_slope_rad = profile.max_slope_rad;
  return config;
}

absl::StatusOr<std::shared_ptr<const Navmesh>> NavmeshCache::Get(const LoadedWorld& world,
                                                                const NavmeshConfig& config) {
  const std::string key = NavmeshKey(world.world_id, config);
  // Built under the lock: two sessions asking for the same navmesh at once get one build.
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = navmeshes_.find(key);
  if (it != navmeshes_.end()) return it->second;
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<Navmesh> built, Navmesh::Build(world.mesh, config));
  std::shared_ptr<const Navmesh> shared(std::move(built));
  navmeshes_.emplace(key, shared);
  return shared;
}

absl::StatusOr<std::shared_ptr<const Navmesh>> NavmeshCache::GetWithContent(const std::string& content_key,
                                                                           const WorldMesh& mesh,
                                                                           const NavmeshConfig& config) {
  const std::string key = NavmeshKey(content_key, config);
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = content_navmeshes_.begin(); it != content_navmeshes_.end();) {
    it = it->second.expired() ? content_navmeshes_.erase(it) : std::next(it);
  }
  auto it = content_navmeshes_.find(key);
  if (it != content_navmeshes_.end()) return it->second.lock();
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<Navmesh> built, Navmesh::Build(mesh, config));
  std::shared_ptr<const Navmesh> shared(std::move(built));
  content_navmeshes_.emplace(key, shared);
  return shared;
}

std::vector<double> StoreyFloorHeights(const WorldMesh& mesh) {
  const uint16_t floor_class = mesh.ClassId("floor");
  std::vector<double> heights;
  if (floor_class == 0) return heights;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t instance = mesh.triangle_instance[t];
    if (mesh.triangle_class[t] != floor_class || instance == 0 || instance > mesh.instances.size()) continue;
    const int storey = mesh.instances[instance - 1].storey;
    if (storey < 0) continue;
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const double z = (mesh.vertices[tri[0]].z() + mesh.vertices[tri[1]].z() + mesh.vertices[tri[2]].z()) / 3.0;
    if (static_cast<size_t>(storey) >= heights.size()) heights.resize(storey + 1, std::numeric_limits<double>::infinity());
    heights[storey] = std::min(heights[storey], z);
  }
  return heights;
}

std::vector<VisibleInstance> VisibleInstances(const RenderTargets& images) {
  // This runs on every frame that reports ground truth, so it walks each row in runs of one instance id
  // (objects cover spans of pixels) rather than pixel by pixel. Instance ids are dense (1 .. instances of
  // the mesh and its objects): a table indexed by id, grown as ids appear.
  const int w = images.width_px, h = images.height_px;
  constexpr uint32_t kInfinityBits = 0x7f800000u;  // +infinity: above every positive finite float
  std::vector<VisibleInstance> table;
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    const uint32_t* ids = images.instance_id.data() + row;
    const float* depth = images.depth_m.data() + row;
    for (int x = 0; x < w;) {
      const uint32_t id = ids[x];
      int end = x + 1;
      while (end < w && ids[end] == id) ++end;
      if (id != 0) {
        // Nearest depth of the run; 0 (no return, out of range) reads as none. Positive floats order as
        // their bit patterns, and bits - 1 sends 0 (and negative values) above every positive finite
        // depth: an unsigned minimum the compiler vectorises.
        uint32_t nearest_key = std::numeric_limits<uint32_t>::max();
        for (int i = x; i < end; ++i) {
          uint32_t bits;
          std::memcpy(&bits, &depth[i], sizeof bits);
          nearest_key = std::min(nearest_key, bits - 1u);
        }
        const bool has_depth = nearest_key < kInfinityBits - 1u;
        float nearest = 0.0f;
        if (has_depth) {
          const uint32_t bits = nearest_key + 1u;
          std::memcpy(&nearest, &bits, sizeof nearest);
        }
        if (id >= table.size()) table.resize(id + 1);
        VisibleInstance& v = table[id];
        if (v.pixel_count == 0) {
          v = {id, images.class_id[row + x], 0, x, y, end, y + 1, 0.0f};
        } else {
          v.x_min = std::min(v.x_min, x);
          v.x_max = std::max(v.x_max, end);
          v.y_max = y + 1;
        }
        v.pixel_count += static_cast<uint32_t>(end - x);
        if (has_depth && (v.min_depth_m == 0.0f || nearest < v.min_depth_m)) v.min_depth_m = nearest;
      }
      x = end;
    }
  }
  std::vector<VisibleInstance> out;
  for (const VisibleInstance& v : table) {
    if (v.pixel_count > 0) out.push_back(v);
  }
  return out;
}

SimSession::SimSession(SessionConfig config, std::unique_ptr<World> world, std::shared_ptr<const Navmesh> navmesh,
                       MotionModel motion, Content content)
    : config_(std::move(config)),
      world_(std::move(world)),
      navmesh_(std::move(navmesh)),
      motion_(std::move(motion)),
      objects_(std::move(content.objects)),
      classes_(std::move(content.classes)),
      object_first_vertex_(std::move(content.first_vertex)),
      render_mesh_(std::move(content.render_mesh)),
      object_bodies_(std::move(content.bodies)),
      open_(objects_.size(), false),
      noise_(config_.seed) {
  RebuildRenderer();
}

void SimSession::RebuildRenderer() {
  RasterizerOptions options;
  options.threads = std::max(1, config_.render_threads);
  renderer_ = std::make_unique<CpuRasterizer>(objects_.empty() ? world_->mesh() : render_mesh_, options);
}

SimSession::~SimSession() = default;

absl::StatusOr<std::unique_ptr<SimSession>> SimSession::Create(SessionConfig config, NavmeshCache* navmeshes) {
  if (!IsSessionId(config.session_id)) {
    return absl::InvalidArgumentError(
        absl::StrCat("session_id: '", config.session_id.substr(0, 130), "' is not 1-128 characters of [A-Za-z0-9._-]"));
  }
  if (config.world == nullptr) return absl::InvalidArgumentError("world: required");
  if (config.video_buffer_frames < 1 || config.video_buffer_frames > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("motion.video_buffer_frames: ", config.video_buffer_frames, " is outside [1, 1000]"));
  }
  if (!(config.odometry_position_noise_m >= 0) || !(config.odometry_yaw_noise_rad >= 0) ||
      !std::isfinite(config.odometry_position_noise_m) || !std::isfinite(config.odometry_yaw_noise_rad)) {
    return absl::InvalidArgumentError("motion: odometry noise must be finite and not negative");
  }
  SITENAV_RETURN_IF_ERROR(Annotate(ValidateRobotProfile(config.profile), "robot_profile"));
  if (config.clutter.enabled) SITENAV_RETURN_IF_ERROR(ValidateClutterConfig(config.clutter));
  const WorldMesh& mesh = config.world->mesh;
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<World> world, World::Create(mesh));
  SITENAV_ASSIGN_OR_RETURN(MotionModel motion, MotionModel::Create(world.get(), config.profile, config.motion));

  // Content: explicit placements first, then the generated layout around them.
  Content content;
  const auto first_id = static_cast<uint32_t>(mesh.instances.size() + 1);
  SITENAV_ASSIGN_OR_RETURN(content.objects, PlaceObjects(*world, config.placements, first_id));
  if (config.clutter.enabled) {
    LayoutInput input;
    input.areas = !config.clutter_areas.empty()       ? config.clutter_areas
                  : !config.world->spaces.empty() ? AreasFromSpaces(config.world->spaces)
                                                  : AreasFromMesh(mesh);
    input.keep_clear = config.keep_clear.empty() ? DoorwaysFromMesh(*world) : config.keep_clear;
    input.existing = content.objects;
    std::vector<PlacedObject> generated =
        GenerateLayout(*world, input, config.clutter, first_id + static_cast<uint32_t>(content.objects.size()));
    for (PlacedObject& o : generated) content.objects.push_back(std::move(o));
  }
  content.classes = mesh.classes;
  std::shared_ptr<const Navmesh> navmesh;
  const NavmeshConfig navmesh_config = NavmeshConfigFor(config.profile);
  if (content.objects.empty()) {
    SITENAV_ASSIGN_OR_RETURN(navmesh, navmeshes->Get(*config.world, navmesh_config));
  } else {
    std::string boxes;  // what the navmesh depends on, for its cache key
    WorldMesh navmesh_mesh = mesh;
    NavmeshConfig with_objects = navmesh_config;
    for (const PlacedObject& o : content.objects) {
      std::vector<BodyId>& bodies = content.bodies.emplace_back();
      for (const BoxSpec& b : o.boxes) {
        SITENAV_ASSIGN_OR_RETURN(BodyId body, world->AddBox(b));
        bodies.push_back(body);
      }
      if (!Blocks(o, config.profile)) continue;
      AppendBoxTriangles(o.boxes, &navmesh_mesh);
      for (const BoxSpec& b : o.boxes) {
        boxes += absl::StrFormat("%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f;", b.center.x(), b.center.y(), b.center.z(),
                                 b.half_extents.x(), b.half_extents.y(), b.half_extents.z(), b.yaw_rad);
      }
    }
    // Objects are never walked on: a pallet top is not floor.
    for (const MeshClass& c : ObjectClasses()) {
      with_objects.non_walkable_classes.push_back(c.name);
      navmesh_mesh.classes.push_back(c);
    }
    SITENAV_ASSIGN_OR_RETURN(navmesh, navmeshes->GetWithContent(
                                          absl::StrCat(config.world->world_id, "+", Sha256Hex(boxes)), navmesh_mesh,
                                          with_objects));
    // AppendObjects writes 8 vertices per box, object after object.
    content.render_mesh = mesh;
    size_t vertex = mesh.vertices.size();
    for (const PlacedObject& o : content.objects) {
      content.first_vertex.push_back(vertex);
      vertex += 8 * o.boxes.size();
    }
    AppendObjects(content.objects, &content.render_mesh);
    content.classes = content.render_mesh.classes;
  }
  return std::unique_ptr<SimSession>(new SimSession(std::move(config), std::move(world), std::move(navmesh),
                                                    std::move(motion), std::move(content)));
}

std::vector<bool> SimSession::OpenObjects() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return open_;
}

void SimSession::SetObjectBoxes(size_t i, const std::vector<BoxSpec>& boxes) {
  std::vector<BodyId>& bodies = object_bodies_[i];
  for (size_t k = 0; k < boxes.size(); ++k) {
    const std::optional<BoxSpec> now = world_->Box(bodies[k]);
    if (now && now->half_extents == boxes[k].half_extents) {
      if (now->center != boxes[k].center || now->yaw_rad != boxes[k].yaw_rad) {
        (void)world_->MoveBox(bodies[k], boxes[k].center, boxes[k].yaw_rad);  // the body exists
      }
    } else {
      // A lid that stands up changes its extents: a new body.
      (void)world_->RemoveBox(bodies[k]);
      absl::StatusOr<BodyId> body = world_->AddBox(boxes[k]);  // a box it took before: valid
      if (body.ok()) bodies[k] = *body;
    }
  }
  WorldMesh moved;
  AppendBoxTriangles(boxes, &moved);
  std::copy(moved.vertices.begin(), moved.vertices.end(), render_mesh_.vertices.begin() + object_first_vertex_[i]);
}

void SimSession::Open(ActionOutcome* out) {
  const int i = OpenableInReach(objects_, open_, state_.robot.pose, config_.profile.action_space.open_reach_m);
  if (i < 0) return;
  SetObjectBoxes(i, OpenedBoxes(objects_[i], state_.robot.pose.position.head<2>()));
  RebuildRenderer();
  open_[i] = true;
  out->opened_instance_id = objects_[i].instance_id;
  ++state_.object_interactions;
}

void SimSession::UpdateDerived() {
  const Eigen::Vector3d& p = state_.robot.pose.position;
  std::optional<WorldHit> ground = world_->CastRay(p + Eigen::Vector3d(0, 0, 0.1), p - Eigen::Vector3d(0, 0, 5.0));
  state_.storey = -1;
  if (ground && ground->instance_id > 0 && ground->instance_id <= world_->mesh().instances.size()) {
    state_.storey = world_->mesh().instances[ground->instance_id - 1].storey;
  }
  const SpaceArea* space = SpaceAt(config_.world->spaces, p);
  state_.space_code = space != nullptr ? space->code : "";
}

absl::StatusOr<SessionState> SimSession::Place(const PlaceRequest& request) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::optional<RobotState> placed;
  if (request.pose.has_value()) {
    Pose pose = *request.pose;
    if (!Finite(pose)) return absl::InvalidArgumentError("pose: not finite");
    if (request.snap_to_navmesh) {
      SITENAV_ASSIGN_OR_RETURN(SnappedPoint snapped, navmesh_->Snap(pose.position, 1.0));
      if (!snapped.found) return absl::InvalidArgumentError("pose: no navigable point within 1 m");
      pose.position = snapped.point;
    }
    SITENAV_ASSIGN_OR_RETURN(RobotState state, motion_.Place(pose, request.mode));
    placed = state;
  } else if (request.random_seed.has_value()) {
    // Navigable points of the largest island; a few may still be refused (under a low beam): try on.
    SampleFilter filter;
    filter.island = 0;
    SITENAV_ASSIGN_OR_RETURN(std::vector<SnappedPoint> points,
                             navmesh_->SampleNavigablePoints(32, *request.random_seed, filter));
    std::mt19937_64 yaw_rng(*request.random_seed);
    for (const SnappedPoint& point : points) {
      const double yaw = std::uniform_real_distribution<double>(-M_PI, M_PI)(yaw_rng);
      absl::StatusOr<RobotState> state = motion_.Place({point.point, yaw}, request.mode);
      if (state.ok()) {
        placed = *state;
        break;
      }
    }
    if (!placed) return absl::FailedPreconditionError("no navigable pose found for the robot on the largest island");
  } else {
    return absl::InvalidArgumentError("placement: a pose or a random_seed is required");
  }
  const SessionState previous = state_;
  state_ = SessionState();
  state_.robot = *placed;
  if (previous.placed && !request.reset_world) {
    // Counters run on unless the world is reset.
    RobotState& r = state_.robot;
    const RobotState& p = previous.robot;
    r.step_count = p.step_count;
    r.collision_count = p.collision_count;
    r.distance_m = p.distance_m;
    r.climbed_m = p.climbed_m;
    r.sim_time_s = p.sim_time_s;
    r.land_time_s = p.land_time_s;
    r.air_time_s = p.air_time_s;
    r.land_distance_m = p.land_distance_m;
    r.air_distance_m = p.air_distance_m;
    r.mode_switches = p.mode_switches;
    r.land_energy_j = p.land_energy_j;
    r.air_energy_j = p.air_energy_j;
    r.switch_energy_j = p.switch_energy_j;
    state_.object_interactions = previous.object_interactions;
  }
  if (request.reset_world) {
    video_.clear();
    const bool any_open = std::find(open_.begin(), open_.end(), true) != open_.end();
    for (size_t i = 0; i < objects_.size(); ++i) {
      if (open_[i]) SetObjectBoxes(i, objects_[i].boxes);
      open_[i] = false;
    }
    if (any_open) RebuildRenderer();
  }
  state_.odometry = state_.robot.pose;
  state_.placed = true;
  UpdateDerived();
  return state_;
}

absl::StatusOr<StepOutcome> SimSession::Step(const std::vector<Action>& actions, const StepOptions& options) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!state_.placed) return absl::FailedPreconditionError("the robot is not placed yet: call PlaceRobot first");
  if (options.expected_step_count && *options.expected_step_count != state_.robot.step_count) {
    return absl::FailedPreconditionError(absl::StrCat("expected_step_count: ", *options.expected_step_count,
                                                      ", but the session is at step ", state_.robot.step_count));
  }
  const auto start = std::chrono::steady_clock::now();
  StepOutcome out;
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (Action action : actions) {
    ActionOutcome result;
    result.action = action;
    if (state_.stopped) {
      result.refusal_reason = "the robot stopped (ACTION_STOP); place it again to go on";
      out.results.push_back(result);
      continue;
    }
    const Pose before = state_.robot.pose;
    result = motion_.Step(action, &state_.robot);
    if (result.executed && action == Action::kStop) state_.stopped = true;
    if (result.executed && action == Action::kOpen) Open(&result);
    if (result.executed) {
      // Odometry: the true motion in the body frame, applied to the odometry pose, plus noise that
      // grows with distance and angle (dead reckoning drifts).
      const Pose& after = state_.robot.pose;
      const Eigen::Vector3d world_delta = after.position - before.position;
      const Eigen::Vector3d body_delta = Eigen::AngleAxisd(-before.yaw_rad, Eigen::Vector3d::UnitZ()) * world_delta;
      const double turned = WrapAngle(after.yaw_rad - before.yaw_rad);
      Eigen::Vector3d noise = Eigen::Vector3d::Zero();
      double yaw_noise = 0.0;
      if (config_.odometry_position_noise_m > 0 && world_delta.norm() > 0) {
        const double sigma = config_.odometry_position_noise_m * world_delta.norm();
        noise = Eigen::Vector3d(sigma * gauss(noise_), sigma * gauss(noise_), 0.0);
      }
      if (config_.odometry_yaw_noise_rad > 0 && turned != 0) {
        yaw_noise = config_.odometry_yaw_noise_rad * std::abs(turned) * gauss(noise_);
      }
      state_.odometry.position += Eigen::AngleAxisd(state_.odometry.yaw_rad, Eigen::Vector3d::UnitZ()) * body_delta + noise;
      state_.odometry.yaw_rad = WrapAngle(state_.odometry.yaw_rad + turned + yaw_noise);
    }
    out.results.push_back(result);
    if (options.stop_on_collision && result.collided) break;
  }
  UpdateDerived();
  out.state = state_;
  out.physics_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

absl::StatusOr<std::vector<CameraRender>> SimSession::Render(const std::vector<std::string>& camera_names,
                                                             const std::optional<Pose>& pose_override, bool record) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!pose_override && !state_.placed) {
    return absl::FailedPreconditionError("the robot is not placed yet: call PlaceRobot or give a pose");
  }
  if (pose_override && !Finite(*pose_override)) return absl::InvalidArgumentError("pose_override: not finite");
  const Pose pose = pose_override ? *pose_override : state_.robot.pose;
  std::vector<const CameraSpec*> cameras;
  for (const std::string& name : camera_names) {
    auto it = std::find_if(config_.profile.cameras.begin(), config_.profile.cameras.end(),
                           [&name](const CameraSpec& c) { return c.name == name; });
    if (it == config_.profile.cameras.end()) {
      return absl::NotFoundError(absl::StrCat("camera_names: robot '", config_.profile.name, "' has no camera '", name, "'"));
    }
    cameras.push_back(&*it);
  }
  if (cameras.empty()) {
    for (const CameraSpec& c : config_.profile.cameras) cameras.push_back(&c);
  }
  std::vector<CameraRender> out;
  for (const CameraSpec* spec : cameras) {
    CameraRender render;
    render.camera = spec;
    PinholeCamera camera;
    camera.width_px = static_cast<int>(spec->width_px);
    camera.height_px = static_cast<int>(spec->height_px);
    camera.hfov_rad = spec->hfov_rad;
    camera.min_depth_m = spec->min_depth_m;
    camera.max_depth_m = spec->max_depth_m;
    camera.world_from_camera = CameraPose(pose.position.head<2>(), pose.position.z(), pose.yaw_rad, spec->mount_position,
                                          spec->mount_yaw_rad, spec->pitch_down_rad);
    render.world_from_camera = camera.world_from_camera;
    renderer_->Render(camera, &render.images);
    if (record) {
      RenderTargets frame;
      frame.width_px = render.images.width_px;
      frame.height_px = render.images.height_px;
      frame.rgb = render.images.rgb;
      auto& buffer = video_[spec->name];
      buffer.emplace_back(state_.robot.step_count, std::move(frame));
      while (buffer.size() > static_cast<size_t>(config_.video_buffer_frames)) buffer.pop_front();
    }
    out.push_back(std::move(render));
  }
  return out;
}

absl::StatusOr<std::vector<std::pair<uint32_t, RenderTargets>>> SimSession::VideoBuffer(const std::string& camera_name,
                                                                                      size_t max_frames) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const bool known = std::any_of(config_.profile.cameras.begin(), config_.profile.cameras.end(),
                                 [&](const CameraSpec& c) { return c.name == camera_name; });
  if (!known) {
    return absl::NotFoundError(absl::StrCat("camera_name: robot '", config_.profile.name, "' has no camera '", camera_name, "'"));
  }
  std::vector<std::pair<uint32_t, RenderTargets>> frames;
  auto it = video_.find(camera_name);
  if (it == video_.end()) return frames;
  const size_t count = max_frames == 0 ? it->second.size() : std::min(max_frames, it->second.size());
  frames.assign(it->second.end() - static_cast<std::ptrdiff_t>(count), it->second.end());
  return frames;
}

SessionState SimSession::state() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return state_;
}

bool IsSessionId(const std::string& id) {
  if (id.empty() || id.size() > 128) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' || c == '-';
  });
}

absl::Status SessionRegistry::Add(std::shared_ptr<SimSession> session) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string& id = session->config().session_id;
  if (sessions_.count(id)) return absl::AlreadyExistsError(absl::StrCat("session_id: session '", id, "' exists"));
  if (sessions_.size() >= max_sessions_) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the simulator holds its maximum of ", max_sessions_, " sessions (--max_sim_sessions); delete one first"));
  }
  sessions_.emplace(id, std::move(session));
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<SimSession>> SessionRegistry::Get(const std::string& session_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sessions_.find(session_id);
  if (it == sessions_.end()) {
    return absl::NotFoundError(absl::StrCat("session_id: no session '", session_id.substr(0, 130), "'"));
  }
  return it->second;
}

bool SessionRegistry::Remove(const std::string& session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  return sessions_.erase(session_id) > 0;
}

std::vector<std::shared_ptr<SimSession>> SessionRegistry::List() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::shared_ptr<SimSession>> out;
  for (const auto& [id, session] : sessions_) out.push_back(session);
  return out;
}

size_t SessionRegistry::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return sessions_.size();
}

}  // namespace sitenav::sim
