#include "services/orchestrator/sample_building_testing.h"

#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "common/bim_client.h"
#include "common/file.h"
#include "common/status.h"
#include "grpcpp/create_channel.h"

namespace sitenav::orchestrator {

std::shared_ptr<grpc::Channel> ChannelTo(const sitenav::testing::ServiceProcess& process) {
  return grpc::CreateChannel(process.grpc_address(), grpc::InsecureChannelCredentials());
}

absl::StatusOr<std::string> StartBimWithSampleBuilding(sitenav::testing::ServiceProcess& bim, const std::string& ifc_path) {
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

}  // namespace sitenav::orchestrator
