#include "services/mapping/floor_map.h"

#include <cmath>
#include <limits>

#include "gtest/gtest.h"
#include "services/mapping/map_session.h"
#include "services/mapping/testing/depth_frames.h"
#include "sim/testing/scenes.h"

namespace sitenav::mapping {
namespace {

using sim::testing::AddBlock;
using sim::testing::FloorMesh;
using sim::testing::kWall;
using testing::CameraAt;
using testing::RenderDepth;

constexpr double kRes = 0.05;

TEST(CellGridTest, GrowsAndKeepsWhatWasWritten) {
  CellGrid<uint8_t> grid(0);
  *grid.Mutable(3, 4) = 7;
  *grid.Mutable(-500, 900) = 9;  // far away: reallocates
  EXPECT_EQ(grid.Get(3, 4), 7);
  EXPECT_EQ(grid.Get(-500, 900), 9);
  EXPECT_EQ(grid.Get(0, 0), 0);
  EXPECT_EQ(grid.bounds().i_min, -500);
  EXPECT_EQ(grid.bounds().j_max, 900);
  const Raster<uint8_t> crop = grid.Crop(CellBox{2, 3, 4, 5});
  EXPECT_EQ(crop.at(3, 4), 7);
  // Row 0 is the northernmost row.
  EXPECT_EQ(crop.Index(2, 5), 0u);
  EXPECT_EQ(grid.Mutable(100000, 100000), nullptr);  // beyond kMaxGridCells
}

TEST(InflationTest, FollowsNav2Costs) {
  Raster<uint8_t> costs(CellBox{0, 0, 40, 0}, kFreeCost);
  costs.at(0, 0) = kLethalCost;
  costs.at(40, 0) = kUnknownCost;
  InflateCosts(0.2, 3.0, kRes, &costs);
  EXPECT_EQ(costs.at(0, 0), kLethalCost);
  EXPECT_EQ(costs.at(4, 0), kInscribedCost);  // 0.20 m
  EXPECT_LT(costs.at(5, 0), kInscribedCost);  // 0.25 m
  for (int i : {5, 10, 20}) {
    const double d = i * kRes;
    EXPECT_NEAR(costs.at(i, 0), 252 * std::exp(-3.0 * (d - 0.2)), 0.5) << i;
  }
  EXPECT_EQ(costs.at(40, 0), kUnknownCost);
}

TEST(ProjectionTest, HeightBandIsIndependentOfThe3dFilter) {
  // A shelf hanging between 1.0 and 1.2 m: an obstacle for a band that reaches it, not for 0.1-0.8 m.
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {1.5f, -0.5f, 1.0f}, {2.0f, 0.5f, 1.2f}, kWall);
  MapSession session(MapConfig{});
  DepthFilter filter;
  filter.height_filter = HeightBand{-0.5, 3.0};
  for (double pitch : {0.0, 0.3}) {
    ASSERT_TRUE(session.Integrate(RenderDepth(mesh, CameraAt({0, 0}, 1.1, 0.0, pitch)).ToScan(filter), 0.0, 0.0,
                                  std::nullopt).ok());
  }
  FloorRegion region;
  region.crop = Eigen::AlignedBox2d(Eigen::Vector2d(0, -1), Eigen::Vector2d(3, 1));
  auto low = session.OccupancyGrid(region, HeightBand{0.1, 0.8}, 0, 3, false);
  auto high = session.OccupancyGrid(region, HeightBand{0.9, 1.3}, 0, 3, true);
  ASSERT_TRUE(low.ok() && high.ok());
  const int i = CellOf(1.525, kRes), j = CellOf(0.0, kRes);
  EXPECT_EQ(high->costs.at(i, j), kLethalCost);
  EXPECT_NEAR(high->top_height_m.at(i, j), 1.2, kRes + 1e-6);
  EXPECT_NE(low->costs.at(i, j), kLethalCost);
  // Below the shelf the camera saw free air in the low band.
  EXPECT_EQ(low->costs.at(CellOf(1.2, kRes), j), kFreeCost);
}

// TreeBounds descends only into subtrees that widen its bounds; it must still equal the XY cells of every
// leaf (the metric extent OcTree::getMetricMin/Max compute by walking them all).
TEST(TreeBoundsTest, MatchesTheLeavesExtent) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {2.0f, -3.0f, 0.0f}, {2.3f, 3.0f, 2.0f}, kWall);
  MapSession session(MapConfig{});
  EXPECT_TRUE(TreeBounds(session.map().tree()).empty());
  for (double yaw : {0.0, 1.2, -2.5}) {
    ASSERT_TRUE(session.Integrate(RenderDepth(mesh, CameraAt({0.3, -0.2}, 0.9, yaw, 0.2)).ToScan(DepthFilter{}), 0.0,
                                  0.0, std::nullopt).ok());
    const octomap::OcTree& tree = session.map().tree();
    CellBox expected;
    for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
      const double half = 0.5 * it.getSize();
      expected.Extend(CellOf(it.getX() - half + 0.5 * kRes, kRes), CellOf(it.getY() - half + 0.5 * kRes, kRes));
      expected.Extend(CellOf(it.getX() + half - 0.5 * kRes, kRes), CellOf(it.getY() + half - 0.5 * kRes, kRes));
    }
    const CellBox bounds = TreeBounds(tree);
    EXPECT_EQ(bounds.i_min, expected.i_min);
    EXPECT_EQ(bounds.j_min, expected.j_min);
    EXPECT_EQ(bounds.i_max, expected.i_max);
    EXPECT_EQ(bounds.j_max, expected.j_max);
  }
}

// ProjectOccupancy descends the tree itself; it must paint what OcTree's leaf_bbx_iterator visits.
TEST(ProjectionTest, MatchesTheLeafBoxIterator) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {1.5f, -1.0f, 0.0f}, {1.8f, 1.0f, 0.6f}, kWall);
  AddBlock(&mesh, {2.5f, -2.0f, 0.0f}, {2.7f, 2.0f, 2.0f}, kWall);
  MapSession session(MapConfig{});
  for (double yaw : {0.0, 0.8, -0.8}) {
    ASSERT_TRUE(session.Integrate(RenderDepth(mesh, CameraAt({0, 0}, 0.9, yaw, 0.25)).ToScan(DepthFilter{}), 0.0, 0.0,
                                  std::nullopt).ok());
  }
  const octomap::OcTree& tree = session.map().tree();
  const CellBox box = TreeBounds(tree).Padded(3);
  for (const HeightBand band : {HeightBand{0.1, 0.8}, HeightBand{-0.2, 2.5}, HeightBand{0.65, 0.7}}) {
    Raster<float> top;
    const Raster<uint8_t> costs = ProjectOccupancy(tree, box, 0.0, band, &top);
    Raster<uint8_t> expected(box, kUnknownCost);
    Raster<float> expected_top(box, std::numeric_limits<float>::quiet_NaN());
    const octomap::OcTreeKey lo(box.i_min + 32768, box.j_min + 32768, CellOf(band.min_m, kRes) + 32768);
    const octomap::OcTreeKey hi(box.i_max + 32768, box.j_max + 32768, CellOf(band.max_m, kRes) + 32768);
    for (auto it = tree.begin_leafs_bbx(lo, hi), end = tree.end_leafs_bbx(); it != end; ++it) {
      const int size = 1 << (tree.getTreeDepth() - it.getDepth());
      const float t = static_cast<float>(it.getZ() + 0.5 * it.getSize());
      for (int j = std::max(box.j_min, it.getIndexKey()[1] - 32768);
           j <= std::min(box.j_max, it.getIndexKey()[1] - 32768 + size - 1); ++j) {
        for (int i = std::max(box.i_min, it.getIndexKey()[0] - 32768);
             i <= std::min(box.i_max, it.getIndexKey()[0] - 32768 + size - 1); ++i) {
          if (tree.isNodeOccupied(*it)) {
            expected.at(i, j) = kLethalCost;
            if (!(expected_top.at(i, j) >= t)) expected_top.at(i, j) = t;
          } else if (expected.at(i, j) != kLethalCost) {
            expected.at(i, j) = kFreeCost;
          }
        }
      }
    }
    EXPECT_EQ(costs.cells, expected.cells);
    ASSERT_EQ(top.cells.size(), expected_top.cells.size());
    for (size_t k = 0; k < top.cells.size(); ++k) {
      if (std::isnan(expected_top.cells[k])) {
        EXPECT_TRUE(std::isnan(top.cells[k])) << k;
      } else {
        EXPECT_EQ(top.cells[k], expected_top.cells[k]) << k;
      }
    }
  }
}

// A closed 6 m x 6 m room seen from one end: the FOV covers part of it, so the explored area ends on the
// FOV's edges, which is where the frontiers must be; the walls bound everything.
TEST(FrontierTest, HalfExploredRoomHasFrontiersOnTheBoundaryAndNoneInWalls) {
  WorldMesh mesh = FloorMesh();
  struct Wall {
    Eigen::Vector3f lo, hi;
  };
  const Wall walls[] = {{{-3.2f, -3.2f, 0}, {3.2f, -3.0f, 2.5f}},
                        {{-3.2f, 3.0f, 0}, {3.2f, 3.2f, 2.5f}},
                        {{-3.2f, -3.0f, 0}, {-3.0f, 3.0f, 2.5f}},
                        {{3.0f, -3.0f, 0}, {3.2f, 3.0f, 2.5f}}};
  for (const Wall& w : walls) AddBlock(&mesh, w.lo, w.hi, kWall);
  const double hfov = 79.0 * M_PI / 180.0;
  const Eigen::Vector2d camera(-1.0, -0.5);  // every ray of the cone meets a wall within 5 m
  const double yaw = 0.3;
  MapConfig config;
  config.min_frontier_cells = 3;
  MapSession session(config);
  DepthFilter filter;
  filter.max_range_m = 5.0;
  const Scan scan = RenderDepth(mesh, CameraAt(camera, 0.88, yaw, 0.0), 640, 480, hfov, 5.0).ToScan(filter);
  auto result = session.Integrate(scan, 0.0, 0.0, std::nullopt);
  ASSERT_TRUE(result.ok());
  EXPECT_GT(result->explored_area_m2, 4.0);
  EXPECT_LT(result->explored_area_m2, 36.0 * 0.6);

  FrontierQuery query;
  query.robot_position = Eigen::Vector3d(camera.x(), camera.y(), 0);
  auto frontiers = session.Frontiers(query);
  ASSERT_TRUE(frontiers.ok());
  ASSERT_FALSE(frontiers->empty());
  auto explored = session.ExploredArea(FloorRegion{});
  ASSERT_TRUE(explored.ok());
  size_t cells = 0, on_fov_edge = 0;
  for (const Frontier& f : *frontiers) {
    EXPECT_GE(f.cell_count, 3u);
    bool midpoint_in_cluster = false;
    for (const Eigen::Vector2d& c : f.cells) {
      ++cells;
      // Inside the room, off the walls (the true geometry).
      EXPECT_LT(std::fabs(c.x()), 3.0) << c.transpose();
      EXPECT_LT(std::fabs(c.y()), 3.0) << c.transpose();
      // On the boundary: explored, with an unexplored 4-neighbour.
      const int i = CellOf(c.x(), kRes), j = CellOf(c.y(), kRes);
      EXPECT_TRUE(explored->at(i, j));
      EXPECT_TRUE(!explored->at(i + 1, j) || !explored->at(i - 1, j) || !explored->at(i, j + 1) ||
                  !explored->at(i, j - 1));
      // ... which for this view is one of the FOV's two edge rays.
      const Eigen::Vector2d d = c - camera;
      const double theta = std::remainder(std::atan2(d.y(), d.x()) - yaw, 2 * M_PI);
      if (std::fabs(std::fabs(theta) - hfov / 2) < 0.06 || d.norm() < 0.3) ++on_fov_edge;
      midpoint_in_cluster |= (c - f.midpoint.head<2>()).norm() < 1e-9;
    }
    EXPECT_TRUE(midpoint_in_cluster);
  }
  EXPECT_GE(on_fov_edge, cells * 9 / 10);
  // Both edges of the cone leave a frontier.
  EXPECT_GE(frontiers->size(), 2u);
  // Sorted nearest first without a value.
  for (size_t k = 1; k < frontiers->size(); ++k) EXPECT_LE((*frontiers)[k - 1].distance_m, (*frontiers)[k].distance_m);
}

TEST(FrontierTest, SmallClustersAreDropped) {
  Raster<uint8_t> costs(CellBox{0, 0, 20, 20}, kFreeCost);
  Raster<uint8_t> explored(CellBox{0, 0, 20, 20}, 0);
  // A 10-cell explored strip: frontier all around it; and a single explored cell.
  for (int i = 2; i < 12; ++i) explored.at(i, 5) = 1;
  explored.at(18, 18) = 1;
  EXPECT_EQ(FindFrontiers(costs, explored, 5).size(), 1u);
  EXPECT_EQ(FindFrontiers(costs, explored, 1).size(), 2u);
  // Next to walls only: no frontier.
  for (int i = 1; i <= 12; ++i) costs.at(i, 4) = costs.at(i, 6) = kLethalCost;
  costs.at(1, 5) = costs.at(12, 5) = kLethalCost;
  EXPECT_EQ(FindFrontiers(costs, explored, 5).size(), 0u);
}

}  // namespace
}  // namespace sitenav::mapping
