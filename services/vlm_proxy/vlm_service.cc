#include "services/vlm_proxy/vlm_service.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "common/config.h"
#include "common/image_proto.h"
#include "common/log.h"
#include "common/status.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/server_context.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/vlm_proxy/baseline.h"
#include "services/vlm_proxy/prompts.h"

ABSL_FLAG(std::string, prompt_dir, "", "Folder of the VLM prompt templates; empty = the source tree's");
ABSL_FLAG(std::string, vlm_base_url, "",
          "OpenAI-compatible endpoint, e.g. http://127.0.0.1:8000/v1 (vLLM, Ollama, llama.cpp, DashScope); "
          "configures the 'openai' backend");
ABSL_FLAG(std::string, vlm_model, "", "Model name sent to the endpoint, e.g. Qwen/Qwen3-VL-8B-Instruct");
ABSL_FLAG(std::string, vlm_api_key_env, "SITENAV_VLM_API_KEY",
          "Environment variable holding the endpoint's API key (never logged); unset variable = no key");
ABSL_FLAG(double, vlm_temperature, 0.7, "Sampling temperature (seed 000: 0.7)");
ABSL_FLAG(int, vlm_max_tokens, 1024, "Completion token limit");
ABSL_FLAG(std::string, vlm_replay_trace, "",
          "Call trace (JSONL, as --vlm_trace_path writes it) the 'replay' backend answers from; when set, replay "
          "is the default backend");
ABSL_FLAG(std::string, vlm_trace_path, "", "JSONL file every VLM call is appended to; empty = no trace file");
ABSL_FLAG(int, vlm_recent_calls, 500, "Calls kept in memory for ListVlmCalls and GetVlmCall");
ABSL_FLAG(int, vlm_cache_max_entries, 1024, "Response cache size in answers; 0 disables the cache");
ABSL_FLAG(int, vlm_cache_max_mb, 64, "Response cache size in MiB; 0 disables the cache");

namespace sitenav::vlm {
namespace {

// What a model gets of an image: JPEG with no side longer than the backend's limit.
struct ModelImage {
  std::string jpeg;
  // SHA-256 (hex) of `jpeg` when already known (an image passed on unchanged); else empty.
  std::string sha256;
  // Size of the image as received; 0 when it was a JPEG passed through without decoding.
  uint32_t width_px = 0;
  uint32_t height_px = 0;
};

// JPEG frames within the size limit pass through untouched (the common case, and the fast one); other
// encodings and larger frames are decoded, scaled down and re-encoded (one codec path, common/image_proto).
// `need_size` decodes a JPEG of unknown size to learn it.
absl::StatusOr<ModelImage> ToModelImage(const v1::Image& image, const std::string& field,
                                        const v1::VlmBackendConfig& config, const RequestDigest& digest,
                                        bool need_size = false) {
  if (image.data().empty()) return absl::InvalidArgumentError(absl::StrCat(field, ".data: no image data"));
  const uint32_t max_side = config.max_image_side_px();
  const bool size_known = image.width_px() > 0 && image.height_px() > 0;
  if (image.encoding() == v1::IMAGE_ENCODING_JPEG && (size_known || !need_size) &&
      std::max(image.width_px(), image.height_px()) <= max_side) {
    auto known = digest.bytes_sha256.find(&image.data());
    return ModelImage{image.data(), known != digest.bytes_sha256.end() ? known->second : "", image.width_px(),
                      image.height_px()};
  }
  SITENAV_ASSIGN_OR_RETURN(cv::Mat mat, ImageToMat(image, field));
  if (mat.depth() != CV_8U) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": a colour or grey image is needed, not depth or labels"));
  }
  ModelImage out{"", "", static_cast<uint32_t>(mat.cols), static_cast<uint32_t>(mat.rows)};
  const int longest = std::max(mat.cols, mat.rows);
  if (longest > static_cast<int>(max_side)) {
    const double scale = static_cast<double>(max_side) / longest;
    cv::Mat scaled;
    cv::resize(mat, scaled, cv::Size(std::max(1, static_cast<int>(std::lround(mat.cols * scale))),
                                     std::max(1, static_cast<int>(std::lround(mat.rows * scale)))),
               0, 0, cv::INTER_AREA);
    mat = scaled;
  }
  SITENAV_ASSIGN_OR_RETURN(v1::Image jpeg, MatToImage(mat, v1::IMAGE_ENCODING_JPEG, static_cast<int>(config.jpeg_quality())));
  out.jpeg = std::move(*jpeg.mutable_data());
  return out;
}

// The JPEGs of `images`; `sha256` receives their hashes when all are known, else stays empty.
absl::StatusOr<std::vector<std::string>> ModelJpegs(const google::protobuf::RepeatedPtrField<v1::Image>& images,
                                                    const char* field, const v1::VlmBackendConfig& config,
                                                    const RequestDigest& digest, std::vector<std::string>* sha256) {
  std::vector<std::string> out;
  out.reserve(images.size());
  sha256->clear();
  bool all_known = true;
  for (int i = 0; i < images.size(); ++i) {
    SITENAV_ASSIGN_OR_RETURN(ModelImage image,
                             ToModelImage(images[i], absl::StrCat(field, "[", i, "]"), config, digest));
    all_known = all_known && !image.sha256.empty();
    sha256->push_back(std::move(image.sha256));
    out.push_back(std::move(image.jpeg));
  }
  if (!all_known) sha256->clear();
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

// The full call record (rendered prompt included) of a task call on `backend`.
v1::VlmCallInfo InfoOf(const TaskCall& call, v1::VlmTask task, const Backend& backend) {
  v1::VlmCallInfo out;
  out.set_task(task);
  out.set_backend_name(backend.name());
  out.set_backend_kind(backend.kind());
  out.set_model(backend.kind() == v1::VLM_BACKEND_KIND_OPENAI ? backend.config().model() : "baseline");
  out.set_template_id(call.template_id);
  out.set_template_version(call.template_version);
  out.set_rendered_prompt(call.rendered_prompt);
  for (const std::string& sha : call.image_sha256) out.add_image_sha256(sha);
  out.mutable_tokens()->set_prompt_tokens(call.prompt_tokens);
  out.mutable_tokens()->set_completion_tokens(call.completion_tokens);
  out.set_attempts(call.attempts);
  out.set_cache_hit(call.cache == CacheUse::kHit);
  out.set_outcome(call.outcome == TaskOutcome::kOk         ? v1::VLM_OUTCOME_OK
                  : call.outcome == TaskOutcome::kRepaired ? v1::VLM_OUTCOME_REPAIRED
                                                           : v1::VLM_OUTCOME_FALLBACK);
  out.set_fallback_reason(Reason(call.fallback));
  out.set_detail(call.detail);
  return out;
}

// The record of a baseline answer: no model, no template, always "ok", and it says so.
TaskCall BaselineCall(const std::string& detail) {
  TaskCall call;
  call.outcome = TaskOutcome::kOk;
  call.detail = absl::StrCat("baseline backend (no model): ", detail);
  return call;
}

std::vector<SceneInstructionText> Instructions(const google::protobuf::RepeatedPtrField<v1::SceneInstruction>& in) {
  std::vector<SceneInstructionText> out;
  for (const v1::SceneInstruction& i : in) out.push_back({i.key(), i.text()});
  return out;
}

// What the baseline reads of the structured context for decide actions.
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

// A semantic or instance image as labels.
absl::StatusOr<LabelView> LabelsOf(const v1::Image& image, const std::string& field) {
  SITENAV_ASSIGN_OR_RETURN(cv::Mat mat, ImageToMat(image, field));
  if (mat.channels() != 1 || (mat.depth() != CV_16U && mat.depth() != CV_32S && mat.depth() != CV_8U)) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": not a label image (one channel of class or instance ids)"));
  }
  cv::Mat ids;
  mat.convertTo(ids, CV_32S);
  LabelView out;
  out.width_px = ids.cols;
  out.height_px = ids.rows;
  out.labels.assign(reinterpret_cast<const uint32_t*>(ids.data), reinterpret_cast<const uint32_t*>(ids.data) + ids.total());
  return out;
}

// The task response as the trace keeps it: proto JSON without the call record.
template <typename Response>
std::string ResponseJson(const Response& response) {
  Response copy = response;
  copy.clear_call();
  return ProtoJson(copy);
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
  options.replay_trace = absl::GetFlag(FLAGS_vlm_replay_trace);
  options.trace_path = absl::GetFlag(FLAGS_vlm_trace_path);
  options.recent_calls = static_cast<size_t>(std::max(1, absl::GetFlag(FLAGS_vlm_recent_calls)));
  options.cache_max_entries = static_cast<size_t>(std::max(0, absl::GetFlag(FLAGS_vlm_cache_max_entries)));
  options.cache_max_bytes = static_cast<size_t>(std::max(0, absl::GetFlag(FLAGS_vlm_cache_max_mb))) << 20;
  options.data_dir = DataDir("vlm");
  return options;
}

VlmServiceImpl::VlmServiceImpl(VlmServiceOptions options, prometheus::Registry* metrics)
    : options_(std::move(options)),
      cache_(ResponseCacheOptions{options_.cache_max_entries, options_.cache_max_bytes}),
      call_id_prefix_(static_cast<uint32_t>(std::random_device{}())) {
  if (metrics != nullptr) metrics_ = std::make_unique<VlmMetrics>(*metrics);
}

VlmServiceImpl::~VlmServiceImpl() = default;

absl::Status VlmServiceImpl::Open() {
  SITENAV_ASSIGN_OR_RETURN(PromptLibrary prompts, PromptLibrary::Load(options_.prompt_dir));
  prompts_ = std::make_unique<PromptLibrary>(std::move(prompts));
  SITENAV_ASSIGN_OR_RETURN(call_log_, CallLog::Open({options_.recent_calls, options_.trace_path}));
  const BackendBuildContext build{prompts_.get(), options_.data_dir, BackendSource::kFlags};

  v1::VlmBackendConfig baseline;
  baseline.set_name("baseline");
  baseline.set_kind(v1::VLM_BACKEND_KIND_BASELINE);
  SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<Backend> built, BuildBackendFromConfig(baseline, build));
  SITENAV_RETURN_IF_ERROR(AddBackend(std::move(built), true));
  if (!options_.base_url.empty()) {
    v1::VlmBackendConfig openai;
    openai.set_name("openai");
    openai.set_kind(v1::VLM_BACKEND_KIND_OPENAI);
    openai.set_base_url(options_.base_url);
    openai.set_model(options_.model);
    openai.set_api_key_env(options_.api_key_env);
    openai.set_temperature(options_.temperature);
    openai.set_max_tokens(options_.max_tokens);
    absl::StatusOr<std::shared_ptr<Backend>> backend = BuildBackendFromConfig(openai, build);
    if (!backend.ok()) return Annotate(backend.status(), "--vlm_base_url / --vlm_model / --vlm_api_key_env");
    SITENAV_RETURN_IF_ERROR(AddBackend(*std::move(backend), true));
  }
  if (!options_.replay_trace.empty()) {
    v1::VlmBackendConfig replay;
    replay.set_name("replay");
    replay.set_kind(v1::VLM_BACKEND_KIND_REPLAY);
    replay.set_replay_trace_file(options_.replay_trace.string());
    absl::StatusOr<std::shared_ptr<Backend>> backend = BuildBackendFromConfig(replay, build);
    if (!backend.ok()) return Annotate(backend.status(), "--vlm_replay_trace");
    SITENAV_RETURN_IF_ERROR(AddBackend(*std::move(backend), true));
  }
  log::Info("vlm backends ready", {{"default", backends_.default_name()},
                                   {"trace_path", options_.trace_path.string()},
                                   {"cache_max_entries", options_.cache_max_entries}});
  ready_ = true;
  return absl::OkStatus();
}

absl::Status VlmServiceImpl::AddBackend(std::shared_ptr<Backend> backend, bool make_default) {
  const v1::VlmBackendConfig& config = backend->config();
  // Never the key: only where it comes from and whether it was found.
  log::Info("vlm backend stored",
            {{"name", config.name()},
             {"kind", v1::VlmBackendKind_Name(config.kind())},
             {"base_url", config.base_url()},
             {"model", config.model()},
             {"api_key_present", backend->Status(false).api_key_present()},
             {"replay_calls", backend->replay() != nullptr ? backend->replay()->size() : size_t{0}}});
  const std::string name = config.name();
  SITENAV_RETURN_IF_ERROR(backends_.Put(std::move(backend), make_default));
  if (metrics_) metrics_->AddBackend(name);
  return absl::OkStatus();
}

std::string VlmServiceImpl::NewCallId() {
  return absl::StrFormat("%08x%012x", call_id_prefix_, ++call_counter_);
}

absl::StatusOr<TaskCallOptions> VlmServiceImpl::CallOptions(const v1::VlmCallOptions& options,
                                                            const grpc::ServerContext* context, const Backend& backend) {
  TaskCallOptions out;
  if (options.has_temperature()) {
    if (!std::isfinite(options.temperature()) || options.temperature() < 0 || options.temperature() > 2) {
      return absl::InvalidArgumentError(absl::StrCat("options.temperature: ", options.temperature(), " is outside [0, 2]"));
    }
  }
  out.temperature = options.has_temperature() ? options.temperature() : backend.config().temperature();
  if (options.has_max_tokens()) {
    if (options.max_tokens() == 0 || options.max_tokens() > 32768) {
      return absl::InvalidArgumentError(absl::StrCat("options.max_tokens: ", options.max_tokens(), " is outside [1, 32768]"));
    }
  }
  out.max_tokens = options.has_max_tokens() ? options.max_tokens() : backend.config().max_tokens();
  if (options.has_seed()) out.seed = options.seed();
  if (!v1::CachePolicy_IsValid(options.cache())) {
    return absl::InvalidArgumentError(absl::StrCat("options.cache: ", static_cast<int>(options.cache()), " is not a CachePolicy"));
  }
  if (options.episode_id().size() > 256) return absl::InvalidArgumentError("options.episode_id: longer than 256 characters");
  // The caller's deadline covers the ask and the repair re-ask.
  const auto deadline = context->deadline();
  if (deadline != std::chrono::system_clock::time_point::max()) out.deadline = absl::FromChrono(deadline);
  // Sampled answers differ call to call: cached only when the caller asks for it.
  const bool cacheable = options.cache() == v1::CACHE_POLICY_USE ||
                         (options.cache() == v1::CACHE_POLICY_UNSPECIFIED && *out.temperature == 0);
  if (cacheable && backend.kind() == v1::VLM_BACKEND_KIND_OPENAI && cache_.enabled()) {
    out.cache = &cache_;
    out.cache_scope = absl::StrCat(backend.config().base_url(), "\n", backend.config().model());
  }
  return out;
}

template <typename Request, typename Response>
grpc::Status VlmServiceImpl::Serve(v1::VlmTask task, const grpc::ServerContext* context, const Request& request,
                                   Response* response, const Answer& answer) {
  auto run = [&]() -> absl::Status {
    if (!ready_.load()) return absl::UnavailableError("the VLM proxy is starting: its backends are not ready yet");
    const absl::Time start = absl::Now();
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<Backend> backend, backends_.Resolve(request.options().backend()));
    SITENAV_ASSIGN_OR_RETURN(TaskCallOptions options, CallOptions(request.options(), context, *backend));
    RequestDigest digest = DigestRequest(request);

    TraceEntry entry;
    TaskCall call;
    v1::VlmCallInfo& info = *entry.trace.mutable_info();
    backend->CallStarted();
    if (metrics_) metrics_->SetInFlight(backend->name(), backend->in_flight());
    absl::Status answered = absl::OkStatus();
    if (backend->kind() == v1::VLM_BACKEND_KIND_REPLAY) {
      // The recorded answer, as it was; only the record of this call is new.
      std::shared_ptr<const TraceEntry> recorded = backend->replay()->Next(task, digest.sha256);
      if (recorded == nullptr) {
        if (metrics_) metrics_->RecordReplayMiss(backend->name());
        answered = absl::NotFoundError(absl::StrCat(
            "replay backend '", backend->name(), "': ", backend->replay()->path().string(), " holds no ",
            v1::VlmTask_Name(task), " call with request sha256 ", digest.sha256, " (", backend->replay()->size(),
            " calls recorded); the run has left its recording"));
      } else {
        google::protobuf::util::JsonParseOptions lenient;
        lenient.ignore_unknown_fields = true;
        if (!google::protobuf::util::JsonStringToMessage(recorded->response_json, response, lenient).ok()) {
          answered = absl::DataLossError(absl::StrCat("replay backend '", backend->name(), "': the response of call ",
                                                      recorded->trace.info().call_id(), " does not parse"));
        }
        info = recorded->trace.info();
        info.set_backend_name(backend->name());
        info.set_backend_kind(v1::VLM_BACKEND_KIND_REPLAY);
        info.clear_tokens();
        info.set_attempts(0);
        info.set_cache_hit(false);
        info.set_detail(absl::StrCat("replay of call ", recorded->trace.info().call_id(), " (backend ",
                                     recorded->trace.info().backend_name(), ")",
                                     recorded->trace.info().detail().empty() ? "" : ": ",
                                     recorded->trace.info().detail()));
        entry.trace.set_raw_response(recorded->trace.raw_response());
        entry.trace.set_parsed_json(recorded->trace.parsed_json());
        entry.extraction_fixes = recorded->extraction_fixes;
      }
    } else {
      absl::StatusOr<TaskCall> made = answer(*backend, options, digest);
      if (made.ok()) {
        call = *std::move(made);
        info = InfoOf(call, task, *backend);
        if (!call.raw_replies.empty()) entry.trace.set_raw_response(call.raw_replies.back());
        entry.trace.set_parsed_json(call.parsed_json);
        entry.extraction_fixes = call.extraction_fixes;
      } else {
        answered = made.status();
      }
    }
    backend->CallFinished();
    if (metrics_) {
      metrics_->SetInFlight(backend->name(), backend->in_flight());
      metrics_->SetBreaker(backend->name(), backend->breaker());
    }
    SITENAV_RETURN_IF_ERROR(answered);

    info.set_call_id(NewCallId());
    info.set_start_time_unix_s(absl::ToDoubleSeconds(start - absl::UnixEpoch()));
    info.set_latency_s(absl::ToDoubleSeconds(absl::Now() - start));
    *response->mutable_call() = info;
    if (!request.options().include_rendered_prompt()) response->mutable_call()->clear_rendered_prompt();
    backend->CountCall(info);
    if (metrics_) {
      metrics_->RecordCall(task, backend->name(), info, call);
      metrics_->SetCache(cache_.stats());
    }

    entry.trace.set_episode_id(request.options().episode_id());
    entry.trace.set_step_index(request.options().step_index());
    entry.request_sha256 = std::move(digest.sha256);
    entry.request = std::move(digest.json);
    entry.response_json = ResponseJson(*response);
    call_log_->Record(std::move(entry));
    if (metrics_) metrics_->RecordTraceWriteErrors(call_log_->write_errors());
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

grpc::Status VlmServiceImpl::DecideActions(grpc::ServerContext* context, const v1::DecideActionsRequest* request,
                                           v1::DecideActionsResponse* response) {
  return Serve(v1::VLM_TASK_DECIDE_ACTIONS, context, *request, response,
               [&](const Backend& backend, TaskCallOptions& options,
                   const RequestDigest& digest) -> absl::StatusOr<TaskCall> {
    DecideActionsInput input;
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
    auto fill = [&](const DecideActionsAnswer& answer) {
      for (NavAction a : answer.actions) response->add_actions(static_cast<v1::Action>(static_cast<int>(a) + 1));
      response->set_subtask_done(answer.subtask_done);
      response->set_rationale(answer.rationale);
    };
    if (backend.tasks() == nullptr) {
      // The baseline reads the structured context, not the frames: they are not decoded.
      SITENAV_ASSIGN_OR_RETURN(BaselineContext baseline, BaselineContextOf(request->context(), request->subtask()));
      fill(BaselineDecideActions(input, baseline));
      return BaselineCall("goal bearing and free depth ahead");
    }
    if (request->frames_size() == 0) return absl::InvalidArgumentError("frames: at least one frame is required");
    if (input.subtask.empty()) return absl::InvalidArgumentError("subtask.text: required");
    SITENAV_ASSIGN_OR_RETURN(input.frames_jpeg,
                             ModelJpegs(request->frames(), "frames", backend.config(), digest, &options.image_sha256));
    SITENAV_ASSIGN_OR_RETURN(auto result, backend.tasks()->DecideActions(input, options));
    fill(result.answer);
    return std::move(result.call);
  });
}

grpc::Status VlmServiceImpl::AssessTraversability(grpc::ServerContext* context,
                                                  const v1::AssessTraversabilityRequest* request,
                                                  v1::AssessTraversabilityResponse* response) {
  return Serve(v1::VLM_TASK_ASSESS_TRAVERSABILITY, context, *request, response,
               [&](const Backend& backend, TaskCallOptions& options,
                   const RequestDigest& digest) -> absl::StatusOr<TaskCall> {
    const double threshold = request->has_confidence_threshold() ? request->confidence_threshold() : 0.85;
    if (!(threshold > 0 && threshold <= 1)) {
      return absl::InvalidArgumentError(absl::StrCat("confidence_threshold: ", threshold, " is not in (0, 1]"));
    }
    v1::TraversabilityAssessment* out = response->mutable_assessment();
    out->set_confidence_threshold(threshold);
    if (backend.tasks() == nullptr) {
      // Without a model nothing tells a curtain from a wall: the conservative verdict (seed 002: fly).
      out->set_traversable(false);
      out->set_mode(v1::LOCOMOTION_MODE_AIR);
      out->set_reason("baseline: soft and rigid obstacles look alike without a model; rigid, fly");
      return BaselineCall("conservative verdict");
    }
    if (request->frames_size() == 0) return absl::InvalidArgumentError("frames: at least one frame is required");
    AssessTraversabilityInput input;
    SITENAV_ASSIGN_OR_RETURN(input.frames_jpeg,
                             ModelJpegs(request->frames(), "frames", backend.config(), digest, &options.image_sha256));
    input.confidence_threshold = threshold;
    if (request->has_obstacle_box()) {
      const v1::PixelBox& b = request->obstacle_box();
      input.obstacle_box = PixelBox{b.x_min_px(), b.y_min_px(), b.x_max_px(), b.y_max_px()};
    }
    SITENAV_ASSIGN_OR_RETURN(auto result, backend.tasks()->AssessTraversability(input, options));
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
    out->set_reason(result.answer.reason);
    out->set_is_fallback(result.call.outcome == TaskOutcome::kFallback);
    return std::move(result.call);
  });
}

grpc::Status VlmServiceImpl::ScoreRelevance(grpc::ServerContext* context, const v1::ScoreRelevanceRequest* request,
                                            v1::ScoreRelevanceResponse* response) {
  if (request->patches_size() > 0) {
    return ToGrpcStatus(absl::UnimplementedError("patches: patch scores are not available yet"));
  }
  return Serve(v1::VLM_TASK_SCORE_RELEVANCE, context, *request, response,
               [&](const Backend& backend, TaskCallOptions& options,
                   const RequestDigest& digest) -> absl::StatusOr<TaskCall> {
    if (backend.tasks() == nullptr) {
      response->set_score(0.0);
      return BaselineCall("no image-text model: score 0");
    }
    ScoreRelevanceInput input;
    SITENAV_ASSIGN_OR_RETURN(ModelImage image, ToModelImage(request->image(), "image", backend.config(), digest));
    if (!image.sha256.empty()) options.image_sha256 = {image.sha256};
    input.image_jpeg = std::move(image.jpeg);
    input.target = request->target();
    input.statement = request->prompt() == v1::RELEVANCE_PROMPT_OBJECT_TARGET ? RelevanceStatement::kObjectTarget
                      : request->prompt() == v1::RELEVANCE_PROMPT_CUSTOM      ? RelevanceStatement::kCustom
                                                                              : RelevanceStatement::kSceneTarget;
    input.custom_prompt = request->custom_prompt();
    if (input.statement == RelevanceStatement::kCustom ? input.custom_prompt.empty() : input.target.empty()) {
      return absl::InvalidArgumentError(input.statement == RelevanceStatement::kCustom
                                            ? "custom_prompt: required with RELEVANCE_PROMPT_CUSTOM"
                                            : "target: required");
    }
    SITENAV_ASSIGN_OR_RETURN(auto result, backend.tasks()->ScoreRelevance(input, options));
    response->set_score(result.answer.score);
    return std::move(result.call);
  });
}

grpc::Status VlmServiceImpl::DetectTarget(grpc::ServerContext* context, const v1::DetectTargetRequest* request,
                                          v1::DetectTargetResponse* response) {
  return Serve(v1::VLM_TASK_DETECT_TARGET, context, *request, response,
               [&](const Backend& backend, TaskCallOptions& options,
                   const RequestDigest& digest) -> absl::StatusOr<TaskCall> {
    if (request->target().empty()) return absl::InvalidArgumentError("target: required");
    if (request->target().size() > 200) return absl::InvalidArgumentError("target: longer than 200 characters");
    const double min_confidence = request->has_min_confidence() ? request->min_confidence() : 0.4;  // seed 001
    if (!(min_confidence >= 0 && min_confidence <= 1)) {
      return absl::InvalidArgumentError(absl::StrCat("min_confidence: ", min_confidence, " is not in [0, 1]"));
    }
    auto fill = [&](const DetectTargetAnswer& answer) {
      for (const DetectedBox& d : answer.detections) {
        if (d.confidence < min_confidence) continue;
        v1::Detection* out = response->add_detections();
        out->mutable_box()->set_x_min_px(d.box.x_min);
        out->mutable_box()->set_y_min_px(d.box.y_min);
        out->mutable_box()->set_x_max_px(d.box.x_max);
        out->mutable_box()->set_y_max_px(d.box.y_max);
        out->set_confidence(d.confidence);
        out->set_label(d.label);
      }
    };
    if (backend.tasks() == nullptr) {
      // Ground truth: the target's pixels in the frame's semantic image, through the world's class names.
      const v1::StructuredContext& structured = request->context();
      if (!structured.latest_frame().has_semantic() || structured.semantic_classes_size() == 0) {
        return BaselineCall("no semantic frame and classes in the context: target not found");
      }
      std::vector<std::pair<uint32_t, std::string>> classes;
      for (const v1::SemanticClass& c : structured.semantic_classes()) classes.emplace_back(c.class_id(), c.name());
      BaselineDetectInput input;
      input.target_class_ids = MatchingClassIds(classes, request->target());
      if (input.target_class_ids.empty()) {
        return BaselineCall(absl::StrCat("no semantic class is called '", request->target(), "': target not found"));
      }
      SITENAV_ASSIGN_OR_RETURN(input.semantic, LabelsOf(structured.latest_frame().semantic(), "context.latest_frame.semantic"));
      if (structured.latest_frame().has_instance()) {
        SITENAV_ASSIGN_OR_RETURN(input.instance,
                                 LabelsOf(structured.latest_frame().instance(), "context.latest_frame.instance"));
      }
      input.label = request->target();
      input.image_width_px = request->image().width_px();
      input.image_height_px = request->image().height_px();
      const DetectTargetAnswer answer = BaselineDetectTarget(input);
      fill(answer);
      return BaselineCall(absl::StrCat("ground-truth semantics: ", answer.detections.size(), " region(s) of '",
                                       request->target(), "'"));
    }
    SITENAV_ASSIGN_OR_RETURN(ModelImage image,
                             ToModelImage(request->image(), "image", backend.config(), digest, /*need_size=*/true));
    if (!image.sha256.empty()) options.image_sha256 = {image.sha256};
    DetectTargetInput input;
    input.image_jpeg = std::move(image.jpeg);
    input.width_px = image.width_px;
    input.height_px = image.height_px;
    input.target = request->target();
    input.min_confidence = min_confidence;
    SITENAV_ASSIGN_OR_RETURN(auto result, backend.tasks()->DetectTarget(input, options));
    fill(result.answer);
    return std::move(result.call);
  });
}

grpc::Status VlmServiceImpl::SelectRoute(grpc::ServerContext* context, const v1::SelectRouteRequest* request,
                                         v1::SelectRouteResponse* response) {
  if (request->candidates_size() == 0) {
    return ToGrpcStatus(absl::InvalidArgumentError("candidates: at least one is required"));
  }
  return Serve(v1::VLM_TASK_SELECT_ROUTE, context, *request, response,
               [&](const Backend& backend, TaskCallOptions& options,
                   const RequestDigest& digest) -> absl::StatusOr<TaskCall> {
    if (backend.tasks() == nullptr) {
      response->set_chosen_index(0);
      response->set_reason("baseline: the planner's first candidate (its cheapest)");
      return BaselineCall("keeps the planner's choice");
    }
    SelectRouteInput input;
    input.instruction = request->instruction();
    SITENAV_ASSIGN_OR_RETURN(input.floor_plans_jpeg, ModelJpegs(request->floor_plans(), "floor_plans", backend.config(),
                                                                digest, &options.image_sha256));
    for (const v1::Route& route : request->candidates()) input.candidates.push_back(route.text());
    SITENAV_ASSIGN_OR_RETURN(auto result, backend.tasks()->SelectRoute(input, options));
    response->set_chosen_index(result.answer.chosen_index);
    response->set_reason(result.answer.reason);
    return std::move(result.call);
  });
}

grpc::Status VlmServiceImpl::WriteRouteText(grpc::ServerContext* context, const v1::WriteRouteTextRequest* request,
                                            v1::WriteRouteTextResponse* response) {
  return Serve(v1::VLM_TASK_WRITE_ROUTE_TEXT, context, *request, response,
               [&](const Backend& backend, TaskCallOptions& options,
                   const RequestDigest& digest) -> absl::StatusOr<TaskCall> {
    if (backend.tasks() == nullptr) {
      // No sub-tasks: the planner's templates take over, as after a model's fallback.
      response->set_global_description(request->route().text());
      return BaselineCall("the planner's route text, no sub-tasks");
    }
    if (request->route().node_codes_size() == 0) return absl::InvalidArgumentError("route.node_codes: required");
    WriteRouteTextInput input;
    input.instruction = request->instruction();
    SITENAV_ASSIGN_OR_RETURN(input.floor_plans_jpeg, ModelJpegs(request->floor_plans(), "floor_plans", backend.config(),
                                                                digest, &options.image_sha256));
    input.node_codes.assign(request->route().node_codes().begin(), request->route().node_codes().end());
    for (const v1::RouteLeg& leg : request->route().legs()) {
      if (!leg.door_code().empty()) input.door_codes.push_back(leg.door_code());
    }
    input.route_text = request->route().text();
    input.instruction_set = Instructions(request->instruction_set());
    SITENAV_ASSIGN_OR_RETURN(auto result, backend.tasks()->WriteRouteText(input, options));
    response->set_global_description(result.answer.global_description);
    for (size_t i = 0; i < result.answer.subtasks.size(); ++i) {
      const RouteSubTask& s = result.answer.subtasks[i];
      v1::SubTask* out = response->add_subtasks();
      out->set_index(static_cast<uint32_t>(i));
      out->set_text(s.text);
      out->set_goal_code(s.goal_code);
      for (const std::string& code : s.node_codes) out->add_node_codes(code);
    }
    return std::move(result.call);
  });
}

grpc::Status VlmServiceImpl::ListVlmCalls(grpc::ServerContext*, const v1::ListVlmCallsRequest* request,
                                          v1::ListVlmCallsResponse* response) {
  if (!ready_.load()) return ToGrpcStatus(absl::UnavailableError("the VLM proxy is starting"));
  return ToGrpcStatus(call_log_->List(*request, response));
}

grpc::Status VlmServiceImpl::GetVlmCall(grpc::ServerContext*, const v1::GetVlmCallRequest* request,
                                        v1::GetVlmCallResponse* response) {
  if (!ready_.load()) return ToGrpcStatus(absl::UnavailableError("the VLM proxy is starting"));
  absl::StatusOr<v1::VlmCallTrace> call = call_log_->Get(request->call_id());
  if (!call.ok()) return ToGrpcStatus(call.status());
  *response->mutable_call() = *std::move(call);
  return grpc::Status::OK;
}

grpc::Status VlmServiceImpl::ListPromptTemplates(grpc::ServerContext*, const v1::ListPromptTemplatesRequest* request,
                                                 v1::ListPromptTemplatesResponse* response) {
  if (!ready_.load()) return ToGrpcStatus(absl::UnavailableError("the prompt templates are not loaded yet"));
  static const v1::VlmTask kTasks[] = {v1::VLM_TASK_SELECT_ROUTE,       v1::VLM_TASK_WRITE_ROUTE_TEXT,
                                       v1::VLM_TASK_DECIDE_ACTIONS,     v1::VLM_TASK_ASSESS_TRAVERSABILITY,
                                       v1::VLM_TASK_SCORE_RELEVANCE,    v1::VLM_TASK_DETECT_TARGET};
  for (const auto& [id, t] : prompts_->templates()) {
    v1::PromptTemplate* out = response->add_templates();
    out->set_template_id(id);
    out->set_task(v1::VLM_TASK_UNSPECIFIED);
    for (v1::VlmTask task : kTasks) {
      if (TaskLabel(task) == id) out->set_task(task);
    }
    out->set_version(t.version());
    out->set_sha256_hex(t.sha256_hex());
    for (const std::string& c : t.components()) out->add_components(c);
    if (!t.output_schema().is_null()) out->set_output_schema_json(t.output_schema().dump());
    if (request->include_text()) (*response->mutable_texts())[id] = t.text();
  }
  return grpc::Status::OK;
}

grpc::Status VlmServiceImpl::ListVlmBackends(grpc::ServerContext*, const v1::ListVlmBackendsRequest*,
                                             v1::ListVlmBackendsResponse* response) {
  if (!ready_.load()) return ToGrpcStatus(absl::UnavailableError("the VLM proxy is starting"));
  const std::string default_name = backends_.default_name();
  for (const std::shared_ptr<Backend>& backend : backends_.List()) {
    *response->add_backends() = backend->Status(backend->name() == default_name);
    if (metrics_) metrics_->SetBreaker(backend->name(), backend->breaker());
  }
  return grpc::Status::OK;
}

grpc::Status VlmServiceImpl::PutVlmBackend(grpc::ServerContext*, const v1::PutVlmBackendRequest* request,
                                           v1::PutVlmBackendResponse* response) {
  auto run = [&]() -> absl::Status {
    if (!ready_.load()) return absl::UnavailableError("the VLM proxy is starting");
    if (!request->has_config()) return absl::InvalidArgumentError("config: required");
    const BackendBuildContext build{prompts_.get(), options_.data_dir, BackendSource::kRequest};
    SITENAV_ASSIGN_OR_RETURN(std::shared_ptr<Backend> backend, BuildBackendFromConfig(request->config(), build));
    const std::string name = backend->name();
    SITENAV_RETURN_IF_ERROR(AddBackend(backend, request->make_default()));
    *response->mutable_backend() = backend->Status(backends_.default_name() == name);
    return absl::OkStatus();
  };
  return ToGrpcStatus(run());
}

}  // namespace sitenav::vlm
