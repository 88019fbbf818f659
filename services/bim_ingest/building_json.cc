#include "services/bim_ingest/building_json.h"

#include "nlohmann/json.hpp"

namespace sitenav::bim {
namespace {

using nlohmann::ordered_json;

ordered_json Xy(const Eigen::Vector2d& p) { return ordered_json::array({p.x(), p.y()}); }
ordered_json Xyz(const Eigen::Vector3d& p) { return ordered_json::array({p.x(), p.y(), p.z()}); }

ordered_json Ring(const std::vector<Eigen::Vector2d>& ring) {
  ordered_json out = ordered_json::array();
  for (const Eigen::Vector2d& p : ring) out.push_back(Xy(p));
  return out;
}

ordered_json FootprintJson(const Footprint& footprint) {
  ordered_json polygons = ordered_json::array();
  for (const Polygon2& polygon : footprint.polygons) {
    ordered_json holes = ordered_json::array();
    for (const auto& hole : polygon.holes) holes.push_back(Ring(hole));
    polygons.push_back({{"outer", Ring(polygon.outer)}, {"holes", holes}});
  }
  return polygons;
}

ordered_json Identity(const IfcIdentity& id) {
  return {{"global_id", id.global_id}, {"name", id.name},       {"long_name", id.long_name},
          {"ifc_type", id.ifc_type},   {"step_id", id.step_id}, {"line", id.line}};
}

ordered_json SolidJson(const Solid& solid) {
  ordered_json out = {{"has_geometry", solid.has_geometry}};
  if (!solid.has_geometry) return out;
  out["area_m2"] = solid.footprint.Area();
  out["centroid"] = Xy(solid.footprint.Centroid());
  out["z_min_m"] = solid.z_min_m;
  out["z_max_m"] = solid.z_max_m;
  out["footprint"] = FootprintJson(solid.footprint);
  return out;
}

ordered_json OpeningJson(const Opening& opening, const std::string& code, const BuildingModel& model) {
  ordered_json out = {{"code", code}, {"storey", opening.storey}};
  out.update(Identity(opening.id));
  out["position"] = Xyz(opening.position);
  out["normal"] = Xy(opening.normal);
  out["width_m"] = opening.width_m;
  out["height_m"] = opening.height_m;
  out["host_wall"] = opening.host_wall >= 0 ? ordered_json(model.walls[opening.host_wall].id.global_id)
                                            : ordered_json(nullptr);
  return out;
}

std::string Dump(const ordered_json& json) {
  // Names from a file are not always valid UTF-8; replace bad bytes rather than fail.
  return json.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace

const char* SpaceKindName(SpaceKind kind) {
  switch (kind) {
    case SpaceKind::kRoom: return "room";
    case SpaceKind::kHallway: return "hallway";
    case SpaceKind::kStaircase: return "staircase";
  }
  return "room";
}

std::string BuildingJson(const BuildingModel& model, const SceneGraph& graph) {
  ordered_json out;
  out["schema"] = model.schema;
  out["project_name"] = model.project_name;
  out["length_unit_m"] = model.length_unit_m;
  ordered_json storeys = ordered_json::array();
  for (size_t i = 0; i < model.storeys.size(); ++i) {
    ordered_json s = {{"index", i}, {"floor", i + 1}, {"elevation_m", model.storeys[i].elevation_m}};
    s.update(Identity(model.storeys[i].id));
    storeys.push_back(s);
  }
  out["storeys"] = storeys;
  ordered_json spaces = ordered_json::array();
  for (size_t i = 0; i < model.spaces.size(); ++i) {
    ordered_json s = {{"code", graph.space_codes[i]}, {"kind", SpaceKindName(graph.space_kinds[i])},
                      {"storey", model.spaces[i].storey}};
    s.update(Identity(model.spaces[i].id));
    s.update(SolidJson(model.spaces[i].solid));
    spaces.push_back(s);
  }
  out["spaces"] = spaces;
  ordered_json doors = ordered_json::array();
  for (size_t i = 0; i < model.doors.size(); ++i) doors.push_back(OpeningJson(model.doors[i], graph.door_codes[i], model));
  out["doors"] = doors;
  ordered_json windows = ordered_json::array();
  for (size_t i = 0; i < model.windows.size(); ++i) {
    windows.push_back(OpeningJson(model.windows[i], graph.window_codes[i], model));
  }
  out["windows"] = windows;
  ordered_json columns = ordered_json::array();
  for (size_t i = 0; i < model.columns.size(); ++i) {
    ordered_json c = {{"code", graph.column_codes[i]}, {"storey", model.columns[i].storey}};
    c.update(Identity(model.columns[i].id));
    c.update(SolidJson(model.columns[i].solid));
    columns.push_back(c);
  }
  out["columns"] = columns;
  ordered_json stairs = ordered_json::array();
  for (const Stair& stair : model.stairs) {
    ordered_json s = {{"storey", stair.storey}, {"flights", stair.flights.size()}};
    s.update(Identity(stair.id));
    s.update(SolidJson(stair.solid));
    stairs.push_back(s);
  }
  out["stairs"] = stairs;
  out["walls"] = model.walls.size();
  out["slabs"] = model.slabs.size();
  ordered_json warnings = ordered_json::array();
  for (const std::string& w : model.warnings) warnings.push_back(w);
  for (const std::string& w : graph.warnings) warnings.push_back(w);
  out["warnings"] = warnings;
  return Dump(out);
}

std::string SceneGraphJson(const BuildingModel& model, const SceneGraph& graph) {
  ordered_json out;
  ordered_json nodes = ordered_json::array();
  for (const SceneNode& node : graph.nodes) {
    const char* kind = node.kind == NodeKind::kWindow   ? "window"
                       : node.kind == NodeKind::kColumn ? "column"
                                                        : SpaceKindName(graph.space_kinds[node.model_index]);
    const IfcIdentity& id = node.kind == NodeKind::kWindow   ? model.windows[node.model_index].id
                            : node.kind == NodeKind::kColumn ? model.columns[node.model_index].id
                                                             : model.spaces[node.model_index].id;
    nodes.push_back({{"code", node.code},
                     {"kind", kind},
                     {"storey", node.storey},
                     {"centre", Xyz(node.centre)},
                     {"global_id", id.global_id},
                     {"name", id.name},
                     {"long_name", id.long_name}});
  }
  out["nodes"] = nodes;
  ordered_json edges = ordered_json::array();
  for (const SceneEdge& edge : graph.edges) {
    ordered_json e = {{"kind", edge.kind == EdgeKind::kAccessibility ? "accessibility" : "inclusion"},
                      {"from", graph.nodes[edge.from].code},
                      {"to", graph.nodes[edge.to].code}};
    if (edge.kind == EdgeKind::kAccessibility) {
      e["via"] = edge.is_stair ? "stair" : edge.is_virtual ? "passage" : "door";
      if (!edge.door_code.empty()) e["door"] = edge.door_code;
      e["width_m"] = edge.width_m;
    }
    edges.push_back(e);
  }
  out["edges"] = edges;
  ordered_json exits = ordered_json::array();
  for (const DoorConnection& c : graph.connections) {
    if (c.space_b >= 0 || c.door < 0) continue;
    exits.push_back({{"space", graph.space_codes[c.space_a]},
                     {"door", graph.door_codes[c.door]},
                     {"width_m", c.width_m},
                     {"to", c.to_outside ? "outside" : "unassigned area"}});
  }
  out["exits"] = exits;
  return Dump(out);
}

}  // namespace sitenav::bim
