// sitenav.v1.VlmService: the gRPC layer of the VLM proxy. It validates requests, converts protos and
// images (any encoding in, JPEG to the model) and calls the typed tasks (tasks.h) on the configured
// backend; no prompt or parsing logic lives here.
//
//   VlmServiceImpl service(VlmServiceOptions::FromFlags());
//   runtime.AddService(&service);
//   runtime.Run([&] { return service.Open(); });   // loads the prompts, builds the backend
//
// Backends: `openai` when --vlm_base_url is set (--vlm_model, --vlm_api_key_env), else the built-in
// `baseline` (baseline.h: goal bearing and free depth from the request's structured context; route
// tasks keep the planner's choice; traversability "rigid, fly"; relevance 0), flagged in every call
// record. DetectTarget, traces and backend management answer UNIMPLEMENTED. Thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_
#define SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "sitenav/v1/vlm.grpc.pb.h"

namespace sitenav::vlm {

class OpenAiClient;
class PromptLibrary;
class VlmTasks;

struct VlmServiceOptions {
  std::filesystem::path prompt_dir;
  // Empty: no model backend.
  std::string base_url;
  std::string model;
  // Environment variable holding the API key (never logged); empty = no key.
  std::string api_key_env;
  double temperature = 0.7;  // seed 000
  uint32_t max_tokens = 1024;

  // --prompt_dir, --vlm_base_url, --vlm_model, --vlm_api_key_env, --vlm_temperature, --vlm_max_tokens.
  static VlmServiceOptions FromFlags();
};

class VlmServiceImpl final : public v1::VlmService::Service {
 public:
  explicit VlmServiceImpl(VlmServiceOptions options);
  ~VlmServiceImpl() override;

  // Loads the prompt templates and builds the backend (the warm-up): INVALID_ARGUMENT / NOT_FOUND
  // naming the template file or the option that is wrong.
  absl::Status Open();

  grpc::Status SelectRoute(grpc::ServerContext*, const v1::SelectRouteRequest*, v1::SelectRouteResponse*) override;
  grpc::Status WriteRouteText(grpc::ServerContext*, const v1::WriteRouteTextRequest*,
                              v1::WriteRouteTextResponse*) override;
  grpc::Status DecideActions(grpc::ServerContext*, const v1::DecideActionsRequest*, v1::DecideActionsResponse*) override;
  grpc::Status AssessTraversability(grpc::ServerContext*, const v1::AssessTraversabilityRequest*,
                                    v1::AssessTraversabilityResponse*) override;
  grpc::Status ScoreRelevance(grpc::ServerContext*, const v1::ScoreRelevanceRequest*,
                              v1::ScoreRelevanceResponse*) override;
  grpc::Status ListPromptTemplates(grpc::ServerContext*, const v1::ListPromptTemplatesRequest*,
                                   v1::ListPromptTemplatesResponse*) override;

 private:
  // The backend the task RPCs use: "openai" with an endpoint, else "baseline".
  std::string BackendName() const { return tasks_ != nullptr ? "openai" : "baseline"; }

  const VlmServiceOptions options_;
  std::unique_ptr<PromptLibrary> prompts_;
  std::unique_ptr<OpenAiClient> client_;
  std::unique_ptr<VlmTasks> tasks_;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_VLM_SERVICE_H_
