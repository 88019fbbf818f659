#include "services/vlm_proxy/vlm_service.h"

#include <cmath>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "grpcpp/server_context.h"
#include "opencv2/core.hpp"
#include "services/vlm_proxy/baseline.h"
#include "services/vlm_proxy/openai_client.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/tasks.h"

ABSL_FLAG(std::string, prompt_dir, "", "Folder of the VLM prompt templates; empty = the source tree's");
ABSL_FLAG(std::string, vlm_base_url, "",
          "OpenAI-compatible endpoint, e.g. http://127.0.0.1:8000/v1 (vLLM, Ollama, llama.cpp, DashScope)");
ABSL_FLAG(std::string, vlm_model, "", "Model name sent to the endpoint, e.g. Qwen/Qwen3-VL-8B-Instruct");
ABSL_FLAG(std::string, vlm_api_key_env, "SITENAV_VLM_API_KEY",
          "Environment variable holding the endpoint's API key (never logged); unset variable = no key");
ABSL_FLAG(double, vlm_temperature, 0.7, "Sampling temperature (seed 000: 0.7)");
ABSL_FLAG(int, vlm_max_tokens, 1024, "Completion token limit");

namespace sitenav::vlm {
namespace {

// Models get JPEG: frames in another encoding are re-encoded (one codec path, common/image_proto).
absl::StatusOr<std::string> Jpeg(const v1::Image& image, const std::string& field) {
  if (image.encoding() == v1::IMAGE_ENCODING_JPEG) return image.data();
  SITENAV_ASSIGN_OR_RETURN(cv::Mat mat, ImageToMat(image, field));
  SITENAV_ASSIGN_OR_RETURN(v1::Image jpeg, MatToImage(mat, v1::IMAGE_ENCODING_JPEG, 90));
  return jpeg.data();
}

absl::StatusOr<std::vector<std::string>> Jpegs(const google::protobuf::RepeatedPtrField<v1::Image>& images,
                                               const char* field) {
  std::vector<std::string> out;
  for (int i = 0; i < images.size(); ++i) {
    SITENAV_ASSIGN_OR_RETURN(std::string jpeg, Jpeg(images[i], absl::StrCat(field, "[", i, "]")));
    out.push_back(std::move(jpeg));
  }
  return out;
}

absl::StatusOr<TaskCallOptions> CallOptions(const v1::VlmCallOptions& options, const grpc::ServerContext* context,
                                            const std::string& configured) {
  if (!options.backend().empty() && options.backend() != configured) {
    return absl::InvalidArgumentError(absl::StrCat("options.backend: no backend '", options.backend().substr(0, 40),
                                                   "' (configured: ", configured, ")"));
  }
  TaskCallOptions out;
  if (options.has_temperature()) {
    if (!std::isfinite(options.temperature()) || options.temperature() < 0 || options.temperature() > 2) {
      return absl::InvalidArgumentError(absl::StrCat("options.temperature: ", options.temperature(), " is outside [0, 2]"));
    }
    out.temperature = options.temperature();
  }
  if (options.has_max_tokens()) {
    if (options.max_tokens() == 0 || options.max_tokens() > 32768) {
      return absl::InvalidArgumentError(absl::StrCat("options.max_tokens: ", options.max_tokens(), " is outside [1, 32768]"));
    }
    out.max_tokens = options.max_tokens();
  }
  if (options.has_seed()) out.seed = options.seed();
  // The caller's deadline covers the ask and the repair re-ask.
  const auto deadline = context->deadline();
  if (deadline != std::chrono::system_clock::time_point::max()) out.deadline = absl::FromChrono(deadline);
  return out;
}

v1::FallbackReason Reason(FallbackCause cause) {
  switch (cause) {
    case FallbackCause::kNone: return v1::FALLBACK_REASON_UNSPECIFIED;
    case FallbackCause::kUnavailable: return v1::FALLBACK_REASON_UNAVAILABLE;
    case FallbackCause::kTimeout: return v1::FALLBACK_REASON_TIMEOUT;
    case FallbackCause::kBackendError: return v1::FALLBACK_REASON_BACKEND_ERROR;
    case FallbackCause::kCircuitOpen: return v1::FALLBACK_REASON_CIRCUIT_OPEN;
    case FallbackCause::kOverloaded: return v1::FALLBACK_REASON_OVERLOADED;
    case FallbackCause::kParseError: return v1::FALLBACK_REASON_PARSE_ERROR;
    case FallbackCause::kSchemaInvalid: return v1::FALLBACK_REASON_SCHEMA_INVALID;
    case FallbackCause::kInvalidChoice: return v1::FALLBACK_REASON_INVALID_CHOICE;
    case FallbackCause::kValidationFailed: return v1::FALLBACK_REASON_VALIDATION_FAILED;
  }
  return v1::FALLBACK_REASON_UNSPECIFIED;
}

void CallInfo(const TaskCall& call, v1::VlmTask task, const std::string& model, const v1::VlmCallOptions& options,
              v1::VlmCallInfo* out) {
  out->set_task(task);
  out->set_backend_name("openai");
  out->set_backend_kind(v1::VLM_BACKEND_KIND_OPENAI);
  out->set_model(model);
  out->set_template_id(call.template_id);
  out->set_template_version(call.template_version);
  if (options.include_rendered_prompt()) out->set_rendered_prompt(call.rendered_prompt);
  for (const std::string& sha : call.image_sha256) out->add_image_sha256(sha);
  out->set_start_time_unix_s(absl::ToDoubleSeconds(call.start - absl::UnixEpoch()));
  out->set_latency_s(absl::ToDoubleSeconds(call.latency));
  out->mutable_tokens()->set_prompt_tokens(call.prompt_tokens);
  out->mutable_tokens()->set_completion_tokens(call.completion_tokens);
  out->set_attempts(call.attempts);
  out->set_outcome(call.outcome == TaskOutcome::kOk         ? v1::VLM_OUTCOME_OK
                   : call.outcome == TaskOutcome::kRepaired ? v1::VLM_OUTCOME_REPAIRED
                                                            : v1::VLM_OUTCOME_FALLBACK);
  out->set_fallback_reason(Reason(call.fallback));
  out->set_detail(call.detail);
}

std::vector<SceneInstructionText> Instructions(const google::protobuf::RepeatedPtrField<v1::SceneInstruction>& in) {
  std::vector<SceneInstructionText> out;
  for (const v1::SceneInstruction& i : in) out.push_back({i.key(), i.text()});
  return out;
}

// The call record of a baseline answer: no model, no template, always "ok".
void BaselineCallInfo(v1::VlmTask task, const std::string& detail, v1::VlmCallInfo* out) {
  out->set_task(task);
  out->set_backend_name("baseline");
  out->set_backend_kind(v1::VLM_BACKEND_KIND_BASELINE);
  out->set_start_time_unix_s(absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch()));
  out->set_outcome(v1::VLM_OUTCOME_OK);
  out->set_detail(absl::StrCat("baseline backend (no model): ", detail));
}

// What the baseline reads of the structured context.
absl::StatusOr<BaselineContext> BaselineContextOf(const v1::StructuredContext& context, const v1::SubTask& subtask) {
  BaselineContext out;
  if (context.has_goal_in_body()) {
    const v1::Point3& g = context.goal_in_body();
    if (!std::isfinite(g.x_m()) || !std::isfinite(g.y_m())) {
      return absl::InvalidArgumentError("context.goal_in_body: not finite");
    }
    out.goal_in_body = Eigen::Vector2d(g.x_m(), g.y_m());
  }
  if (subtask.goal_radius_m() > 0) out.goal_radius_m = subtask.goal_radius_m();
  const v1::CameraFrame& frame = context.latest_frame();
  if (frame.has_depth()) {
    SITENAV_ASSIGN_OR_RETURN(cv::Mat metres, DepthToMetres(frame.depth(), "context.latest_frame.depth"));
    if (!(frame.intrinsics().fx_px() > 0)) {
      return absl::InvalidArgumentError("context.latest_frame.intrinsics.fx_px: required with a depth image");
    }
    DepthView view;
    view.width_px = metres.cols;
    view.height_px = metres.rows;
    view.hfov_rad = 2 * std::atan(metres.cols / 2.0 / frame.intrinsics().fx_px());
    view.depth_m.assign(reinterpret_cast<const float*>(metres.data),
                        reinterpret_cast<const float*>(metres.data) + metres.total());
    out.depth = std::move(view);
  }
  return out;
}

}  // namespace

VlmServiceOptions VlmServiceOptions::FromFlags() {
  VlmServiceOptions options;
  options.prompt_dir = absl::GetFlag(FLAGS_prompt_dir).empty() ? DefaultPromptDir()
                                                               : std::filesystem::path(absl::GetFlag(FLAGS_prompt_dir));
  options.base_url = absl::GetFlag(FLAGS_vlm_base_url);
  options.model = absl::GetFlag(FLAGS_vlm_model);
  options.api_key_env = absl::GetFlag(FLAGS_vlm_api_key_env);
  options.temperature = absl::GetFlag(FLAGS_vlm_temperature);
  options.max_tokens = static_cast<uint32_t>(std::max(1, absl::GetFlag(FLAGS_vlm_max_tokens)));
  return options;
}

VlmServiceImpl::VlmServiceImpl(VlmServiceOptions options) : options_(std::move(options)) {}
VlmServiceImpl::~VlmServiceImpl() = default;

absl::Status VlmServiceImpl::Open() {
  SITENAV_ASSIGN_OR_RETURN(PromptLibrary prompts, PromptLibrary::Load(options_.prompt_dir));
  prompts_ = std::make_unique<PromptLibrary>(std::move(prompts));
  if (options_.base_url.empty()) return absl::OkStatus();
  OpenAiClientOptions client;
  client.base_url = options_.base_url;
  client.model = options_.model;
  // An unset variable means no key (local servers); the client reads it, never logs it.
  if (!options_.api_key_env.empty() && std::getenv(options_.api_key_env.c_str()) != nullptr) {
    client.api_key_env = options_.api_key_env;
  }
  client.temperature = options_.temperature;
  client.max_tokens = options_.max_tokens;
  SITENAV_ASSIGN_OR_RETURN(client_, OpenAiClient::Create(client));
  SITENAV_ASSIGN_OR_RETURN(VlmTasks tasks, VlmTasks::Create(client_.get(), prompts_.get()));
  tasks_ = std::make_unique<VlmTasks>(std::move(tasks));
  return absl::OkStatus();
}

grpc::Status VlmServiceImpl::DecideActions(grpc::ServerContext* context, const v1::DecideActionsRequest* request,
                                           v1::DecideActionsResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(TaskCallOptions options, CallOptions(request->options(), context, BackendName()));
    DecideActionsInput input;
    SITENAV_ASSIGN_OR_RETURN(input.frames_jpeg, Jpegs(request->frames(), "frames"));
    input.memory.assign(request->memory().begin(), request->memory().end());
    input.subtask = request->subtask().text();
    input.global_description = request->global_description();
    if (!request->scene_description().empty()) input.scene_description = request->scene_description();
    if (request->has_camera()) {
      input.camera.name = request->camera().name();
      input.camera.height_m = request->camera().mount_position().z_m();
      input.camera.hfov_deg = request->camera().hfov_rad() * 180 / M_PI;
      input.camera.width_px = request->camera().width_px();
      input.camera.height_px = request->camera().height_px();
    }
    if (request->has_action_space()) {
      const v1::ActionSpace& space = request->action_space();
      input.allowed_actions.clear();
      for (int i = 0; i < space.allowed_actions_size(); ++i) {
        const int a = space.allowed_actions(i);
        if (a <= v1::ACTION_UNSPECIFIED || a > v1::ACTION_DESCEND) {
          return absl::InvalidArgumentError(absl::StrCat("action_space.allowed_actions[", i, "]: ", a, " is not an action"));
        }
        input.allowed_actions.push_back(static_cast<NavAction>(a - 1));  // NavAction counts from MOVE_FORWARD
      }
      if (space.forward_step_m() > 0) input.forward_step_m = space.forward_step_m();
      if (space.turn_angle_rad() > 0) input.turn_angle_deg = space.turn_angle_rad() * 180 / M_PI;
    }
    if (request->has_max_actions()) input.max_actions = request->max_actions();
    input.scene_instructions = Instructions(request->scene_instructions());
    if (tasks_ == nullptr) {
      SITENAV_ASSIGN_OR_RETURN(BaselineContext baseline, BaselineContextOf(request->context(), request->subtask()));
      const DecideActionsAnswer answer = BaselineDecideActions(input, baseline);
      for (NavAction a : answer.actions) response->add_actions(static_cast<v1::Action>(static_cast<int>(a) + 1));
      response->set_subtask_done(answer.subtask_done);
      response->set_rationale(answer.rationale);
      BaselineCallInfo(v1::VLM_TASK_DECIDE_ACTIONS, "goal bearing and free depth ahead", response->mutable_call());
      return absl::OkStatus();
    }
    SITENAV_ASSIGN_OR_RETURN(auto result, tasks_->DecideActions(input, options));
    for (NavAction a : result.answer.actions) response->add_actions(static_cast<v1::Action>(static_cast<int>(a) + 1));
    response->set_subtask_done(result.answer.subtask_done);
    response->set_rationale(result.answer.rationale);
    CallInfo(result.call, v1::VLM_TASK_DECIDE_ACTIONS, options_.model, request->options(), response->mutable_call());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status VlmServiceImpl::AssessTraversability(grpc::ServerContext* context,
                                                  const v1::AssessTraversabilityRequest* request,
                                                  v1::AssessTraversabilityResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(TaskCallOptions options, CallOptions(request->options(), context, BackendName()));
    if (tasks_ == nullptr) {
      // Without a model nothing tells a curtain from a wall: the conservative verdict (seed 002: fly).
      v1::TraversabilityAssessment* out = response->mutable_assessment();
      out->set_traversable(false);
      out->set_mode(v1::LOCOMOTION_MODE_AIR);
      out->set_confidence_threshold(request->has_confidence_threshold() ? request->confidence_threshold() : 0.85);
      out->set_reason("baseline: soft and rigid obstacles look alike without a model; rigid, fly");
      BaselineCallInfo(v1::VLM_TASK_ASSESS_TRAVERSABILITY, "conservative verdict", response->mutable_call());
      return absl::OkStatus();
    }
    const VlmTasks* tasks = tasks_.get();
    AssessTraversabilityInput input;
    SITENAV_ASSIGN_OR_RETURN(input.frames_jpeg, Jpegs(request->frames(), "frames"));
    if (request->has_confidence_threshold()) input.confidence_threshold = request->confidence_threshold();
    if (request->has_obstacle_box()) {
      const v1::PixelBox& b = request->obstacle_box();
      input.obstacle_box = PixelBox{b.x_min_px(), b.y_min_px(), b.x_max_px(), b.y_max_px()};
    }
    SITENAV_ASSIGN_OR_RETURN(auto result, tasks->AssessTraversability(input, options));
    v1::TraversabilityAssessment* out = response->mutable_assessment();
    for (const TraversabilityVote& v : result.answer.votes) {
      v1::TraversabilityVote* vote = out->add_votes();
      vote->set_frame_index(v.frame_index);
      vote->set_obstacle_class(v.obstacle == ObstacleClass::kSoft    ? v1::TRAVERSABILITY_CLASS_SOFT
                               : v.obstacle == ObstacleClass::kRigid ? v1::TRAVERSABILITY_CLASS_RIGID
                                                                     : v1::TRAVERSABILITY_CLASS_UNKNOWN);
      vote->set_confidence(v.confidence);
      vote->set_note(v.note);
    }
    // Seed 002: A = 0 (go through on land) when traversable, else A = 1 (fly over).
    out->set_traversable(result.answer.traversable);
    out->set_mode(result.answer.traversable ? v1::LOCOMOTION_MODE_LAND : v1::LOCOMOTION_MODE_AIR);
    out->set_confidence_threshold(input.confidence_threshold);
    out->set_reason(result.answer.reason);
    out->set_is_fallback(result.call.outcome == TaskOutcome::kFallback);
    CallInfo(result.call, v1::VLM_TASK_ASSESS_TRAVERSABILITY, options_.model, request->options(), response->mutable_call());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status VlmServiceImpl::ScoreRelevance(grpc::ServerContext* context, const v1::ScoreRelevanceRequest* request,
                                            v1::ScoreRelevanceResponse* response) {
  auto run = [&]() -> absl::Status {
    if (request->patches_size() > 0) return absl::UnimplementedError("patches: patch scores are not available yet");
    SITENAV_ASSIGN_OR_RETURN(TaskCallOptions options, CallOptions(request->options(), context, BackendName()));
    if (tasks_ == nullptr) {
      response->set_score(0.0);
      BaselineCallInfo(v1::VLM_TASK_SCORE_RELEVANCE, "no image-text model: score 0", response->mutable_call());
      return absl::OkStatus();
    }
    const VlmTasks* tasks = tasks_.get();
    ScoreRelevanceInput input;
    SITENAV_ASSIGN_OR_RETURN(input.image_jpeg, Jpeg(request->image(), "image"));
    input.target = request->target();
    input.statement = request->prompt() == v1::RELEVANCE_PROMPT_OBJECT_TARGET ? RelevanceStatement::kObjectTarget
                      : request->prompt() == v1::RELEVANCE_PROMPT_CUSTOM      ? RelevanceStatement::kCustom
                                                                              : RelevanceStatement::kSceneTarget;
    input.custom_prompt = request->custom_prompt();
    SITENAV_ASSIGN_OR_RETURN(auto result, tasks->ScoreRelevance(input, options));
    response->set_score(result.answer.score);
    CallInfo(result.call, v1::VLM_TASK_SCORE_RELEVANCE, options_.model, request->options(), response->mutable_call());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status VlmServiceImpl::SelectRoute(grpc::ServerContext* context, const v1::SelectRouteRequest* request,
                                         v1::SelectRouteResponse* response) {
  auto run = [&]() -> absl::Status {
    if (request->candidates_size() == 0) return absl::InvalidArgumentError("candidates: at least one is required");
    SITENAV_ASSIGN_OR_RETURN(TaskCallOptions options, CallOptions(request->options(), context, BackendName()));
    if (tasks_ == nullptr) {
      response->set_chosen_index(0);
      response->set_reason("baseline: the planner's first candidate (its cheapest)");
      BaselineCallInfo(v1::VLM_TASK_SELECT_ROUTE, "keeps the planner's choice", response->mutable_call());
      return absl::OkStatus();
    }
    const VlmTasks* tasks = tasks_.get();
    SelectRouteInput input;
    input.instruction = request->instruction();
    SITENAV_ASSIGN_OR_RETURN(input.floor_plans_jpeg, Jpegs(request->floor_plans(), "floor_plans"));
    for (const v1::Route& route : request->candidates()) input.candidates.push_back(route.text());
    SITENAV_ASSIGN_OR_RETURN(auto result, tasks->SelectRoute(input, options));
    response->set_chosen_index(result.answer.chosen_index);
    response->set_reason(result.answer.reason);
    CallInfo(result.call, v1::VLM_TASK_SELECT_ROUTE, options_.model, request->options(), response->mutable_call());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status VlmServiceImpl::WriteRouteText(grpc::ServerContext* context, const v1::WriteRouteTextRequest* request,
                                            v1::WriteRouteTextResponse* response) {
  auto run = [&]() -> absl::Status {
    SITENAV_ASSIGN_OR_RETURN(TaskCallOptions options, CallOptions(request->options(), context, BackendName()));
    if (tasks_ == nullptr) {
      // No sub-tasks: the planner's templates take over, as after a model's fallback.
      response->set_global_description(request->route().text());
      BaselineCallInfo(v1::VLM_TASK_WRITE_ROUTE_TEXT, "the planner's route text, no sub-tasks", response->mutable_call());
      return absl::OkStatus();
    }
    const VlmTasks* tasks = tasks_.get();
    WriteRouteTextInput input;
    input.instruction = request->instruction();
    SITENAV_ASSIGN_OR_RETURN(input.floor_plans_jpeg, Jpegs(request->floor_plans(), "floor_plans"));
    input.node_codes.assign(request->route().node_codes().begin(), request->route().node_codes().end());
    for (const v1::RouteLeg& leg : request->route().legs()) {
      if (!leg.door_code().empty()) input.door_codes.push_back(leg.door_code());
    }
    input.route_text = request->route().text();
    input.instruction_set = Instructions(request->instruction_set());
    SITENAV_ASSIGN_OR_RETURN(auto result, tasks->WriteRouteText(input, options));
    response->set_global_description(result.answer.global_description);
    for (size_t i = 0; i < result.answer.subtasks.size(); ++i) {
      const RouteSubTask& s = result.answer.subtasks[i];
      v1::SubTask* out = response->add_subtasks();
      out->set_index(static_cast<uint32_t>(i));
      out->set_text(s.text);
      out->set_goal_code(s.goal_code);
      for (const std::string& code : s.node_codes) out->add_node_codes(code);
    }
    CallInfo(result.call, v1::VLM_TASK_WRITE_ROUTE_TEXT, options_.model, request->options(), response->mutable_call());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status VlmServiceImpl::ListPromptTemplates(grpc::ServerContext*, const v1::ListPromptTemplatesRequest* request,
                                                 v1::ListPromptTemplatesResponse* response) {
  if (prompts_ == nullptr) return ToGrpcStatus(absl::UnavailableError("the prompt templates are not loaded yet"));
  static const std::map<std::string, v1::VlmTask, std::less<>> kTasks = {
      {std::string(kSelectRouteTemplate), v1::VLM_TASK_SELECT_ROUTE},
      {std::string(kWriteRouteTextTemplate), v1::VLM_TASK_WRITE_ROUTE_TEXT},
      {std::string(kDecideActionsTemplate), v1::VLM_TASK_DECIDE_ACTIONS},
      {std::string(kAssessTraversabilityTemplate), v1::VLM_TASK_ASSESS_TRAVERSABILITY},
      {std::string(kScoreRelevanceTemplate), v1::VLM_TASK_SCORE_RELEVANCE}};
  for (const auto& [id, t] : prompts_->templates()) {
    v1::PromptTemplate* out = response->add_templates();
    out->set_template_id(id);
    auto task = kTasks.find(id);
    out->set_task(task != kTasks.end() ? task->second : v1::VLM_TASK_UNSPECIFIED);
    out->set_version(t.version());
    out->set_sha256_hex(t.sha256_hex());
    for (const std::string& c : t.components()) out->add_components(c);
    if (!t.output_schema().is_null()) out->set_output_schema_json(t.output_schema().dump());
    if (request->include_text()) (*response->mutable_texts())[id] = t.text();
  }
  return grpc::Status::OK;
}

}  // namespace sitenav::vlm
