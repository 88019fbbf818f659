#include "services/mapping/occupancy_map.h"

#include <algorithm>
#include <random>
#include <sstream>

#include "gtest/gtest.h"
#include "services/mapping/internal/scan_inserter.h"
#include "services/mapping/testing/depth_frames.h"
#include "sim/testing/scenes.h"

namespace sitenav::mapping {
namespace {

using sim::testing::AddBlock;
using sim::testing::FloorMesh;
using sim::testing::kWall;
using testing::Agreement;
using testing::CameraAt;
using testing::RenderDepth;

constexpr double kRes = 0.05;

// A floor, a wall across +X at 2 m and a 0.4 m box in front of it, left of the optical axis.
WorldMesh WallAndBox() {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {2.0f, -5, 0}, {2.2f, 5, 2.5f}, kWall);
  AddBlock(&mesh, {1.0f, 0.3f, 0}, {1.4f, 0.7f, 0.4f}, kWall);
  return mesh;
}

enum class Cell { kUnknown, kFree, kOccupied };

Cell At(const octomap::OcTree& tree, double x, double y, double z) {
  const octomap::OcTreeNode* node = tree.search(x, y, z);
  if (node == nullptr) return Cell::kUnknown;
  return tree.isNodeOccupied(node) ? Cell::kOccupied : Cell::kFree;
}

// Whether a voxel on either side of the face x = face_x is occupied (hits on a face round to either).
bool FaceOccupied(const octomap::OcTree& tree, double face_x, double y, double z) {
  return At(tree, face_x - 0.5 * kRes, y, z) == Cell::kOccupied || At(tree, face_x + 0.5 * kRes, y, z) == Cell::kOccupied;
}

class BothMethods : public ::testing::TestWithParam<InsertionMethod> {};

TEST_P(BothMethods, WallAndBoxAreOccupiedAndTheRaysFree) {
  OccupancyMap map(kRes, SensorModel{});
  const auto frame = RenderDepth(WallAndBox(), CameraAt({0, 0}, 0.8, 0.0, 0.25));
  DepthFilter filter;
  filter.max_range_m = 6.0;
  map.Insert(frame.ToScan(filter), GetParam(), 0.0);
  const octomap::OcTree& tree = map.tree();
  // The wall's face at x = 2 (the voxel on either side of the face, where the rounding puts the hits).
  int wall_hits = 0, wall_samples = 0;
  for (double y = -0.6; y <= -0.1; y += 0.1) {
    for (double z = 0.5; z <= 1.2; z += 0.1) {
      ++wall_samples;
      if (FaceOccupied(tree, 2.0, y, z)) ++wall_hits;
    }
  }
  EXPECT_EQ(wall_hits, wall_samples);
  // The box's top (z = 0.4) and its face towards the camera (x = 1.0).
  EXPECT_TRUE(At(tree, 1.2, 0.5, 0.425) == Cell::kOccupied || At(tree, 1.2, 0.5, 0.375) == Cell::kOccupied);
  EXPECT_TRUE(FaceOccupied(tree, 1.0, 0.5, 0.2));
  // Free along the rays: the air between the camera and the wall, outside the box.
  for (double x = 0.3; x <= 1.8; x += 0.25) {
    EXPECT_EQ(At(tree, x, -0.3, 0.7), Cell::kFree) << "x " << x;
  }
  EXPECT_EQ(At(tree, 1.7, 0.5, 0.6), Cell::kFree);
  // Inside the box and behind the wall nothing is known.
  EXPECT_EQ(At(tree, 1.2, 0.5, 0.2), Cell::kUnknown);
  EXPECT_EQ(At(tree, 2.5, 0.0, 1.0), Cell::kUnknown);
}

INSTANTIATE_TEST_SUITE_P(Methods, BothMethods, ::testing::Values(InsertionMethod::kFast, InsertionMethod::kNaive));

TEST(OccupancyMapTest, FastAgreesWithInsertPointCloudOnSyntheticScans) {
  WorldMesh mesh = WallAndBox();
  AddBlock(&mesh, {-1.0f, 1.5f, 0}, {0.5f, 1.7f, 1.2f}, kWall);  // a low partition on the left
  OccupancyMap fast(kRes, SensorModel{});
  OccupancyMap naive(kRes, SensorModel{});
  DepthFilter filter;
  filter.max_range_m = 4.0;  // the far floor becomes max-range rays
  const Eigen::Isometry3d poses[] = {CameraAt({0, 0}, 0.8, 0.0, 0.25), CameraAt({0.2, -0.3}, 1.0, 0.5, 0.1),
                                     CameraAt({-0.5, 0.2}, 0.6, 1.2, 0.4), CameraAt({0.4, 0.1}, 0.9, -0.4, 0.0)};
  for (const Eigen::Isometry3d& pose : poses) {
    const Scan scan = RenderDepth(mesh, pose).ToScan(filter);
    fast.Insert(scan, InsertionMethod::kFast, 0.0);
    naive.Insert(scan, InsertionMethod::kNaive, 0.0);
    const Agreement agreement = testing::CompareClassification(fast.tree(), naive.tree());
    EXPECT_GT(agreement.union_cells, 10000u);
    EXPECT_GE(agreement.fraction(), 0.99) << agreement.same << " of " << agreement.union_cells;
  }
}

TEST(OccupancyMapTest, FastAgreesWithInsertPointCloudOnSimulatorFrames) {
  auto world = sim::testing::LoadBuildingWorld(SITENAV_SAMPLE_BUILDING);
  ASSERT_TRUE(world.ok()) << world.status();
  OccupancyMap fast(kRes, SensorModel{});
  OccupancyMap naive(kRes, SensorModel{});
  DepthFilter filter;
  filter.max_range_m = 5.0;
  const std::vector<Eigen::Isometry3d> views = sim::testing::CorridorViews(*world, 4, 0.88);
  ASSERT_EQ(views.size(), 4u);
  for (const Eigen::Isometry3d& pose : views) {
    const Scan scan = RenderDepth(world->mesh, pose, 640, 480, 79.0 * M_PI / 180.0).ToScan(filter);
    ASSERT_GT(scan.hit_points, 100000u);
    fast.Insert(scan, InsertionMethod::kFast, 0.0);
    naive.Insert(scan, InsertionMethod::kNaive, 0.0);
    const Agreement agreement = testing::CompareClassification(fast.tree(), naive.tree());
    EXPECT_GE(agreement.fraction(), 0.99) << agreement.same << " of " << agreement.union_cells;
  }
}

TEST(OccupancyMapTest, BatchUpdateEqualsOctomapUpdateNode) {
  // Random hits, misses and forced-free updates on a small block, applied in rounds both ways.
  internal::BatchOcTree batch(kRes);
  octomap::OcTree reference(kRes);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> coord(32768 - 12, 32768 + 12), op(0, 9);
  std::vector<uint64_t> updates, scratch;
  for (int round = 0; round < 30; ++round) {
    std::unordered_map<octomap::OcTreeKey, internal::VoxelOp, octomap::OcTreeKey::KeyHash> ops;
    for (int k = 0; k < 3000; ++k) {
      const int o = op(rng);
      ops[octomap::OcTreeKey(coord(rng), coord(rng), coord(rng))] =
          o < 4 ? internal::VoxelOp::kHit : (o < 9 ? internal::VoxelOp::kMiss : internal::VoxelOp::kSetFree);
    }
    updates.clear();
    for (const auto& [key, o] : ops) {
      updates.push_back(internal::Update(key, o));
      if (o == internal::VoxelOp::kSetFree) {
        reference.setNodeValue(key, reference.getClampingThresMinLog());
      } else {
        reference.updateNode(key, o == internal::VoxelOp::kHit);
      }
    }
    internal::SortUpdates(&updates, &scratch);
    batch.ApplySorted(updates);
  }
  ASSERT_EQ(batch.size(), reference.size());
  for (auto it = reference.begin_leafs(), end = reference.end_leafs(); it != end; ++it) {
    const octomap::OcTreeNode* node = batch.search(it.getKey(), it.getDepth());
    ASSERT_NE(node, nullptr);
    EXPECT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
  }
}

TEST(OccupancyMapTest, BatchDeleteTurnsVoxelsUnknownAndFreesEmptyBranches) {
  internal::BatchOcTree tree(kRes);
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> coord(30000, 36000);
  std::vector<octomap::OcTreeKey> keys;
  std::vector<uint64_t> updates, scratch;
  for (int k = 0; k < 2000; ++k) keys.emplace_back(coord(rng), coord(rng), coord(rng));
  std::sort(keys.begin(), keys.end(), [](const auto& a, const auto& b) {
    return internal::MortonCode(a) < internal::MortonCode(b);
  });
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  for (const auto& key : keys) updates.push_back(internal::Update(key, internal::VoxelOp::kHit));
  internal::SortUpdates(&updates, &scratch);
  tree.ApplySorted(updates);
  updates.clear();
  for (size_t k = 0; k < keys.size(); k += 2) updates.push_back(internal::Update(keys[k], internal::VoxelOp::kDelete));
  // Deleting what is not there changes nothing.
  updates.push_back(internal::Update(octomap::OcTreeKey(100, 100, 100), internal::VoxelOp::kDelete));
  internal::SortUpdates(&updates, &scratch);
  tree.ApplySorted(updates);
  for (size_t k = 0; k < keys.size(); ++k) {
    const octomap::OcTreeNode* node = tree.search(keys[k]);
    if (k % 2 == 0) {
      EXPECT_EQ(node, nullptr);
    } else {
      ASSERT_NE(node, nullptr);
      EXPECT_TRUE(tree.isNodeOccupied(node));
    }
  }
  updates.clear();
  for (size_t k = 1; k < keys.size(); k += 2) updates.push_back(internal::Update(keys[k], internal::VoxelOp::kDelete));
  internal::SortUpdates(&updates, &scratch);
  tree.ApplySorted(updates);
  EXPECT_EQ(tree.size(), 0u);
  EXPECT_EQ(tree.getRoot(), nullptr);
}

TEST(OccupancyMapTest, MortonCodesRoundTripAndFollowChildOrder) {
  const octomap::OcTreeKey key(40000, 1234, 65535);
  EXPECT_EQ(internal::KeyOfCode(internal::MortonCode(key)), key);
  // Child index at the deepest level: x is bit 0, y bit 1, z bit 2, as OcTree::computeChildIdx.
  EXPECT_EQ(internal::MortonCode(octomap::OcTreeKey(1, 0, 0)), 1u);
  EXPECT_EQ(internal::MortonCode(octomap::OcTreeKey(0, 1, 0)), 2u);
  EXPECT_EQ(internal::MortonCode(octomap::OcTreeKey(0, 0, 1)), 4u);
  EXPECT_EQ(internal::MortonCode(octomap::OcTreeKey(2, 0, 0)), 8u);
}

// The box seen from the origin, then the camera turns away: without decay the box stays; with decay it
// goes unknown, while what the camera keeps seeing stays.
TEST(OccupancyMapTest, DecayClearsARemovedObstacle) {
  WorldMesh with_box = FloorMesh();
  AddBlock(&with_box, {1.0f, -0.2f, 0}, {1.4f, 0.2f, 0.5f}, kWall);
  const WorldMesh without_box = FloorMesh();
  DepthFilter filter;
  const Scan seen = RenderDepth(with_box, CameraAt({0, 0}, 0.8, 0.0, 0.3)).ToScan(filter);
  // Box removed; the robot looks the other way and never sees the spot again.
  const Scan away = RenderDepth(without_box, CameraAt({0, 0}, 0.8, M_PI, 0.3)).ToScan(filter);
  for (bool decay : {false, true}) {
    OccupancyMap map(kRes, SensorModel{});
    if (decay) map.set_occupied_decay(2.0);
    map.Insert(seen, InsertionMethod::kFast, 0.0);
    ASSERT_TRUE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
    const InsertionStats later = map.Insert(away, InsertionMethod::kFast, 5.0);
    const bool box_face = FaceOccupied(map.tree(), 1.0, 0.0, 0.3);
    if (decay) {
      EXPECT_FALSE(box_face);
      EXPECT_EQ(At(map.tree(), 1.025, 0.0, 0.3), Cell::kUnknown);
      EXPECT_NE(At(map.tree(), 1.2, 0.0, 0.475), Cell::kOccupied);  // the top
      EXPECT_NE(At(map.tree(), 1.2, 0.0, 0.525), Cell::kOccupied);
      EXPECT_GT(later.decayed_voxels, 50u);
      // The floor behind the robot was just hit: it stays.
      EXPECT_TRUE(At(map.tree(), -1.5, 0.0, -0.025) == Cell::kOccupied ||
                  At(map.tree(), -1.5, 0.0, 0.025) == Cell::kOccupied);
    } else {
      EXPECT_TRUE(box_face);
      EXPECT_EQ(later.decayed_voxels, 0u);
    }
  }
}

TEST(OccupancyMapTest, TraversabilityFreesTheRegionAndKeepsItFree) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {1.0f, -0.3f, 0}, {1.2f, 0.3f, 0.6f}, kWall);   // the "soft" obstacle
  AddBlock(&mesh, {3.0f, -5.0f, 0}, {3.2f, 5.0f, 2.5f}, kWall);   // a wall beyond d_clear
  const Eigen::Isometry3d pose = CameraAt({0, 0}, 0.8, 0.0, 0.2);
  const Scan scan = RenderDepth(mesh, pose).ToScan(DepthFilter{});
  OccupancyMap map(kRes, SensorModel{});
  for (int i = 0; i < 3; ++i) map.Insert(scan, InsertionMethod::kFast, i);
  ASSERT_TRUE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
  ASSERT_TRUE(FaceOccupied(map.tree(), 3.0, 0.0, 1.0));

  const ClearanceRegion region{pose.translation(), 1.5, std::nullopt};
  const uint64_t cleared = map.ApplyClearance("u1", region, /*keep_free=*/true);
  EXPECT_GT(cleared, 100u);
  EXPECT_EQ(map.ApplyClearance("u1", region, true), 0u);  // same id: nothing happens
  EXPECT_FALSE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
  EXPECT_EQ(At(map.tree(), 1.025, 0.0, 0.3), Cell::kFree);
  EXPECT_EQ(At(map.tree(), 0.5, 0.8, 0.1), Cell::kFree);  // unknown before, inside d_clear: free now
  // Later hits on the obstacle do not bring it back, for either method; the far wall is untouched.
  for (int i = 0; i < 5; ++i) {
    map.Insert(scan, i % 2 ? InsertionMethod::kNaive : InsertionMethod::kFast, 10.0 + i);
  }
  EXPECT_FALSE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
  EXPECT_EQ(At(map.tree(), 1.025, 0.0, 0.3), Cell::kFree);
  EXPECT_TRUE(FaceOccupied(map.tree(), 3.0, 0.0, 1.0));
  // Revoked: normal log-odds updates again, the obstacle comes back after a few hits.
  EXPECT_TRUE(map.Revoke("u1"));
  EXPECT_FALSE(map.Revoke("u1"));
  for (int i = 0; i < 4; ++i) map.Insert(scan, InsertionMethod::kFast, 20.0 + i);
  EXPECT_TRUE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
}

TEST(OccupancyMapTest, ClearanceWithLaterHitsOnlyClearsOnce) {
  WorldMesh mesh = FloorMesh();
  AddBlock(&mesh, {1.0f, -0.3f, 0}, {1.2f, 0.3f, 0.6f}, kWall);
  const Eigen::Isometry3d pose = CameraAt({0, 0}, 0.8, 0.0, 0.2);
  const Scan scan = RenderDepth(mesh, pose).ToScan(DepthFilter{});
  OccupancyMap map(kRes, SensorModel{});
  map.Insert(scan, InsertionMethod::kFast, 0);
  map.ApplyClearance("once", ClearanceRegion{pose.translation(), 1.5, std::nullopt}, /*keep_free=*/false);
  EXPECT_FALSE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
  EXPECT_EQ(At(map.tree(), 1.025, 0.0, 0.3), Cell::kFree);
  for (int i = 0; i < 4; ++i) map.Insert(scan, InsertionMethod::kFast, 1 + i);
  EXPECT_TRUE(FaceOccupied(map.tree(), 1.0, 0.0, 0.3));
}

TEST(OccupancyMapTest, SerializesReadableOctomapFiles) {
  OccupancyMap map(kRes, SensorModel{});
  map.Insert(RenderDepth(WallAndBox(), CameraAt({0, 0}, 0.8, 0.0, 0.25)).ToScan(DepthFilter{}), InsertionMethod::kFast,
             0.0);
  std::istringstream bt(map.Serialize(OctreeFormat::kBinary));
  octomap::OcTree read(0.1);
  ASSERT_TRUE(read.readBinary(bt));
  EXPECT_DOUBLE_EQ(read.getResolution(), kRes);
  EXPECT_EQ(read.getNumLeafNodes(), map.tree().getNumLeafNodes());
  std::istringstream ot(map.Serialize(OctreeFormat::kFull));
  std::unique_ptr<octomap::AbstractOcTree> full(octomap::AbstractOcTree::read(ot));
  ASSERT_NE(full, nullptr);
  EXPECT_EQ(full->getTreeType(), "OcTree");
  EXPECT_EQ(full->size(), map.tree().size());
}

}  // namespace
}  // namespace sitenav::mapping
