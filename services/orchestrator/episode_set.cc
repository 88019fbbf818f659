#include "services/orchestrator/episode_set.h"

#include <zlib.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "nlohmann/json.hpp"

namespace sitenav::orchestrator {
namespace {

using nlohmann::json;

constexpr double kHalfPi = 1.57079632679489661923;

// Y-up world -> Z-up world: a +90 degree turn about X, (x, y, z) -> (x, -z, y).
const Eigen::Quaterniond& ZupFromYup() {
  static const Eigen::Quaterniond q(Eigen::AngleAxisd(kHalfPi, Eigen::Vector3d::UnitX()));
  return q;
}

// Habitat's agent body (x right, y up, looking along -z) from SiteNav's body (x forward, y left, z up).
const Eigen::Quaterniond& HabitatBodyFromBody() {
  static const Eigen::Quaterniond q = [] {
    Eigen::Matrix3d m;
    m.col(0) = Eigen::Vector3d(0, 0, -1);  // forward
    m.col(1) = Eigen::Vector3d(-1, 0, 0);  // left
    m.col(2) = Eigen::Vector3d(0, 1, 0);   // up
    return Eigen::Quaterniond(m);
  }();
  return q;
}

enum class RotationKind { kAgent, kObject };

// Frame changes of axis-aligned rotations leave rounding noise (1e-17) where a component is 0.
Eigen::Quaterniond Clean(Eigen::Quaterniond q) {
  q.normalize();
  for (double* c : {&q.w(), &q.x(), &q.y(), &q.z()}) {
    if (std::abs(*c) < 1e-12) *c = 0.0;
  }
  return q;
}

std::string TaskName(v1::TaskKind task) {
  std::string name = v1::TaskKind_Name(task);
  return absl::AsciiStrToLower(name.substr(std::string("TASK_KIND_").size()));
}

// ---- reading ----

class Reader {
 public:
  explicit Reader(const EpisodeSetReadOptions& options) : options_(options) {}

  absl::Status Bad(const std::string& field, const std::string& what) const {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
  }

  absl::StatusOr<double> Number(const json& j, const std::string& field) const {
    if (!j.is_number()) return Bad(field, "expected a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) return Bad(field, "is not finite");
    return v;
  }

  absl::StatusOr<std::string> String(const json& j, const std::string& field) const {
    if (!j.is_string()) return Bad(field, "expected a string");
    return j.get<std::string>();
  }

  absl::StatusOr<bool> Bool(const json& j, const std::string& field) const {
    if (!j.is_boolean()) return Bad(field, "expected true or false");
    return j.get<bool>();
  }

  absl::StatusOr<uint64_t> Unsigned(const json& j, const std::string& field) const {
    if (!j.is_number_unsigned()) return Bad(field, "expected a non-negative integer");
    return j.get<uint64_t>();
  }

  absl::StatusOr<Eigen::Vector3d> Vector(const json& j, const std::string& field) const {
    if (!j.is_array() || j.size() != 3) return Bad(field, "expected an array of 3 numbers");
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) {
      SITENAV_ASSIGN_OR_RETURN(v[i], Number(j[i], absl::StrCat(field, "[", i, "]")));
    }
    return v;
  }

  absl::Status Position(const json& j, const std::string& field, v1::Point3* out) const {
    SITENAV_ASSIGN_OR_RETURN(const Eigen::Vector3d v, Vector(j, field));
    ToProto(options_.y_up ? Eigen::Vector3d(v.x(), -v.z(), v.y()) : v, out);
    return absl::OkStatus();
  }

  // Habitat writes quaternions as [x, y, z, w].
  absl::Status Rotation(const json& j, const std::string& field, RotationKind kind, v1::Quaternion* out) const {
    if (!j.is_array() || j.size() != 4) return Bad(field, "expected an array of 4 numbers [x, y, z, w]");
    double c[4];
    for (int i = 0; i < 4; ++i) {
      SITENAV_ASSIGN_OR_RETURN(c[i], Number(j[i], absl::StrCat(field, "[", i, "]")));
    }
    Eigen::Quaterniond q(c[3], c[0], c[1], c[2]);
    if (!(q.norm() > 1e-9)) return Bad(field, "is not a rotation (zero quaternion)");
    if (std::abs(q.norm() - 1.0) > 1e-9) q.normalize();  // unit ones are kept bit for bit
    if (options_.y_up) {
      q = Clean(kind == RotationKind::kAgent ? ZupFromYup() * q * HabitatBodyFromBody()
                                             : ZupFromYup() * q * ZupFromYup().conjugate());
    }
    ToProto(q, out);
    return absl::OkStatus();
  }

  absl::Status Task(const json& j, const std::string& field, v1::TaskKind* out) const {
    SITENAV_ASSIGN_OR_RETURN(std::string name, String(j, field));
    for (v1::TaskKind t : {v1::TASK_KIND_INSPECTION_ROUTE, v1::TASK_KIND_OBJECT_NAV, v1::TASK_KIND_INTERACTIVE_OBJECT_NAV,
                           v1::TASK_KIND_LAND_AIR_POINT_GOAL}) {
      if (name == TaskName(t) || name == v1::TaskKind_Name(t)) {
        *out = t;
        return absl::OkStatus();
      }
    }
    return Bad(field, absl::StrCat("unknown task '", name,
                                   "' (inspection_route, object_nav, interactive_object_nav, land_air_point_goal)"));
  }

  // A goal; an ObjectNav goal with view points adds one goal per view point.
  absl::Status Goals(const json& j, const std::string& field, v1::EpisodeSpec* spec) const {
    if (!j.is_object()) return Bad(field, "expected an object");
    v1::EpisodeGoal goal;
    if (j.contains("radius") && !j["radius"].is_null()) {
      SITENAV_ASSIGN_OR_RETURN(const double r, Number(j["radius"], field + ".radius"));
      goal.set_radius_m(r);
    }
    if (j.contains("object_category")) {
      SITENAV_ASSIGN_OR_RETURN(*goal.mutable_object_category(), String(j["object_category"], field + ".object_category"));
    }
    if (j.contains("object_id") && !j["object_id"].is_null()) {
      SITENAV_ASSIGN_OR_RETURN(const uint64_t id, Unsigned(j["object_id"], field + ".object_id"));
      goal.set_instance_id(static_cast<uint32_t>(id));
    }
    if (j.contains("space_code")) {
      SITENAV_ASSIGN_OR_RETURN(*goal.mutable_space_code(), String(j["space_code"], field + ".space_code"));
    }
    const json* view_points = j.contains("view_points") ? &j["view_points"] : nullptr;
    if (view_points != nullptr && view_points->is_array() && !view_points->empty()) {
      for (size_t i = 0; i < view_points->size(); ++i) {
        const std::string at = absl::StrCat(field, ".view_points[", i, "]");
        const json& vp = (*view_points)[i];
        if (!vp.is_object() || !vp.contains("agent_state") || !vp["agent_state"].contains("position")) {
          return Bad(at, "expected {\"agent_state\": {\"position\": [x, y, z]}}");
        }
        v1::EpisodeGoal* out = spec->add_goals();
        *out = goal;
        SITENAV_RETURN_IF_ERROR(Position(vp["agent_state"]["position"], at + ".agent_state.position", out->mutable_position()));
      }
      return absl::OkStatus();
    }
    if (!j.contains("position")) return Bad(field + ".position", "missing");
    SITENAV_RETURN_IF_ERROR(Position(j["position"], field + ".position", goal.mutable_position()));
    *spec->add_goals() = std::move(goal);
    return absl::OkStatus();
  }

  absl::Status Clutter(const json& j, const std::string& field, v1::ClutterConfig* out) const {
    if (!j.is_object()) return Bad(field, "expected an object");
    for (const auto& [key, value] : j.items()) {
      const std::string at = absl::StrCat(field, ".", key);
      if (key == "enabled") {
        SITENAV_ASSIGN_OR_RETURN(const bool b, Bool(value, at));
        out->set_enabled(b);
      } else if (key == "layout_seed") {
        SITENAV_ASSIGN_OR_RETURN(const uint64_t v, Unsigned(value, at));
        out->set_layout_seed(v);
      } else if (key == "categories") {
        if (!value.is_array()) return Bad(at, "expected an array of strings");
        for (size_t i = 0; i < value.size(); ++i) {
          SITENAV_ASSIGN_OR_RETURN(*out->add_categories(), String(value[i], absl::StrCat(at, "[", i, "]")));
        }
      } else if (key == "density_per_m2") {
        SITENAV_ASSIGN_OR_RETURN(const double v, Number(value, at));
        out->set_density_per_m2(v);
      } else if (key == "soft_obstacle_count" || key == "rigid_lookalike_count" || key == "openable_container_count") {
        SITENAV_ASSIGN_OR_RETURN(const uint64_t v, Unsigned(value, at));
        const auto count = static_cast<uint32_t>(v);
        if (key == "soft_obstacle_count") out->set_soft_obstacle_count(count);
        if (key == "rigid_lookalike_count") out->set_rigid_lookalike_count(count);
        if (key == "openable_container_count") out->set_openable_container_count(count);
      } else {
        return Bad(at, "unknown field");
      }
    }
    return absl::OkStatus();
  }

  absl::Status Placement(const json& j, const std::string& field, v1::ObjectPlacement* out) const {
    if (!j.is_object()) return Bad(field, "expected an object");
    if (!j.contains("category")) return Bad(field + ".category", "missing");
    SITENAV_ASSIGN_OR_RETURN(*out->mutable_category(), String(j["category"], field + ".category"));
    if (!j.contains("position")) return Bad(field + ".position", "missing");
    SITENAV_RETURN_IF_ERROR(Position(j["position"], field + ".position", out->mutable_pose()->mutable_position()));
    if (j.contains("rotation")) {
      SITENAV_RETURN_IF_ERROR(
          Rotation(j["rotation"], field + ".rotation", RotationKind::kObject, out->mutable_pose()->mutable_orientation()));
    } else {
      out->mutable_pose()->mutable_orientation()->set_w(1.0);
    }
    if (j.contains("scale")) {
      SITENAV_ASSIGN_OR_RETURN(const double s, Number(j["scale"], field + ".scale"));
      out->set_scale(s);
    }
    if (j.contains("soft")) {
      SITENAV_ASSIGN_OR_RETURN(const bool b, Bool(j["soft"], field + ".soft"));
      out->set_soft(b);
    }
    if (j.contains("openable")) {
      SITENAV_ASSIGN_OR_RETURN(const bool b, Bool(j["openable"], field + ".openable"));
      out->set_openable(b);
    }
    if (j.contains("contents")) {
      const json& c = j["contents"];
      if (!c.is_array()) return Bad(field + ".contents", "expected an array of strings");
      for (size_t i = 0; i < c.size(); ++i) {
        SITENAV_ASSIGN_OR_RETURN(*out->add_contents(), String(c[i], absl::StrCat(field, ".contents[", i, "]")));
      }
    }
    return absl::OkStatus();
  }

  absl::Status Episode(const json& j, const std::string& field, v1::TaskKind default_task,
                       const json* goals_by_category, v1::EpisodeSpec* spec) const {
    if (!j.is_object()) return Bad(field, "expected an object");
    if (!j.contains("episode_id")) return Bad(field + ".episode_id", "missing");
    const json& id = j["episode_id"];
    if (id.is_number_unsigned()) {
      spec->set_episode_id(std::to_string(id.get<uint64_t>()));
    } else {
      SITENAV_ASSIGN_OR_RETURN(*spec->mutable_episode_id(), String(id, field + ".episode_id"));
    }
    spec->set_task(default_task);
    if (j.contains("task")) {
      v1::TaskKind task = v1::TASK_KIND_UNSPECIFIED;
      SITENAV_RETURN_IF_ERROR(Task(j["task"], field + ".task", &task));
      spec->set_task(task);
    }
    for (const char* key : {"scene_id", "building_id", "robot_profile", "object_category", "start_code", "target_code"}) {
      if (!j.contains(key) || j[key].is_null()) continue;
      SITENAV_ASSIGN_OR_RETURN(std::string value, String(j[key], absl::StrCat(field, ".", key)));
      const std::string_view k = key;
      if (k == "scene_id") spec->set_scene_id(std::move(value));
      if (k == "building_id") spec->set_building_id(std::move(value));
      if (k == "robot_profile") spec->set_robot_profile(std::move(value));
      if (k == "object_category") spec->set_object_category(std::move(value));
      if (k == "start_code") spec->set_start_code(std::move(value));
      if (k == "target_code") spec->set_target_code(std::move(value));
    }
    if (spec->building_id().empty() && spec->scene_id().empty()) spec->set_building_id(options_.default_building_id);
    if (spec->task() == v1::TASK_KIND_UNSPECIFIED && !spec->object_category().empty()) {
      spec->set_task(v1::TASK_KIND_OBJECT_NAV);  // habitat ObjectNav files carry no task name
    }
    if (j.contains("start_position")) {
      SITENAV_RETURN_IF_ERROR(Position(j["start_position"], field + ".start_position", spec->mutable_start_position()));
    }
    if (j.contains("start_rotation")) {
      SITENAV_RETURN_IF_ERROR(
          Rotation(j["start_rotation"], field + ".start_rotation", RotationKind::kAgent, spec->mutable_start_rotation()));
    }
    if (j.contains("goals")) {
      const json& goals = j["goals"];
      if (!goals.is_array()) return Bad(field + ".goals", "expected an array");
      for (size_t i = 0; i < goals.size(); ++i) {
        SITENAV_RETURN_IF_ERROR(Goals(goals[i], absl::StrCat(field, ".goals[", i, "]"), spec));
      }
    }
    // Habitat ObjectNav keeps the goals once per scene and category: "<scene file name>_<category>".
    if (spec->goals().empty() && !spec->object_category().empty() && goals_by_category != nullptr) {
      const std::string key =
          absl::StrCat(std::filesystem::path(spec->scene_id()).filename().string(), "_", spec->object_category());
      if (goals_by_category->contains(key)) {
        const json& goals = (*goals_by_category)[key];
        if (!goals.is_array()) return Bad(absl::StrCat("goals_by_category.", key), "expected an array");
        for (size_t i = 0; i < goals.size(); ++i) {
          SITENAV_RETURN_IF_ERROR(Goals(goals[i], absl::StrCat("goals_by_category.", key, "[", i, "]"), spec));
        }
      }
    }
    if (j.contains("instruction") && !j["instruction"].is_null()) {
      const json& in = j["instruction"];
      if (in.is_string()) {
        spec->set_instruction(in.get<std::string>());
      } else if (in.is_object() && in.contains("instruction_text")) {
        SITENAV_ASSIGN_OR_RETURN(*spec->mutable_instruction(),
                                 String(in["instruction_text"], field + ".instruction.instruction_text"));
      } else {
        return Bad(field + ".instruction", "expected {\"instruction_text\": \"...\"}");
      }
    }
    if (j.contains("reference_path") && !j["reference_path"].is_null()) {
      const json& path = j["reference_path"];
      if (!path.is_array()) return Bad(field + ".reference_path", "expected an array of [x, y, z]");
      for (size_t i = 0; i < path.size(); ++i) {
        SITENAV_RETURN_IF_ERROR(Position(path[i], absl::StrCat(field, ".reference_path[", i, "]"),
                                         spec->mutable_reference_path()->add_points()));
      }
    }
    if (j.contains("info") && j["info"].is_object()) {
      const json& info = j["info"];
      if (info.contains("geodesic_distance") && !info["geodesic_distance"].is_null()) {
        SITENAV_ASSIGN_OR_RETURN(const double d, Number(info["geodesic_distance"], field + ".info.geodesic_distance"));
        spec->mutable_info()->set_geodesic_distance_m(d);
      }
      if (info.contains("euclidean_distance") && !info["euclidean_distance"].is_null()) {
        SITENAV_ASSIGN_OR_RETURN(const double d, Number(info["euclidean_distance"], field + ".info.euclidean_distance"));
        spec->mutable_info()->set_euclidean_distance_m(d);
      }
    }
    if (j.contains("seed")) {
      SITENAV_ASSIGN_OR_RETURN(const uint64_t seed, Unsigned(j["seed"], field + ".seed"));
      spec->set_seed(seed);
    }
    if (j.contains("max_steps")) {
      SITENAV_ASSIGN_OR_RETURN(const uint64_t steps, Unsigned(j["max_steps"], field + ".max_steps"));
      spec->set_max_steps(static_cast<uint32_t>(steps));
    }
    if (j.contains("success_distance")) {
      SITENAV_ASSIGN_OR_RETURN(const double d, Number(j["success_distance"], field + ".success_distance"));
      spec->set_success_distance_m(d);
    }
    if (j.contains("clutter")) SITENAV_RETURN_IF_ERROR(Clutter(j["clutter"], field + ".clutter", spec->mutable_clutter()));
    if (j.contains("placements")) {
      const json& p = j["placements"];
      if (!p.is_array()) return Bad(field + ".placements", "expected an array");
      for (size_t i = 0; i < p.size(); ++i) {
        SITENAV_RETURN_IF_ERROR(Placement(p[i], absl::StrCat(field, ".placements[", i, "]"), spec->add_placements()));
      }
    }
    return absl::OkStatus();
  }

 private:
  const EpisodeSetReadOptions& options_;
};

// ---- writing ----

class Writer {
 public:
  explicit Writer(const EpisodeSetWriteOptions& options) : options_(options) {}

  json Position(const v1::Point3& p) const {
    const Eigen::Vector3d v = FromProto(p);
    if (options_.y_up) return json::array({v.x(), v.z(), -v.y()});
    return json::array({v.x(), v.y(), v.z()});
  }

  json Rotation(const v1::Quaternion& proto, RotationKind kind) const {
    if (!options_.y_up) return json::array({proto.x(), proto.y(), proto.z(), proto.w()});
    const Eigen::Quaterniond q = FromProto(proto);
    const Eigen::Quaterniond h = Clean(kind == RotationKind::kAgent
                                           ? ZupFromYup().conjugate() * q * HabitatBodyFromBody().conjugate()
                                           : ZupFromYup().conjugate() * q * ZupFromYup());
    return json::array({h.x(), h.y(), h.z(), h.w()});
  }

  json Episode(const v1::EpisodeSpec& spec) const {
    json j;
    j["episode_id"] = spec.episode_id();
    j["task"] = TaskName(spec.task());
    j["scene_id"] = spec.scene_id();
    if (!spec.building_id().empty()) j["building_id"] = spec.building_id();
    if (!spec.robot_profile().empty()) j["robot_profile"] = spec.robot_profile();
    if (spec.has_start_position()) j["start_position"] = Position(spec.start_position());
    if (spec.has_start_rotation()) j["start_rotation"] = Rotation(spec.start_rotation(), RotationKind::kAgent);
    json goals = json::array();
    for (const v1::EpisodeGoal& g : spec.goals()) {
      json goal;
      goal["position"] = Position(g.position());
      goal["radius"] = g.radius_m() > 0 ? json(g.radius_m()) : json(nullptr);
      if (!g.object_category().empty()) goal["object_category"] = g.object_category();
      if (g.instance_id() != 0) goal["object_id"] = g.instance_id();
      if (!g.space_code().empty()) goal["space_code"] = g.space_code();
      goals.push_back(std::move(goal));
    }
    j["goals"] = std::move(goals);
    if (!spec.object_category().empty()) j["object_category"] = spec.object_category();
    if (!spec.instruction().empty()) j["instruction"] = {{"instruction_text", spec.instruction()}};
    if (!spec.start_code().empty()) j["start_code"] = spec.start_code();
    if (!spec.target_code().empty()) j["target_code"] = spec.target_code();
    if (spec.reference_path().points_size() > 0) {
      json path = json::array();
      for (const v1::Point3& p : spec.reference_path().points()) path.push_back(Position(p));
      j["reference_path"] = std::move(path);
    }
    if (spec.has_info()) j["info"] = {{"geodesic_distance", spec.info().geodesic_distance_m()},
                 {"euclidean_distance", spec.info().euclidean_distance_m()}};
    j["seed"] = spec.seed();
    if (spec.has_max_steps()) j["max_steps"] = spec.max_steps();
    if (spec.has_success_distance_m()) j["success_distance"] = spec.success_distance_m();
    if (spec.has_clutter()) {
      const v1::ClutterConfig& c = spec.clutter();
      json clutter = {{"enabled", c.enabled()},
                      {"layout_seed", c.layout_seed()},
                      {"soft_obstacle_count", c.soft_obstacle_count()},
                      {"rigid_lookalike_count", c.rigid_lookalike_count()},
                      {"openable_container_count", c.openable_container_count()}};
      if (c.categories_size() > 0) clutter["categories"] = std::vector<std::string>(c.categories().begin(), c.categories().end());
      if (c.has_density_per_m2()) clutter["density_per_m2"] = c.density_per_m2();
      j["clutter"] = std::move(clutter);
    }
    if (spec.placements_size() > 0) {
      json placements = json::array();
      for (const v1::ObjectPlacement& p : spec.placements()) {
        json o = {{"category", p.category()},
                  {"position", Position(p.pose().position())},
                  {"rotation", Rotation(p.pose().orientation(), RotationKind::kObject)},
                  {"soft", p.soft()},
                  {"openable", p.openable()}};
        if (p.has_scale()) o["scale"] = p.scale();
        if (p.contents_size() > 0) o["contents"] = std::vector<std::string>(p.contents().begin(), p.contents().end());
        placements.push_back(std::move(o));
      }
      j["placements"] = std::move(placements);
    }
    return j;
  }

 private:
  const EpisodeSetWriteOptions& options_;
};

absl::Status FiniteOrBad(const v1::Point3& p, const std::string& field) {
  if (!std::isfinite(p.x_m()) || !std::isfinite(p.y_m()) || !std::isfinite(p.z_m())) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": is not finite"));
  }
  return absl::OkStatus();
}

bool IsGzip(std::string_view bytes) {
  return bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f && static_cast<unsigned char>(bytes[1]) == 0x8b;
}

}  // namespace

absl::Status ValidateEpisodeSet(const v1::EpisodeSet& set) {
  std::set<std::string> ids;
  for (int i = 0; i < set.episodes_size(); ++i) {
    const v1::EpisodeSpec& e = set.episodes(i);
    const std::string at = absl::StrCat("episodes[", i, "]");
    auto bad = [&](const std::string& field, const std::string& what) {
      return absl::InvalidArgumentError(absl::StrCat(at, ".", field, ": ", what));
    };
    if (e.episode_id().empty()) return bad("episode_id", "is empty");
    if (!ids.insert(e.episode_id()).second) return bad("episode_id", absl::StrCat("'", e.episode_id(), "' is repeated"));
    if (e.task() == v1::TASK_KIND_UNSPECIFIED) return bad("task", "missing (and not implied by an object_category)");
    if (e.building_id().empty() && e.scene_id().empty()) return bad("building_id", "neither building_id nor scene_id is set");
    if (e.has_start_position()) SITENAV_RETURN_IF_ERROR(FiniteOrBad(e.start_position(), at + ".start_position"));
    const bool inspection = e.task() == v1::TASK_KIND_INSPECTION_ROUTE;
    if (!e.has_start_position() && !(inspection && (!e.start_code().empty() || !e.instruction().empty()))) {
      return bad("start_position", "missing (only an inspection may start from a start_code)");
    }
    for (int g = 0; g < e.goals_size(); ++g) {
      const std::string goal = absl::StrCat(at, ".goals[", g, "]");
      SITENAV_RETURN_IF_ERROR(FiniteOrBad(e.goals(g).position(), goal + ".position"));
      if (!(e.goals(g).radius_m() >= 0)) return absl::InvalidArgumentError(goal + ".radius: is negative");
    }
    const bool objects = e.task() == v1::TASK_KIND_OBJECT_NAV || e.task() == v1::TASK_KIND_INTERACTIVE_OBJECT_NAV;
    if (e.goals().empty() && !(objects && !e.object_category().empty()) &&
        !(inspection && (!e.target_code().empty() || !e.instruction().empty()))) {
      return bad("goals", "empty (and no object_category, target_code or instruction gives them)");
    }
    for (int p = 0; p < e.reference_path().points_size(); ++p) {
      SITENAV_RETURN_IF_ERROR(FiniteOrBad(e.reference_path().points(p), absl::StrCat(at, ".reference_path[", p, "]")));
    }
    if (e.info().geodesic_distance_m() < 0) return bad("info.geodesic_distance", "is negative");
    if (e.has_success_distance_m() && !(e.success_distance_m() > 0)) return bad("success_distance", "must be > 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::EpisodeSet> ParseEpisodeSet(std::string_view bytes, const EpisodeSetReadOptions& options) {
  std::string inflated;
  if (IsGzip(bytes)) {
    SITENAV_ASSIGN_OR_RETURN(inflated, GzipDecompress(bytes, options.max_bytes));
    bytes = inflated;
  } else if (bytes.size() > options.max_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("episode set: ", bytes.size(), " bytes is more than ", options.max_bytes));
  }
  const json root = json::parse(bytes.begin(), bytes.end(), nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return absl::InvalidArgumentError("episode set: not valid JSON");
  if (!root.is_object() || !root.contains("episodes") || !root["episodes"].is_array()) {
    return absl::InvalidArgumentError("episodes: expected an array under the top-level key \"episodes\"");
  }
  Reader reader(options);
  v1::EpisodeSet set;
  for (const char* key : {"episode_set_id", "name", "description"}) {
    if (!root.contains(key)) continue;
    SITENAV_ASSIGN_OR_RETURN(std::string value, reader.String(root[key], key));
    const std::string_view k = key;
    if (k == "episode_set_id") set.set_episode_set_id(std::move(value));
    if (k == "name") set.set_name(std::move(value));
    if (k == "description") set.set_description(std::move(value));
  }
  v1::TaskKind default_task = v1::TASK_KIND_UNSPECIFIED;
  if (root.contains("task")) SITENAV_RETURN_IF_ERROR(reader.Task(root["task"], "task", &default_task));
  const json* goals_by_category = root.contains("goals_by_category") ? &root["goals_by_category"] : nullptr;
  const json& episodes = root["episodes"];
  std::map<std::pair<v1::TaskKind, std::string>, uint32_t> counts;
  for (size_t i = 0; i < episodes.size(); ++i) {
    v1::EpisodeSpec* spec = set.add_episodes();
    SITENAV_RETURN_IF_ERROR(reader.Episode(episodes[i], absl::StrCat("episodes[", i, "]"), default_task, goals_by_category, spec));
    ++counts[{spec->task(), spec->robot_profile()}];
  }
  SITENAV_RETURN_IF_ERROR(ValidateEpisodeSet(set));
  set.set_episode_count(static_cast<uint32_t>(set.episodes_size()));
  for (const auto& [key, count] : counts) {
    v1::TaskQuota* quota = set.add_task_counts();
    quota->set_task(key.first);
    quota->set_robot_profile(key.second);
    quota->set_count(count);
  }
  return set;
}

absl::StatusOr<std::string> SerializeEpisodeSet(const v1::EpisodeSet& set, const EpisodeSetWriteOptions& options) {
  SITENAV_RETURN_IF_ERROR(ValidateEpisodeSet(set));
  Writer writer(options);
  json root;
  if (!set.episode_set_id().empty()) root["episode_set_id"] = set.episode_set_id();
  if (!set.name().empty()) root["name"] = set.name();
  if (!set.description().empty()) root["description"] = set.description();
  json episodes = json::array();
  for (const v1::EpisodeSpec& spec : set.episodes()) episodes.push_back(writer.Episode(spec));
  root["episodes"] = std::move(episodes);
  // Invalid UTF-8 in a string is replaced rather than thrown on.
  std::string text = root.dump(1, ' ', false, json::error_handler_t::replace);
  if (!options.gzip) return text;
  return GzipCompress(text);
}

absl::StatusOr<std::string> GzipCompress(std::string_view bytes) {
  z_stream z{};
  if (deflateInit2(&z, Z_DEFAULT_COMPRESSION, Z_DEFLATED, 16 + MAX_WBITS, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    return absl::InternalError("gzip: deflateInit2 failed");
  }
  std::string out(deflateBound(&z, bytes.size()), '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  const int rc = deflate(&z, Z_FINISH);
  out.resize(z.total_out);
  deflateEnd(&z);
  if (rc != Z_STREAM_END) return absl::InternalError("gzip: deflate did not finish");
  return out;
}

absl::StatusOr<std::string> GzipDecompress(std::string_view bytes, size_t max_bytes) {
  z_stream z{};
  if (inflateInit2(&z, 16 + MAX_WBITS) != Z_OK) return absl::InternalError("gzip: inflateInit2 failed");
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  std::string out;
  char buffer[1 << 16];
  int rc = Z_OK;
  while (rc == Z_OK) {
    z.next_out = reinterpret_cast<Bytef*>(buffer);
    z.avail_out = sizeof(buffer);
    rc = inflate(&z, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END) break;
    out.append(buffer, sizeof(buffer) - z.avail_out);
    if (out.size() > max_bytes) {
      inflateEnd(&z);
      return absl::InvalidArgumentError(absl::StrCat("episode set: more than ", max_bytes, " bytes once decompressed"));
    }
  }
  inflateEnd(&z);
  if (rc != Z_STREAM_END) return absl::InvalidArgumentError("episode set: corrupt gzip data");
  return out;
}

std::string DefaultRobotProfile(v1::TaskKind task) {
  switch (task) {
    case v1::TASK_KIND_INSPECTION_ROUTE:
      return "quadruped";
    case v1::TASK_KIND_INTERACTIVE_OBJECT_NAV:
      return "mobile_manipulator";
    case v1::TASK_KIND_LAND_AIR_POINT_GOAL:
      return "land_air";
    default:
      return "objectnav_agent";
  }
}

}  // namespace sitenav::orchestrator
