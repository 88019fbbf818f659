// The navigation topology of a building (seed 000, section 2.1): space kinds, Type-Floor-ID codes and
// the heterogeneous scene graph of spatial nodes (rooms R, hallways H, staircases S) joined by
// accessibility edges through doorways (D) and stairs, and component nodes (windows W, columns C)
// joined to their space by inclusion edges.
//
//   SITENAV_ASSIGN_OR_RETURN(BuildingModel model, ReadBuildingModel(step));
//   SceneGraph graph = BuildSceneGraph(model);
//   for (const SceneEdge& edge : graph.edges) ...
//
// Door -> spaces comes from IfcRelSpaceBoundary where the file has it and from geometry otherwise:
// points probed on both sides of the host wall through the opening, tested against the footprints of
// the spaces on the door's storey. Codes are deterministic for a given file and unique; a space named with a room number of its floor
// ("105") keeps that number ("H105").
#ifndef SITENAV_SERVICES_BIM_INGEST_SCENE_GRAPH_H_
#define SITENAV_SERVICES_BIM_INGEST_SCENE_GRAPH_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "services/bim_ingest/ifc_model.h"

namespace sitenav::bim {

enum class SpaceKind { kRoom, kHallway, kStaircase };
// Why a space got its kind: a stair stands in it, its name says so, its shape does, or none of these.
enum class KindReason { kStairOverlap, kName, kShape, kDefault };

// 'R', 'H' or 'S'.
char SpaceKindLetter(SpaceKind kind);

// How a door's spaces were found.
enum class ConnectionSource { kSpaceBoundary, kGeometry };

// A doorway or open passage between two spaces (space_b = -1: an exit to the outside).
struct DoorConnection {
  int door = -1;          // index into BuildingModel::doors; -1 for an open (virtual) passage
  int space_a = -1;       // indices into BuildingModel::spaces
  int space_b = -1;
  double width_m = 0.0;   // passage width: the door's width, or the virtual boundary's extent
  bool is_virtual = false;
  ConnectionSource source = ConnectionSource::kSpaceBoundary;
  // With space_b = -1: true when the far side is outside the building, false when it is inside the
  // storey's floor slab but in no IfcSpace (a landing or a stair, as in split-level houses).
  bool to_outside = true;
  // Type-Floor-ID code: the door's, or for an open passage one of its own (D codes continue the
  // storey's door numbering).
  std::string code{};
  // Where it is crossed, world metres: the door's centre at its sill; for an open passage the middle of
  // the outline the two spaces share, at the floor of the first.
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  int storey = -1;
};

// A stair joining a staircase space to the one above it on the next storey.
struct StairConnection {
  int stair = -1;
  int space_lower = -1;
  int space_upper = -1;
};

enum class NodeKind { kSpace, kWindow, kColumn };
enum class EdgeKind { kAccessibility, kInclusion };

struct SceneNode {
  std::string code;        // "H102", "R230", "W105", "C111"
  NodeKind kind = NodeKind::kSpace;
  char letter = 'R';       // R H S W C
  int model_index = -1;    // index into spaces / windows / columns of the BuildingModel
  int storey = -1;
  // World metres. Spaces: a point well inside the footprint (the centroid when it is, else the point
  // farthest from the outline, as for L-shaped rooms) at floor level.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
};

struct SceneEdge {
  EdgeKind kind = EdgeKind::kAccessibility;
  int from = -1;           // node indices
  int to = -1;
  std::string door_code;   // accessibility through a door or passage: "D103"; "" for stairs
  double width_m = 0.0;    // passage width (accessibility)
  bool is_stair = false;   // vertical accessibility through a stair
  bool is_virtual = false; // open passage (virtual space boundary)
  // Accessibility: where the edge is crossed, world metres (the door or passage; a stair's foot).
  Eigen::Vector3d via_point = Eigen::Vector3d::Zero();
};

struct SceneGraph {
  std::vector<SpaceKind> space_kinds;            // per BuildingModel::spaces
  std::vector<KindReason> space_kind_reasons;    // per space
  std::vector<std::string> space_codes;          // per space
  std::vector<std::string> door_codes;           // per door
  std::vector<std::string> window_codes;         // per window
  std::vector<std::string> column_codes;         // per column
  std::vector<DoorConnection> connections;       // every door / passage, exits included
  std::vector<StairConnection> stair_connections;
  std::vector<int> window_space;                 // per window: containing space, -1 if none found
  std::vector<int> column_space;                 // per column
  std::vector<SceneNode> nodes;                  // spaces first (same order as model.spaces), then W, C
  std::vector<SceneEdge> edges;
  std::vector<std::string> warnings;             // doors with no space found, etc.
};

// A point inside `footprint` away from its outline: the centroid when it lies inside with at least
// half a metre of clearance, else the grid point farthest from the outline.
Eigen::Vector2d InteriorPoint(const Footprint& footprint);

// Classifies a space from its name (several languages), stair overlap and shape.
SpaceKind ClassifySpace(const BuildingModel& model, int space, int door_count, KindReason* reason = nullptr);

SceneGraph BuildSceneGraph(const BuildingModel& model);

// Connected component of every space over the accessibility edges (doors, passages, stairs): spaces
// with the same number reach each other. Components are numbered from 0 in order of their first space.
std::vector<int> SpaceComponents(const SceneGraph& graph, int space_count);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_SCENE_GRAPH_H_
