// The grid planning RPCs of sitenav.v1.PlannerService (PlanGridPath, OptimizeTrajectory) as free
// functions: validation of the request (INVALID_ARGUMENT naming the field), conversion to the grid
// libraries (cost_map.h, grid_astar.h, hybrid_astar.h, path_smoother.h, trajectory.h) and back. Domain
// results (no path, timeout, occupied endpoints) are reasons in the response with an OK status, as Nav2's
// ComputePathToPose does. The service class calls them in one line each:
//
//   grpc::Status PlanGridPath(grpc::ServerContext* context, const v1::PlanGridPathRequest* request,
//                             v1::PlanGridPathResponse* response) override {
//     return planner::PlanGridPath(*request, response, planner::ControlOf(context));
//   }
//
// Thread-safe: no shared state.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_GRID_PROTO_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_GRID_PROTO_H_

#include <functional>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/server_context.h"
#include "grpcpp/support/status.h"
#include "services/route_planner/cost_map.h"
#include "services/route_planner/grid_astar.h"
#include "sitenav/v1/planner.pb.h"

namespace sitenav::planner {

// Largest grid accepted, in cells (a 400 m x 400 m floor at 5 cm).
inline constexpr uint64_t kMaxGridCells = 64ull << 20;

// What bounds a call besides its own time budget.
struct CallControl {
  // Polled during long searches; true stops them (CANCELLED). Null = never.
  std::function<bool()> is_cancelled;
  // The call's deadline; the time budget is cut to it.
  absl::Time deadline = absl::InfiniteFuture();
};

// The cancel check and deadline of a server call (null context: none).
CallControl ControlOf(const grpc::ServerContext* context);

// The cost grid of `grid` after checking it: positive finite resolution, non-zero size within
// kMaxGridCells, finite corner, one cost byte per cell. INVALID_ARGUMENT naming `field`.
absl::StatusOr<CostMap> CostMapFromProto(const v1::OccupancyGrid& grid, std::string_view field);
// The inverse (geometry and costs only).
void ToProto(const CostMap& costs, v1::OccupancyGrid* out);

// The Nav2 reason of a planner status.
v1::PathPlanReason ToProto(PlanStatus status);

grpc::Status PlanGridPath(const v1::PlanGridPathRequest& request, v1::PlanGridPathResponse* response,
                          const CallControl& control = {});

grpc::Status OptimizeTrajectory(const v1::OptimizeTrajectoryRequest& request, v1::OptimizeTrajectoryResponse* response,
                                const CallControl& control = {});

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_GRID_PROTO_H_
