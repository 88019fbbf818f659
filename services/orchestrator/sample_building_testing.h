// Test support for episodes on the sample building: a running sitenav-bim with
// sim/scenes/sample_building.ifc ingested (floor plans skipped).
//
//   ServiceProcess bim;
//   auto building_id = StartBimWithSampleBuilding(bim);   // "--bim_addr=" + bim.grpc_address() for peers
#ifndef SITENAV_SERVICES_ORCHESTRATOR_SAMPLE_BUILDING_TESTING_H_
#define SITENAV_SERVICES_ORCHESTRATOR_SAMPLE_BUILDING_TESTING_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "grpcpp/channel.h"
#include "sitenav/v1/orchestrator.pb.h"
#include "tests/support/service_process.h"

namespace sitenav::orchestrator {

// An insecure channel to a service process on loopback.
std::shared_ptr<grpc::Channel> ChannelTo(const sitenav::testing::ServiceProcess& process);

// Starts `bim` and ingests the sample building at `ifc_path`; returns its building id.
absl::StatusOr<std::string> StartBimWithSampleBuilding(sitenav::testing::ServiceProcess& bim, const std::string& ifc_path);

// An inspection episode from space `from` to space `to` of `building_id`, simulator seed 11.
v1::EpisodeSpec InspectionSpec(const std::string& building_id, const std::string& from, const std::string& to);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_SAMPLE_BUILDING_TESTING_H_
