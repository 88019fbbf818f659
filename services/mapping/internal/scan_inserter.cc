#include "services/mapping/internal/scan_inserter.h"

#include <algorithm>
#include <limits>
#include <unordered_map>

namespace sitenav::mapping::internal {
namespace {

constexpr uint64_t kCodeMask = (uint64_t{1} << 48) - 1;
constexpr uint64_t kMissOp = static_cast<uint64_t>(VoxelOp::kMiss) << 56;
// The Morton code bits of each axis.
constexpr uint64_t kAxisBits[3] = {0x249249249249ULL, 0x249249249249ULL << 1, 0x249249249249ULL << 2};
// Bounding boxes up to this many voxels use the dense scratch grid (1 byte each), larger ones a hash map.
constexpr uint64_t kDenseCellLimit = uint64_t{1} << 25;

constexpr uint8_t kHitFlag = 1;
constexpr uint8_t kFreeFlag = 2;
constexpr uint8_t kRayFlag = 4;
constexpr uint8_t kLastRayFlag = 8;
// Voxels in a row already marked by earlier rays after which a ray's walk stops (see Walk).
constexpr int kCoveredRun = 16;

uint64_t Spread(uint64_t x) {
  x &= 0xffff;
  x = (x | x << 16) & 0x0000ff0000ffULL;
  x = (x | x << 8) & 0x00f00f00f00fULL;
  x = (x | x << 4) & 0x0c30c30c30c3ULL;
  x = (x | x << 2) & 0x249249249249ULL;
  return x;
}

uint16_t Compact(uint64_t x) {
  x &= 0x249249249249ULL;
  x = (x ^ (x >> 2)) & 0x0c30c30c30c3ULL;
  x = (x ^ (x >> 4)) & 0x00f00f00f00fULL;
  x = (x ^ (x >> 8)) & 0x0000ff0000ffULL;
  x = (x ^ (x >> 16)) & 0xffffULL;
  return static_cast<uint16_t>(x);
}

// Cells of the scan's bounding box, one byte each, reset to 0 after every scan.
class DenseCells {
 public:
  DenseCells(std::vector<uint8_t>* data, const octomap::OcTreeKey& lo, const octomap::OcTreeKey& hi) : lo_(lo) {
    sx_ = size_t{hi[0]} - lo[0] + 1;
    sxy_ = sx_ * (size_t{hi[1]} - lo[1] + 1);
    volume_ = sxy_ * (size_t{hi[2]} - lo[2] + 1);
    if (data->size() < volume_) data->resize(volume_, 0);
    data_ = data->data();
  }
  uint8_t& operator[](const octomap::OcTreeKey& k) {
    return data_[(k[0] - lo_[0]) + sx_ * (k[1] - lo_[1]) + sxy_ * (k[2] - lo_[2])];
  }
  // A cell that a ray walk moves one voxel at a time.
  struct Cursor {
    uint8_t* cell;
    const ptrdiff_t* stride;
    uint8_t& operator*() { return *cell; }
    void Step(int axis, int step) { cell += step * stride[axis]; }
  };
  Cursor At(const octomap::OcTreeKey& k) {
    stride_[0] = 1;
    stride_[1] = static_cast<ptrdiff_t>(sx_);
    stride_[2] = static_cast<ptrdiff_t>(sxy_);
    return Cursor{&(*this)[k], stride_};
  }
  // Zeroes the cells `updates` name (a scan touches no others), or the whole box when that is cheaper.
  void Clear(const std::vector<uint64_t>& updates) {
    if (updates.size() * 16 >= volume_) {
      std::fill(data_, data_ + volume_, uint8_t{0});
      return;
    }
    for (uint64_t u : updates) (*this)[KeyOfCode(u)] = 0;
  }

 private:
  octomap::OcTreeKey lo_;
  size_t sx_ = 0, sxy_ = 0, volume_ = 0;
  ptrdiff_t stride_[3] = {0, 0, 0};
  uint8_t* data_ = nullptr;
};

class HashCells {
 public:
  uint8_t& operator[](const octomap::OcTreeKey& k) { return cells_[MortonCode(k)]; }
  struct Cursor {
    HashCells* cells;
    octomap::OcTreeKey key;
    uint8_t& operator*() { return (*cells)[key]; }
    void Step(int axis, int step) { key[axis] = static_cast<octomap::key_type>(key[axis] + step); }
  };
  Cursor At(const octomap::OcTreeKey& k) { return Cursor{this, k}; }
  void Clear(const std::vector<uint64_t>&) { cells_.clear(); }

 private:
  std::unordered_map<uint64_t, uint8_t> cells_;
};

}  // namespace

uint64_t MortonCode(const octomap::OcTreeKey& key) {
  return Spread(key[0]) | (Spread(key[1]) << 1) | (Spread(key[2]) << 2);
}

octomap::OcTreeKey KeyOfCode(uint64_t code) {
  return octomap::OcTreeKey(Compact(code), Compact(code >> 1), Compact(code >> 2));
}

void SortUpdates(std::vector<uint64_t>* updates, std::vector<uint64_t>* scratch) {
  if (updates->size() < 1024) {
    std::sort(updates->begin(), updates->end(),
              [](uint64_t a, uint64_t b) { return (a & kCodeMask) < (b & kCodeMask); });
    return;
  }
  // Only the code bits that differ somewhere need sorting (a scan's box spans a few hundred voxels per
  // axis: ~27 bits); they are split into as few digits of at most 16 bits as cover them.
  const uint64_t first = (*updates)[0] & kCodeMask;
  uint64_t differ = 0;
  for (uint64_t u : *updates) differ |= (u ^ first) & kCodeMask;
  if (differ == 0) return;
  int bits = 64;
  while (!(differ >> (bits - 1))) --bits;
  const int passes = (bits + 15) / 16;
  const int digit = (bits + passes - 1) / passes;
  const uint64_t digit_mask = (uint64_t{1} << digit) - 1;
  scratch->resize(updates->size());
  std::vector<uint32_t> counts(size_t{1} << digit);
  uint64_t* from = updates->data();
  uint64_t* to = scratch->data();
  const size_t n = updates->size();
  for (int pass = 0; pass < passes; ++pass) {
    const int shift = digit * pass;
    std::fill(counts.begin(), counts.end(), 0);
    for (size_t i = 0; i < n; ++i) ++counts[(from[i] >> shift) & digit_mask];
    uint32_t sum = 0;
    for (uint32_t& c : counts) {
      const uint32_t here = c;
      c = sum;
      sum += here;
    }
    for (size_t i = 0; i < n; ++i) to[counts[(from[i] >> shift) & digit_mask]++] = from[i];
    std::swap(from, to);
  }
  // An odd number of passes leaves the sorted data in the scratch buffer.
  if (passes % 2 == 1) updates->swap(*scratch);
}

void BatchOcTree::ApplySorted(const std::vector<uint64_t>& updates) {
  if (updates.empty()) return;
  bool created = false;
  if (root == nullptr) {
    if (std::all_of(updates.begin(), updates.end(), [](uint64_t u) { return OpOf(u) == VoxelOp::kDelete; })) return;
    root = new octomap::OcTreeNode();
    ++tree_size;
    size_changed = true;
    created = true;
  }
  if (ApplyRecurs(root, created, 0, updates.data(), updates.data() + updates.size())) clear();
}

void BatchOcTree::DeleteEmptyChild(octomap::OcTreeNode* node, unsigned pos, unsigned child_depth) {
  octomap::OcTreeNode* child = getNodeChild(node, pos);
  if (child_depth < tree_depth) {
    // An inner node whose children were all deleted still holds its child array: refilling and pruning
    // it frees the array through the public API.
    expandNode(child);
    pruneNode(child);
  }
  deleteNodeChild(node, pos);
}

bool BatchOcTree::ApplyRecurs(octomap::OcTreeNode* node, bool just_created, unsigned depth, const uint64_t* begin,
                              const uint64_t* end) {
  if (depth == tree_depth) {
    // One update per key: this leaf's.
    switch (OpOf(*begin)) {
      case VoxelOp::kHit: updateNodeLogOdds(node, prob_hit_log); break;
      case VoxelOp::kMiss: updateNodeLogOdds(node, prob_miss_log); break;
      case VoxelOp::kSetFree: node->setLogOdds(clamping_thres_min); break;
      case VoxelOp::kDelete: return true;
    }
    return false;
  }
  if (!nodeHasChildren(node) && !just_created) {
    // A pruned leaf: nothing to do when every update would leave it at its clamping value (OctoMap's early
    // abort in updateNode), else expand it as updateNodeRecurs does.
    const float value = node->getLogOdds();
    const bool no_op = std::all_of(begin, end, [&](uint64_t u) {
      switch (OpOf(u)) {
        case VoxelOp::kHit: return value >= clamping_thres_max;
        case VoxelOp::kMiss: return value <= clamping_thres_min;
        case VoxelOp::kSetFree: return value == clamping_thres_min;
        case VoxelOp::kDelete: return false;
      }
      return false;
    });
    if (no_op) return false;
    expandNode(node);
  }
  const unsigned shift = 3 * (tree_depth - 1 - depth);
  for (const uint64_t* run = begin; run != end;) {
    const unsigned pos = (*run >> shift) & 7;
    // The codes are sorted and share the bits above `shift`: the run of child `pos` ends at the first code
    // whose child digit is larger (a binary search on long runs, near the root).
    const uint64_t* run_end;
    if (end - run > 32) {
      run_end = std::partition_point(run, end, [&](uint64_t u) { return ((u >> shift) & 7) == pos; });
    } else {
      run_end = run + 1;
      while (run_end != end && ((*run_end >> shift) & 7) == pos) ++run_end;
    }
    bool created = false;
    if (!nodeChildExists(node, pos)) {
      if (std::all_of(run, run_end, [](uint64_t u) { return OpOf(u) == VoxelOp::kDelete; })) {
        run = run_end;  // nothing there to delete
        continue;
      }
      createNodeChild(node, pos);
      created = true;
    }
    if (ApplyRecurs(getNodeChild(node, pos), created, depth + 1, run, run_end)) DeleteEmptyChild(node, pos, depth + 1);
    run = run_end;
  }
  if (!nodeHasChildren(node)) return true;
  if (!pruneNode(node)) node->updateOccupancyChildren();
  return false;
}

void ScanInserter::ComputeUpdates(const octomap::OcTree& tree, const Scan& scan, std::vector<uint64_t>* updates,
                                  std::vector<octomap::OcTreeKey>* hits) {
  rays_.clear();
  updates->clear();
  hits->clear();
  origin_ = octomap::point3d(static_cast<float>(scan.origin.x()), static_cast<float>(scan.origin.y()),
                             static_cast<float>(scan.origin.z()));
  octomap::OcTreeKey origin_key;
  if (!tree.coordToKeyChecked(origin_, origin_key)) return;
  octomap::OcTreeKey lo = origin_key, hi = origin_key;
  const double max_range = scan.max_range_m;
  rays_.reserve(scan.points.size());
  for (size_t i = 0; i < scan.points.size(); ++i) {
    const octomap::point3d& p = scan.points[i];
    const octomap::point3d d = p - origin_;
    const bool hit = max_range < 0.0 || d.norm() <= max_range;
    // As computeUpdate: a ray longer than max range is cut there and only clears space.
    const octomap::point3d end = hit ? p : origin_ + d.normalized() * static_cast<float>(max_range);
    octomap::OcTreeKey key;
    if (!tree.coordToKeyChecked(end, key)) continue;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], key[a]);
      hi[a] = std::max(hi[a], key[a]);
    }
    rays_.push_back({key, end, hit});
  }
  // One voxel of margin: a ray's DDA may round past its end voxel before it stops.
  for (int a = 0; a < 3; ++a) {
    lo[a] = static_cast<octomap::key_type>(std::max(1, int{lo[a]}) - 1);
    hi[a] = static_cast<octomap::key_type>(std::min(0xfffe, int{hi[a]}) + 1);
  }
  const uint64_t volume = (uint64_t{hi[0]} - lo[0] + 1) * (uint64_t{hi[1]} - lo[1] + 1) * (uint64_t{hi[2]} - lo[2] + 1);
  if (volume <= kDenseCellLimit) {
    DenseCells cells(&dense_, lo, hi);
    Walk(tree, cells, updates, hits);
  } else {
    HashCells cells;
    Walk(tree, cells, updates, hits);
  }
  SortUpdates(updates, &sort_scratch_);
}

template <typename Cells>
void ScanInserter::Walk(const octomap::OcTree& tree, Cells& cells, std::vector<uint64_t>* updates,
                        std::vector<octomap::OcTreeKey>* hits) {
  // Hits first (a hit wins over a miss). Two rays per distinct end voxel: to the first and to the last point
  // that fell in it (scan order is row order, so the two are spread across the voxel's bundle of rays).
  const size_t n = rays_.size();
  std::vector<uint8_t>& keep = keep_;
  keep.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const Ray& ray = rays_[i];
    uint8_t& cell = cells[ray.end_key];
    if (ray.hit && !(cell & kHitFlag)) {
      cell |= kHitFlag;
      hits->push_back(ray.end_key);
    }
    if (!(cell & kRayFlag)) {
      cell |= kRayFlag;
      keep[i] = 1;
    }
  }
  for (size_t i = n; i-- > 0;) {
    uint8_t& cell = cells[rays_[i].end_key];
    if (!(cell & kLastRayFlag)) {
      cell |= kLastRayFlag;
      keep[i] = 1;
    }
  }
  size_t kept = 0;
  for (size_t i = 0; i < n; ++i) {
    if (keep[i]) rays_[kept++] = rays_[i];
  }
  rays_.resize(kept);

  const double resolution = tree.getResolution();
  octomap::OcTreeKey origin_key;
  tree.coordToKeyChecked(origin_, origin_key);
  // Marks a cell free unless it is a hit or already free; false when it was covered already.
  auto mark_free = [&](uint8_t& cell, uint64_t code) {
    if (cell & (kHitFlag | kFreeFlag)) return false;
    cell |= kFreeFlag;
    updates->push_back(code | kMissOp);
    return true;
  };
  // The voxels of OcTreeBaseImpl::computeRayKeys (the origin voxel and every voxel crossed before the end
  // voxel), walked with the same DDA from the end back towards the origin; each axis takes exactly as many
  // steps as the keys differ, so the walk ends in the origin voxel whatever the rounding. Rays from one
  // origin converge: once a ray has crossed kCoveredRun voxels in a row that earlier rays marked, the rest
  // of its way lies in the cone those rays already filled, and the walk stops there. The walk carries the
  // cell's Morton code and steps it in place (dilated-integer addition on the axis' bits).
  bool any_ray = false;
  size_t marked = 0;  // in misses_
  for (const Ray& ray : rays_) {
    if (ray.end_key == origin_key) continue;
    any_ray = true;
    octomap::point3d direction = origin_ - ray.end;
    direction /= static_cast<float>(direction.norm());
    int step[3];
    int remaining = 0;
    int left[3];
    double t_max[3], t_delta[3];
    uint64_t dilated_step[3];  // +1 or -1 on the axis, in its Morton bits
    const octomap::OcTreeKey& key = ray.end_key;
    for (int a = 0; a < 3; ++a) {
      left[a] = std::abs(int{origin_key[a]} - int{key[a]});
      remaining += left[a];
      step[a] = origin_key[a] > key[a] ? 1 : (origin_key[a] < key[a] ? -1 : 0);
      dilated_step[a] = step[a] > 0 ? uint64_t{1} << a : kAxisBits[a];
      if (step[a] != 0 && direction(a) != 0.0f) {
        const double border = tree.keyToCoord(key[a]) + static_cast<float>(step[a] * resolution * 0.5);
        t_max[a] = (border - ray.end(a)) / direction(a);
        t_delta[a] = resolution / std::fabs(direction(a));
      } else {
        t_max[a] = t_delta[a] = std::numeric_limits<double>::max();
      }
    }
    auto cursor = cells.At(key);
    uint64_t code = MortonCode(key);
    int covered_run = 0;
    // Room for every cell the ray may mark: each step writes its update and counts it only when the cell
    // was not covered yet (no branch on the outcome, which follows no pattern the predictor could learn).
    if (misses_.size() < marked + remaining) misses_.resize(2 * (marked + remaining));
    uint64_t* const out = misses_.data();
    // The DDA state lives in registers: the axis is picked and stepped with selects, not indexed stores.
    double tx = t_max[0], ty = t_max[1], tz = t_max[2];
    int lx = left[0], ly = left[1], lz = left[2];
    while (--remaining > 0) {
      // The axis of the nearest border (ties as computeRayKeys breaks them).
      const int a01 = !(tx < ty);
      int a = (a01 ? ty : tx) < tz ? a01 : 2;
      if ((a == 0 ? lx : a == 1 ? ly : lz) == 0) {
        // Rounding: this axis is done, take the nearest other one that is not.
        const double t[3] = {tx, ty, tz};
        const int l[3] = {lx, ly, lz};
        a = -1;
        for (int b = 0; b < 3; ++b) {
          if (l[b] > 0 && (a < 0 || t[b] < t[a])) a = b;
        }
      }
      lx -= a == 0;
      ly -= a == 1;
      lz -= a == 2;
      tx += a == 0 ? t_delta[0] : 0.0;
      ty += a == 1 ? t_delta[1] : 0.0;
      tz += a == 2 ? t_delta[2] : 0.0;
      const uint64_t bits = kAxisBits[a];
      code = (((code | ~bits) + dilated_step[a]) & bits) | (code & ~bits);
      cursor.Step(a, step[a]);
      uint8_t& cell = *cursor;
      const int fresh = !(cell & (kHitFlag | kFreeFlag));
      cell |= kFreeFlag;  // harmless on a hit: a hit cell is never marked free
      out[marked] = code | kMissOp;
      marked += fresh;
      covered_run = (covered_run + 1) & (fresh - 1);  // 0 on a fresh cell
      if (covered_run >= kCoveredRun) break;
    }
  }
  updates->assign(misses_.begin(), misses_.begin() + marked);
  if (any_ray) mark_free(cells[origin_key], MortonCode(origin_key));
  for (const octomap::OcTreeKey& key : *hits) updates->push_back(Update(key, VoxelOp::kHit));
  // Leave the scratch grid zeroed for the next scan: every flagged cell is a ray end or a free cell.
  for (const Ray& ray : rays_) cells[ray.end_key] = 0;
  cells.Clear(*updates);
}

}  // namespace sitenav::mapping::internal
