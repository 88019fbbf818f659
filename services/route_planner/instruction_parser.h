// Inspection instructions -> start and target places of a building (seed 000 section 2.2: "the system
// parses the inspection task instruction given in natural language, mapping it to a start node n_start
// and a target node n_target within the scene graph").
//
//   SITENAV_ASSIGN_OR_RETURN(SceneRouteGraph graph, SceneRouteGraph::Build(scene_graph));
//   v1::ParseInstructionResponse parsed = ParseInstruction(graph, "inspect R230 starting from H101", "");
//   if (parsed.outcome() == v1::PARSE_OUTCOME_RESOLVED) ... parsed.start().place().code() ...
//
// The instruction is split into a start part and a target part by cue words ("from", "starting
// from/at", "start at", "leave" -> start; "to", "go to", "inspect", "reach", "towards", "into" -> target;
// text before any cue is the target). Each part's mention is matched against the spatial nodes by, best
// first:
//   - a code (score 1): "R230"; a window or column code means the space that includes it (0.95);
//     a door code means the spaces it joins (ambiguous unless one);
//   - a name (0.9): the IFC Name, e.g. "room 230", "230";
//   - a long name (1 exact, 0.9 through synonyms such as kitchen = Küche, corridor = Flur, east = Ost;
//     a part of a longer name scores the share of its words): "the lecture hall", "corridor west";
//   - a kind of place (0.6): "the staircase", "a hallway", "the room";
// and a floor phrase in the same part ("on floor 2", "second floor", "ground floor", "level 3"; floor 1
// is the ground floor, as codes count) keeps the places on that floor. A part resolves when its best
// score is held by one place; several places at the best score are AMBIGUOUS, and words that match
// nothing are UNKNOWN_PLACE, both with the candidates found (similar names, the same kind on other
// floors, spaces whose Name is a code-like mention's number), never a guess. Without a start mention
// the default start code is used; without either, the outcome is NO_START. Thread-safe (no state).
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_INSTRUCTION_PARSER_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_INSTRUCTION_PARSER_H_

#include <string>

#include "services/route_planner/scene_routes.h"
#include "sitenav/v1/planner.pb.h"

namespace sitenav::planner {

// Longest instruction accepted, in bytes.
inline constexpr size_t kMaxInstructionBytes = 4096;

// Parses `instruction` against `graph`. `default_start_code` (may be empty) is used when the instruction
// names no start; the caller checks that it is a space of the graph.
v1::ParseInstructionResponse ParseInstruction(const SceneRouteGraph& graph, const std::string& instruction,
                                              const std::string& default_start_code);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_INSTRUCTION_PARSER_H_
