#include "services/vlm_proxy/tasks.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <set>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/sha256.h"
#include "common/status.h"
#include "services/vlm_proxy/json_extract.h"

namespace sitenav::vlm {
namespace {

using nlohmann::json;

constexpr NavAction kAllActions[] = {NavAction::kMoveForward, NavAction::kTurnLeft, NavAction::kTurnRight,
                                     NavAction::kStop,        NavAction::kOpen,     NavAction::kTakeOff,
                                     NavAction::kLand,        NavAction::kAscend,   NavAction::kDescend};

// Why a reply was not usable.
struct Rejection {
  FallbackCause cause;
  std::string message;
};

// A task's domain rules over a schema-valid answer; nullopt when it passes.
using DomainCheck = std::function<std::optional<Rejection>(const json&)>;

FallbackCause CauseOf(CallFailure failure) {
  switch (failure) {
    case CallFailure::kDeadline: return FallbackCause::kTimeout;
    case CallFailure::kOverloaded: return FallbackCause::kOverloaded;
    case CallFailure::kBreakerOpen: return FallbackCause::kCircuitOpen;
    case CallFailure::kTransport: return FallbackCause::kUnavailable;
    default: return FallbackCause::kBackendError;
  }
}

// Extraction, schema and domain rules, in that order; the first failure is the reply's rejection.
std::optional<Rejection> Evaluate(const std::string& reply, const json& schema, const DomainCheck& check,
                                  ExtractedJson* extracted) {
  absl::StatusOr<ExtractedJson> found = ExtractJsonObject(reply);
  if (!found.ok()) return Rejection{FallbackCause::kParseError, std::string(found.status().message())};
  if (absl::Status valid = ValidateSchema(found->value, schema); !valid.ok()) {
    return Rejection{FallbackCause::kSchemaInvalid, std::string(valid.message())};
  }
  if (check) {
    if (std::optional<Rejection> rejected = check(found->value)) return rejected;
  }
  *extracted = *std::move(found);
  return std::nullopt;
}

// One task call: ask, check, repair once, or give up with the cause. `accepted` receives the answer.
absl::StatusOr<TaskCall> Run(ChatCompletionClient& client, const PromptLibrary& prompts, std::string_view template_id,
                             const json& context, const json& schema, const std::vector<std::string>& images,
                             const TaskCallOptions& options, const DomainCheck& check, json* accepted) {
  TaskCall call;
  call.start = absl::Now();
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts.Get(template_id));
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* repair, prompts.Get(kRepairTemplate));
  SITENAV_ASSIGN_OR_RETURN(RenderedPrompt prompt, tmpl->Render(context));
  call.template_id = prompt.template_id;
  call.template_version = prompt.version;
  call.rendered_prompt = absl::StrCat(prompt.system, "\n\n", prompt.user);
  const bool hashed = options.image_sha256.size() == images.size();
  for (size_t i = 0; i < images.size(); ++i) {
    call.image_sha256.push_back(hashed ? options.image_sha256[i] : Sha256Hex(images[i]));
    absl::StrAppend(&call.rendered_prompt, "\n<image sha256=", call.image_sha256.back(), ">");
  }

  std::string cache_key;
  if (options.cache != nullptr && options.cache->enabled()) {
    auto optional = [](const auto& value) { return value ? absl::StrCat(*value) : std::string("unset"); };
    const std::string schema_text = schema.dump();
    const std::string temperature = optional(options.temperature);
    const std::string max_tokens = optional(options.max_tokens);
    const std::string seed = optional(options.seed);
    cache_key = ResponseCache::Key({options.cache_scope, call.template_id, call.template_version, call.rendered_prompt,
                                    schema_text, temperature, max_tokens, seed});
    if (std::optional<CachedAnswer> hit = options.cache->Lookup(cache_key)) {
      json value = json::parse(hit->parsed_json, nullptr, /*allow_exceptions=*/false);
      if (value.is_object()) {
        call.cache = CacheUse::kHit;
        call.outcome = TaskOutcome::kOk;
        call.parsed_json = std::move(hit->parsed_json);
        call.raw_replies.push_back(std::move(hit->raw_reply));
        *accepted = std::move(value);
        call.latency = absl::Now() - call.start;
        return call;
      }
    }
    call.cache = CacheUse::kMiss;
  }

  ChatRequest request;
  request.messages = {ChatMessage::System(prompt.system), ChatMessage::User(prompt.user, images)};
  request.temperature = options.temperature;
  request.max_tokens = options.max_tokens;
  request.seed = options.seed;
  request.deadline = options.deadline;

  std::vector<std::string> problems;
  for (int round = 0; round < 2; ++round) {
    CallStats stats;
    absl::StatusOr<ChatReply> reply = client.Complete(request, &stats);
    call.attempts += stats.attempts;
    call.retries += stats.attempts > 1 ? stats.attempts - 1 : 0;
    if (!reply.ok()) {
      // A request the client refuses to send is the caller's input, not the backend's fault.
      if (stats.failure == CallFailure::kInvalidRequest) return reply.status();
      // The client has already retried what is worth retrying; a re-ask would only repeat the failure.
      call.fallback = CauseOf(stats.failure);
      problems.push_back(absl::StrCat("backend: ", reply.status().ToString()));
      break;
    }
    call.prompt_tokens += reply->prompt_tokens;
    call.completion_tokens += reply->completion_tokens;
    call.raw_replies.push_back(reply->text);
    ExtractedJson extracted;
    std::optional<Rejection> rejected = Evaluate(reply->text, schema, check, &extracted);
    if (!rejected) {
      call.outcome = round == 0 ? TaskOutcome::kOk : TaskOutcome::kRepaired;
      call.parsed_json = extracted.value.dump();
      call.extraction_fixes = std::move(extracted.fixes);
      *accepted = std::move(extracted.value);
      // Only validated answers are kept: a fallback must not outlive the failure behind it.
      if (!cache_key.empty()) options.cache->Insert(cache_key, {call.parsed_json, reply->text});
      break;
    }
    call.rejections.push_back(rejected->cause);
    problems.push_back(absl::StrCat(round == 0 ? "reply" : "repaired reply", ": ", rejected->message));
    if (round == 0) {
      SITENAV_ASSIGN_OR_RETURN(RenderedPrompt ask, repair->Render(json{{"error", rejected->message}}));
      request.messages.push_back(ChatMessage::Assistant(reply->text));
      request.messages.push_back(ChatMessage::User(ask.user));
    } else {
      call.fallback = rejected->cause;
    }
  }
  if (call.outcome == TaskOutcome::kFallback) call.detail = absl::StrJoin(problems, "; ");
  else if (call.outcome == TaskOutcome::kRepaired) call.detail = problems.front();
  call.latency = absl::Now() - call.start;
  return call;
}

json InstructionsJson(const std::vector<SceneInstructionText>& instructions) {
  json list = json::array();
  for (const SceneInstructionText& instruction : instructions) {
    list.push_back({{"key", instruction.key}, {"text", instruction.text}});
  }
  return list;
}

std::optional<NavAction> ParseAction(std::string_view name) {
  for (NavAction action : kAllActions) {
    if (NavActionName(action) == name) return action;
  }
  return std::nullopt;
}

}  // namespace

std::string_view NavActionName(NavAction action) {
  switch (action) {
    case NavAction::kMoveForward: return "move_forward";
    case NavAction::kTurnLeft: return "turn_left";
    case NavAction::kTurnRight: return "turn_right";
    case NavAction::kStop: return "stop";
    case NavAction::kOpen: return "open";
    case NavAction::kTakeOff: return "take_off";
    case NavAction::kLand: return "land";
    case NavAction::kAscend: return "ascend";
    case NavAction::kDescend: return "descend";
  }
  return "unknown";
}

std::string_view FallbackCauseName(FallbackCause cause) {
  switch (cause) {
    case FallbackCause::kNone: return "none";
    case FallbackCause::kUnavailable: return "unavailable";
    case FallbackCause::kTimeout: return "timeout";
    case FallbackCause::kBackendError: return "backend_error";
    case FallbackCause::kCircuitOpen: return "circuit_open";
    case FallbackCause::kOverloaded: return "overloaded";
    case FallbackCause::kParseError: return "parse_error";
    case FallbackCause::kSchemaInvalid: return "schema_invalid";
    case FallbackCause::kInvalidChoice: return "invalid_choice";
    case FallbackCause::kValidationFailed: return "validation_failed";
  }
  return "unknown";
}

void ApplyTraversabilityConsensus(double threshold, uint32_t min_frames, TraversabilityAnswer* answer) {
  answer->traversable = false;
  if (answer->votes.size() < min_frames) {
    answer->reason = absl::StrCat(answer->votes.size(), " frame(s) judged, consensus needs ", min_frames);
    return;
  }
  for (const TraversabilityVote& vote : answer->votes) {
    if (vote.obstacle != ObstacleClass::kSoft) {
      answer->reason = absl::StrCat("frame ", vote.frame_index, ": not soft");
      return;
    }
    if (vote.confidence < threshold) {
      answer->reason = absl::StrCat("frame ", vote.frame_index, ": confidence ", vote.confidence, " < ", threshold);
      return;
    }
  }
  answer->traversable = true;
  answer->reason = absl::StrCat("all ", answer->votes.size(), " frames soft with confidence >= ", threshold);
}

absl::StatusOr<VlmTasks> VlmTasks::Create(ChatCompletionClient* client, const PromptLibrary* prompts) {
  for (std::string_view id : {kDecideActionsTemplate, kSelectRouteTemplate, kWriteRouteTextTemplate,
                              kAssessTraversabilityTemplate, kScoreRelevanceTemplate, kDetectTargetTemplate}) {
    SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts->Get(id));
    if (tmpl->output_schema().is_null()) {
      return absl::NotFoundError(absl::StrCat("prompt template ", std::string(id), " in ", prompts->dir().string(),
                                              " has no ", std::string(id), ".v", tmpl->version(), ".schema.json"));
    }
  }
  SITENAV_RETURN_IF_ERROR(prompts->Get(kRepairTemplate).status());
  return VlmTasks(client, prompts);
}

absl::StatusOr<TaskResult<DecideActionsAnswer>> VlmTasks::DecideActions(const DecideActionsInput& input,
                                                                        const TaskCallOptions& options) const {
  if (input.frames_jpeg.empty()) return absl::InvalidArgumentError("decide actions needs at least one frame");
  if (input.subtask.empty()) return absl::InvalidArgumentError("decide actions needs the current sub-task");
  if (input.max_actions == 0) return absl::InvalidArgumentError("max_actions must be at least 1");
  std::set<NavAction> allowed(input.allowed_actions.begin(), input.allowed_actions.end());
  if (allowed.empty() || allowed.size() != input.allowed_actions.size()) {
    return absl::InvalidArgumentError("allowed_actions must be non-empty and without repeats");
  }

  json allowed_flags = json::object();
  std::vector<std::string> names;
  for (NavAction action : kAllActions) allowed_flags[std::string(NavActionName(action))] = allowed.count(action) > 0;
  for (NavAction action : input.allowed_actions) names.emplace_back(NavActionName(action));
  size_t first_memory = input.memory.size() > kMaxMemoryEntries ? input.memory.size() - kMaxMemoryEntries : 0;
  json context = {
      {"scene_description", input.scene_description},
      {"camera",
       {{"name", input.camera.name},
        {"height_m", input.camera.height_m},
        {"hfov_deg", input.camera.hfov_deg},
        {"width_px", input.camera.width_px},
        {"height_px", input.camera.height_px}}},
      {"global_description", input.global_description},
      {"subtask", input.subtask},
      {"allowed", allowed_flags},
      {"action_names", absl::StrJoin(names, ", ")},
      {"forward_step_m", input.forward_step_m},
      {"turn_angle_deg", input.turn_angle_deg},
      {"max_actions", input.max_actions},
      {"frame_count", input.frames_jpeg.size()},
      {"memory", std::vector<std::string>(input.memory.begin() + first_memory, input.memory.end())},
      {"scene_instructions", InstructionsJson(input.scene_instructions)},
  };
  // The file's schema lists every action; this call accepts only the allowed ones and at most L, so that a
  // violation comes back from ValidateSchema with the allowed list, ready for the repair re-ask.
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts_->Get(kDecideActionsTemplate));
  json schema = tmpl->output_schema();
  schema["properties"]["actions"]["items"]["enum"] = names;
  schema["properties"]["actions"]["maxItems"] = input.max_actions;

  json accepted;
  TaskResult<DecideActionsAnswer> result;
  SITENAV_ASSIGN_OR_RETURN(result.call, Run(*client_, *prompts_, kDecideActionsTemplate, context, schema,
                                            input.frames_jpeg, options, nullptr, &accepted));
  if (result.call.outcome == TaskOutcome::kFallback) {
    result.answer.rationale = absl::StrCat("No valid VLM answer (", std::string(FallbackCauseName(result.call.fallback)),
                                           "); holding position.");
    return result;
  }
  for (const json& name : accepted["actions"]) result.answer.actions.push_back(*ParseAction(name.get<std::string>()));
  result.answer.subtask_done = accepted["done"].get<bool>();
  result.answer.rationale = accepted["rationale"].get<std::string>();
  return result;
}

absl::StatusOr<TaskResult<SelectRouteAnswer>> VlmTasks::SelectRoute(const SelectRouteInput& input,
                                                                    const TaskCallOptions& options) const {
  if (input.candidates.empty()) return absl::InvalidArgumentError("select route needs at least one candidate");
  json candidates = json::array();
  for (size_t i = 0; i < input.candidates.size(); ++i) {
    candidates.push_back({{"index", i}, {"text", input.candidates[i]}});
  }
  json context = {{"instruction", input.instruction},
                  {"floor_plan_count", input.floor_plans_jpeg.size()},
                  {"candidates", candidates},
                  {"max_index", input.candidates.size() - 1}};
  const size_t count = input.candidates.size();
  DomainCheck check = [count](const json& answer) -> std::optional<Rejection> {
    int64_t index = answer["route_index"].get<int64_t>();
    if (index >= 0 && static_cast<size_t>(index) < count) return std::nullopt;
    return Rejection{FallbackCause::kInvalidChoice,
                     absl::StrCat("route_index: ", index, " is not a candidate (0 to ", count - 1, ")")};
  };
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts_->Get(kSelectRouteTemplate));
  json accepted;
  TaskResult<SelectRouteAnswer> result;
  SITENAV_ASSIGN_OR_RETURN(result.call, Run(*client_, *prompts_, kSelectRouteTemplate, context, tmpl->output_schema(),
                                            input.floor_plans_jpeg, options, check, &accepted));
  if (result.call.outcome == TaskOutcome::kFallback) {
    result.answer.reason = absl::StrCat("No valid VLM answer (", std::string(FallbackCauseName(result.call.fallback)),
                                        "); the planner's cheapest candidate.");
    return result;
  }
  result.answer.chosen_index = accepted["route_index"].get<uint32_t>();
  result.answer.reason = accepted["reason"].get<std::string>();
  return result;
}

absl::StatusOr<TaskResult<WriteRouteTextAnswer>> VlmTasks::WriteRouteText(const WriteRouteTextInput& input,
                                                                          const TaskCallOptions& options) const {
  if (input.node_codes.empty()) return absl::InvalidArgumentError("write route text needs the route's node codes");
  json context = {{"instruction", input.instruction},
                  {"floor_plan_count", input.floor_plans_jpeg.size()},
                  {"nodes", absl::StrJoin(input.node_codes, " -> ")},
                  {"doors", absl::StrJoin(input.door_codes, ", ")},
                  {"route_text", input.route_text},
                  {"instruction_set", InstructionsJson(input.instruction_set)}};
  std::set<std::string> nodes(input.node_codes.begin(), input.node_codes.end());
  std::set<std::string> goals = nodes;
  goals.insert(input.door_codes.begin(), input.door_codes.end());
  // Sub-tasks drive the robot to codes the planner resolves to points; an invented code has no point.
  DomainCheck check = [&nodes, &goals](const json& answer) -> std::optional<Rejection> {
    std::vector<std::string> errors;
    for (size_t i = 0; i < answer["subtasks"].size(); ++i) {
      const json& subtask = answer["subtasks"][i];
      std::string goal = subtask["goal_code"].get<std::string>();
      if (goals.count(goal) == 0) errors.push_back(absl::StrCat("subtasks[", i, "].goal_code: '", goal, "' is not on the route"));
      for (const json& code : subtask["node_codes"]) {
        if (nodes.count(code.get<std::string>()) == 0) {
          errors.push_back(absl::StrCat("subtasks[", i, "].node_codes: '", code.get<std::string>(), "' is not a route node"));
        }
      }
    }
    if (errors.empty()) return std::nullopt;
    return Rejection{FallbackCause::kValidationFailed, absl::StrJoin(errors, "; ")};
  };
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts_->Get(kWriteRouteTextTemplate));
  json accepted;
  TaskResult<WriteRouteTextAnswer> result;
  SITENAV_ASSIGN_OR_RETURN(result.call, Run(*client_, *prompts_, kWriteRouteTextTemplate, context, tmpl->output_schema(),
                                            input.floor_plans_jpeg, options, check, &accepted));
  if (result.call.outcome == TaskOutcome::kFallback) return result;
  result.answer.global_description = accepted["global_description"].get<std::string>();
  for (const json& subtask : accepted["subtasks"]) {
    result.answer.subtasks.push_back({subtask["text"].get<std::string>(), subtask["goal_code"].get<std::string>(),
                                      subtask["node_codes"].get<std::vector<std::string>>()});
  }
  return result;
}

absl::StatusOr<TaskResult<TraversabilityAnswer>> VlmTasks::AssessTraversability(
    const AssessTraversabilityInput& input, const TaskCallOptions& options) const {
  if (input.frames_jpeg.empty()) return absl::InvalidArgumentError("assess traversability needs at least one frame");
  if (!(input.confidence_threshold > 0 && input.confidence_threshold <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("confidence_threshold ", input.confidence_threshold, " is not in (0, 1]"));
  }
  const size_t frames = input.frames_jpeg.size();
  json context = {{"frame_count", frames}, {"last_index", frames - 1}, {"threshold", input.confidence_threshold},
                  {"obstacle_box", false}};
  if (input.obstacle_box) {
    const PixelBox& box = *input.obstacle_box;
    context["obstacle_box"] = {{"x_min", box.x_min}, {"y_min", box.y_min}, {"x_max", box.x_max}, {"y_max", box.y_max}};
  }
  // The consensus is over the frames sent: a vote missing or doubled would make it over something else.
  DomainCheck check = [frames](const json& answer) -> std::optional<Rejection> {
    std::vector<int> seen(frames, 0);
    for (const json& vote : answer["frames"]) {
      int64_t index = vote["frame"].get<int64_t>();
      if (index < 0 || static_cast<size_t>(index) >= frames) {
        return Rejection{FallbackCause::kValidationFailed,
                         absl::StrCat("frames: frame ", index, " does not exist (0 to ", frames - 1, ")")};
      }
      ++seen[index];
    }
    for (size_t i = 0; i < frames; ++i) {
      if (seen[i] != 1) {
        return Rejection{FallbackCause::kValidationFailed,
                         absl::StrCat("frames: frame ", i, " judged ", seen[i], " times, expected exactly once")};
      }
    }
    return std::nullopt;
  };
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts_->Get(kAssessTraversabilityTemplate));
  json accepted;
  TaskResult<TraversabilityAnswer> result;
  SITENAV_ASSIGN_OR_RETURN(result.call, Run(*client_, *prompts_, kAssessTraversabilityTemplate, context,
                                            tmpl->output_schema(), input.frames_jpeg, options, check, &accepted));
  if (result.call.outcome == TaskOutcome::kFallback) {
    // Seed 002: when in doubt, fly; a wrong "soft" drives into a wall, a wrong "rigid" only costs energy.
    result.answer.reason = absl::StrCat("no valid VLM answer (", std::string(FallbackCauseName(result.call.fallback)), "): rigid, fly");
    return result;
  }
  for (const json& vote : accepted["frames"]) {
    std::string obstacle = vote["obstacle"].get<std::string>();
    result.answer.votes.push_back(
        {vote["frame"].get<uint32_t>(),
         obstacle == "soft" ? ObstacleClass::kSoft : obstacle == "rigid" ? ObstacleClass::kRigid : ObstacleClass::kUnknown,
         vote["confidence"].get<double>(), vote.value("note", "")});
  }
  std::sort(result.answer.votes.begin(), result.answer.votes.end(),
            [](const TraversabilityVote& a, const TraversabilityVote& b) { return a.frame_index < b.frame_index; });
  ApplyTraversabilityConsensus(input.confidence_threshold, input.min_consensus_frames, &result.answer);
  return result;
}

absl::StatusOr<TaskResult<ScoreRelevanceAnswer>> VlmTasks::ScoreRelevance(const ScoreRelevanceInput& input,
                                                                          const TaskCallOptions& options) const {
  if (input.image_jpeg.empty()) return absl::InvalidArgumentError("score relevance needs an image");
  bool custom = input.statement == RelevanceStatement::kCustom;
  if (custom ? input.custom_prompt.empty() : input.target.empty()) {
    return absl::InvalidArgumentError(custom ? "a custom relevance statement needs custom_prompt"
                                             : "score relevance needs a target");
  }
  json context = {{"target", input.target},
                  {"custom_prompt", input.custom_prompt},
                  {"scene_target", input.statement == RelevanceStatement::kSceneTarget},
                  {"object_target", input.statement == RelevanceStatement::kObjectTarget},
                  {"custom", custom}};
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts_->Get(kScoreRelevanceTemplate));
  json accepted;
  TaskResult<ScoreRelevanceAnswer> result;
  SITENAV_ASSIGN_OR_RETURN(result.call, Run(*client_, *prompts_, kScoreRelevanceTemplate, context, tmpl->output_schema(),
                                            {input.image_jpeg}, options, nullptr, &accepted));
  if (result.call.outcome == TaskOutcome::kFallback) return result;
  result.answer.score = accepted["score"].get<double>();
  result.answer.reason = accepted.value("reason", "");
  return result;
}

absl::StatusOr<TaskResult<DetectTargetAnswer>> VlmTasks::DetectTarget(const DetectTargetInput& input,
                                                                      const TaskCallOptions& options) const {
  if (input.image_jpeg.empty()) return absl::InvalidArgumentError("detect target needs an image");
  if (input.width_px == 0 || input.height_px == 0) {
    return absl::InvalidArgumentError("detect target needs the image's width and height");
  }
  if (input.target.empty()) return absl::InvalidArgumentError("detect target needs a target");
  if (!(input.min_confidence >= 0 && input.min_confidence <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("min_confidence ", input.min_confidence, " is not in [0, 1]"));
  }
  // Boxes travel normalised to 0-1000 (what Qwen-VL and Gemini models emit natively); pixels here.
  json context = {{"target", input.target}, {"width_px", input.width_px}, {"height_px", input.height_px}};
  DomainCheck check = [](const json& answer) -> std::optional<Rejection> {
    const json& detections = answer["detections"];
    for (size_t i = 0; i < detections.size(); ++i) {
      const json& box = detections[i]["box_2d"];
      if (box[0].get<int64_t>() >= box[2].get<int64_t>() || box[1].get<int64_t>() >= box[3].get<int64_t>()) {
        return Rejection{FallbackCause::kValidationFailed,
                         absl::StrCat("detections[", i, "].box_2d: [", box[0].get<int64_t>(), ", ", box[1].get<int64_t>(),
                                      ", ", box[2].get<int64_t>(), ", ", box[3].get<int64_t>(),
                                      "] is not [x_min, y_min, x_max, y_max] with x_min < x_max and y_min < y_max")};
      }
    }
    return std::nullopt;
  };
  SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts_->Get(kDetectTargetTemplate));
  json accepted;
  TaskResult<DetectTargetAnswer> result;
  SITENAV_ASSIGN_OR_RETURN(result.call, Run(*client_, *prompts_, kDetectTargetTemplate, context, tmpl->output_schema(),
                                            {input.image_jpeg}, options, check, &accepted));
  if (result.call.outcome == TaskOutcome::kFallback) return result;
  auto pixels = [](int64_t normalised, uint32_t size) {
    return static_cast<uint32_t>(std::lround(static_cast<double>(normalised) * size / 1000.0));
  };
  for (const json& detection : accepted["detections"]) {
    const double confidence = detection["confidence"].get<double>();
    if (confidence < input.min_confidence) continue;
    const json& box = detection["box_2d"];
    DetectedBox out;
    out.box = PixelBox{pixels(box[0].get<int64_t>(), input.width_px), pixels(box[1].get<int64_t>(), input.height_px),
                       pixels(box[2].get<int64_t>(), input.width_px), pixels(box[3].get<int64_t>(), input.height_px)};
    out.confidence = confidence;
    out.label = detection.value("label", input.target);
    result.answer.detections.push_back(std::move(out));
  }
  std::stable_sort(result.answer.detections.begin(), result.answer.detections.end(),
                   [](const DetectedBox& a, const DetectedBox& b) { return a.confidence > b.confidence; });
  return result;
}

}  // namespace sitenav::vlm
