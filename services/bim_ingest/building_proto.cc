#include "services/bim_ingest/building_proto.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "Eigen/Geometry"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/strip.h"
#include "absl/strings/numbers.h"
#include "common/geometry_proto.h"
#include "common/world_mesh.h"
#include "google/protobuf/util/json_util.h"

namespace sitenav::bim {
namespace {

// The category a Type-Floor-ID letter stands for (seed 000: L = {S, H, R, D, W, C}).
v1::ElementCategory CategoryOfLetter(char letter) {
  switch (letter) {
    case 'S': return v1::ELEMENT_CATEGORY_STAIRCASE;
    case 'H': return v1::ELEMENT_CATEGORY_HALLWAY;
    case 'R': return v1::ELEMENT_CATEGORY_ROOM;
    case 'D': return v1::ELEMENT_CATEGORY_DOORWAY;
    case 'W': return v1::ELEMENT_CATEGORY_WINDOW;
    case 'C': return v1::ELEMENT_CATEGORY_COLUMN;
  }
  return v1::ELEMENT_CATEGORY_UNSPECIFIED;
}

v1::ElementCategory SpaceCategory(SpaceKind kind) { return CategoryOfLetter(SpaceKindLetter(kind)); }

v1::SpaceClassification Classification(KindReason reason) {
  switch (reason) {
    case KindReason::kStairOverlap: return v1::SPACE_CLASSIFICATION_STAIR_OVERLAP;
    case KindReason::kName: return v1::SPACE_CLASSIFICATION_NAME;
    case KindReason::kShape: return v1::SPACE_CLASSIFICATION_SHAPE;
    case KindReason::kDefault: return v1::SPACE_CLASSIFICATION_DEFAULT;
  }
  return v1::SPACE_CLASSIFICATION_DEFAULT;
}

void SetPlace(const IfcIdentity& id, const std::string& code, v1::ElementCategory category, int storey,
              v1::PlaceRef* out) {
  out->set_code(code);
  out->set_category(category);
  out->set_name(id.name);
  out->set_long_name(id.long_name);
  out->set_storey_index(storey);
  out->set_ifc_global_id(id.global_id);
}

// The largest polygon of a footprint (the proto has one outline per element), or nullptr.
const Polygon2* MainPolygon(const Footprint& footprint) {
  const Polygon2* best = nullptr;
  double best_area = -1;
  for (const Polygon2& polygon : footprint.polygons) {
    Footprint one{{polygon}};
    const double area = one.Area();
    if (area > best_area) {
      best_area = area;
      best = &polygon;
    }
  }
  return best;
}

void SetOutline(const Footprint& footprint, v1::Polygon2* outer,
                google::protobuf::RepeatedPtrField<v1::Polygon2>* holes) {
  const Polygon2* main = MainPolygon(footprint);
  if (main == nullptr) return;
  ToProto(main->outer, outer);
  if (holes == nullptr) return;
  for (const auto& hole : main->holes) ToProto(hole, holes->Add());
}

double Yaw(const Eigen::Vector2d& direction) { return std::atan2(direction.y(), direction.x()); }

// Grows `box` by a solid's footprint and height range.
void Extend(const Solid& solid, Eigen::AlignedBox3d* box) {
  if (!solid.has_geometry) return;
  for (const Polygon2& polygon : solid.footprint.polygons) {
    for (const Eigen::Vector2d& p : polygon.outer) {
      box->extend(Eigen::Vector3d(p.x(), p.y(), solid.z_min_m));
      box->extend(Eigen::Vector3d(p.x(), p.y(), solid.z_max_m));
    }
  }
}

// "line 812: IfcSpace #700 has ..." -> line 812, entity 700; the message stays whole.
v1::IngestWarning Warning(const std::string& text) {
  v1::IngestWarning warning;
  warning.set_message(text);
  absl::string_view view(text);
  if (absl::ConsumePrefix(&view, "line ")) {
    const size_t end = view.find_first_not_of("0123456789");
    uint32_t line = 0;
    if (absl::SimpleAtoi(view.substr(0, end), &line)) warning.set_line(line);
  }
  const size_t hash = text.find('#');
  if (hash != std::string::npos) {
    const size_t end = text.find_first_not_of("0123456789", hash + 1);
    uint64_t id = 0;
    if (absl::SimpleAtoi(text.substr(hash + 1, end == std::string::npos ? end : end - hash - 1), &id)) {
      warning.set_entity_id(id);
    }
  }
  return warning;
}

}  // namespace

v1::Building BuildingProto(const BuildingModel& model, const SceneGraph& graph, const BuildingSource& source) {
  v1::Building out;
  out.set_building_id(source.building_id);
  out.set_display_name(!source.display_name.empty() ? source.display_name
                       : !model.project_name.empty() ? model.project_name
                                                     : source.file_name);
  out.mutable_source_file()->set_file_name(source.file_name);
  out.mutable_source_file()->set_size_bytes(source.size_bytes);
  out.mutable_source_file()->set_sha256_hex(source.building_id);
  const std::string schema = absl::AsciiStrToUpper(model.schema);
  out.set_schema(absl::StartsWith(schema, "IFC2X3") ? v1::IFC_SCHEMA_IFC2X3
                 : absl::StartsWith(schema, "IFC4X3") ? v1::IFC_SCHEMA_IFC4X3
                 : absl::StartsWith(schema, "IFC4")   ? v1::IFC_SCHEMA_IFC4
                                                      : v1::IFC_SCHEMA_UNSPECIFIED);
  out.set_authoring_app(source.authoring_application);
  out.set_file_length_unit_m(model.length_unit_m);
  out.set_ingest_time_unix_s(source.ingest_time_unix_s);

  const int storey_count = static_cast<int>(model.storeys.size());
  std::vector<double> storey_area(storey_count, 0.0);
  for (const Space& space : model.spaces) {
    if (space.storey >= 0 && space.solid.has_geometry) storey_area[space.storey] += space.solid.footprint.Area();
  }
  for (int i = 0; i < storey_count; ++i) {
    const Storey& storey = model.storeys[i];
    v1::Storey* s = out.add_storeys();
    s->set_storey_index(i);
    s->set_floor_number(i + 1);
    s->set_name(storey.id.name);
    s->set_ifc_global_id(storey.id.global_id);
    s->set_elevation_m(storey.elevation_m);
    s->set_height_m(i + 1 < storey_count ? model.storeys[i + 1].elevation_m - storey.elevation_m : 0.0);
    s->set_space_area_m2(storey_area[i]);
  }

  // Doors and passages: their spaces and the doors on each space's boundary.
  std::vector<std::set<std::string>> space_doors(model.spaces.size());
  std::vector<std::vector<const DoorConnection*>> door_connections(model.doors.size());
  std::vector<const DoorConnection*> passages;
  for (const DoorConnection& c : graph.connections) {
    if (c.space_a >= 0) space_doors[c.space_a].insert(c.code);
    if (c.space_b >= 0) space_doors[c.space_b].insert(c.code);
    if (c.door >= 0) {
      door_connections[c.door].push_back(&c);
    } else {
      passages.push_back(&c);
    }
  }

  Eigen::AlignedBox3d bounds;
  for (size_t i = 0; i < model.spaces.size(); ++i) {
    const Space& space = model.spaces[i];
    const SceneNode& node = graph.nodes[i];
    v1::Space* s = out.add_spaces();
    SetPlace(space.id, graph.space_codes[i], SpaceCategory(graph.space_kinds[i]), space.storey, s->mutable_place());
    s->set_classification(Classification(graph.space_kind_reasons[i]));
    SetOutline(space.solid.footprint, s->mutable_footprint(), s->mutable_holes());
    s->set_floor_z_m(space.solid.z_min_m);
    s->set_ceiling_z_m(space.solid.z_max_m);
    ToProto(node.centre, s->mutable_centre());
    s->set_area_m2(space.solid.has_geometry ? space.solid.footprint.Area() : 0.0);
    for (const std::string& code : space_doors[i]) s->add_door_codes(code);
    Extend(space.solid, &bounds);
  }

  auto add_door = [&](const v1::PlaceRef& place, const std::vector<const DoorConnection*>& connections) {
    v1::Door* d = out.add_doors();
    *d->mutable_place() = place;
    std::set<int> spaces;
    for (const DoorConnection* c : connections) {
      if (c->space_a >= 0) spaces.insert(c->space_a);
      if (c->space_b >= 0) spaces.insert(c->space_b);
      d->set_is_exterior(d->is_exterior() || (c->space_b < 0 && c->to_outside));
      d->set_connection_source(c->is_virtual && c->source == ConnectionSource::kSpaceBoundary
                                   ? v1::CONNECTION_SOURCE_VIRTUAL_BOUNDARY
                               : c->source == ConnectionSource::kSpaceBoundary ? v1::CONNECTION_SOURCE_SPACE_BOUNDARY
                                                                               : v1::CONNECTION_SOURCE_GEOMETRY);
    }
    for (int space : spaces) d->add_space_codes(graph.space_codes[space]);
    return d;
  };
  for (size_t i = 0; i < model.doors.size(); ++i) {
    const Opening& door = model.doors[i];
    v1::PlaceRef place;
    SetPlace(door.id, graph.door_codes[i], v1::ELEMENT_CATEGORY_DOORWAY, door.storey, &place);
    v1::Door* d = add_door(place, door_connections[i]);
    ToProto(door.position, d->mutable_position());
    d->set_normal_yaw_rad(Yaw(door.normal));
    d->set_width_m(door.width_m);
    d->set_height_m(door.height_m);
    if (door.host_wall >= 0) d->set_host_wall_global_id(model.walls[door.host_wall].id.global_id);
    if (door.opening_solid.has_geometry) SetOutline(door.opening_solid.footprint, d->mutable_opening_footprint(), nullptr);
  }
  for (const DoorConnection* c : passages) {
    v1::PlaceRef place;
    place.set_code(c->code);
    place.set_category(v1::ELEMENT_CATEGORY_DOORWAY);
    place.set_storey_index(c->storey);
    v1::Door* d = add_door(place, {c});
    d->set_is_open_passage(true);
    ToProto(c->position, d->mutable_position());
    d->set_width_m(c->width_m);
    const Space& space = model.spaces[c->space_a];
    if (space.solid.has_geometry) d->set_height_m(space.solid.z_max_m - space.solid.z_min_m);
  }

  for (size_t i = 0; i < model.windows.size(); ++i) {
    const Opening& window = model.windows[i];
    v1::Window* w = out.add_windows();
    SetPlace(window.id, graph.window_codes[i], v1::ELEMENT_CATEGORY_WINDOW, window.storey, w->mutable_place());
    ToProto(Eigen::Vector3d(window.position + Eigen::Vector3d(0, 0, window.height_m / 2)), w->mutable_position());
    w->set_width_m(window.width_m);
    w->set_height_m(window.height_m);
    const double floor = window.storey >= 0 ? model.storeys[window.storey].elevation_m : 0.0;
    w->set_sill_height_m(window.position.z() - floor);
    if (window.host_wall >= 0) w->set_host_wall_global_id(model.walls[window.host_wall].id.global_id);
    if (graph.window_space[i] >= 0) w->set_space_code(graph.space_codes[graph.window_space[i]]);
  }
  for (size_t i = 0; i < model.columns.size(); ++i) {
    const Element& column = model.columns[i];
    v1::Column* c = out.add_columns();
    SetPlace(column.id, graph.column_codes[i], v1::ELEMENT_CATEGORY_COLUMN, column.storey, c->mutable_place());
    const Eigen::Vector2d centre = column.solid.has_geometry ? column.solid.footprint.Centroid() : Eigen::Vector2d::Zero();
    ToProto(Eigen::Vector3d(centre.x(), centre.y(), column.solid.z_min_m), c->mutable_position());
    SetOutline(column.solid.footprint, c->mutable_footprint(), nullptr);
    c->set_height_m(column.solid.z_max_m - column.solid.z_min_m);
    if (graph.column_space[i] >= 0) c->set_space_code(graph.space_codes[graph.column_space[i]]);
    Extend(column.solid, &bounds);
  }
  for (const Element& wall : model.walls) {
    v1::Wall* w = out.add_walls();
    w->set_ifc_global_id(wall.id.global_id);
    w->set_name(wall.id.name);
    w->set_storey_index(wall.storey);
    SetOutline(wall.solid.footprint, w->mutable_footprint(), nullptr);
    w->set_bottom_z_m(wall.solid.z_min_m);
    w->set_top_z_m(wall.solid.z_max_m);
    Extend(wall.solid, &bounds);
  }
  for (const Element& slab : model.slabs) {
    v1::Slab* s = out.add_slabs();
    s->set_ifc_global_id(slab.id.global_id);
    s->set_name(slab.id.name);
    s->set_storey_index(slab.storey);
    SetOutline(slab.solid.footprint, s->mutable_footprint(), s->mutable_holes());
    s->set_top_z_m(slab.solid.z_max_m);
    s->set_thickness_m(slab.solid.z_max_m - slab.solid.z_min_m);
    Extend(slab.solid, &bounds);
  }
  std::map<int, const StairConnection*> stair_link;
  for (const StairConnection& c : graph.stair_connections) stair_link[c.stair] = &c;
  for (size_t i = 0; i < model.stairs.size(); ++i) {
    const Stair& stair = model.stairs[i];
    v1::Stair* s = out.add_stairs();
    s->set_ifc_global_id(stair.id.global_id);
    s->set_name(stair.id.name);
    s->set_bottom_storey_index(stair.storey);
    s->set_top_storey_index(stair.storey >= 0 && stair.storey + 1 < storey_count ? stair.storey + 1 : stair.storey);
    std::vector<const Element*> flights;
    for (const Element& flight : stair.flights) flights.push_back(&flight);
    std::sort(flights.begin(), flights.end(),
              [](const Element* a, const Element* b) { return a->solid.z_min_m < b->solid.z_min_m; });
    for (const Element* flight : flights) {
      v1::StairFlight* f = s->add_flights();
      f->set_ifc_global_id(flight->id.global_id);
      SetOutline(flight->solid.footprint, f->mutable_footprint(), nullptr);
      f->set_bottom_z_m(flight->solid.z_min_m);
      f->set_top_z_m(flight->solid.z_max_m);
    }
    SetOutline(stair.solid.footprint, s->mutable_footprint(), nullptr);
    auto link = stair_link.find(static_cast<int>(i));
    if (link != stair_link.end()) {
      s->add_space_codes(graph.space_codes[link->second->space_lower]);
      s->add_space_codes(graph.space_codes[link->second->space_upper]);
      s->set_top_storey_index(model.spaces[link->second->space_upper].storey);
    }
    Extend(stair.solid, &bounds);
  }
  if (!bounds.isEmpty()) ToProto(bounds, out.mutable_bounds());

  v1::BuildingStats* stats = out.mutable_stats();
  stats->set_storey_count(storey_count);
  for (SpaceKind kind : graph.space_kinds) {
    if (kind == SpaceKind::kStaircase) stats->set_staircase_count(stats->staircase_count() + 1);
    if (kind == SpaceKind::kHallway) stats->set_hallway_count(stats->hallway_count() + 1);
    if (kind == SpaceKind::kRoom) stats->set_room_count(stats->room_count() + 1);
  }
  stats->set_door_count(out.doors_size());
  for (const SceneEdge& edge : graph.edges) {
    if (edge.kind == EdgeKind::kAccessibility && !edge.is_stair) stats->set_connection_count(stats->connection_count() + 1);
  }
  for (const v1::Door& door : out.doors()) stats->set_exit_count(stats->exit_count() + (door.is_exterior() ? 1 : 0));
  stats->set_window_count(model.windows.size());
  stats->set_column_count(model.columns.size());
  stats->set_stair_count(model.stairs.size());
  stats->set_wall_count(model.walls.size());
  double area = 0;
  for (double a : storey_area) area += a;
  stats->set_space_area_m2(area);

  for (const std::string& w : model.warnings) *out.add_warnings() = Warning(w);
  for (const std::string& w : graph.warnings) *out.add_warnings() = Warning(w);
  return out;
}

v1::Building BasicView(const v1::Building& full) {
  v1::Building basic = full;
  basic.clear_spaces();
  basic.clear_doors();
  basic.clear_windows();
  basic.clear_columns();
  basic.clear_walls();
  basic.clear_slabs();
  basic.clear_stairs();
  return basic;
}

v1::SceneGraph SceneGraphProto(const BuildingModel& model, const SceneGraph& graph, const std::string& building_id) {
  v1::SceneGraph out;
  out.set_building_id(building_id);
  std::vector<std::vector<std::string>> exits(model.spaces.size());
  for (const DoorConnection& c : graph.connections) {
    if (c.space_b < 0 && c.space_a >= 0 && c.to_outside) exits[c.space_a].push_back(c.code);
  }
  for (const SceneNode& node : graph.nodes) {
    v1::SceneNode* n = out.add_nodes();
    n->set_kind(node.kind == NodeKind::kSpace ? v1::SCENE_NODE_KIND_SPATIAL : v1::SCENE_NODE_KIND_COMPONENT);
    ToProto(node.centre, n->mutable_position());
    switch (node.kind) {
      case NodeKind::kSpace:
        SetPlace(model.spaces[node.model_index].id, node.code, SpaceCategory(graph.space_kinds[node.model_index]),
                 node.storey, n->mutable_place());
        for (const std::string& code : exits[node.model_index]) n->add_exit_door_codes(code);
        break;
      case NodeKind::kWindow:
        SetPlace(model.windows[node.model_index].id, node.code, v1::ELEMENT_CATEGORY_WINDOW, node.storey,
                 n->mutable_place());
        break;
      case NodeKind::kColumn:
        SetPlace(model.columns[node.model_index].id, node.code, v1::ELEMENT_CATEGORY_COLUMN, node.storey,
                 n->mutable_place());
        break;
    }
  }
  for (const SceneEdge& edge : graph.edges) {
    v1::SceneEdge* e = out.add_edges();
    const SceneNode& from = graph.nodes[edge.from];
    const SceneNode& to = graph.nodes[edge.to];
    e->set_from_code(from.code);
    e->set_to_code(to.code);
    if (edge.kind == EdgeKind::kInclusion) {
      e->set_kind(v1::SCENE_EDGE_KIND_INCLUSION);
      continue;
    }
    e->set_kind(v1::SCENE_EDGE_KIND_ACCESSIBILITY);
    e->set_access(edge.is_stair ? v1::ACCESS_TYPE_STAIR : edge.is_virtual ? v1::ACCESS_TYPE_OPEN_PASSAGE
                                                                          : v1::ACCESS_TYPE_DOOR);
    e->set_door_code(edge.door_code);
    e->set_passage_width_m(edge.width_m);
    e->set_length_m((from.centre - edge.via_point).norm() + (edge.via_point - to.centre).norm());
    ToProto(edge.via_point, e->mutable_via_point());
    e->set_floor_delta(from.storey >= 0 && to.storey >= 0 ? to.storey - from.storey : 0);
  }
  return out;
}

v1::WorldMeshInfo WorldMeshInfoProto(const WorldMesh& mesh, const std::string& glb, const std::string& building_id) {
  v1::WorldMeshInfo info;
  info.set_building_id(building_id);
  info.set_size_bytes(glb.size());
  info.set_triangle_count(mesh.triangle_count());
  const auto [low, high] = mesh.Bounds();
  ToProto(Eigen::AlignedBox3d(low.cast<double>(), high.cast<double>()), info.mutable_bounds());
  for (const MeshClass& c : mesh.classes) {
    v1::SemanticClass* out = info.add_classes();
    out->set_class_id(c.id);
    out->set_name(c.name);
    out->set_category(CategoryOfLetter(c.code_letter));
  }
  for (const MeshInstance& instance : mesh.instances) {
    v1::PlaceRef* place = info.add_instances();
    place->set_code(instance.code);
    place->set_name(instance.name);
    place->set_storey_index(instance.storey);
    place->set_ifc_global_id(instance.global_id);
    if (!instance.code.empty()) place->set_category(CategoryOfLetter(instance.code[0]));
  }
  return info;
}

std::string ProtoJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  std::string json;
  // Printing a message we built cannot fail (invalid UTF-8 names are replaced on the way in).
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return json;
}

}  // namespace sitenav::bim
