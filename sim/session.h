// One simulation session (an episode's world): the robot in its Bullet world, its cameras, the navmesh
// for its body, odometry noise and the video buffer; and the bounded registry of open sessions.
//
//   SITENAV_ASSIGN_OR_RETURN(auto session, SimSession::Create(std::move(config), &navmeshes));
//   SITENAV_ASSIGN_OR_RETURN(RobotState state, session->Place(PlaceRequest{.pose = Pose{{2, 7.5, 0}, 0}}));
//   StepOutcome step = session->Step({Action::kMoveForward, Action::kTurnLeft}, {});
//   SITENAV_ASSIGN_OR_RETURN(std::vector<CameraRender> frames, session->Render({}, std::nullopt));
//
// With content (SessionConfig::clutter, placements; sim/clutter.h) the session's World holds the objects as
// boxes (soft ones passable), its renders show them (the world mesh plus their triangles, under the
// catalogue's classes) and its navmesh is built around the objects that block its robot. OPEN opens the
// openable object in reach in front of the robot (OpenableInReach): a door leaf swings away from the
// robot, a container's door or lid opens and shows what is inside; the renderer is rebuilt on the
// changed mesh (a few milliseconds on the sample building). Placing with reset_world closes them again.
//
// A session is thread-safe: its calls are serialised by its own mutex, so calls on different sessions
// run in parallel. The same configuration, placements and actions give bit-identical states and images.
#ifndef SITENAV_SIM_SESSION_H_
#define SITENAV_SIM_SESSION_H_

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "sim/clutter.h"
#include "sim/motion.h"
#include "sim/navmesh.h"
#include "sim/renderer.h"
#include "sim/robot_profile.h"
#include "sim/world.h"
#include "sim/world_library.h"

namespace sitenav::sim {

// Navmeshes shared by sessions on the same world with the same body (building one takes ~1 s).
class NavmeshCache {
 public:
  absl::StatusOr<std::shared_ptr<const Navmesh>> Get(const LoadedWorld& world, const NavmeshConfig& config);
  // The navmesh of `mesh`, a world with objects identified by `content_key`. Layouts change per episode,
  // so these are shared only while some session holds them.
  absl::StatusOr<std::shared_ptr<const Navmesh>> GetWithContent(const std::string& content_key, const WorldMesh& mesh,
                                                                const NavmeshConfig& config);

 private:
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const Navmesh>> navmeshes_;           // guarded by mutex_
  std::map<std::string, std::weak_ptr<const Navmesh>> content_navmeshes_;  // guarded by mutex_
};

// The navmesh parameters of a robot body.
NavmeshConfig NavmeshConfigFor(const RobotProfile& profile);

struct SessionConfig {
  std::string session_id;
  std::shared_ptr<const LoadedWorld> world;
  RobotProfile profile;
  uint64_t seed = 0;
  MotionOptions motion;
  // Odometry noise: standard deviations per metre travelled and per radian turned (0 = exact).
  double odometry_position_noise_m = 0.0;
  double odometry_yaw_noise_rad = 0.0;
  // Frames kept per camera in the video buffer (seed 000: m = 20).
  int video_buffer_frames = 20;
  // Threads of each render.
  int render_threads = 1;
  // Construction-site content (sim/clutter.h). Generated clutter goes into clutter_areas (empty: the
  // building's spaces, AreasFromSpaces, else the floor of the mesh, AreasFromMesh) and keeps off keep_clear (empty: the doorways of the mesh,
  // DoorwaysFromMesh); a BIM building's spaces and doors may be passed here instead.
  ClutterConfig clutter;
  std::vector<FunctionalArea> clutter_areas;
  std::vector<KeepClearDisc> keep_clear;
  std::vector<ObjectPlacement> placements;
};

// The robot's state with what the session adds to the motion model's.
struct SessionState {
  RobotState robot;
  Pose odometry;           // the pose an agent sees: true pose plus accumulated noise
  bool placed = false;
  bool stopped = false;    // STOP executed; motion refused until the next placement
  int storey = -1;         // storey of the ground under the robot (from the mesh instance), -1 unknown
  std::string space_code;  // the building space the robot is in (SpaceAt); empty when unknown or outside
  uint32_t object_interactions = 0;  // successful OPENs since the last reset
};

struct PlaceRequest {
  std::optional<Pose> pose;              // a pose, or
  std::optional<uint64_t> random_seed;   // a random navigable pose on the largest island
  bool snap_to_navmesh = false;          // snap pose.position to the navmesh (within 1 m) first
  LocomotionMode mode = LocomotionMode::kLand;
  bool reset_world = false;              // also clear counters, video buffer
};

struct StepOptions {
  bool stop_on_collision = false;
  std::optional<uint32_t> expected_step_count;  // FAILED_PRECONDITION unless it equals the step count
};

struct StepOutcome {
  std::vector<ActionOutcome> results;
  SessionState state;
  double physics_time_s = 0.0;
};

// One camera's render.
struct CameraRender {
  const CameraSpec* camera = nullptr;
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  RenderTargets images;
};

// An object instance of the world seen in a frame (ground truth).
struct VisibleInstance {
  uint32_t instance_id = 0;
  uint16_t class_id = 0;
  uint32_t pixel_count = 0;
  int x_min = 0, y_min = 0, x_max = 0, y_max = 0;  // bounding box, max exclusive
  float min_depth_m = 0.0f;
};

// The floor height of each storey of a building world: the lowest floor-class triangle of the
// instances on that storey (index = storey). Empty when the mesh names no storeys (a plain GLB).
std::vector<double> StoreyFloorHeights(const WorldMesh& mesh);

// The instances visible in `images`, by instance id.
std::vector<VisibleInstance> VisibleInstances(const RenderTargets& images);

class SimSession {
 public:
  // INVALID_ARGUMENT for a profile that cannot be simulated or bad content (ValidateClutterConfig,
  // PlaceObjects); the navmesh's error when it cannot be built.
  static absl::StatusOr<std::unique_ptr<SimSession>> Create(SessionConfig config, NavmeshCache* navmeshes);
  ~SimSession();

  const SessionConfig& config() const { return config_; }
  const Navmesh& navmesh() const { return *navmesh_; }
  const World& world() const { return *world_; }
  // The placed objects (closed), by instance id; immutable.
  const std::vector<PlacedObject>& objects() const { return objects_; }
  // Which of objects() are open now.
  std::vector<bool> OpenObjects() const;
  // The classes of what renders show: the world's, and the catalogue's when there are objects.
  const std::vector<MeshClass>& classes() const { return classes_; }

  // Places the robot. INVALID_ARGUMENT for a pose that is not finite or where the body cannot be (in a
  // wall, no ground), naming what is in the way.
  absl::StatusOr<SessionState> Place(const PlaceRequest& request);

  // Executes actions in order. FAILED_PRECONDITION before the first placement or when
  // expected_step_count does not match; refused actions come back with executed = false.
  absl::StatusOr<StepOutcome> Step(const std::vector<Action>& actions, const StepOptions& options);

  // Renders the named cameras (empty = all) from the robot's pose or `pose_override`. When
  // `record` is true the RGB frames join the video buffer. NOT_FOUND for an unknown camera name.
  absl::StatusOr<std::vector<CameraRender>> Render(const std::vector<std::string>& camera_names,
                                                   const std::optional<Pose>& pose_override, bool record = false);

  // The newest frames (at most max_frames, 0 = all) of a camera's video buffer, oldest first, with the
  // step count at which each was rendered.
  absl::StatusOr<std::vector<std::pair<uint32_t, RenderTargets>>> VideoBuffer(const std::string& camera_name,
                                                                            size_t max_frames) const;

  SessionState state() const;

 private:
  struct Content;
  SimSession(SessionConfig config, std::unique_ptr<World> world, std::shared_ptr<const Navmesh> navmesh,
             MotionModel motion, Content content);
  void UpdateDerived();  // storey from the ground under the robot
  // Opens what OPEN reaches from the robot's pose; sets out->opened_instance_id.
  void Open(ActionOutcome* out);
  // Moves object i's boxes in the World and the render mesh (the renderer is rebuilt by the caller).
  void SetObjectBoxes(size_t i, const std::vector<BoxSpec>& boxes);
  void RebuildRenderer();

  const SessionConfig config_;
  const std::unique_ptr<World> world_;
  const std::shared_ptr<const Navmesh> navmesh_;
  const MotionModel motion_;
  const std::vector<PlacedObject> objects_;
  const std::vector<MeshClass> classes_;
  const std::vector<size_t> object_first_vertex_;  // of each object's boxes in render_mesh_
  mutable std::mutex mutex_;
  WorldMesh render_mesh_;                          // guarded by mutex_
  std::vector<std::vector<BodyId>> object_bodies_; // guarded by mutex_
  std::vector<bool> open_;                         // guarded by mutex_
  SessionState state_;                            // guarded by mutex_
  std::mt19937_64 noise_;                         // guarded by mutex_
  std::unique_ptr<CpuRasterizer> renderer_;       // guarded by mutex_
  std::map<std::string, std::deque<std::pair<uint32_t, RenderTargets>>> video_;  // guarded by mutex_
};

// The open sessions, at most `max_sessions` at once.
class SessionRegistry {
 public:
  explicit SessionRegistry(size_t max_sessions) : max_sessions_(max_sessions) {}

  // Adds a session. ALREADY_EXISTS for a taken id, RESOURCE_EXHAUSTED when full.
  absl::Status Add(std::shared_ptr<SimSession> session);
  // NOT_FOUND naming the id.
  absl::StatusOr<std::shared_ptr<SimSession>> Get(const std::string& session_id) const;
  bool Remove(const std::string& session_id);
  std::vector<std::shared_ptr<SimSession>> List() const;  // by id
  size_t size() const;
  size_t max_sessions() const { return max_sessions_; }

 private:
  const size_t max_sessions_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<SimSession>> sessions_;  // guarded by mutex_
};

// Whether `id` is a valid session id: 1-128 characters of [A-Za-z0-9._-].
bool IsSessionId(const std::string& id);

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_SESSION_H_
