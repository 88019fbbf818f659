// The `baseline` backend: deterministic answers without a model, from the structured context the
// orchestrator passes (the latest depth frame and the sub-task's goal in the robot's body frame). It
// is the default when no endpoint is configured, a floor for comparing models, and it says so in
// every call record (backend kind BASELINE).
//
//   DecideActionsAnswer answer = BaselineDecideActions(input, context);
//
// Decide actions: done within the goal radius; else turn toward the goal when it lies outside the
// depth view (or off the heading by more than half a turn without depth); else take, of the headings a
// whole number of turns away that the view covers and whose corridor is clear for the body, the one
// nearest the goal's bearing: step forward when it is the current heading, turn to it otherwise; when
// none is clear, turn toward the half of the view with more free space (the same way as the previous
// answer, read from the memory, while still blocked). Route tasks keep the planner's choice (candidate 0)
// and leave sub-tasks to the planner's templates; traversability answers the conservative "rigid, fly";
// relevance is 0. Detect target reads the frame's ground-truth semantics: one box per connected region
// (per instance, when instance ids are given) of the target's classes; without semantics it finds
// nothing. Pure functions, thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_BASELINE_H_
#define SITENAV_SERVICES_VLM_PROXY_BASELINE_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "services/vlm_proxy/tasks.h"

namespace sitenav::vlm {

// A metric z-depth image (0 = no return) and its horizontal field of view.
struct DepthView {
  int width_px = 0;
  int height_px = 0;
  std::vector<float> depth_m;  // row-major
  double hfov_rad = 0.0;
};

struct BaselineContext {
  std::optional<DepthView> depth;
  // Goal of the sub-task in the body frame (x forward, y left), metres.
  std::optional<Eigen::Vector2d> goal_in_body;
  double goal_radius_m = 0.5;
  // Body half-width kept clear when stepping forward.
  double body_radius_m = 0.3;
};

// A label image (semantic class ids or instance ids, 0 = none), row-major.
struct LabelView {
  int width_px = 0;
  int height_px = 0;
  std::vector<uint32_t> labels;
};

struct BaselineDetectInput {
  LabelView semantic;
  // Instance ids of the same pixels; separates touching instances of the target.
  std::optional<LabelView> instance;
  // Class ids that are the target (MatchingClassIds) and the name reported as the label.
  std::vector<uint32_t> target_class_ids;
  std::string label;
  // Size of the image the boxes refer to; the semantic image's size when 0.
  uint32_t image_width_px = 0;
  uint32_t image_height_px = 0;
};

// Ids of the classes whose name is the target's, ignoring case, '_' / '-' against spaces, and a
// plural 's' ("Fire_Extinguishers" matches "fire extinguisher").
std::vector<uint32_t> MatchingClassIds(const std::vector<std::pair<uint32_t, std::string>>& classes,
                                       std::string_view target);

// Boxes around the target's pixels, largest first, with confidence 1 (ground truth); regions smaller
// than 1/5000 of the image (at least 16 pixels) are dropped as slivers.
DetectTargetAnswer BaselineDetectTarget(const BaselineDetectInput& input);

DecideActionsAnswer BaselineDecideActions(const DecideActionsInput& input, const BaselineContext& context);

// Nearest depth (m) in the image columns that a body of `half_width_m` sweeps when it walks straight
// ahead, over the middle band of rows (ignoring the floor below and the ceiling above); +infinity when
// nothing returns. `offset_m` shifts the corridor sideways (positive = left).
double FreeDepthAhead(const DepthView& depth, double half_width_m, double offset_m = 0.0);

// Nearest distance (m) along a corridor of `half_width_m` on each side of a heading `heading_rad` from
// the optical axis (counter-clockwise, left positive) over the same rows; +infinity when nothing returns.
double FreeDepthToward(const DepthView& depth, double half_width_m, double heading_rad);

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_BASELINE_H_
