// sitenav vlm: the VLM proxy from the shell.
//
//   sitenav vlm ask --task decide-actions --frames DIR --subtask "Walk to door D103" [--goal=x,y]
//       [--backend baseline|openai|replay|NAME] [--server=vlm|HOST:PORT]
//   sitenav vlm ask --task assess-traversability --frames DIR
//   sitenav vlm ask --task detect-target --frames DIR --target "fire extinguisher"   (the last frame)
//   sitenav vlm backends                 the configured backends, breaker states and counters
//   sitenav vlm calls [--task=...]       the recent calls, newest first
//
// Frames are the PNG/JPEG files of DIR in name order (oldest first). --backend names a backend of the
// service: "baseline" (always there), "openai" (--vlm_base_url set), "replay" (--vlm_replay_trace set),
// or one stored with PutVlmBackend; empty = the service's default. Answers are printed as the
// response's JSON (proto field names), call record included.
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "common/client.h"
#include "common/file.h"
#include "common/status.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/client_context.h"
#include "sitenav/v1/vlm.grpc.pb.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, task, "",
          "vlm ask: decide-actions (empty), assess-traversability or detect-target; vlm calls: only this task "
          "(empty = all)");
ABSL_FLAG(std::string, frames, "", "vlm ask: folder of the frames (PNG or JPEG files, in name order)");
ABSL_FLAG(std::string, subtask, "", "vlm ask: the current sub-task (decide-actions)");
ABSL_FLAG(std::string, goal, "", "vlm ask: the sub-task goal x,y in the robot's body frame, metres (for the baseline)");
ABSL_FLAG(std::string, backend, "",
          "vlm ask: baseline, openai, replay or another configured backend name; empty = the service's default");
ABSL_FLAG(std::string, target, "", "vlm ask: the target category (detect-target), e.g. \"fire extinguisher\"");
ABSL_FLAG(double, vlm_timeout_s, 120, "vlm ask: deadline of the call, in seconds (models take seconds)");
ABSL_DECLARE_FLAG(std::string, server);

namespace sitenav::cli {
namespace {

namespace fs = std::filesystem;

absl::StatusOr<std::vector<v1::Image>> ReadFrames(const std::string& dir) {
  if (dir.empty()) return absl::InvalidArgumentError("--frames: required (a folder of PNG or JPEG files)");
  std::vector<fs::path> files;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") files.push_back(entry.path());
  }
  if (error) return absl::InvalidArgumentError(absl::StrCat("--frames: cannot list '", dir, "': ", error.message()));
  if (files.empty()) return absl::InvalidArgumentError(absl::StrCat("--frames: no PNG or JPEG file in '", dir, "'"));
  std::sort(files.begin(), files.end());
  std::vector<v1::Image> frames;
  for (const fs::path& file : files) {
    v1::Image image;
    const std::string ext = file.extension().string();
    image.set_encoding(ext == ".png" || ext == ".PNG" ? v1::IMAGE_ENCODING_PNG : v1::IMAGE_ENCODING_JPEG);
    SITENAV_ASSIGN_OR_RETURN(*image.mutable_data(), ReadFile(file, uint64_t{64} << 20));
    frames.push_back(std::move(image));
  }
  return frames;
}

absl::StatusOr<std::unique_ptr<v1::VlmService::Stub>> Stub() {
  SITENAV_ASSIGN_OR_RETURN(auto channel, ServerChannel("vlm"));
  return v1::VlmService::NewStub(channel);
}

void Print(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions json;
  json.add_whitespace = true;
  json.preserve_proto_field_names = true;
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(message, &out, json);
  std::printf("%s\n", out.c_str());
}

absl::Status Ask() {
  SITENAV_ASSIGN_OR_RETURN(auto stub, Stub());
  SITENAV_ASSIGN_OR_RETURN(std::vector<v1::Image> frames, ReadFrames(absl::GetFlag(FLAGS_frames)));
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_vlm_timeout_s)));
  const std::string task = absl::GetFlag(FLAGS_task).empty() ? "decide-actions" : absl::GetFlag(FLAGS_task);
  if (task == "decide-actions") {
    v1::DecideActionsRequest request;
    for (v1::Image& frame : frames) *request.add_frames() = std::move(frame);
    if (absl::GetFlag(FLAGS_subtask).empty()) return absl::InvalidArgumentError("--subtask: required for decide-actions");
    request.mutable_subtask()->set_text(absl::GetFlag(FLAGS_subtask));
    request.mutable_options()->set_backend(absl::GetFlag(FLAGS_backend));
    if (!absl::GetFlag(FLAGS_goal).empty()) {
      std::vector<std::string> parts = absl::StrSplit(absl::GetFlag(FLAGS_goal), ',');
      double x = 0, y = 0;
      if (parts.size() != 2 || !absl::SimpleAtod(parts[0], &x) || !absl::SimpleAtod(parts[1], &y)) {
        return absl::InvalidArgumentError("--goal: expected x,y in metres");
      }
      request.mutable_context()->mutable_goal_in_body()->set_x_m(x);
      request.mutable_context()->mutable_goal_in_body()->set_y_m(y);
    }
    v1::DecideActionsResponse response;
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->DecideActions(&context, request, &response)));
    Print(response);
  } else if (task == "assess-traversability") {
    v1::AssessTraversabilityRequest request;
    for (v1::Image& frame : frames) *request.add_frames() = std::move(frame);
    request.mutable_options()->set_backend(absl::GetFlag(FLAGS_backend));
    v1::AssessTraversabilityResponse response;
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->AssessTraversability(&context, request, &response)));
    Print(response);
  } else if (task == "detect-target") {
    if (absl::GetFlag(FLAGS_target).empty()) return absl::InvalidArgumentError("--target: required for detect-target");
    v1::DetectTargetRequest request;
    *request.mutable_image() = std::move(frames.back());
    request.set_target(absl::GetFlag(FLAGS_target));
    request.mutable_options()->set_backend(absl::GetFlag(FLAGS_backend));
    v1::DetectTargetResponse response;
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->DetectTarget(&context, request, &response)));
    Print(response);
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--task: '", task, "' is not decide-actions, assess-traversability or detect-target"));
  }
  return absl::OkStatus();
}

absl::Status Backends() {
  SITENAV_ASSIGN_OR_RETURN(auto stub, Stub());
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(10));
  v1::ListVlmBackendsResponse response;
  SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->ListVlmBackends(&context, {}, &response)));
  Print(response);
  return absl::OkStatus();
}

absl::Status Calls() {
  SITENAV_ASSIGN_OR_RETURN(auto stub, Stub());
  v1::ListVlmCallsRequest request;
  const std::string task = absl::GetFlag(FLAGS_task);
  // The CLI's task names are the proto's: decide-actions -> VLM_TASK_DECIDE_ACTIONS.
  std::string name = absl::StrCat("VLM_TASK_", task);
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return c == '-' ? '_' : std::toupper(c); });
  v1::VlmTask parsed = v1::VLM_TASK_UNSPECIFIED;
  if (!task.empty() && !v1::VlmTask_Parse(name, &parsed)) {
    return absl::InvalidArgumentError(absl::StrCat("--task: '", task, "' is not a VLM task"));
  }
  request.set_task(parsed);
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(10));
  v1::ListVlmCallsResponse response;
  SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->ListVlmCalls(&context, request, &response)));
  Print(response);
  return absl::OkStatus();
}

}  // namespace

int RunVlm(const std::vector<std::string>& args) {
  const std::string command = args.size() == 1 ? args[0] : "";
  if (command != "ask" && command != "backends" && command != "calls") {
    std::fprintf(stderr,
                 "usage: sitenav vlm ask --task decide-actions|assess-traversability|detect-target --frames DIR\n"
                 "           [--subtask TEXT] [--goal x,y] [--target TEXT] [--backend baseline|openai|replay|NAME]\n"
                 "           [--server vlm|HOST:PORT]\n"
                 "       sitenav vlm backends [--server ...]\n"
                 "       sitenav vlm calls [--task decide-actions|...] [--server ...]\n");
    return 2;
  }
  absl::Status status = command == "ask" ? Ask() : command == "backends" ? Backends() : Calls();
  if (!status.ok()) {
    std::fprintf(stderr, "sitenav vlm: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}

}  // namespace sitenav::cli
