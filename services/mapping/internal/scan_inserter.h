// Internals of the fast insertion path (services/mapping/occupancy_map.h); not part of the public API.
//
// OctoMap's insertPointCloud casts one ray per point and keeps the touched keys in hash sets, then
// descends the tree once per key. For a 640x480 frame that is ~300k rays and ~30M hash inserts. Here:
//   1. endpoints are de-duplicated per voxel and two rays are cast per distinct end voxel (to the first and
//      the last point that fell in it), which is what makes the result differ from OctoMap's: a few cells
//      that only some of a voxel's other rays graze stay unknown;
//   2. rays are walked (the same Amanatides-Woo DDA as OcTree::computeRayKeys, from the end back to the
//      sensor) in a dense scratch grid over the scan's bounding box, each cell marked once per scan: hits
//      first, so that a hit wins over a miss as in OccupancyOcTreeBase::computeUpdate; a walk stops once it
//      has crossed 16 voxels in a row that earlier rays marked (rays from one origin converge);
//      the walk carries the cell's Morton code (stepped by dilated-integer addition), keeps its DDA state
//      in registers and writes every step's update, counting it only for a fresh cell, so that the
//      unpredictable covered/fresh outcome costs no branch;
//   3. the touched keys are radix-sorted in Morton order (the octree's child order) over the code bits
//      that differ, and applied in one depth-first pass that visits every touched node once (child runs
//      found by binary search near the root), with OctoMap's update, clamping, expansion of pruned nodes
//      and pruning rules.
#ifndef SITENAV_SERVICES_MAPPING_INTERNAL_SCAN_INSERTER_H_
#define SITENAV_SERVICES_MAPPING_INTERNAL_SCAN_INSERTER_H_

#include <cstdint>
#include <vector>

#include "octomap/OcTree.h"
#include "services/mapping/depth_scan.h"

namespace sitenav::mapping::internal {

// What a sorted update does to its leaf. kDelete turns the voxel unknown (OcTree::deleteNode, which Debian's liboctomap cannot do for a voxel whose
// parent empties: it deletes the parent with its child array still allocated and fails an assertion).
enum class VoxelOp : uint8_t { kMiss = 0, kHit = 1, kSetFree = 2, kDelete = 3 };

// A Morton code (16 bits per axis, interleaved as OctoMap numbers children: x lowest) with the op in bits
// 56-57.
uint64_t MortonCode(const octomap::OcTreeKey& key);
octomap::OcTreeKey KeyOfCode(uint64_t code);
inline uint64_t Update(const octomap::OcTreeKey& key, VoxelOp op) {
  return MortonCode(key) | (static_cast<uint64_t>(op) << 56);
}
inline VoxelOp OpOf(uint64_t update) { return static_cast<VoxelOp>((update >> 56) & 3); }

// Sorts updates by their Morton code (stable LSD radix sort over the code bits that differ among them).
void SortUpdates(std::vector<uint64_t>* updates, std::vector<uint64_t>* scratch);

// An OcTree that applies a batch of updates in one pass. The file format and tree type stay OcTree's.
class BatchOcTree : public octomap::OcTree {
 public:
  using octomap::OcTree::OcTree;
  // `updates` sorted by SortUpdates, one per key.
  void ApplySorted(const std::vector<uint64_t>& updates);

 private:
  // True when the node is left without children (deleted below) and must go too.
  bool ApplyRecurs(octomap::OcTreeNode* node, bool just_created, unsigned depth, const uint64_t* begin,
                   const uint64_t* end);
  // Deletes the `pos` child of `node`, which has no children left (its child array freed first).
  void DeleteEmptyChild(octomap::OcTreeNode* node, unsigned pos, unsigned child_depth);
};

// Scratch state of the fast path, reused from scan to scan (one per map; not thread-safe).
class ScanInserter {
 public:
  // Fills `updates` (sorted, one per key) with the hits and misses of `scan` and `hits` with its hit keys.
  void ComputeUpdates(const octomap::OcTree& tree, const Scan& scan, std::vector<uint64_t>* updates,
                      std::vector<octomap::OcTreeKey>* hits);
  // Scratch space for SortUpdates.
  std::vector<uint64_t>& sort_scratch() { return sort_scratch_; }

 private:
  template <typename Cells>
  void Walk(const octomap::OcTree& tree, Cells& cells, std::vector<uint64_t>* updates,
            std::vector<octomap::OcTreeKey>* hits);

  struct Ray {
    octomap::OcTreeKey end_key;
    octomap::point3d end;
    bool hit;
  };
  std::vector<Ray> rays_;
  std::vector<uint8_t> keep_;
  std::vector<uint8_t> dense_;
  std::vector<uint64_t> misses_;  // the walk's miss updates; only grows
  std::vector<uint64_t> sort_scratch_;
  octomap::point3d origin_;
};

}  // namespace sitenav::mapping::internal

#endif  // SITENAV_SERVICES_MAPPING_INTERNAL_SCAN_INSERTER_H_
