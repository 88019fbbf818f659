#include "services/orchestrator/episode_generator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/client.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/episode_set.h"

namespace sitenav::orchestrator {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Land-air goals stay on the floor of the start (a point goal, not a climb).
constexpr double kSameFloorM = 0.3;
// The curtain hangs this far at least from start and goal, on a straight stretch at least this long.
constexpr double kCurtainClearanceM = 2.0;
constexpr double kCurtainStretchM = 1.0;
// The ground path with the curtain placed passes this close to its centre.
constexpr double kCurtainOnPathM = 0.05;
// Instances without a space code: their centre snapped to the navmesh within this is their goal.
constexpr double kGoalSnapM = 1.5;
// View points of an ObjectNav goal (habitat-lab's ObjectGoal.view_points): navigable points of the
// instance's own space within the success distance of its bounds, so that the distance to the goal is
// measured to where the object is seen from and never to a point behind a wall. With SiteNav's success
// distance (1 m, to the nearest view point) they are the inner ring round the object, where the robot
// stands beside it: points within half the success distance of the bounds (or within kViewRingM of the
// nearest navigable point when none is that near), at least kViewSpacingM apart.
constexpr double kViewInnerFraction = 0.5;
constexpr double kViewRingM = 0.25;
constexpr double kViewSpacingM = 0.6;
// Navigable points sampled per space to choose view points from, in batches (the simulator's rejection
// sampler gives up on a large count in a small space).
constexpr int kViewSampleBatches = 8;
constexpr uint32_t kViewSamplesPerBatch = 500;
// A view point lies at most this far below the instance's bottom (objects on tables, shelves) and not
// above its top: the instance's storey.
constexpr double kViewBelowM = 1.5;

std::string ProfileFor(const v1::TaskQuota& quota) {
  return quota.robot_profile().empty() ? DefaultRobotProfile(quota.task()) : quota.robot_profile();
}

absl::Status CallFailed(const char* service, const char* call, const grpc::Status& status) {
  return Annotate(FromGrpcStatus(status), absl::StrCat(service, " ", call));
}

struct Geodesic {
  bool reachable = false;
  double distance_m = 0.0;
  double euclidean_m = 0.0;
  uint32_t nearest = 0;
};

class Generator {
 public:
  Generator(const GeneratorServices& services, std::string set_id, const v1::EpisodeSetGeneratorConfig& config)
      : services_(services), set_id_(std::move(set_id)), config_(config), rng_(config.seed()) {
    min_m_ = config.has_min_geodesic_distance_m() ? config.min_geodesic_distance_m() : 1.0;
    max_m_ = config.has_max_geodesic_distance_m() ? config.max_geodesic_distance_m() : 30.0;
    ratio_ = config.has_min_geodesic_ratio() ? config.min_geodesic_ratio() : 1.1;
  }

  ~Generator() {
    for (const std::string& id : sessions_) DeleteSession(id);
  }

  absl::StatusOr<GeneratedEpisodeSet> Run() {
    if (!services_.sim) return absl::FailedPreconditionError("generator: the simulator service is required");
    if (config_.building_id().empty()) return absl::InvalidArgumentError("config.building_id: required");
    if (!(min_m_ >= 0 && max_m_ > min_m_)) {
      return absl::InvalidArgumentError(absl::StrCat("config: geodesic bounds [", min_m_, ", ", max_m_, "] are empty"));
    }
    GeneratedEpisodeSet out;
    out.set.set_episode_set_id(set_id_);
    *out.set.mutable_generator() = config_;
    for (int q = 0; q < config_.quotas_size(); ++q) {
      const v1::TaskQuota& quota = config_.quotas(q);
      const std::string at = absl::StrCat("config.quotas[", q, "]");
      if (quota.task() == v1::TASK_KIND_UNSPECIFIED) return absl::InvalidArgumentError(at + ".task: required");
      const std::string profile = ProfileFor(quota);
      SITENAV_ASSIGN_OR_RETURN(const std::string session, Session(profile));
      uint32_t made = 0;
      const int attempts = kAttemptsPerEpisode * static_cast<int>(std::max<uint32_t>(quota.count(), 1));
      for (int a = 0; a < attempts && made < quota.count(); ++a) {
        v1::EpisodeSpec spec;
        spec.set_task(quota.task());
        spec.set_building_id(config_.building_id());
        spec.set_robot_profile(profile);
        spec.set_seed(rng_());
        *spec.mutable_clutter() = config_.clutter();
        absl::StatusOr<bool> ok = false;
        switch (quota.task()) {
          case v1::TASK_KIND_LAND_AIR_POINT_GOAL:
            ok = LandAir(session, &spec);
            break;
          case v1::TASK_KIND_OBJECT_NAV:
          case v1::TASK_KIND_INTERACTIVE_OBJECT_NAV:
            ok = ObjectNav(session, made, &spec);
            break;
          case v1::TASK_KIND_INSPECTION_ROUTE:
            ok = Inspection(session, &spec);
            break;
          default:
            return absl::InvalidArgumentError(absl::StrCat(at, ".task: ", v1::TaskKind_Name(quota.task()), " is not generated"));
        }
        if (!ok.ok()) return ok.status();
        if (!*ok) {
          ++out.rejected_samples;
          continue;
        }
        spec.set_episode_id(absl::StrFormat("%s-%04d", TaskLabel(quota.task()), out.set.episodes_size()));
        *out.set.add_episodes() = std::move(spec);
        ++made;
      }
      if (made < quota.count()) {
        return absl::FailedPreconditionError(absl::StrCat(at, ": only ", made, " of ", quota.count(), " ",
                                                          v1::TaskKind_Name(quota.task()),
                                                          " episodes meet the constraints after ", attempts, " samples"));
      }
      v1::TaskQuota* count = out.set.add_task_counts();
      *count = quota;
      count->set_robot_profile(profile);
    }
    out.set.set_episode_count(static_cast<uint32_t>(out.set.episodes_size()));
    return out;
  }

 private:
  static std::string TaskLabel(v1::TaskKind task) {
    switch (task) {
      case v1::TASK_KIND_INSPECTION_ROUTE:
        return "inspect";
      case v1::TASK_KIND_OBJECT_NAV:
        return "objectnav";
      case v1::TASK_KIND_INTERACTIVE_OBJECT_NAV:
        return "interactive";
      default:
        return "landair";
    }
  }

  // The sampling session of a profile, opened once.
  absl::StatusOr<std::string> Session(const std::string& profile) {
    const std::string id = absl::StrCat("gen-", set_id_.substr(0, 80), "-", profile);
    if (sessions_.count(id) > 0) return id;
    v1::EpisodeSpec world;
    world.set_robot_profile(profile);
    world.set_seed(config_.seed());
    SITENAV_RETURN_IF_ERROR(CreateSession(id, world));
    sessions_.insert(id);
    return id;
  }

  // A session with the world of `spec` (its profile, seed, clutter and placements).
  absl::Status CreateSession(const std::string& id, const v1::EpisodeSpec& spec) {
    grpc::ClientContext context;
    SetDeadline(context, services_.session_timeout);
    v1::CreateSimSessionRequest request;
    request.set_session_id(id);
    request.mutable_world()->set_building_id(config_.building_id());
    request.set_robot_profile_name(spec.robot_profile());
    request.set_seed(spec.seed());
    *request.mutable_clutter() = config_.clutter();
    *request.mutable_placements() = spec.placements();
    v1::CreateSimSessionResponse response;
    const grpc::Status status = services_.sim->CreateSimSession(&context, request, &response);
    if (!status.ok()) return CallFailed("sim", "CreateSimSession", status);
    const double success_m = response.session().profile().default_success_distance_m();
    view_radius_m_[id] = success_m > 0 ? success_m : 1.0;
    return absl::OkStatus();
  }

  void DeleteSession(const std::string& id) {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::DeleteSimSessionRequest request;
    request.set_session_id(id);
    request.set_allow_missing(true);
    v1::DeleteSimSessionResponse response;
    (void)services_.sim->DeleteSimSession(&context, request, &response);  // the simulator's limits reap leftovers
  }

  absl::StatusOr<v1::GetShortestPathResponse> ShortestPath(const std::string& session, const v1::Point3& start,
                                                           const v1::Point3& end) {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::GetShortestPathRequest request;
    request.set_session_id(session);
    *request.mutable_start() = start;
    *request.mutable_end() = end;
    v1::GetShortestPathResponse response;
    const grpc::Status status = services_.sim->GetShortestPath(&context, request, &response);
    if (!status.ok()) return CallFailed("sim", "GetShortestPath", status);
    return response;
  }

  absl::StatusOr<std::vector<v1::Point3>> Sample(const std::string& session, uint32_t count,
                                                 const std::vector<std::string>& space_codes = {}) {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::SampleNavigablePointsRequest request;
    request.set_session_id(session);
    request.set_count(count);
    request.set_seed(rng_());
    for (const std::string& code : space_codes) request.add_space_codes(code);
    v1::SampleNavigablePointsResponse response;
    const grpc::Status status = services_.sim->SampleNavigablePoints(&context, request, &response);
    // A space without navigable floor (a shaft, a room the robot cannot enter) is a rejected sample.
    if (status.error_code() == grpc::StatusCode::NOT_FOUND && !space_codes.empty()) return std::vector<v1::Point3>{};
    if (!status.ok()) return CallFailed("sim", "SampleNavigablePoints", status);
    std::vector<v1::Point3> points;
    for (const v1::SnappedPoint& p : response.points()) {
      if (p.found()) points.push_back(p.point());
    }
    return points;
  }

  absl::StatusOr<Geodesic> Distance(const std::string& session, const v1::Point3& start,
                                    const std::vector<v1::Point3>& goals) {
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::GetGeodesicDistanceRequest request;
    request.set_session_id(session);
    *request.mutable_start() = start;
    for (const v1::Point3& g : goals) *request.add_goals() = g;
    v1::GetGeodesicDistanceResponse response;
    const grpc::Status status = services_.sim->GetGeodesicDistance(&context, request, &response);
    if (!status.ok()) return CallFailed("sim", "GetGeodesicDistance", status);
    return Geodesic{response.reachable(), response.distance_m(), response.euclidean_distance_m(),
                    response.nearest_goal_index()};
  }

  bool WithinBounds(const Geodesic& g) const {
    return g.reachable && std::isfinite(g.distance_m) && g.distance_m >= min_m_ && g.distance_m <= max_m_;
  }

  void SetStart(const v1::Point3& start, v1::EpisodeSpec* spec) {
    *spec->mutable_start_position() = start;
    std::uniform_real_distribution<double> yaw(-kPi, kPi);
    const double half = 0.5 * yaw(rng_);
    spec->mutable_start_rotation()->set_w(std::cos(half));
    spec->mutable_start_rotation()->set_z(std::sin(half));
  }

  // Start and goal within the bounds and the ratio on one floor, a soft curtain across the path between.
  absl::StatusOr<bool> LandAir(const std::string& session, v1::EpisodeSpec* spec) {
    SITENAV_ASSIGN_OR_RETURN(const std::vector<v1::Point3> points, Sample(session, 2));
    if (points.size() < 2 || std::abs(points[0].z_m() - points[1].z_m()) > kSameFloorM) return false;
    SITENAV_ASSIGN_OR_RETURN(const Geodesic g, Distance(session, points[0], {points[1]}));
    if (!WithinBounds(g) || !(g.euclidean_m > 0) || g.distance_m / g.euclidean_m < ratio_) return false;
    SITENAV_ASSIGN_OR_RETURN(const v1::GetShortestPathResponse response, ShortestPath(session, points[0], points[1]));
    std::vector<Eigen::Vector3d> path;
    for (const v1::Point3& p : response.path().points()) path.push_back(FromProto(p));
    // The straight stretch nearest the path's middle that leaves room for the curtain.
    const double half = 0.5 * response.distance_m();
    double along = 0.0, best_offset = 1e300;
    std::optional<std::pair<Eigen::Vector3d, double>> curtain;  // position, yaw of the path there
    for (size_t i = 1; i < path.size(); ++i) {
      const Eigen::Vector3d d = path[i] - path[i - 1];
      const double length = d.head<2>().norm();
      if (length >= kCurtainStretchM) {
        const double lo = std::max(along + 0.5 * kCurtainStretchM, kCurtainClearanceM);
        const double hi = std::min(along + length - 0.5 * kCurtainStretchM, response.distance_m() - kCurtainClearanceM);
        if (lo <= hi) {
          const double at = std::clamp(half, lo, hi);
          if (std::abs(at - half) < best_offset) {
            best_offset = std::abs(at - half);
            curtain = {{path[i - 1] + d * ((at - along) / length)}, std::atan2(d.y(), d.x())};
          }
        }
      }
      along += length;
    }
    if (!curtain) return false;
    SetStart(points[0], spec);
    v1::EpisodeGoal* goal = spec->add_goals();
    *goal->mutable_position() = points[1];
    v1::ObjectPlacement* placement = spec->add_placements();
    placement->set_category("curtain");
    placement->set_soft(true);
    Eigen::Vector3d base = curtain->first;
    base.z() = std::min(points[0].z_m(), points[1].z_m());
    // The curtain's width runs along its x axis: across the path.
    ToProto(Eigen::Isometry3d(Eigen::Translation3d(base) * Eigen::AngleAxisd(curtain->second + kPi / 2, Eigen::Vector3d::UnitZ())),
            placement->mutable_pose());
    return CheckWithCurtain(*spec, base);
  }

  // The episode's own world (the curtain placed, the episode's seed): the bounds and the ratio still
  // hold, the ground path still runs through the curtain, and info comes from this world.
  absl::StatusOr<bool> CheckWithCurtain(v1::EpisodeSpec& spec, const Eigen::Vector3d& curtain) {
    const std::string id = absl::StrCat("gen-", set_id_.substr(0, 80), "-check");
    SITENAV_RETURN_IF_ERROR(CreateSession(id, spec));
    absl::StatusOr<bool> ok = [&]() -> absl::StatusOr<bool> {
      SITENAV_ASSIGN_OR_RETURN(const Geodesic g, Distance(id, spec.start_position(), {spec.goals(0).position()}));
      if (!WithinBounds(g) || !(g.euclidean_m > 0) || g.distance_m / g.euclidean_m < ratio_) return false;
      SITENAV_ASSIGN_OR_RETURN(const v1::GetShortestPathResponse path,
                               ShortestPath(id, spec.start_position(), spec.goals(0).position()));
      double nearest = std::numeric_limits<double>::infinity();
      for (int i = 1; i < path.path().points_size(); ++i) {
        const Eigen::Vector2d a = FromProto(path.path().points(i - 1)).head<2>();
        const Eigen::Vector2d ab = FromProto(path.path().points(i)).head<2>() - a;
        const double t = std::clamp((curtain.head<2>() - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
        nearest = std::min(nearest, (a + t * ab - curtain.head<2>()).norm());
      }
      if (!(nearest < kCurtainOnPathM)) return false;
      spec.mutable_info()->set_geodesic_distance_m(g.distance_m);
      spec.mutable_info()->set_euclidean_distance_m(g.euclidean_m);
      return true;
    }();
    DeleteSession(id);
    return ok;
  }

  // The view points of `instance` (see kViewInnerFraction), or its centre snapped to the navmesh when it has
  // no space code; empty when no navigable point of its space is near enough.
  absl::StatusOr<std::vector<v1::Point3>> ViewPoints(const std::string& session, const v1::ObjectInstance& instance) {
    if (instance.space_code().empty()) {
      grpc::ClientContext context;
      SetDeadline(context, services_.call_timeout);
      v1::SnapToNavmeshRequest snap;
      snap.set_session_id(session);
      *snap.add_points() = instance.position();
      snap.set_max_distance_m(kGoalSnapM);
      v1::SnapToNavmeshResponse snapped;
      const grpc::Status s = services_.sim->SnapToNavmesh(&context, snap, &snapped);
      if (!s.ok()) return CallFailed("sim", "SnapToNavmesh", s);
      if (snapped.points_size() == 1 && snapped.points(0).found()) return std::vector<v1::Point3>{snapped.points(0).point()};
      return std::vector<v1::Point3>{};
    }
    const std::string key = absl::StrCat(session, "/", instance.space_code());
    auto cached = space_points_.find(key);
    if (cached == space_points_.end()) {
      std::vector<v1::Point3> points;
      for (int batch = 0; batch < kViewSampleBatches; ++batch) {
        SITENAV_ASSIGN_OR_RETURN(const std::vector<v1::Point3> more, Sample(session, kViewSamplesPerBatch, {instance.space_code()}));
        points.insert(points.end(), more.begin(), more.end());
      }
      cached = space_points_.emplace(key, std::move(points)).first;
    }
    const double radius_m = view_radius_m_[session];
    const Eigen::Vector3d lo = FromProto(instance.bounds().min()), hi = FromProto(instance.bounds().max());
    std::vector<std::pair<double, v1::Point3>> candidates;  // gap to the box in XY, point
    for (const v1::Point3& p : cached->second) {
      if (p.z_m() < lo.z() - kViewBelowM || p.z_m() > hi.z()) continue;
      const Eigen::Vector2d q(p.x_m(), p.y_m());
      const double gap = (q - q.cwiseMax(lo.head<2>()).cwiseMin(hi.head<2>())).norm();
      if (gap <= radius_m) candidates.emplace_back(gap, p);
    }
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<v1::Point3> out;
    if (candidates.empty()) return out;
    // The inner ring (where the robot stands beside the object), spaced kViewSpacingM apart.
    const double inner_m = std::min(radius_m, std::max(kViewInnerFraction * radius_m, candidates.front().first + kViewRingM));
    for (const auto& [gap, p] : candidates) {
      if (gap > inner_m) break;
      const bool covered = std::any_of(out.begin(), out.end(), [&](const v1::Point3& q) {
        return std::hypot(q.x_m() - p.x_m(), q.y_m() - p.y_m()) < kViewSpacingM;
      });
      if (!covered) out.push_back(p);
    }
    return out;
  }

  absl::StatusOr<const std::vector<std::pair<std::string, std::vector<v1::Point3>>>*> Categories(const std::string& session) {
    if (categories_.count(session) > 0) return &categories_[session];
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::ListObjectInstancesRequest request;
    request.set_session_id(session);
    for (const std::string& c : config_.object_categories()) request.add_categories(c);
    v1::ListObjectInstancesResponse response;
    const grpc::Status status = services_.sim->ListObjectInstances(&context, request, &response);
    if (!status.ok()) return CallFailed("sim", "ListObjectInstances", status);
    std::map<std::string, std::vector<v1::Point3>> view_points;
    for (const v1::ObjectInstance& o : response.instances()) {
      // Structural elements (doors, columns) are no search targets unless asked for by name.
      if (config_.object_categories().empty() && (o.has_element() || o.soft())) continue;
      SITENAV_ASSIGN_OR_RETURN(std::vector<v1::Point3> points, ViewPoints(session, o));
      std::vector<v1::Point3>& goals = view_points[o.category()];
      goals.insert(goals.end(), points.begin(), points.end());
    }
    std::vector<std::pair<std::string, std::vector<v1::Point3>>>& out = categories_[session];
    for (auto& [category, goals] : view_points) {
      if (!goals.empty()) out.emplace_back(category, std::move(goals));
    }
    if (out.empty()) {
      return absl::FailedPreconditionError(absl::StrCat("config.object_categories: no instance of ",
                                                        config_.object_categories().empty() ? "any category" : "them",
                                                        " lies near the navmesh of building ", config_.building_id()));
    }
    return &out;
  }

  absl::StatusOr<bool> ObjectNav(const std::string& session, uint32_t index, v1::EpisodeSpec* spec) {
    SITENAV_ASSIGN_OR_RETURN(const auto* categories, Categories(session));
    const auto& [category, goals] = (*categories)[index % categories->size()];
    SITENAV_ASSIGN_OR_RETURN(const std::vector<v1::Point3> points, Sample(session, 1));
    if (points.empty()) return false;
    SITENAV_ASSIGN_OR_RETURN(const Geodesic g, Distance(session, points[0], goals));
    if (!WithinBounds(g)) return false;
    SetStart(points[0], spec);
    spec->set_object_category(category);
    for (const v1::Point3& p : goals) {
      v1::EpisodeGoal* goal = spec->add_goals();
      *goal->mutable_position() = p;
      goal->set_object_category(category);
    }
    spec->mutable_info()->set_geodesic_distance_m(g.distance_m);
    spec->mutable_info()->set_euclidean_distance_m(g.euclidean_m);
    return true;
  }

  absl::StatusOr<const std::vector<std::string>*> SpaceCodes() {
    if (space_codes_) return &*space_codes_;
    if (!services_.bim) return absl::FailedPreconditionError("generator: inspection routes need the BIM service");
    grpc::ClientContext context;
    SetDeadline(context, services_.call_timeout);
    v1::GetBuildingRequest request;
    request.set_building_id(config_.building_id());
    request.set_view(v1::RESOURCE_VIEW_FULL);
    v1::GetBuildingResponse response;
    const grpc::Status status = services_.bim->GetBuilding(&context, request, &response);
    if (!status.ok()) return CallFailed("bim", "GetBuilding", status);
    std::vector<std::string> codes;
    for (const v1::Space& space : response.building().spaces()) {
      // Staircases are passed through, not inspected.
      if (space.classification() == v1::SPACE_CLASSIFICATION_STAIR_OVERLAP || space.place().code().empty()) continue;
      codes.push_back(space.place().code());
    }
    std::sort(codes.begin(), codes.end());  // the building's order must not change the set
    if (codes.size() < 2) {
      return absl::FailedPreconditionError(absl::StrCat("building ", config_.building_id(), " has fewer than two spaces"));
    }
    space_codes_ = std::move(codes);
    return &*space_codes_;
  }

  absl::StatusOr<bool> Inspection(const std::string& session, v1::EpisodeSpec* spec) {
    SITENAV_ASSIGN_OR_RETURN(const std::vector<std::string>* codes, SpaceCodes());
    std::uniform_int_distribution<size_t> pick(0, codes->size() - 1);
    const std::string& from = (*codes)[pick(rng_)];
    const std::string& to = (*codes)[pick(rng_)];
    if (from == to) return false;
    SITENAV_ASSIGN_OR_RETURN(const std::vector<v1::Point3> start, Sample(session, 1, {from}));
    SITENAV_ASSIGN_OR_RETURN(const std::vector<v1::Point3> target, Sample(session, 1, {to}));
    if (start.empty() || target.empty()) return false;
    SITENAV_ASSIGN_OR_RETURN(const Geodesic g, Distance(session, start[0], target));
    if (!WithinBounds(g)) return false;
    SetStart(start[0], spec);
    v1::EpisodeGoal* goal = spec->add_goals();
    *goal->mutable_position() = target[0];
    goal->set_space_code(to);
    spec->set_instruction(absl::StrCat("inspect ", to, " starting from ", from));
    spec->set_start_code(from);
    spec->set_target_code(to);
    spec->mutable_info()->set_geodesic_distance_m(g.distance_m);
    spec->mutable_info()->set_euclidean_distance_m(g.euclidean_m);
    return true;
  }

  const GeneratorServices& services_;
  const std::string set_id_;
  const v1::EpisodeSetGeneratorConfig& config_;
  std::mt19937_64 rng_;
  double min_m_, max_m_, ratio_;
  std::set<std::string> sessions_;
  std::map<std::string, std::vector<std::pair<std::string, std::vector<v1::Point3>>>> categories_;
  std::optional<std::vector<std::string>> space_codes_;
  // Navigable points sampled per "<session>/<space code>", for view points.
  std::map<std::string, std::vector<v1::Point3>> space_points_;
  // View points lie within this of their instance: the session's profile's success distance, per session.
  std::map<std::string, double> view_radius_m_;
};

}  // namespace

absl::StatusOr<GeneratedEpisodeSet> GenerateEpisodeSet(const GeneratorServices& services,
                                                       const std::string& episode_set_id,
                                                       const v1::EpisodeSetGeneratorConfig& config) {
  Generator generator(services, episode_set_id, config);
  return generator.Run();
}

}  // namespace sitenav::orchestrator
