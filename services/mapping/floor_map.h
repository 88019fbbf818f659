// 2-D products of one floor: cells of the world lattice, growable per-floor grids, the occupancy grid of a
// height band projected from the octree (independent of the 3-D filters), Nav2-style inflation, VLFM's
// explored area (fog of war within the FOV up to the first obstacle) and frontier clusters.
//
//   CellBox box = TreeBounds(map.tree());
//   Raster<uint8_t> costs = ProjectOccupancy(map.tree(), box, floor_z, {0.1, 0.8}, nullptr);
//   InflateCosts(0.18, 3.0, 0.05, &costs);
//   std::vector<FrontierCluster> frontiers = FindFrontiers(costs, explored.Crop(box), 5);
//
// Cell (i, j) covers x in [i r, (i + 1) r) and y in [j r, (j + 1) r): the columns of the octree's voxels.
// Rasters read like images (GridGeometry in types.proto): row 0 is the largest j, columns grow with i.
#ifndef SITENAV_SERVICES_MAPPING_FLOOR_MAP_H_
#define SITENAV_SERVICES_MAPPING_FLOOR_MAP_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "octomap/OcTree.h"
#include "services/mapping/depth_scan.h"

namespace sitenav::mapping {

// Nav2 costmap values (types.proto OccupancyGrid).
inline constexpr uint8_t kFreeCost = 0;
inline constexpr uint8_t kInscribedCost = 253;
inline constexpr uint8_t kLethalCost = 254;
inline constexpr uint8_t kUnknownCost = 255;

// Largest grid a floor keeps or a request gets, in cells (4096 x 4096: 205 m square at 5 cm).
inline constexpr int64_t kMaxGridCells = int64_t{1} << 24;

inline int CellOf(double coordinate_m, double resolution_m) {
  return static_cast<int>(std::floor(coordinate_m / resolution_m));
}
inline double CellCentre(int cell, double resolution_m) { return (cell + 0.5) * resolution_m; }

// An inclusive box of cells; empty when a max is below its min.
struct CellBox {
  int i_min = 0, j_min = 0, i_max = -1, j_max = -1;

  bool empty() const { return i_max < i_min || j_max < j_min; }
  int width() const { return empty() ? 0 : i_max - i_min + 1; }
  int height() const { return empty() ? 0 : j_max - j_min + 1; }
  int64_t cells() const { return int64_t{width()} * height(); }
  bool Contains(int i, int j) const { return i >= i_min && i <= i_max && j >= j_min && j <= j_max; }
  void Extend(int i, int j);
  void Extend(const CellBox& other);
  CellBox Intersect(const CellBox& other) const;
  CellBox Padded(int n) const { return empty() ? *this : CellBox{i_min - n, j_min - n, i_max + n, j_max + n}; }
  // The cells whose centres lie in the XY rectangle [lo, hi].
  static CellBox OfRect(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, double resolution_m);
};

// Values over a CellBox in raster order.
template <typename T>
struct Raster {
  CellBox box;
  std::vector<T> cells;

  Raster() = default;
  Raster(const CellBox& b, T fill) : box(b), cells(static_cast<size_t>(b.cells()), fill) {}
  size_t Index(int i, int j) const {
    return static_cast<size_t>(box.j_max - j) * box.width() + static_cast<size_t>(i - box.i_min);
  }
  T& at(int i, int j) { return cells[Index(i, j)]; }
  const T& at(int i, int j) const { return cells[Index(i, j)]; }
};

// A grid of one floor that grows as cells are written; cells never written read as `fill`.
template <typename T>
class CellGrid {
 public:
  explicit CellGrid(T fill) : fill_(fill) {}

  // The cells written so far.
  const CellBox& bounds() const { return used_; }
  T Get(int i, int j) const { return alloc_.Contains(i, j) ? data_[Index(i, j)] : fill_; }
  // The cell, allocating it; null when the grid would grow beyond kMaxGridCells.
  T* Mutable(int i, int j) {
    if (!alloc_.Contains(i, j) && !Grow(i, j)) return nullptr;
    used_.Extend(i, j);
    return &data_[Index(i, j)];
  }
  Raster<T> Crop(const CellBox& box) const {
    Raster<T> out(box, fill_);
    const CellBox overlap = box.Intersect(alloc_);
    for (int j = overlap.j_min; j <= overlap.j_max; ++j) {
      for (int i = overlap.i_min; i <= overlap.i_max; ++i) out.at(i, j) = data_[Index(i, j)];
    }
    return out;
  }

 private:
  size_t Index(int i, int j) const {
    return static_cast<size_t>(j - alloc_.j_min) * alloc_.width() + static_cast<size_t>(i - alloc_.i_min);
  }
  bool Grow(int i, int j) {
    CellBox grown = alloc_;
    if (grown.empty()) grown = CellBox{i, j, i, j};
    grown.Extend(i, j);
    // Grow by a margin so that a robot walking along does not reallocate every step.
    grown = grown.Padded(64);
    if (grown.cells() > kMaxGridCells) return false;
    std::vector<T> data(static_cast<size_t>(grown.cells()), fill_);
    for (int jj = alloc_.j_min; jj <= alloc_.j_max; ++jj) {
      for (int ii = alloc_.i_min; ii <= alloc_.i_max; ++ii) {
        data[static_cast<size_t>(jj - grown.j_min) * grown.width() + (ii - grown.i_min)] = data_[Index(ii, jj)];
      }
    }
    data_.swap(data);
    alloc_ = grown;
    return true;
  }

  T fill_;
  CellBox alloc_;
  CellBox used_;
  std::vector<T> data_;
};

// XY cells of the octree's known leaves.
CellBox TreeBounds(const octomap::OcTree& tree);

// The occupancy grid of `box` for the voxels between floor_z + band.min_m and floor_z + band.max_m:
// kLethalCost where one of them is occupied, kFreeCost where one is free and none occupied, else
// kUnknownCost (octomap_server's 2-D projection, with its own band). When `top_height_m` is given it gets
// the top of the highest occupied voxel in the band above the floor per cell (NaN = none).
Raster<uint8_t> ProjectOccupancy(const octomap::OcTree& tree, const CellBox& box, double floor_z_m,
                                 const HeightBand& band, Raster<float>* top_height_m);

// Nav2's inflation of lethal cells over free ones: kInscribedCost within radius_m of an obstacle, then
// 252 * exp(-cost_scaling_per_m * (d - radius_m)) while it rounds to 1 or more; unknown cells stay unknown.
void InflateCosts(double radius_m, double cost_scaling_per_m, double resolution_m, Raster<uint8_t>* costs);

// How far a scan saw in each of `bins` azimuth sectors across `cone` (horizontal distance of its farthest
// point, capped at max range); sectors without points get `default_reach_m`.
std::vector<double> AzimuthReach(const Scan& scan, const ViewCone& cone, int bins, double default_reach_m);

// The number of sectors a 2-D ray fan across `cone` needs to leave no gaps at `range_m`.
int FanSectors(const ViewCone& cone, double range_m, double resolution_m);

// VLFM's fog of war (seed 001): marks explored the cells of the scan's view up to the first obstacle of
// each ray, an obstacle being a cell holding a point of this scan in `obstacle_band` above the floor. A
// camera frame reveals its FOV (sectors without a return up to max range, as VLFM reads missing depth);
// a cloud reveals the sectors its points fall in. Returns the cells newly explored.
uint64_t RevealExplored(const Scan& scan, double floor_z_m, const HeightBand& obstacle_band, double resolution_m,
                        CellGrid<uint8_t>* explored);

// A cluster of frontier cells: explored cells, not lethal, with an unexplored, non-lethal 4-neighbour.
struct FrontierCells {
  std::vector<Eigen::Vector2i> cells;
  // The cell of the cluster nearest its centroid (the frontier point, on the boundary).
  Eigen::Vector2i midpoint = Eigen::Vector2i::Zero();
};

// Frontier cells of `costs` and `explored` (same box), 8-connected into clusters; clusters of fewer than
// `min_cells` cells are dropped.
std::vector<FrontierCells> FindFrontiers(const Raster<uint8_t>& costs, const Raster<uint8_t>& explored,
                                         int min_cells);

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_FLOOR_MAP_H_
