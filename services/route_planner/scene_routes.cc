#include "services/route_planner/scene_routes.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/geometry_proto.h"
#include "common/status.h"

namespace sitenav::planner {
namespace {


bool IsSpatialLetter(char c) { return c == 'R' || c == 'H' || c == 'S'; }

// Whether a node is a spatial node: its kind, or for graphs that leave the kind unset its category or
// code letter.
bool IsSpatial(const v1::SceneNode& node) {
  if (node.kind() != v1::SCENE_NODE_KIND_UNSPECIFIED) return node.kind() == v1::SCENE_NODE_KIND_SPATIAL;
  switch (node.place().category()) {
    case v1::ELEMENT_CATEGORY_ROOM:
    case v1::ELEMENT_CATEGORY_HALLWAY:
    case v1::ELEMENT_CATEGORY_STAIRCASE: return true;
    case v1::ELEMENT_CATEGORY_UNSPECIFIED: return !node.place().code().empty() && IsSpatialLetter(node.place().code()[0]);
    default: return false;
  }
}

absl::Status CheckNonNegative(double value, const std::string& field) {
  if (!std::isfinite(value) || value < 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", value, " is not a finite non-negative number"));
  }
  return absl::OkStatus();
}

// Signed angle from `in` to `out` in the XY plane, counter-clockwise; 0 when either is degenerate.
double TurnXY(const Eigen::Vector3d& in, const Eigen::Vector3d& out) {
  const Eigen::Vector2d a = in.head<2>(), b = out.head<2>();
  if (a.norm() < 1e-6 || b.norm() < 1e-6) return 0.0;
  return std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
}

std::string Named(const v1::PlaceRef& place) {
  return place.long_name().empty() ? place.code() : absl::StrCat(place.code(), " (", place.long_name(), ")");
}

}  // namespace

absl::StatusOr<RouteCosts> RouteCosts::FromProto(const v1::RouteCostModel& model) {
  RouteCosts costs;
  if (model.has_stair_cost_m_per_floor()) costs.stair_cost_m_per_floor = model.stair_cost_m_per_floor();
  if (model.has_narrow_door_width_m()) costs.narrow_door_width_m = model.narrow_door_width_m();
  if (model.has_narrow_door_penalty_m()) costs.narrow_door_penalty_m = model.narrow_door_penalty_m();
  costs.min_passage_width_m = model.min_passage_width_m();
  SITENAV_RETURN_IF_ERROR(CheckNonNegative(costs.stair_cost_m_per_floor, "cost_model.stair_cost_m_per_floor"));
  SITENAV_RETURN_IF_ERROR(CheckNonNegative(costs.narrow_door_width_m, "cost_model.narrow_door_width_m"));
  SITENAV_RETURN_IF_ERROR(CheckNonNegative(costs.narrow_door_penalty_m, "cost_model.narrow_door_penalty_m"));
  SITENAV_RETURN_IF_ERROR(CheckNonNegative(costs.min_passage_width_m, "cost_model.min_passage_width_m"));
  return costs;
}

absl::StatusOr<SceneRouteGraph> SceneRouteGraph::Build(const v1::SceneGraph& graph) {
  SceneRouteGraph out;
  out.graph_ = graph;
  const v1::SceneGraph& g = out.graph_;
  for (int i = 0; i < g.nodes_size(); ++i) {
    const v1::SceneNode& node = g.nodes(i);
    const std::string field = absl::StrCat("scene_graph.nodes[", i, "]");
    if (node.place().code().empty()) return absl::InvalidArgumentError(absl::StrCat(field, ".place.code: empty"));
    if (!out.nodes_by_code_.emplace(node.place().code(), i).second) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".place.code: duplicate '", node.place().code(), "'"));
    }
    SITENAV_RETURN_IF_ERROR(ValidatePoint(node.position(), field + ".position"));
    if (!IsSpatial(node)) continue;
    out.spatial_index_[node.place().code()] = static_cast<int>(out.spatial_.size());
    out.spatial_.push_back(i);
    out.positions_.push_back(FromProto(node.position()));
    out.floors_.push_back(node.place().storey_index());
  }
  if (out.spatial_.empty()) return absl::InvalidArgumentError("scene_graph.nodes: no spatial node (R, H or S)");

  for (int i = 0; i < g.edges_size(); ++i) {
    const v1::SceneEdge& edge = g.edges(i);
    const std::string field = absl::StrCat("scene_graph.edges[", i, "]");
    auto from = out.nodes_by_code_.find(edge.from_code());
    auto to = out.nodes_by_code_.find(edge.to_code());
    if (from == out.nodes_by_code_.end()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".from_code: '", edge.from_code(), "' is not a node"));
    }
    if (to == out.nodes_by_code_.end()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".to_code: '", edge.to_code(), "' is not a node"));
    }
    auto a = out.spatial_index_.find(edge.from_code());
    auto b = out.spatial_index_.find(edge.to_code());
    if (edge.kind() == v1::SCENE_EDGE_KIND_ACCESSIBILITY) {
      if (a == out.spatial_index_.end() || b == out.spatial_index_.end()) {
        return absl::InvalidArgumentError(absl::StrCat(field, ": an accessibility edge joins spatial nodes only (",
                                                       edge.from_code(), ", ", edge.to_code(), ")"));
      }
      SITENAV_RETURN_IF_ERROR(CheckNonNegative(edge.length_m(), field + ".length_m"));
      SITENAV_RETURN_IF_ERROR(CheckNonNegative(edge.passage_width_m(), field + ".passage_width_m"));
      if (edge.has_via_point()) SITENAV_RETURN_IF_ERROR(ValidatePoint(edge.via_point(), field + ".via_point"));
      Access access;
      access.a = a->second;
      access.b = b->second;
      access.edge = i;
      const Eigen::Vector3d pa = out.positions_[access.a], pb = out.positions_[access.b];
      if (edge.length_m() > 0) {
        access.length_m = edge.length_m();
      } else if (edge.has_via_point()) {
        access.length_m = (pa - FromProto(edge.via_point())).norm() + (FromProto(edge.via_point()) - pb).norm();
      } else {
        access.length_m = (pa - pb).norm();
      }
      access.floor_delta = edge.floor_delta();
      if (access.floor_delta == 0 && out.floors_[access.a] >= 0 && out.floors_[access.b] >= 0) {
        access.floor_delta = out.floors_[access.b] - out.floors_[access.a];
      }
      if (!edge.door_code().empty()) out.door_edges_[edge.door_code()].push_back(static_cast<int>(out.access_.size()));
      out.access_.push_back(access);
    } else if (edge.kind() == v1::SCENE_EDGE_KIND_INCLUSION) {
      const bool from_space = a != out.spatial_index_.end(), to_space = b != out.spatial_index_.end();
      if (from_space == to_space) {
        return absl::InvalidArgumentError(absl::StrCat(field, ": an inclusion edge joins a spatial node and a component (",
                                                       edge.from_code(), ", ", edge.to_code(), ")"));
      }
      const std::string& space = from_space ? edge.from_code() : edge.to_code();
      const int component = from_space ? to->second : from->second;
      out.included_[space].push_back(component);
      out.container_[g.nodes(component).place().code()] = from_space ? from->second : to->second;
    } else {
      return absl::InvalidArgumentError(absl::StrCat(field, ".kind: unspecified"));
    }
  }
  return out;
}

const v1::SceneNode* SceneRouteGraph::FindNode(const std::string& code) const {
  auto it = nodes_by_code_.find(code);
  return it == nodes_by_code_.end() ? nullptr : &graph_.nodes(it->second);
}

std::vector<std::string> SceneRouteGraph::SpacesOfDoor(const std::string& code) const {
  std::vector<std::string> spaces;
  auto it = door_edges_.find(code);
  if (it == door_edges_.end()) return spaces;
  for (int index : it->second) {
    for (int s : {access_[index].a, access_[index].b}) {
      const std::string& c = Spatial(s).place().code();
      if (std::find(spaces.begin(), spaces.end(), c) == spaces.end()) spaces.push_back(c);
    }
  }
  return spaces;
}

const v1::SceneNode* SceneRouteGraph::SpaceOfComponent(const std::string& code) const {
  auto it = container_.find(code);
  return it == container_.end() ? nullptr : &graph_.nodes(it->second);
}

v1::Route SceneRouteGraph::MakeRoute(const GraphPath& path, const std::string& route_id) const {
  v1::Route route;
  route.set_route_id(route_id);
  route.set_cost_m(path.cost);
  std::vector<Eigen::Vector3d> points = {positions_[path.nodes[0]]};
  // The point the robot comes from into node i and the point it heads for out of it.
  std::vector<Eigen::Vector3d> arrive_from(path.nodes.size()), leave_to(path.nodes.size());
  for (int node : path.nodes) *route.add_node_codes() = Spatial(node).place().code();
  double length = 0.0;
  uint32_t floors = 0, doors = 0;
  for (size_t i = 0; i < path.edges.size(); ++i) {
    const Access& access = access_[path.edges[i]];
    const v1::SceneEdge& edge = graph_.edges(access.edge);
    const int from = path.nodes[i], to = path.nodes[i + 1];
    const bool forward = access.a == from;
    v1::RouteLeg* leg = route.add_legs();
    leg->set_from_code(Spatial(from).place().code());
    leg->set_to_code(Spatial(to).place().code());
    leg->set_door_code(edge.door_code());
    v1::AccessType type = edge.access();
    if (type == v1::ACCESS_TYPE_UNSPECIFIED) type = edge.door_code().empty() ? v1::ACCESS_TYPE_STAIR : v1::ACCESS_TYPE_DOOR;
    leg->set_access(type);
    leg->set_passage_width_m(edge.passage_width_m());
    leg->set_length_m(access.length_m);
    leg->set_floor_delta(forward ? access.floor_delta : -access.floor_delta);
    // Without a via point the passage is taken to lie halfway, so the polyline always has one per leg.
    const Eigen::Vector3d via =
        edge.has_via_point() ? FromProto(edge.via_point()) : 0.5 * (positions_[from] + positions_[to]);
    points.push_back(via);
    points.push_back(positions_[to]);
    leave_to[i] = via;
    arrive_from[i + 1] = via;
    length += access.length_m;
    floors += static_cast<uint32_t>(std::abs(leg->floor_delta()));
    if (!edge.door_code().empty()) ++doors;
  }
  uint32_t turns = 0;
  for (size_t i = 1; i < path.edges.size(); ++i) {
    const Eigen::Vector3d centre = positions_[path.nodes[i]];
    const double turn = TurnXY(centre - arrive_from[i], leave_to[i] - centre);
    route.mutable_legs(static_cast<int>(i))->set_turn_rad(turn);
    if (std::abs(turn) > kSharpTurnRad) ++turns;
  }
  route.set_length_m(length);
  route.set_floor_changes(floors);
  route.set_door_count(doors);
  route.set_turn_count(turns);
  for (const Eigen::Vector3d& p : points) ToProto(p, route.mutable_waypoints()->add_points());

  // Landmarks in route order: a staircase itself, then the components its spaces include.
  std::vector<std::string> columns, windows, stairs;
  for (int node : path.nodes) {
    const v1::SceneNode& space = Spatial(node);
    if (space.place().category() == v1::ELEMENT_CATEGORY_STAIRCASE ||
        (space.place().category() == v1::ELEMENT_CATEGORY_UNSPECIFIED && space.place().code()[0] == 'S')) {
      v1::Landmark* landmark = route.add_landmarks();
      *landmark->mutable_element() = space.place();
      landmark->set_space_code(space.place().code());
      stairs.push_back(space.place().code());
    }
    auto included = included_.find(space.place().code());
    if (included == included_.end()) continue;
    for (int component : included->second) {
      const v1::PlaceRef& place = graph_.nodes(component).place();
      v1::Landmark* landmark = route.add_landmarks();
      *landmark->mutable_element() = place;
      landmark->set_space_code(space.place().code());
      const bool column = place.category() == v1::ELEMENT_CATEGORY_COLUMN ||
                          (place.category() == v1::ELEMENT_CATEGORY_UNSPECIFIED && place.code()[0] == 'C');
      (column ? columns : windows).push_back(place.code());
    }
  }

  // The candidate's text in the selection prompt: the node sequence with what joins the nodes, then the
  // numbers and the landmarks.
  std::string text = Named(Spatial(path.nodes[0]).place());
  for (const v1::RouteLeg& leg : route.legs()) {
    if (leg.access() == v1::ACCESS_TYPE_STAIR) {
      absl::StrAppend(&text, " -> stairs ", leg.floor_delta() > 0 ? "up" : "down");
    } else {
      absl::StrAppend(&text, " -> ", leg.access() == v1::ACCESS_TYPE_OPEN_PASSAGE ? "open passage " : "door ",
                      leg.door_code());
    }
    absl::StrAppend(&text, " -> ", Named(FindNode(leg.to_code())->place()));
  }
  absl::StrAppend(&text, absl::StrFormat("; %.1f m, %u floor change%s, %u door%s, %u sharp turn%s", length, floors,
                                         floors == 1 ? "" : "s", doors, doors == 1 ? "" : "s", turns,
                                         turns == 1 ? "" : "s"));
  std::vector<std::string> parts;
  if (!stairs.empty()) parts.push_back(absl::StrCat("staircases ", absl::StrJoin(stairs, ", ")));
  if (!columns.empty()) parts.push_back(absl::StrCat("columns ", absl::StrJoin(columns, ", ")));
  if (!windows.empty()) parts.push_back(absl::StrCat("windows ", absl::StrJoin(windows, ", ")));
  absl::StrAppend(&text, "; landmarks: ", parts.empty() ? "none" : absl::StrJoin(parts, "; "));
  route.set_text(text);
  return route;
}

absl::StatusOr<RoutePlan> SceneRouteGraph::Plan(const RouteQuery& query, const CancelCheck& cancel) const {
  auto space = [this](const std::string& code, const std::string& field) -> absl::StatusOr<int> {
    if (code.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ": required"));
    auto it = spatial_index_.find(code);
    if (it == spatial_index_.end()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": '", code, "' is not a space of the scene graph"));
    }
    return it->second;
  };
  SITENAV_ASSIGN_OR_RETURN(const int start, space(query.start_code, "start_code"));
  SITENAV_ASSIGN_OR_RETURN(const int target, space(query.target_code, "target_code"));
  if (query.k < 1 || query.k > kMaxCandidates) {
    return absl::InvalidArgumentError(absl::StrCat("k: ", query.k, " is not in 1..", kMaxCandidates));
  }

  // One search edge per passable accessibility edge.
  SearchGraph search(static_cast<int>(spatial_.size()));
  std::vector<int> access_of;
  std::vector<int> search_of(access_.size(), -1);
  const RouteCosts& c = query.costs;
  for (size_t i = 0; i < access_.size(); ++i) {
    const Access& access = access_[i];
    const v1::SceneEdge& edge = graph_.edges(access.edge);
    const double width = edge.passage_width_m();
    if (width > 0 && width < c.min_passage_width_m) continue;
    double cost = access.length_m + c.stair_cost_m_per_floor * std::abs(access.floor_delta);
    const bool doorway = !edge.door_code().empty() && edge.access() != v1::ACCESS_TYPE_STAIR;
    if (doorway && width > 0 && width < c.narrow_door_width_m) cost += c.narrow_door_penalty_m;
    search_of[i] = search.AddEdge(access.a, access.b, cost);
    access_of.push_back(static_cast<int>(i));
  }
  SearchMask mask(search);
  for (size_t i = 0; i < query.avoid_codes.size(); ++i) {
    const std::string& code = query.avoid_codes[i];
    const std::string field = absl::StrCat("avoid_codes[", i, "]");
    if (code == query.start_code || code == query.target_code) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": '", code, "' is the start or the target"));
    }
    if (auto it = spatial_index_.find(code); it != spatial_index_.end()) {
      mask.blocked_node[it->second] = 1;
    } else if (auto door = door_edges_.find(code); door != door_edges_.end()) {
      for (int a : door->second) {
        if (search_of[a] >= 0) mask.blocked_edge[search_of[a]] = 1;
      }
    } else {
      return absl::InvalidArgumentError(absl::StrCat(field, ": '", code, "' is neither a space nor a door of the scene graph"));
    }
  }
  std::vector<int> prefer;
  for (size_t i = 0; i < query.prefer_codes.size(); ++i) {
    SITENAV_ASSIGN_OR_RETURN(const int node, space(query.prefer_codes[i], absl::StrCat("prefer_codes[", i, "]")));
    if (mask.blocked_node[node]) {
      return absl::InvalidArgumentError(
          absl::StrCat("prefer_codes[", i, "]: '", query.prefer_codes[i], "' is also in avoid_codes"));
    }
    if (std::find(prefer.begin(), prefer.end(), node) == prefer.end()) prefer.push_back(node);
  }

  RoutePlan plan;
  if (start == target) {
    GraphPath single;
    single.nodes = {start};
    plan.outcome = v1::ROUTE_PLAN_OUTCOME_SAME_PLACE;
    plan.candidates.push_back(MakeRoute(single, "route-1"));
    plan.message = absl::StrCat(query.start_code, " is both start and target");
    return plan;
  }

  const std::vector<double> h = ConsistentHeuristic(search, positions_, floors_, c.stair_cost_m_per_floor, target);
  std::vector<GraphPath> paths = KShortestPaths(search, start, target, query.k, &h, mask, cancel);

  if (!prefer.empty() && !paths.empty()) {
    auto hits = [&prefer](const GraphPath& p) {
      int n = 0;
      for (int node : prefer) n += std::count(p.nodes.begin(), p.nodes.end(), node) > 0 ? 1 : 0;
      return n;
    };
    const bool passes_all = std::any_of(paths.begin(), paths.end(),
                                        [&](const GraphPath& p) { return hits(p) == static_cast<int>(prefer.size()); });
    if (!passes_all) {
      // The cheapest loopless route through the preferred spaces in order: one leg after another, each
      // avoiding the nodes of the legs before it.
      std::vector<int> stops = {start};
      for (int node : prefer) {
        if (node != start && node != target) stops.push_back(node);
      }
      stops.push_back(target);
      SearchMask via_mask = mask;
      GraphPath via;
      via.nodes = {start};
      bool ok = true;
      for (size_t i = 0; i + 1 < stops.size() && ok; ++i) {
        for (size_t j = i + 2; j < stops.size(); ++j) via_mask.blocked_node[stops[j]] = 1;
        std::vector<double> hv = ConsistentHeuristic(search, positions_, floors_, c.stair_cost_m_per_floor, stops[i + 1]);
        std::optional<GraphPath> leg = ShortestPath(search, stops[i], stops[i + 1], &hv, via_mask, cancel);
        for (size_t j = i + 2; j < stops.size(); ++j) via_mask.blocked_node[stops[j]] = mask.blocked_node[stops[j]];
        if (!leg) {
          ok = false;
          break;
        }
        for (int node : leg->nodes) via_mask.blocked_node[node] = 1;
        via_mask.blocked_node[stops[i + 1]] = 0;
        via.nodes.insert(via.nodes.end(), leg->nodes.begin() + 1, leg->nodes.end());
        via.edges.insert(via.edges.end(), leg->edges.begin(), leg->edges.end());
        via.cost += leg->cost;
      }
      if (ok) {
        if (static_cast<int>(paths.size()) == query.k) paths.pop_back();
        paths.push_back(std::move(via));
      }
    }
    std::stable_sort(paths.begin(), paths.end(), [&](const GraphPath& x, const GraphPath& y) {
      if (x.cost != y.cost) return x.cost < y.cost;
      return hits(x) > hits(y);
    });
  }

  if (paths.empty()) {
    plan.outcome = v1::ROUTE_PLAN_OUTCOME_NO_ROUTE;
    plan.message = absl::StrCat("no route from ", query.start_code, " to ", query.target_code,
                                query.avoid_codes.empty() && c.min_passage_width_m <= 0 ? "" : " under the constraints");
    return plan;
  }
  plan.outcome = v1::ROUTE_PLAN_OUTCOME_SUCCEEDED;
  for (size_t i = 0; i < paths.size(); ++i) {
    GraphPath path = paths[i];
    for (int& e : path.edges) e = access_of[e];
    plan.candidates.push_back(MakeRoute(path, absl::StrCat("route-", i + 1)));
  }
  if (static_cast<int>(paths.size()) < query.k) {
    plan.message = absl::StrCat(paths.size(), " of ", query.k, " candidates exist");
  }
  return plan;
}

}  // namespace sitenav::planner
