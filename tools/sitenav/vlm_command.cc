// sitenav vlm ask: one task call to the VLM proxy, from the shell.
//
//   sitenav vlm ask --task=decide-actions --frames=DIR --subtask="Walk to door D103" [--goal=x,y]
//       [--server=vlm|HOST:PORT] [--backend=NAME]
//   sitenav vlm ask --task=assess-traversability --frames=DIR
//
// Frames are the PNG/JPEG files of DIR in name order (oldest first). The answer is printed as the
// response's JSON (proto field names), call record included.
#include <algorithm>
#include <cstdio>
#include <filesystem>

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

ABSL_FLAG(std::string, task, "decide-actions", "vlm ask: decide-actions or assess-traversability");
ABSL_FLAG(std::string, frames, "", "vlm ask: folder of the frames (PNG or JPEG files, in name order)");
ABSL_FLAG(std::string, subtask, "", "vlm ask: the current sub-task (decide-actions)");
ABSL_FLAG(std::string, goal, "", "vlm ask: the sub-task goal x,y in the robot's body frame, metres (for the baseline)");
ABSL_FLAG(std::string, backend, "", "vlm ask: backend name; empty = the service's default");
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

absl::Status Ask() {
  std::vector<Target> targets;
  const std::string server = absl::GetFlag(FLAGS_server).empty() ? "vlm" : absl::GetFlag(FLAGS_server);
  if (!ResolveTargets({server}, &targets)) return absl::InvalidArgumentError("--server: bad target");
  SITENAV_ASSIGN_OR_RETURN(auto channel, NewChannel(targets[0].address));
  auto stub = v1::VlmService::NewStub(channel);
  SITENAV_ASSIGN_OR_RETURN(std::vector<v1::Image> frames, ReadFrames(absl::GetFlag(FLAGS_frames)));
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_vlm_timeout_s)));
  google::protobuf::util::JsonPrintOptions json;
  json.add_whitespace = true;
  json.preserve_proto_field_names = true;
  std::string out;
  const std::string task = absl::GetFlag(FLAGS_task);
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
    (void)google::protobuf::util::MessageToJsonString(response, &out, json);
  } else if (task == "assess-traversability") {
    v1::AssessTraversabilityRequest request;
    for (v1::Image& frame : frames) *request.add_frames() = std::move(frame);
    request.mutable_options()->set_backend(absl::GetFlag(FLAGS_backend));
    v1::AssessTraversabilityResponse response;
    SITENAV_RETURN_IF_ERROR(FromGrpcStatus(stub->AssessTraversability(&context, request, &response)));
    (void)google::protobuf::util::MessageToJsonString(response, &out, json);
  } else {
    return absl::InvalidArgumentError(absl::StrCat("--task: '", task, "' is not decide-actions or assess-traversability"));
  }
  std::printf("%s\n", out.c_str());
  return absl::OkStatus();
}

}  // namespace

int RunVlm(const std::vector<std::string>& args) {
  if (args.size() != 1 || args[0] != "ask") {
    std::fprintf(stderr,
                 "usage: sitenav vlm ask --task=decide-actions|assess-traversability --frames=DIR [--subtask=TEXT]\n"
                 "       [--goal=x,y] [--server=vlm|HOST:PORT] [--backend=NAME]\n");
    return 2;
  }
  absl::Status status = Ask();
  if (!status.ok()) {
    std::fprintf(stderr, "sitenav vlm: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}

}  // namespace sitenav::cli
