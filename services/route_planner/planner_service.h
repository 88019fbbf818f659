// sitenav.v1.PlannerService: the gRPC layer of the route planner. It validates requests (INVALID_ARGUMENT
// naming the field), fetches what it needs from the BIM service (scene graphs, floor plans) with
// deadlines, converts protos and calls the libraries; no algorithm lives here.
//
//   PlannerServiceImpl service(PlannerServiceOptions::FromFlags(), &runtime.metrics());
//   runtime.AddService(&service);
//   runtime.Run();
//
// Served: ParseInstruction (instruction_parser.h), PlanRoutes (scene_routes.h), ChooseRoute
// (route_choice.h), DescribeRoute (route_text.h), EvaluateText (text_metrics.h). PlanGridPath and
// OptimizeTrajectory answer UNIMPLEMENTED until the grid planners land. Route selection and route text
// go through the VLM proxy only with --plan_with_vlm; otherwise they are deterministic and say so
// (FALLBACK_REASON_NOT_CONFIGURED). Stateless and thread-safe.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_PLANNER_SERVICE_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_PLANNER_SERVICE_H_

#include <memory>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/route_planner/route_vlm.h"
#include "sitenav/v1/bim.grpc.pb.h"
#include "sitenav/v1/planner.grpc.pb.h"

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav::planner {

struct PlannerMetrics;

struct PlannerServiceOptions {
  // The BIM service (scene graphs by building id, floor plans, long names); null = only requests that
  // carry their scene graph can be served.
  std::shared_ptr<grpc::Channel> bim_channel;
  // Deadline of each call to the BIM service.
  absl::Duration bim_timeout = absl::Seconds(10);
  // The VLM proxy for route selection and route text; null = deterministic scorer and templates.
  std::shared_ptr<RouteVlm> vlm;

  // --bim_addr, --planner_bim_timeout_s (10); with --plan_with_vlm (false) the proxy at --vlm_addr with
  // --planner_vlm_timeout_s (120: models take seconds).
  static absl::StatusOr<PlannerServiceOptions> FromFlags();
};

class PlannerServiceImpl final : public v1::PlannerService::Service {
 public:
  // `metrics` (may be null) receives the sitenav_planner_* series; it must outlive this.
  PlannerServiceImpl(PlannerServiceOptions options, prometheus::Registry* metrics);
  ~PlannerServiceImpl() override;

  grpc::Status ParseInstruction(grpc::ServerContext* context, const v1::ParseInstructionRequest* request,
                                v1::ParseInstructionResponse* response) override;
  grpc::Status PlanRoutes(grpc::ServerContext* context, const v1::PlanRoutesRequest* request,
                          v1::PlanRoutesResponse* response) override;
  grpc::Status ChooseRoute(grpc::ServerContext* context, const v1::ChooseRouteRequest* request,
                           v1::ChooseRouteResponse* response) override;
  grpc::Status DescribeRoute(grpc::ServerContext* context, const v1::DescribeRouteRequest* request,
                             v1::DescribeRouteResponse* response) override;
  grpc::Status EvaluateText(grpc::ServerContext* context, const v1::EvaluateTextRequest* request,
                            v1::EvaluateTextResponse* response) override;
  // Grid planning and land-air trajectories (grid_proto.h).
  grpc::Status PlanGridPath(grpc::ServerContext* context, const v1::PlanGridPathRequest* request,
                            v1::PlanGridPathResponse* response) override;
  grpc::Status OptimizeTrajectory(grpc::ServerContext* context, const v1::OptimizeTrajectoryRequest* request,
                                  v1::OptimizeTrajectoryResponse* response) override;

 private:
  // The scene graph of `building_id` from the BIM service.
  absl::StatusOr<v1::SceneGraph> FetchSceneGraph(const std::string& building_id) const;
  // Floor plans of the storeys that `codes` lie on, lowest first.
  absl::StatusOr<std::vector<v1::Image>> FetchFloorPlans(const std::string& building_id, const v1::SceneGraph& graph,
                                                         const std::vector<std::string>& codes) const;
  // Whether a call with `preference` will ask the VLM.
  bool UsesVlm(v1::MethodPreference preference) const {
    return options_.vlm != nullptr && preference != v1::METHOD_PREFERENCE_DETERMINISTIC;
  }

  const PlannerServiceOptions options_;
  std::unique_ptr<v1::BimService::Stub> bim_;
  std::unique_ptr<PlannerMetrics> metrics_;
};

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_PLANNER_SERVICE_H_
