// Candidate inspection routes on a building's scene graph (seed 000 section 2.2): the instruction's start
// and target spaces are joined by the N cheapest distinct loopless routes P_cand over accessibility edges
// (A* and Yen's K shortest paths, graph_search.h), each described for selection and text generation.
//
//   SITENAV_ASSIGN_OR_RETURN(SceneRouteGraph graph, SceneRouteGraph::Build(scene_graph_proto));
//   RouteQuery query{"H101", "R230"};
//   SITENAV_ASSIGN_OR_RETURN(RoutePlan plan, graph.Plan(query));
//   for (const v1::Route& route : plan.candidates) ... route.text() ...
//
// Edge cost (metres): the edge's length centre -> door -> centre (from the graph, else from the node and
// via points), plus stair_cost_m_per_floor per storey climbed or descended, plus narrow_door_penalty_m for
// a door or passage narrower than narrow_door_width_m; passages narrower than min_passage_width_m are
// left out. Routes go through spatial nodes only; inclusion edges give each route its landmarks.
//
// Build() validates the graph and says what is wrong with the field path (nodes[3].place.code ...).
// A SceneRouteGraph is immutable and thread-safe.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_SCENE_ROUTES_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_SCENE_ROUTES_H_

#include <map>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "services/route_planner/graph_search.h"
#include "sitenav/v1/bim.pb.h"
#include "sitenav/v1/planner.pb.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::planner {

// Edge costs; the defaults are planner.proto's RouteCostModel defaults.
struct RouteCosts {
  // Added per storey climbed or descended, in metres.
  double stair_cost_m_per_floor = 10.0;
  // Doors and passages narrower than this get the narrow-door penalty, in metres.
  double narrow_door_width_m = 0.9;
  // Added for a narrow door or passage, in metres.
  double narrow_door_penalty_m = 5.0;
  // Passages (doors, open passages, stairs) narrower than this are impassable, in metres; 0 = none.
  double min_passage_width_m = 0.0;

  // The proto's fields with its defaults for unset ones. INVALID_ARGUMENT naming the field for a
  // negative or non-finite value.
  static absl::StatusOr<RouteCosts> FromProto(const v1::RouteCostModel& model);
};

struct RouteQuery {
  std::string start_code;
  std::string target_code;
  // Number of candidates N (1 to kMaxCandidates).
  int k = 5;
  // Spatial node codes or door codes no route may pass.
  std::vector<std::string> avoid_codes;
  // Spatial node codes routes should pass: among equal costs a route through more of them comes first,
  // and when no candidate passes them all, the cheapest loopless route through them (in the order
  // given) replaces the last candidate.
  std::vector<std::string> prefer_codes;
  RouteCosts costs;
};

inline constexpr int kDefaultCandidates = 5;
inline constexpr int kMaxCandidates = 20;
// A turn sharper than this counts in Route.turn_count (types.proto).
inline constexpr double kSharpTurnRad = 0.7853981633974483;  // 45 degrees

struct RoutePlan {
  v1::RoutePlanOutcome outcome = v1::ROUTE_PLAN_OUTCOME_UNSPECIFIED;
  // Cheapest first; route ids "route-1", "route-2", ...
  std::vector<v1::Route> candidates;
  std::string message;
};

class SceneRouteGraph {
 public:
  // Indexes `graph` (spatial nodes, accessibility and inclusion edges). INVALID_ARGUMENT naming the
  // field for a graph without spatial nodes, duplicate or empty codes, edges to unknown nodes,
  // accessibility edges touching component nodes, or non-finite numbers.
  static absl::StatusOr<SceneRouteGraph> Build(const v1::SceneGraph& graph);

  // Plans the candidates. INVALID_ARGUMENT naming the query field for unknown codes, k out of range,
  // or avoiding the start or target. A disconnected pair is not an error: outcome NO_ROUTE.
  absl::StatusOr<RoutePlan> Plan(const RouteQuery& query, const CancelCheck& cancel = nullptr) const;

  // The spatial or component node with `code`, or nullptr.
  const v1::SceneNode* FindNode(const std::string& code) const;
  // True when `code` names a door or passage of an accessibility edge.
  bool HasDoor(const std::string& code) const { return door_edges_.count(code) > 0; }
  // Codes of the spaces a door or passage joins (empty for an unknown code).
  std::vector<std::string> SpacesOfDoor(const std::string& code) const;
  // The spatial node that includes component `code` (inclusion edge), or nullptr.
  const v1::SceneNode* SpaceOfComponent(const std::string& code) const;

  const v1::SceneGraph& proto() const { return graph_; }
  int spatial_count() const { return static_cast<int>(spatial_.size()); }

 private:
  SceneRouteGraph() = default;

  // A route from a path over spatial nodes (node indices into spatial_, edge indices into access_).
  v1::Route MakeRoute(const GraphPath& path, const std::string& route_id) const;

  // Indices, not pointers, into graph_: the object moves.
  struct Access {
    int a = -1;     // indices into spatial_
    int b = -1;
    int edge = -1;  // index into graph_.edges()
    double length_m = 0.0;
    int floor_delta = 0;  // a -> b
  };
  const v1::SceneNode& Spatial(int i) const { return graph_.nodes(spatial_[i]); }

  v1::SceneGraph graph_;
  std::vector<int> spatial_;  // spatial node -> index into graph_.nodes()
  std::vector<Eigen::Vector3d> positions_;
  std::vector<int> floors_;
  std::vector<Access> access_;
  std::map<std::string, int> spatial_index_;            // code -> index into spatial_
  std::map<std::string, int> nodes_by_code_;            // code -> index into graph_.nodes()
  std::map<std::string, std::vector<int>> door_edges_;  // door code -> indices into access_
  std::map<std::string, std::vector<int>> included_;    // space code -> component node indices
  std::map<std::string, int> container_;                // component code -> space node index
};

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_SCENE_ROUTES_H_
