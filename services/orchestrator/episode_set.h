// Episode set files: JSON with habitat-lab's episode-dataset field names where they fit, plus SiteNav's.
//
//   SITENAV_ASSIGN_OR_RETURN(v1::EpisodeSet set, ParseEpisodeSet(bytes, {.y_up = true}));  // a habitat file
//   SITENAV_ASSIGN_OR_RETURN(std::string json, SerializeEpisodeSet(set, {}));
//
// The file is {"episodes": [...]} (habitat) with optional "episode_set_id", "name", "description", a
// default "task" for episodes without one, and habitat ObjectNav's "goals_by_category". One episode:
//
//   habitat-lab: "episode_id" (string or number), "scene_id", "start_position" [x, y, z],
//     "start_rotation" [x, y, z, w] (habitat's quaternion order), "goals" [{"position", "radius",
//     "object_category", "object_id", "view_points": [{"agent_state": {"position"}}]}],
//     "object_category", "instruction" {"instruction_text"}, "reference_path" [[x, y, z], ...],
//     "info" {"geodesic_distance", "euclidean_distance"};
//   SiteNav: "task" ("inspection_route", "object_nav", "interactive_object_nav", "land_air_point_goal"),
//     "robot_profile", "building_id", "seed", "start_code", "target_code", "space_code" of a goal,
//     "max_steps", "success_distance", "clutter" {ClutterConfig's field names}, "placements"
//     [{"category", "position", "rotation", "scale", "soft", "openable", "contents"}].
//
// Frames: SiteNav is Z-up with the body's x forward and z up; habitat is Y-up with the agent looking
// along -Z. With y_up, positions map (x, y, z) -> (x, -z, y) (a +90 degree turn about X) and agent
// rotations also change the body convention, so habitat's identity rotation becomes a yaw of +90 degrees
// (facing +Y); placement rotations only change the frame. Writing with y_up is the exact inverse.
// An ObjectNav goal with view points becomes one goal per view point (habitat measures the distance to
// them); without view points, its position. Pure functions, thread-safe.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_SET_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_SET_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "sitenav/v1/orchestrator.pb.h"

namespace sitenav::orchestrator {

struct EpisodeSetReadOptions {
  // Positions and rotations in the file are Y-up (habitat) and are converted to Z-up.
  bool y_up = false;
  // Building id of episodes that name neither a building_id nor a scene_id; may be empty.
  std::string default_building_id;
  // Largest JSON text accepted (after decompression), in bytes.
  size_t max_bytes = 256u << 20;
};

struct EpisodeSetWriteOptions {
  // Write positions and rotations Y-up (habitat).
  bool y_up = false;
  // Compress the JSON with gzip.
  bool gzip = false;
};

// The set in `bytes` (JSON, optionally gzip-compressed: detected by its magic bytes), validated
// (ValidateEpisodeSet). INVALID_ARGUMENT names the episode index and field, e.g.
// "episodes[3].start_position: expected an array of 3 numbers".
absl::StatusOr<v1::EpisodeSet> ParseEpisodeSet(std::string_view bytes, const EpisodeSetReadOptions& options = {});

// The JSON file of `set` (its episodes, id, name and description); INVALID_ARGUMENT when the set does
// not validate.
absl::StatusOr<std::string> SerializeEpisodeSet(const v1::EpisodeSet& set, const EpisodeSetWriteOptions& options = {});

// OK when every episode can run: a task, a building or scene, unique non-empty ids, finite coordinates, a
// start (position or start code), goals or what gives them (object category, target code or instruction),
// non-negative radii. The error names the first bad episode's index and field.
absl::Status ValidateEpisodeSet(const v1::EpisodeSet& set);

// The robot profile a task runs with when an episode names none (ARCHITECTURE.md parameters).
std::string DefaultRobotProfile(v1::TaskKind task);

// gzip of `bytes`, and its inverse (INVALID_ARGUMENT for corrupt data or more than `max_bytes` out).
absl::StatusOr<std::string> GzipCompress(std::string_view bytes);
absl::StatusOr<std::string> GzipDecompress(std::string_view bytes, size_t max_bytes);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_SET_H_
