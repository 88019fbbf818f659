// sitenav.v1.SimService: the gRPC layer of the simulator. It validates requests, converts protos and
// calls the library (sim/session.h, sim/world_library.h); no algorithm lives here.
//
//   SimServiceImpl service(SimServiceOptions::FromFlags());
//   runtime.AddService(&service);
//
// Sessions live in memory, at most --max_sessions at once; uploaded worlds persist under --data_dir.
// Clutter (ClutterConfig) and placed objects (ObjectPlacement) go to sim/clutter.h; ListObjectInstances
// lists them with the building's windows and columns (filtering by space_code is not available yet:
// UNIMPLEMENTED). Thread-safe.
#ifndef SITENAV_SIM_SIM_SERVICE_H_
#define SITENAV_SIM_SIM_SERVICE_H_

#include <filesystem>
#include <memory>

#include "sitenav/v1/sim.grpc.pb.h"

namespace sitenav::sim {

class NavmeshCache;
class SessionRegistry;
class WorldFetcher;
class WorldLibrary;

struct SimServiceOptions {
  // Folder of uploaded worlds and of GLBs sessions may open by path.
  std::filesystem::path data_dir;
  // Sessions open at once; more are refused with RESOURCE_EXHAUSTED.
  int max_sessions = 16;
  // Threads of each render.
  int render_threads = 1;
  // Largest GLB UploadWorld accepts, in bytes.
  uint64_t max_world_bytes = uint64_t{1} << 30;

  // --data_dir (DataDir("sim")), --max_sessions, --render_threads.
  static SimServiceOptions FromFlags();
};

class SimServiceImpl final : public v1::SimService::Service {
 public:
  // `bim` fetches building worlds (null: building worlds are refused).
  SimServiceImpl(SimServiceOptions options, std::unique_ptr<WorldFetcher> bim);
  ~SimServiceImpl() override;

  grpc::Status ListRobotProfiles(grpc::ServerContext*, const v1::ListRobotProfilesRequest*,
                                 v1::ListRobotProfilesResponse*) override;
  grpc::Status UploadWorld(grpc::ServerContext*, grpc::ServerReader<v1::UploadWorldRequest>*,
                           v1::UploadWorldResponse*) override;
  grpc::Status CreateSimSession(grpc::ServerContext*, const v1::CreateSimSessionRequest*,
                                v1::CreateSimSessionResponse*) override;
  grpc::Status DeleteSimSession(grpc::ServerContext*, const v1::DeleteSimSessionRequest*,
                                v1::DeleteSimSessionResponse*) override;
  grpc::Status GetSimSession(grpc::ServerContext*, const v1::GetSimSessionRequest*, v1::GetSimSessionResponse*) override;
  grpc::Status ListSimSessions(grpc::ServerContext*, const v1::ListSimSessionsRequest*,
                               v1::ListSimSessionsResponse*) override;
  grpc::Status PlaceRobot(grpc::ServerContext*, const v1::PlaceRobotRequest*, v1::PlaceRobotResponse*) override;
  grpc::Status Step(grpc::ServerContext*, const v1::StepRequest*, v1::StepResponse*) override;
  grpc::Status Render(grpc::ServerContext*, const v1::RenderRequest*, v1::RenderResponse*) override;
  grpc::Status GetVideoBuffer(grpc::ServerContext*, const v1::GetVideoBufferRequest*,
                              v1::GetVideoBufferResponse*) override;
  grpc::Status GetGeodesicDistance(grpc::ServerContext*, const v1::GetGeodesicDistanceRequest*,
                                   v1::GetGeodesicDistanceResponse*) override;
  grpc::Status GetShortestPath(grpc::ServerContext*, const v1::GetShortestPathRequest*,
                               v1::GetShortestPathResponse*) override;
  grpc::Status SnapToNavmesh(grpc::ServerContext*, const v1::SnapToNavmeshRequest*, v1::SnapToNavmeshResponse*) override;
  grpc::Status SampleNavigablePoints(grpc::ServerContext*, const v1::SampleNavigablePointsRequest*,
                                     v1::SampleNavigablePointsResponse*) override;
  grpc::Status ListObjectInstances(grpc::ServerContext*, const v1::ListObjectInstancesRequest*,
                                   v1::ListObjectInstancesResponse*) override;

 private:
  const SimServiceOptions options_;
  std::unique_ptr<WorldLibrary> worlds_;
  std::unique_ptr<NavmeshCache> navmeshes_;
  std::unique_ptr<SessionRegistry> sessions_;
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_SIM_SERVICE_H_
