// Test support for episodes on the sample building: a running sitenav-bim with
// sim/scenes/sample_building.ifc ingested (floor plans skipped), and the peer services an episode needs
// as child processes on loopback.
//
//   TestStack stack;
//   ASSERT_TRUE(stack.Start(SITENAV_SAMPLE_BUILDING, {.sim = true, .mapping = true}).ok());
//   EpisodeRunner runner(stack.Services(), "e1", InspectionSpec(stack.building_id(), "H105", "H205"), ...);
//
// Or the bim alone:
//   ServiceProcess bim;
//   auto building_id = StartBimWithSampleBuilding(bim, SITENAV_SAMPLE_BUILDING);
#ifndef SITENAV_SERVICES_ORCHESTRATOR_SAMPLE_BUILDING_TESTING_H_
#define SITENAV_SERVICES_ORCHESTRATOR_SAMPLE_BUILDING_TESTING_H_

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/channel.h"

namespace sitenav::testing {
class ServiceProcess;
}  // namespace sitenav::testing

namespace sitenav::v1 {
class EpisodeSpec;
}  // namespace sitenav::v1

namespace sitenav::orchestrator {

struct Downstream;
struct OrchestratorServiceOptions;

// An insecure channel to a service process on loopback.
std::shared_ptr<grpc::Channel> ChannelTo(const sitenav::testing::ServiceProcess& process);

// Starts `bim` and ingests the sample building at `ifc_path`; returns its building id.
absl::StatusOr<std::string> StartBimWithSampleBuilding(sitenav::testing::ServiceProcess& bim, const std::string& ifc_path);

// An inspection episode from space `from` to space `to` of `building_id`, simulator seed 11.
v1::EpisodeSpec InspectionSpec(const std::string& building_id, const std::string& from, const std::string& to);

// A fresh, empty folder <test temp dir>/<prefix>_<pid>_<current test's name>, for one test's records.
std::filesystem::path FreshTestDataDir(const std::string& prefix);

// Which peers a TestStack starts besides sitenav-bim.
struct TestStackOptions {
  // sitenav-sim with --bim_addr of the stack's bim.
  bool sim = false;
  // sitenav-mapping.
  bool mapping = false;
  // sitenav-vlm with `vlm_args` (none: its baseline backend).
  bool vlm = false;
  std::vector<std::string> vlm_args = {};
  // sitenav-trigger with --vlm_addr of the stack's vlm; needs `vlm`.
  bool trigger = false;
  // sitenav-planner with --bim_addr of the stack's bim.
  bool planner = false;
  // Downstream::call_timeout of Services().
  absl::Duration call_timeout = absl::Seconds(20);
};

// sitenav-bim with the sample building and the peers TestStackOptions asks for, stopped with the stack.
// Not thread-safe; tests keep one per suite or per test.
class TestStack {
 public:
  TestStack();
  ~TestStack();  // stops the processes

  // Starts sitenav-bim, ingests the building at `ifc_path`, then the peers of `options`. The error names
  // the binary that failed, with its stderr.
  absl::Status Start(const std::string& ifc_path, const TestStackOptions& options);

  // Starts a simulator on `port` (0: a free one) in place of the current one, e.g. on the port of one the
  // test killed.
  absl::Status StartSim(int port = 0);

  const std::string& building_id() const { return building_id_; }

  // The processes; only bim and those the options asked for are there.
  sitenav::testing::ServiceProcess& bim() const { return *bim_; }
  sitenav::testing::ServiceProcess& sim() const { return *sim_; }
  sitenav::testing::ServiceProcess& mapping() const { return *mapping_; }
  sitenav::testing::ServiceProcess& vlm() const { return *vlm_; }
  sitenav::testing::ServiceProcess& trigger() const { return *trigger_; }
  sitenav::testing::ServiceProcess& planner() const { return *planner_; }

  // Stubs to every process of the stack, with the options' call timeout.
  Downstream Services() const;

  // An orchestrator over `data_dir` running `max_parallel` episodes with the stack's bim and sim as peers,
  // call timeout 20 s, peer wait 5 s.
  OrchestratorServiceOptions ServiceOptions(const std::filesystem::path& data_dir, int max_parallel) const;

 private:
  TestStackOptions options_;
  std::string building_id_;
  std::unique_ptr<sitenav::testing::ServiceProcess> bim_, sim_, mapping_, vlm_, trigger_, planner_;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_SAMPLE_BUILDING_TESTING_H_
