#include "services/mapping/floor_map.h"

#include <limits>

#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav::mapping {
namespace {

constexpr double kTwoPi = 6.283185307179586;

double WrapAngle(double a) {
  a = std::fmod(a + M_PI, kTwoPi);
  if (a < 0) a += kTwoPi;
  return a - M_PI;
}

// The key of cell `c` on an axis (OcTree::coordToKey of the cell's centre), clamped to the key space.
octomap::key_type AxisKey(int c) {
  constexpr int kMaxVal = 32768;  // tree_max_val of a 16-level OcTree
  return static_cast<octomap::key_type>(std::clamp(c + kMaxVal, 0, 2 * kMaxVal - 1));
}

}  // namespace

void CellBox::Extend(int i, int j) {
  if (empty()) {
    *this = CellBox{i, j, i, j};
    return;
  }
  i_min = std::min(i_min, i);
  j_min = std::min(j_min, j);
  i_max = std::max(i_max, i);
  j_max = std::max(j_max, j);
}

void CellBox::Extend(const CellBox& other) {
  if (other.empty()) return;
  Extend(other.i_min, other.j_min);
  Extend(other.i_max, other.j_max);
}

CellBox CellBox::Intersect(const CellBox& other) const {
  return CellBox{std::max(i_min, other.i_min), std::max(j_min, other.j_min), std::min(i_max, other.i_max),
                 std::min(j_max, other.j_max)};
}

CellBox CellBox::OfRect(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, double resolution_m) {
  return CellBox{static_cast<int>(std::ceil(lo.x() / resolution_m - 0.5)),
                 static_cast<int>(std::ceil(lo.y() / resolution_m - 0.5)),
                 static_cast<int>(std::floor(hi.x() / resolution_m - 0.5)),
                 static_cast<int>(std::floor(hi.y() / resolution_m - 0.5))};
}

namespace {

// Extends `bounds` (keys) by the XY key ranges of the leaves under `node`, whose key box starts at
// (x0, y0) and spans `size` keys; subtrees that cannot widen the bounds are skipped.
void ExtendLeafKeyBounds(const octomap::OcTree& tree, const octomap::OcTreeNode* node, int x0, int y0, int size,
                         CellBox* bounds) {
  const int x1 = x0 + size - 1, y1 = y0 + size - 1;
  if (!bounds->empty() && x0 >= bounds->i_min && x1 <= bounds->i_max && y0 >= bounds->j_min && y1 <= bounds->j_max) {
    return;
  }
  if (!tree.nodeHasChildren(node)) {
    bounds->Extend(CellBox{x0, y0, x1, y1});
    return;
  }
  const int half = size / 2;
  for (unsigned pos = 0; pos < 8; ++pos) {  // OctoMap's child order: x is bit 0, y bit 1
    if (!tree.nodeChildExists(node, pos)) continue;
    ExtendLeafKeyBounds(tree, tree.getNodeChild(node, pos), x0 + (pos & 1 ? half : 0), y0 + (pos & 2 ? half : 0), half,
                        bounds);
  }
}

}  // namespace

CellBox TreeBounds(const octomap::OcTree& tree) {
  if (tree.size() == 0 || tree.getRoot() == nullptr) return CellBox{};
  // The const getMetricMin/Max walk every leaf on each call (their cache is for the non-const ones); the
  // descent above visits only the subtrees that reach beyond the bounds found so far.
  CellBox keys;
  ExtendLeafKeyBounds(tree, tree.getRoot(), 0, 0, 1 << tree.getTreeDepth(), &keys);
  const int offset = static_cast<int>(AxisKey(0));  // key - cell
  return CellBox{keys.i_min - offset, keys.j_min - offset, keys.i_max - offset, keys.j_max - offset};
}

namespace {

// Paints the leaves under `node` (key box from `corner`, at `depth`) that meet the key box [lo, hi] into
// `costs` (and `top_height_m`), as ProjectOccupancy documents: the leaves OcTree's leaf_bbx_iterator
// visits, found by a plain descent that skips the subtrees outside the box (the iterator's bookkeeping
// cost more than the painting).
struct Projection {
  const octomap::OcTree& tree;
  octomap::OcTreeKey lo, hi;
  int offset;  // key - cell
  double floor_z_m;
  Raster<uint8_t>* costs;
  Raster<float>* top_height_m;

  void Visit(const octomap::OcTreeNode* node, const int corner[3], unsigned depth) const {
    const int size = 1 << (tree.getTreeDepth() - depth);
    // leaf_bbx_iterator's test, kept as it is: an inner node's span counts one key past its end.
    const int reach = depth == tree.getTreeDepth() ? 0 : size;
    for (int a = 0; a < 3; ++a) {
      if (corner[a] > hi[a] || corner[a] + reach < lo[a]) return;
    }
    if (tree.nodeHasChildren(node)) {
      const int half = size / 2;
      for (unsigned pos = 0; pos < 8; ++pos) {
        if (!tree.nodeChildExists(node, pos)) continue;
        const int child[3] = {corner[0] + (pos & 1 ? half : 0), corner[1] + (pos & 2 ? half : 0),
                              corner[2] + (pos & 4 ? half : 0)};
        Visit(tree.getNodeChild(node, pos), child, depth + 1);
      }
      return;
    }
    const CellBox& box = costs->box;
    const bool occupied = tree.isNodeOccupied(node);
    const int i0 = std::max(box.i_min, corner[0] - offset), i1 = std::min(box.i_max, corner[0] - offset + size - 1);
    const int j0 = std::max(box.j_min, corner[1] - offset), j1 = std::min(box.j_max, corner[1] - offset + size - 1);
    // The node's centre as OcTree's iterators give it (keyToCoord of its centre key at its depth).
    const int centre = depth == tree.getTreeDepth() ? corner[2] : corner[2] + size / 2;
    const float top = static_cast<float>(tree.keyToCoord(static_cast<octomap::key_type>(centre), depth) +
                                         0.5 * tree.getNodeSize(depth) - floor_z_m);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        uint8_t& cost = costs->at(i, j);
        if (occupied) {
          cost = kLethalCost;
          if (top_height_m != nullptr) {
            float& height = top_height_m->at(i, j);
            if (!(height >= top)) height = top;
          }
        } else if (cost != kLethalCost) {
          cost = kFreeCost;
        }
      }
    }
  }
};

}  // namespace

Raster<uint8_t> ProjectOccupancy(const octomap::OcTree& tree, const CellBox& box, double floor_z_m,
                                 const HeightBand& band, Raster<float>* top_height_m) {
  Raster<uint8_t> costs(box, kUnknownCost);
  if (top_height_m != nullptr) *top_height_m = Raster<float>(box, std::numeric_limits<float>::quiet_NaN());
  if (box.empty() || tree.size() == 0 || tree.getRoot() == nullptr) return costs;
  const double r = tree.getResolution();
  const octomap::OcTreeKey lo(AxisKey(box.i_min), AxisKey(box.j_min),
                              AxisKey(CellOf(floor_z_m + band.min_m, r)));
  const octomap::OcTreeKey hi(AxisKey(box.i_max), AxisKey(box.j_max),
                              AxisKey(CellOf(floor_z_m + band.max_m, r)));
  const Projection projection{tree, lo, hi, static_cast<int>(lo[0]) - box.i_min, floor_z_m, &costs, top_height_m};
  const int root[3] = {0, 0, 0};
  projection.Visit(tree.getRoot(), root, 0);
  return costs;
}

void InflateCosts(double radius_m, double cost_scaling_per_m, double resolution_m, Raster<uint8_t>* costs) {
  if (radius_m <= 0 || costs->box.empty()) return;
  cv::Mat grid(costs->box.height(), costs->box.width(), CV_8UC1, costs->cells.data());
  cv::Mat not_lethal = grid != kLethalCost;
  cv::Mat distance_px;
  cv::distanceTransform(not_lethal, distance_px, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  for (int row = 0; row < grid.rows; ++row) {
    uint8_t* cost = grid.ptr<uint8_t>(row);
    const float* d_px = distance_px.ptr<float>(row);
    for (int col = 0; col < grid.cols; ++col) {
      if (cost[col] != kFreeCost) continue;
      const double d = d_px[col] * resolution_m;
      if (d <= radius_m) {
        cost[col] = kInscribedCost;
      } else {
        const double c = (kInscribedCost - 1) * std::exp(-cost_scaling_per_m * (d - radius_m));
        cost[col] = static_cast<uint8_t>(std::clamp(std::lround(c), 0L, long{kInscribedCost - 1}));
      }
    }
  }
}

int FanSectors(const ViewCone& cone, double range_m, double resolution_m) {
  const double sectors = std::ceil(cone.hfov_rad * range_m / (0.5 * resolution_m));
  return static_cast<int>(std::clamp(sectors, 16.0, 8192.0));
}

std::vector<double> AzimuthReach(const Scan& scan, const ViewCone& cone, int bins, double default_reach_m) {
  std::vector<double> reach(bins, -1.0);
  const size_t n = scan.points.size();
  const size_t stride = std::max<size_t>(1, n / 60000);
  const double max_range = scan.max_range_m;
  for (size_t k = 0; k < n; k += stride) {
    const octomap::point3d& p = scan.points[k];
    const double dx = p.x() - scan.origin.x(), dy = p.y() - scan.origin.y();
    const double az = WrapAngle(std::atan2(dy, dx) - cone.heading_rad);
    const double f = (az + 0.5 * cone.hfov_rad) / cone.hfov_rad;
    if (f < -0.01 || f > 1.01) continue;
    const int b = std::clamp(static_cast<int>(f * bins), 0, bins - 1);
    const Eigen::Vector3d d(dx, dy, p.z() - scan.origin.z());
    const double horizontal = d.norm() > max_range ? max_range * std::hypot(dx, dy) / d.norm() : std::hypot(dx, dy);
    reach[b] = std::max(reach[b], horizontal);
  }
  for (double& r : reach) {
    if (r < 0) r = default_reach_m;
  }
  return reach;
}

uint64_t RevealExplored(const Scan& scan, double floor_z_m, const HeightBand& obstacle_band, double resolution_m,
                        CellGrid<uint8_t>* explored) {
  const double range = scan.max_range_m;
  const ViewCone cone = scan.cone.value_or(ViewCone{0.0, kTwoPi});
  const int bins = FanSectors(cone, range, resolution_m);
  const std::vector<double> reach = AzimuthReach(scan, cone, bins, scan.cone ? range : 0.0);

  // This scan's obstacle cells, in a square around the sensor.
  const int oi = CellOf(scan.origin.x(), resolution_m), oj = CellOf(scan.origin.y(), resolution_m);
  const int half = static_cast<int>(std::ceil(range / resolution_m)) + 2;
  const int side = 2 * half + 1;
  std::vector<uint8_t> obstacle(static_cast<size_t>(side) * side, 0);
  auto local = [&](int i, int j) -> uint8_t* {
    const int x = i - oi + half, y = j - oj + half;
    return (x < 0 || y < 0 || x >= side || y >= side) ? nullptr : &obstacle[static_cast<size_t>(y) * side + x];
  };
  const octomap::point3d origin(scan.origin.x(), scan.origin.y(), scan.origin.z());
  for (size_t k = 0; k < scan.points.size(); ++k) {
    const octomap::point3d& p = scan.points[k];
    if (!obstacle_band.Contains(p.z() - floor_z_m) || (p - origin).norm() > range) continue;
    if (uint8_t* cell = local(CellOf(p.x(), resolution_m), CellOf(p.y(), resolution_m))) *cell = 1;
  }

  uint64_t revealed = 0;
  const double step = 0.5 * resolution_m;
  for (int b = 0; b < bins; ++b) {
    const double a = cone.heading_rad - 0.5 * cone.hfov_rad + (b + 0.5) * cone.hfov_rad / bins;
    const double cx = std::cos(a), cy = std::sin(a);
    int last_i = oi + 1, last_j = oj;  // differs from the first cell
    for (double t = 0.0; t <= reach[b] + 1e-9; t += step) {
      const int i = CellOf(scan.origin.x() + t * cx, resolution_m), j = CellOf(scan.origin.y() + t * cy, resolution_m);
      if (i == last_i && j == last_j) continue;
      last_i = i;
      last_j = j;
      uint8_t* cell = explored->Mutable(i, j);
      if (cell != nullptr && *cell == 0) {
        *cell = 1;
        ++revealed;
      }
      const uint8_t* blocked = local(i, j);
      if (blocked != nullptr && *blocked) break;
    }
  }
  return revealed;
}

std::vector<FrontierCells> FindFrontiers(const Raster<uint8_t>& costs, const Raster<uint8_t>& explored,
                                         int min_cells) {
  const CellBox& box = costs.box;
  auto open = [&](int i, int j) {  // unexplored and not an obstacle
    return box.Contains(i, j) && !explored.at(i, j) && costs.at(i, j) != kLethalCost;
  };
  Raster<uint8_t> frontier(box, 0);
  for (int j = box.j_min; j <= box.j_max; ++j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      if (!explored.at(i, j) || costs.at(i, j) == kLethalCost) continue;
      if (open(i + 1, j) || open(i - 1, j) || open(i, j + 1) || open(i, j - 1)) frontier.at(i, j) = 1;
    }
  }
  std::vector<FrontierCells> clusters;
  std::vector<Eigen::Vector2i> queue;
  for (int j = box.j_max; j >= box.j_min; --j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      if (frontier.at(i, j) != 1) continue;
      FrontierCells cluster;
      queue.assign(1, Eigen::Vector2i(i, j));
      frontier.at(i, j) = 2;
      while (!queue.empty()) {
        const Eigen::Vector2i c = queue.back();
        queue.pop_back();
        cluster.cells.push_back(c);
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) {
            const int ni = c.x() + di, nj = c.y() + dj;
            if (box.Contains(ni, nj) && frontier.at(ni, nj) == 1) {
              frontier.at(ni, nj) = 2;
              queue.emplace_back(ni, nj);
            }
          }
        }
      }
      if (static_cast<int>(cluster.cells.size()) < min_cells) continue;
      Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
      for (const Eigen::Vector2i& c : cluster.cells) centroid += c.cast<double>();
      centroid /= static_cast<double>(cluster.cells.size());
      cluster.midpoint = *std::min_element(cluster.cells.begin(), cluster.cells.end(), [&](const auto& a, const auto& b) {
        return (a.template cast<double>() - centroid).squaredNorm() < (b.template cast<double>() - centroid).squaredNorm();
      });
      clusters.push_back(std::move(cluster));
    }
  }
  return clusters;
}

}  // namespace sitenav::mapping
