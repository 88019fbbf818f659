// The VLM proxy's typed tasks: each renders its prompt template, asks a ChatCompletionClient, reads and
// checks the answer, and never passes a misbehaving model on to the caller.
//
//   VlmTasks tasks(&client, &prompts);
//   DecideActionsInput input;
//   input.frames_jpeg = frames;
//   input.subtask = "Turn left to face door D12 and walk through it.";
//   input.allowed_actions = {NavAction::kMoveForward, NavAction::kTurnLeft, NavAction::kTurnRight};
//   SITENAV_ASSIGN_OR_RETURN(TaskResult<DecideActionsAnswer> result, tasks.DecideActions(input, {}));
//   if (result.call.outcome == TaskOutcome::kFallback) LOG(WARNING) << result.call.detail;
//
// Every call goes: render the template -> system prompt + user text with the JPEG images -> extract the JSON
// object (json_extract.h) -> strict schema check -> the task's domain rules. When the first reply fails
// any step, one repair re-ask is sent carrying the error; when that fails too, or the backend fails (after
// the client's own retries), the task's safe fallback answer is returned with the reason. The result is
// then an OK status: only invalid input (INVALID_ARGUMENT) or a broken template folder (NOT_FOUND,
// INVALID_ARGUMENT) are errors. With TaskCallOptions::cache set, a validated answer is stored under the
// call's content (cache scope, template and version, rendered prompt with the image hashes, schema,
// sampling parameters) and a repeat of that content is answered from it without asking the model.
//
// Thread-safe when the client is (OpenAiClient is); the client and the library must outlive VlmTasks.
#ifndef SITENAV_SERVICES_VLM_PROXY_TASKS_H_
#define SITENAV_SERVICES_VLM_PROXY_TASKS_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/vlm_proxy/openai_client.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/response_cache.h"

namespace sitenav::vlm {

// Seed 000's action space plus the land-air actions of seed 002 (the same order as sitenav.v1.Action).
enum class NavAction { kMoveForward, kTurnLeft, kTurnRight, kStop, kOpen, kTakeOff, kLand, kAscend, kDescend };
// "move_forward", ...: the names the prompts and answers use.
std::string_view NavActionName(NavAction action);

// How a call ended (sitenav.v1.VlmOutcome).
enum class TaskOutcome { kOk, kRepaired, kFallback };

// Why the fallback answer was returned (sitenav.v1.FallbackReason, same meanings).
enum class FallbackCause {
  kNone,
  kUnavailable,       // transport error, TLS failure
  kTimeout,           // the call's deadline passed
  kBackendError,      // HTTP 4xx/5xx after retries, or a 200 without a completion
  kCircuitOpen,       // the client's breaker was open
  kOverloaded,        // no concurrency slot before the deadline
  kParseError,        // no JSON object in the reply
  kSchemaInvalid,     // the JSON broke the schema (actions outside the allowed set included)
  kInvalidChoice,     // a choice that does not exist (route index out of range)
  kValidationFailed,  // a domain rule (codes not on the route, one vote per frame ...)
};
std::string_view FallbackCauseName(FallbackCause cause);

// Whether a call's answer came from the response cache.
enum class CacheUse {
  kNotUsed,  // no cache for this call (policy, temperature, or none configured)
  kHit,      // answered from the cache; no model was asked
  kMiss,     // looked up, not found; a validated answer was stored
};

// The record of one task call (sitenav.v1.VlmCallInfo's content).
struct TaskCall {
  TaskOutcome outcome = TaskOutcome::kFallback;
  FallbackCause fallback = FallbackCause::kNone;
  // Why the first reply (and the repair) were rejected, or the backend error; empty for kOk.
  std::string detail;
  std::string template_id;
  std::string template_version;
  // System prompt, user text and one "<image sha256=...>" line per image.
  std::string rendered_prompt;
  // SHA-256 (hex) of each image sent, in prompt order.
  std::vector<std::string> image_sha256;
  // The model's reply text per completion received: one, or two with a repair re-ask.
  std::vector<std::string> raw_replies;
  // The accepted answer as JSON; empty on fallback.
  std::string parsed_json;
  // Repairs ExtractJsonObject applied to the accepted answer (kFix* names).
  std::vector<std::string> extraction_fixes;
  // Summed over the first ask and the repair.
  uint32_t prompt_tokens = 0;
  uint32_t completion_tokens = 0;
  // HTTP attempts, client retries and the repair re-ask included.
  uint32_t attempts = 0;
  // HTTP attempts beyond the first of each ask (the client's retries on 429, 5xx, transport errors).
  uint32_t retries = 0;
  // Why each rejected reply was rejected, in order (kParseError, kSchemaInvalid, kInvalidChoice,
  // kValidationFailed): the first reply's, then the repaired reply's.
  std::vector<FallbackCause> rejections;
  CacheUse cache = CacheUse::kNotUsed;
  absl::Time start;
  absl::Duration latency;
};

template <typename Answer>
struct TaskResult {
  // The validated answer, or the task's fallback when call.outcome is kFallback.
  Answer answer;
  TaskCall call;
};

// Sampling and deadline of one call; unset fields take the client's defaults.
struct TaskCallOptions {
  std::optional<double> temperature;
  std::optional<uint32_t> max_tokens;
  std::optional<uint64_t> seed;
  // Covers the first ask and the repair re-ask.
  absl::Time deadline = absl::InfiniteFuture();
  // Response cache to read and write; null = none. Not owned. Whether a call may use it (CachePolicy,
  // temperature) is the caller's decision.
  ResponseCache* cache = nullptr;
  // What else decides the answer besides the prompt, images and sampling (backend name, endpoint,
  // model); part of the cache key.
  std::string cache_scope;
  // SHA-256 (hex) of the call's images in prompt order, when the caller has them already; otherwise
  // (or when the count differs) they are computed here.
  std::vector<std::string> image_sha256;
};

// A scene-specific navigation instruction (seed 000), e.g. {"doorway", "Align the door centre first."}.
struct SceneInstructionText {
  std::string key;
  std::string text;
};

// ---- decide actions (seed 000 section 2.3) ----

// Seed 000: text memory of at most omega = 10 entries; older entries are dropped, oldest first.
inline constexpr size_t kMaxMemoryEntries = 10;

struct CameraBackground {
  std::string name = "front";
  // Seed 000: 1.0 m, 90 degrees, 1280x720.
  double height_m = 1.0;
  double hfov_deg = 90;
  uint32_t width_px = 1280;
  uint32_t height_px = 720;
};

struct DecideActionsInput {
  // Video memory V_t, oldest first (seed 000: m = 20). At least one.
  std::vector<std::string> frames_jpeg;
  // Text memory M_text, oldest first; only the last kMaxMemoryEntries are sent.
  std::vector<std::string> memory;
  // The current sub-task T_j. Required.
  std::string subtask;
  // Task overview parts.
  std::string global_description;
  std::string scene_description = "an indoor construction site: texture-less concrete, clutter, temporary works";
  CameraBackground camera;
  // Action space definition; at least one, no repeats.
  std::vector<NavAction> allowed_actions = {NavAction::kMoveForward, NavAction::kTurnLeft, NavAction::kTurnRight,
                                            NavAction::kStop};
  // Seed 000: l = 0.3 m, theta = 15 degrees.
  double forward_step_m = 0.3;
  double turn_angle_deg = 15;
  // L: most actions per answer (seed 000: 2). At least 1.
  uint32_t max_actions = 2;
  std::vector<SceneInstructionText> scene_instructions;
};

struct DecideActionsAnswer {
  // In execution order, each in allowed_actions, at most max_actions; the fallback is empty (no motion).
  std::vector<NavAction> actions;
  bool subtask_done = false;
  // The new text-memory entry.
  std::string rationale;
};

// ---- select route / write route text (seed 000 section 2.2) ----

struct SelectRouteInput {
  std::string instruction;
  // Floor plans as JPEG, lowest storey first.
  std::vector<std::string> floor_plans_jpeg;
  // Candidate descriptions; at least one. The fallback picks 0, the planner's cheapest.
  std::vector<std::string> candidates;
};

struct SelectRouteAnswer {
  uint32_t chosen_index = 0;
  std::string reason;
};

struct WriteRouteTextInput {
  std::string instruction;
  std::vector<std::string> floor_plans_jpeg;
  // The route's node codes in order (at least one) and the doors it crosses.
  std::vector<std::string> node_codes;
  std::vector<std::string> door_codes;
  std::string route_text;
  std::vector<SceneInstructionText> instruction_set;
};

struct RouteSubTask {
  std::string text;
  // A node or door code of the route.
  std::string goal_code;
  // Route nodes the sub-task covers, in order.
  std::vector<std::string> node_codes;
};

struct WriteRouteTextAnswer {
  std::string global_description;
  // Empty on fallback: the planner then writes its template sub-tasks.
  std::vector<RouteSubTask> subtasks;
};

// ---- traversability (seed 002 section IV-A) ----

enum class ObstacleClass { kSoft, kRigid, kUnknown };

struct PixelBox {
  uint32_t x_min = 0, y_min = 0, x_max = 0, y_max = 0;
};

struct AssessTraversabilityInput {
  // O_seq, oldest first.
  std::vector<std::string> frames_jpeg;
  // C_th (seed 002: 0.85), in (0, 1].
  double confidence_threshold = 0.85;
  // Seed 002's sequence is 3 frames; fewer can never make the obstacle traversable.
  uint32_t min_consensus_frames = 3;
  // Where the obstacle is in the last frame.
  std::optional<PixelBox> obstacle_box;
};

struct TraversabilityVote {
  uint32_t frame_index = 0;
  ObstacleClass obstacle = ObstacleClass::kUnknown;
  double confidence = 0;  // C_k in [0, 1]
  std::string note;
};

struct TraversabilityAnswer {
  // One per frame, oldest first; empty on fallback.
  std::vector<TraversabilityVote> votes;
  // A = 0 (land through) when true, A = 1 (fly) otherwise; false on fallback: "rigid, fly".
  bool traversable = false;
  // Why, e.g. "frame 2: confidence 0.84 < 0.85".
  std::string reason;
};

// Seed 002's strict consensus: traversable only when there are at least `min_frames` votes and every one
// says soft with C_k >= `threshold`. Fills answer->traversable and answer->reason from answer->votes.
void ApplyTraversabilityConsensus(double threshold, uint32_t min_frames, TraversabilityAnswer* answer);

// ---- relevance (seeds 001, 003) ----

enum class RelevanceStatement {
  kSceneTarget,   // "Seems like there is a <target> ahead." (VLFM, seed 001)
  kObjectTarget,  // "It seems to appear together with <target>." (VLION, seed 003)
  kCustom,        // custom_prompt
};

struct ScoreRelevanceInput {
  std::string image_jpeg;
  std::string target;
  RelevanceStatement statement = RelevanceStatement::kSceneTarget;
  std::string custom_prompt;
};

struct ScoreRelevanceAnswer {
  // In [0, 1]; the fallback is 0.
  double score = 0;
  std::string reason;
};

// ---- detection (the VLM as object detector, seed 001 pipeline) ----

struct DetectTargetInput {
  std::string image_jpeg;
  // Size of the image, in pixels (boxes come back in these pixels). Both required.
  uint32_t width_px = 0;
  uint32_t height_px = 0;
  // Target category, e.g. "bricks pile".
  std::string target;
  // Detections below this confidence are dropped (seed 001: 0.4 for non-COCO categories), in [0, 1].
  double min_confidence = 0.4;
};

struct DetectedBox {
  PixelBox box;
  double confidence = 0;  // in [0, 1]
  std::string label;
};

struct DetectTargetAnswer {
  // Highest confidence first; empty when nothing was found, and on fallback.
  std::vector<DetectedBox> detections;
};

// Template ids the tasks use; a prompt folder must hold all of them.
inline constexpr std::string_view kDecideActionsTemplate = "decide_actions";
inline constexpr std::string_view kSelectRouteTemplate = "select_route";
inline constexpr std::string_view kWriteRouteTextTemplate = "write_route_text";
inline constexpr std::string_view kAssessTraversabilityTemplate = "assess_traversability";
inline constexpr std::string_view kScoreRelevanceTemplate = "score_relevance";
inline constexpr std::string_view kDetectTargetTemplate = "detect_target";
inline constexpr std::string_view kRepairTemplate = "repair";

class VlmTasks {
 public:
  // Checks that `prompts` holds every template the tasks use (NOT_FOUND naming the first missing one),
  // with an output schema where one is needed.
  static absl::StatusOr<VlmTasks> Create(ChatCompletionClient* client, const PromptLibrary* prompts);

  absl::StatusOr<TaskResult<DecideActionsAnswer>> DecideActions(const DecideActionsInput& input,
                                                                const TaskCallOptions& options) const;
  absl::StatusOr<TaskResult<SelectRouteAnswer>> SelectRoute(const SelectRouteInput& input,
                                                            const TaskCallOptions& options) const;
  absl::StatusOr<TaskResult<WriteRouteTextAnswer>> WriteRouteText(const WriteRouteTextInput& input,
                                                                  const TaskCallOptions& options) const;
  absl::StatusOr<TaskResult<TraversabilityAnswer>> AssessTraversability(const AssessTraversabilityInput& input,
                                                                        const TaskCallOptions& options) const;
  absl::StatusOr<TaskResult<ScoreRelevanceAnswer>> ScoreRelevance(const ScoreRelevanceInput& input,
                                                                  const TaskCallOptions& options) const;
  absl::StatusOr<TaskResult<DetectTargetAnswer>> DetectTarget(const DetectTargetInput& input,
                                                              const TaskCallOptions& options) const;

 private:
  VlmTasks(ChatCompletionClient* client, const PromptLibrary* prompts) : client_(client), prompts_(prompts) {}

  ChatCompletionClient* client_;
  const PromptLibrary* prompts_;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_TASKS_H_
