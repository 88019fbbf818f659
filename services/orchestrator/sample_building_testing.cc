#include "services/orchestrator/sample_building_testing.h"

#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "common/bim_client.h"
#include "common/file.h"
#include "common/status.h"
#include "grpcpp/create_channel.h"
#include "gtest/gtest.h"
#include "services/orchestrator/episode_context.h"
#include "services/orchestrator/orchestrator_service.h"
#include "sitenav/v1/orchestrator.pb.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {

using sitenav::testing::ServiceProcess;

std::shared_ptr<grpc::Channel> ChannelTo(const ServiceProcess& process) {
  return grpc::CreateChannel(process.grpc_address(), grpc::InsecureChannelCredentials());
}

absl::StatusOr<std::string> StartBimWithSampleBuilding(ServiceProcess& bim, const std::string& ifc_path) {
  if (const absl::Status started = bim.Start("sitenav-bim"); !started.ok()) {
    return Annotate(started, absl::StrCat("sitenav-bim: ", bim.Stderr()));
  }
  SITENAV_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(ifc_path));
  auto stub = v1::BimService::NewStub(ChannelTo(bim));
  v1::IngestOptions options;
  options.set_skip_floor_plans(true);
  SITENAV_ASSIGN_OR_RETURN(auto result, UploadIfc(*stub, bytes, "sample_building.ifc", options, 1 << 20, absl::Seconds(60)));
  return result.building().building_id();
}

v1::EpisodeSpec InspectionSpec(const std::string& building_id, const std::string& from, const std::string& to) {
  v1::EpisodeSpec spec;
  spec.set_task(v1::TASK_KIND_INSPECTION_ROUTE);
  spec.set_building_id(building_id);
  spec.set_start_code(from);
  spec.set_target_code(to);
  spec.set_seed(11);
  return spec;
}

std::filesystem::path FreshTestDataDir(const std::string& prefix) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) /
      absl::StrCat(prefix, "_", ::getpid(), "_", ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(dir);
  return dir;
}

namespace {

// Starts `binary` with `args` into a fresh `process`.
absl::Status StartPeer(std::unique_ptr<ServiceProcess>& process, const std::string& binary,
                       const std::vector<std::string>& args = {}) {
  process = std::make_unique<ServiceProcess>();
  if (const absl::Status started = process->Start(binary, args); !started.ok()) {
    return Annotate(started, absl::StrCat(binary, ": ", process->Stderr()));
  }
  return absl::OkStatus();
}

}  // namespace

TestStack::TestStack() = default;
TestStack::~TestStack() = default;

absl::Status TestStack::Start(const std::string& ifc_path, const TestStackOptions& options) {
  options_ = options;
  bim_ = std::make_unique<ServiceProcess>();
  SITENAV_ASSIGN_OR_RETURN(building_id_, StartBimWithSampleBuilding(*bim_, ifc_path));
  if (options.sim) SITENAV_RETURN_IF_ERROR(StartSim());
  if (options.mapping) SITENAV_RETURN_IF_ERROR(StartPeer(mapping_, "sitenav-mapping"));
  if (options.vlm) SITENAV_RETURN_IF_ERROR(StartPeer(vlm_, "sitenav-vlm", options.vlm_args));
  if (options.trigger) {
    if (vlm_ == nullptr) return absl::InvalidArgumentError("TestStackOptions: trigger needs vlm");
    SITENAV_RETURN_IF_ERROR(StartPeer(trigger_, "sitenav-trigger", {"--vlm_addr=" + vlm_->grpc_address()}));
  }
  if (options.planner) {
    SITENAV_RETURN_IF_ERROR(StartPeer(planner_, "sitenav-planner", {"--bim_addr=" + bim_->grpc_address()}));
  }
  return absl::OkStatus();
}

absl::Status TestStack::StartSim(int port) {
  std::vector<std::string> args = {"--bim_addr=" + bim_->grpc_address()};
  if (port != 0) args.push_back("--grpc_port=" + std::to_string(port));
  return StartPeer(sim_, "sitenav-sim", args);
}

Downstream TestStack::Services() const {
  Downstream d;
  if (bim_) d.bim = v1::BimService::NewStub(ChannelTo(*bim_));
  if (sim_) d.sim = v1::SimService::NewStub(ChannelTo(*sim_));
  if (mapping_) d.mapping = v1::MappingService::NewStub(ChannelTo(*mapping_));
  if (vlm_) d.vlm = v1::VlmService::NewStub(ChannelTo(*vlm_));
  if (trigger_) d.trigger = v1::TriggerService::NewStub(ChannelTo(*trigger_));
  if (planner_) d.planner = v1::PlannerService::NewStub(ChannelTo(*planner_));
  d.call_timeout = options_.call_timeout;
  return d;
}

OrchestratorServiceOptions TestStack::ServiceOptions(const std::filesystem::path& data_dir, int max_parallel) const {
  OrchestratorServiceOptions options;
  options.data_dir = data_dir;
  options.max_parallel_episodes = max_parallel;
  options.peers = {{"bim", bim_->grpc_address()}, {"sim", sim_->grpc_address()}};
  options.call_timeout = absl::Seconds(20);
  options.peer_wait = absl::Seconds(5);
  return options;
}

}  // namespace sitenav::orchestrator
