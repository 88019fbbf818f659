// Occupancy grids and the inflated cost maps the grid planners search (seed 003 section IV-B: "inflate the
// occupancy grid according to the robot's radius ... converted into a cost map, where cells closer to
// obstacles are assigned higher traversal costs"), with Nav2's cost values and inflation formula.
//
//   SITENAV_ASSIGN_OR_RETURN(CostMap occupancy, ReadOccupancyPng(png_bytes, GridFrame{...}));
//   InflationOptions inflation;
//   inflation.inscribed_radius_m = 0.28;
//   CostMap costs = Inflate(occupancy, inflation);
//   costs.cost(col, row) ... costs.ObstacleDistanceM({x, y}) ...
//
// Rasters read like images (sitenav.v1.GridGeometry): row-major, row 0 is the northernmost row (largest
// y), columns grow with +X and rows with -Y. Plain data, thread-compatible; const methods are safe to call
// from several threads.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_COST_MAP_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_COST_MAP_H_

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"

namespace sitenav::planner {

// Nav2 costmap values (nav2_costmap_2d/cost_values.hpp).
inline constexpr uint8_t kFreeCost = 0;
inline constexpr uint8_t kMaxNonObstacleCost = 252;
inline constexpr uint8_t kInscribedCost = 253;  // the footprint would touch an obstacle
inline constexpr uint8_t kLethalCost = 254;     // occupied
inline constexpr uint8_t kUnknownCost = 255;

// Where a raster lies in the world XY plane.
struct GridFrame {
  // World XY of the top-left corner of cell (0, 0), in metres.
  Eigen::Vector2d top_left = Eigen::Vector2d::Zero();
  // Edge length of a cell, in metres (> 0).
  double resolution_m = 0.05;
  int width = 0;   // columns
  int height = 0;  // rows

  size_t cell_count() const { return static_cast<size_t>(width) * static_cast<size_t>(height); }
  bool Contains(int col, int row) const { return col >= 0 && row >= 0 && col < width && row < height; }
  int Index(int col, int row) const { return row * width + col; }
  // Continuous grid coordinates: (col, row) of the cell holding the point plus the fraction inside it
  // (a cell's centre is at (col + 0.5, row + 0.5)).
  Eigen::Vector2d WorldToGrid(const Eigen::Vector2d& world) const;
  Eigen::Vector2d GridToWorld(const Eigen::Vector2d& grid) const;
  Eigen::Vector2d CellCentre(int col, int row) const { return GridToWorld({col + 0.5, row + 0.5}); }
  // The cell holding `world`; false when it lies outside the grid.
  bool WorldToCell(const Eigen::Vector2d& world, int* col, int* row) const;
};

// A grid of Nav2 cost values with the Euclidean distance of every cell to the nearest lethal cell.
class CostMap {
 public:
  CostMap() = default;
  // `costs` holds frame.cell_count() values; the distance field is computed from its lethal cells.
  CostMap(const GridFrame& frame, std::vector<uint8_t> costs);

  const GridFrame& frame() const { return frame_; }
  int width() const { return frame_.width; }
  int height() const { return frame_.height; }
  double resolution_m() const { return frame_.resolution_m; }
  const std::vector<uint8_t>& costs() const { return costs_; }
  uint8_t cost(int col, int row) const { return costs_[frame_.Index(col, row)]; }
  uint8_t cost(int index) const { return costs_[index]; }
  // The cost of the cell holding `world`; unknown outside the grid.
  uint8_t CostAt(const Eigen::Vector2d& world) const;

  // Distance from the cell's centre to the nearest lethal cell's centre, in metres; infinity when the
  // grid has no lethal cell.
  float ObstacleDistanceM(int index) const { return distance_m_[index]; }
  // The distance field interpolated bilinearly at `world` (clamped to the grid at its border).
  double ObstacleDistanceM(const Eigen::Vector2d& world) const;
  // The same and its gradient with respect to `world`.
  double ObstacleDistanceM(const Eigen::Vector2d& world, Eigen::Vector2d* gradient) const;
  const std::vector<float>& distance_field_m() const { return distance_m_; }

 private:
  GridFrame frame_;
  std::vector<uint8_t> costs_;
  std::vector<float> distance_m_;
};

// Whether a planner may put the robot's centre on a cell of this cost: below inscribed, or unknown when
// unknown space is allowed.
inline bool IsTraversable(uint8_t cost, bool allow_unknown) {
  return cost < kInscribedCost || (allow_unknown && cost == kUnknownCost);
}

// The Nav2 inflation layer. Unset values take the defaults of sitenav.v1.InflationParams.
struct InflationOptions {
  // Radius of the robot's footprint: cells this close to an obstacle are inscribed (253), in metres.
  double inscribed_radius_m = 0.0;
  // Costs decay to 0 beyond this distance from obstacles, in metres; negative = inscribed + 0.55.
  double inflation_radius_m = -1.0;
  // Exponential decay rate of the cost with distance (Nav2 cost_scaling_factor), per metre.
  double cost_scaling_factor_per_m = 3.0;
};

// Nav2's InflationLayer::computeCost for a cell `distance_m` from the nearest lethal cell: 254 at 0,
// 253 within the inscribed radius, (253 - 1) * exp(-cost_scaling_factor * (d - inscribed_radius)) up to
// the inflation radius, 0 beyond.
uint8_t InflatedCost(double distance_m, const InflationOptions& options);

// The inflated cost map of `occupancy` (an exact Euclidean distance transform, then InflatedCost per
// cell). A cell keeps its own cost when that is higher; unknown cells stay unknown unless they are
// within the inscribed radius of an obstacle, as Nav2 does without inflate_unknown.
CostMap Inflate(const CostMap& occupancy, const InflationOptions& options);

// An occupancy grid from an image (a map_server PNG: dark occupied, light free, mid grey unknown, the
// trinary thresholds of Nav2's map_server: occupied above 0.65, free below 0.25 of (255 - grey) / 255);
// colour is reduced to grey (the image codec drops alpha). `frame`'s width and height are
// taken from the image. INVALID_ARGUMENT for bytes that are no image or a bad resolution.
absl::StatusOr<CostMap> ReadOccupancyPng(const std::string& png_bytes, GridFrame frame);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_COST_MAP_H_
