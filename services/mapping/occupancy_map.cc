#include "services/mapping/occupancy_map.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "octomap/octomap_utils.h"
#include "services/mapping/internal/scan_inserter.h"

namespace sitenav::mapping {

using internal::BatchOcTree;
using internal::VoxelOp;

bool ClearanceRegion::Contains(const Eigen::Vector3d& p) const {
  return (p - centre).squaredNorm() <= radius_m * radius_m && (!box || box->contains(p));
}

OccupancyMap::OccupancyMap(double resolution_m, const SensorModel& model)
    : model_(model),
      tree_(std::make_unique<BatchOcTree>(resolution_m)),
      inserter_(std::make_unique<internal::ScanInserter>()) {
  tree_->setProbHit(model.prob_hit);
  tree_->setProbMiss(model.prob_miss);
  tree_->setClampingThresMin(model.clamp_min);
  tree_->setClampingThresMax(model.clamp_max);
  tree_->setOccupancyThres(model.occupancy_threshold);
}

OccupancyMap::~OccupancyMap() = default;

const octomap::OcTree& OccupancyMap::tree() const { return *tree_; }

double OccupancyMap::resolution() const { return tree_->getResolution(); }

bool OccupancyMap::InBounds(const Eigen::Vector3d& p) const {
  octomap::OcTreeKey key;
  return p.allFinite() && tree_->coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key);
}

InsertionStats OccupancyMap::Insert(const Scan& scan, InsertionMethod method, double episode_time_s) {
  InsertionStats stats;
  hit_keys_.clear();
  if (method == InsertionMethod::kNaive) {
    const octomap::point3d origin(scan.origin.x(), scan.origin.y(), scan.origin.z());
    tree_->insertPointCloud(scan.points, origin, scan.max_range_m, /*lazy_eval=*/false, /*discretize=*/false);
    if (decay_s_ || active_clearances() > 0) {
      // The scan's hit keys, for the bookkeeping below (insertPointCloud does not return them).
      octomap::KeySet hits;
      for (size_t i = 0; i < scan.points.size(); ++i) {
        octomap::OcTreeKey key;
        if ((scan.points[i] - origin).norm() <= scan.max_range_m && tree_->coordToKeyChecked(scan.points[i], key)) {
          hits.insert(key);
        }
      }
      hit_keys_.assign(hits.begin(), hits.end());
    }
  } else {
    inserter_->ComputeUpdates(*tree_, scan, &updates_, &hit_keys_);
    tree_->ApplySorted(updates_);
    stats.hit_voxels = hit_keys_.size();
    stats.miss_voxels = updates_.size() - hit_keys_.size();
  }
  // Seed 002 eq. (4): inside a region kept free, M(v) = M_free whatever the scan said.
  std::vector<octomap::OcTreeKey> forced_free;
  const bool any_kept_free = std::any_of(clearances_.begin(), clearances_.end(),
                                         [](const auto& c) { return c.second.active && c.second.keep_free; });
  for (const octomap::OcTreeKey& key : any_kept_free ? hit_keys_ : std::vector<octomap::OcTreeKey>{}) {
    const octomap::point3d c = tree_->keyToCoord(key);
    const Eigen::Vector3d p(c.x(), c.y(), c.z());
    for (const auto& [id, clearance] : clearances_) {
      if (clearance.active && clearance.keep_free && clearance.region.Contains(p)) {
        forced_free.push_back(key);
        break;
      }
    }
  }
  SetFree(forced_free);
  if (decay_s_) {
    for (const octomap::OcTreeKey& key : hit_keys_) last_hit_s_[key] = episode_time_s;
    stats.decayed_voxels = DecayStale(episode_time_s);
  }
  return stats;
}

uint64_t OccupancyMap::DecayStale(double now_s) {
  updates_.clear();
  for (auto it = last_hit_s_.begin(); it != last_hit_s_.end();) {
    const octomap::OcTreeNode* node = tree_->search(it->first);
    if (node == nullptr || !tree_->isNodeOccupied(node)) {
      // Cleared by misses (or already gone): nothing left to decay.
      it = last_hit_s_.erase(it);
    } else if (now_s - it->second > *decay_s_) {
      updates_.push_back(internal::Update(it->first, VoxelOp::kDelete));
      it = last_hit_s_.erase(it);
    } else {
      ++it;
    }
  }
  internal::SortUpdates(&updates_, &inserter_->sort_scratch());
  tree_->ApplySorted(updates_);
  return updates_.size();
}

void OccupancyMap::SetFree(const std::vector<octomap::OcTreeKey>& keys) {
  if (keys.empty()) return;
  updates_.clear();
  for (const octomap::OcTreeKey& key : keys) updates_.push_back(internal::Update(key, VoxelOp::kSetFree));
  internal::SortUpdates(&updates_, &inserter_->sort_scratch());
  tree_->ApplySorted(updates_);
}

std::vector<octomap::OcTreeKey> OccupancyMap::RegionKeys(const ClearanceRegion& region) const {
  std::vector<octomap::OcTreeKey> keys;
  Eigen::AlignedBox3d bounds(region.centre - Eigen::Vector3d::Constant(region.radius_m),
                             region.centre + Eigen::Vector3d::Constant(region.radius_m));
  if (region.box) bounds = bounds.intersection(*region.box);
  if (bounds.isEmpty() || !InBounds(bounds.min()) || !InBounds(bounds.max())) return keys;
  const octomap::OcTreeKey lo = tree_->coordToKey(bounds.min().x(), bounds.min().y(), bounds.min().z());
  const octomap::OcTreeKey hi = tree_->coordToKey(bounds.max().x(), bounds.max().y(), bounds.max().z());
  for (unsigned z = lo[2]; z <= hi[2]; ++z) {
    for (unsigned y = lo[1]; y <= hi[1]; ++y) {
      for (unsigned x = lo[0]; x <= hi[0]; ++x) {
        const octomap::OcTreeKey key(x, y, z);
        const octomap::point3d c = tree_->keyToCoord(key);
        if (region.Contains(Eigen::Vector3d(c.x(), c.y(), c.z()))) keys.push_back(key);
      }
    }
  }
  return keys;
}

uint64_t OccupancyMap::RegionVoxelCount(const ClearanceRegion& region) const {
  Eigen::AlignedBox3d bounds(region.centre - Eigen::Vector3d::Constant(region.radius_m),
                             region.centre + Eigen::Vector3d::Constant(region.radius_m));
  if (region.box) bounds = bounds.intersection(*region.box);
  if (bounds.isEmpty()) return 0;
  const Eigen::Vector3d cells = (bounds.sizes() / resolution()).array().ceil() + 1.0;
  return static_cast<uint64_t>(cells.prod());
}

uint64_t OccupancyMap::ApplyClearance(const std::string& id, const ClearanceRegion& region, bool keep_free) {
  if (clearances_.count(id) > 0) return 0;
  clearances_[id] = Clearance{region, keep_free, true};
  const std::vector<octomap::OcTreeKey> keys = RegionKeys(region);
  const float free_log_odds = tree_->getClampingThresMinLog();
  uint64_t turned_free = 0;
  for (const octomap::OcTreeKey& key : keys) {
    const octomap::OcTreeNode* node = tree_->search(key);
    if (node == nullptr || node->getLogOdds() > free_log_odds) ++turned_free;
  }
  SetFree(keys);
  return turned_free;
}

bool OccupancyMap::Revoke(const std::string& id) {
  auto it = clearances_.find(id);
  if (it == clearances_.end() || !it->second.active) return false;
  it->second.active = false;
  return true;
}

size_t OccupancyMap::active_clearances() const {
  return std::count_if(clearances_.begin(), clearances_.end(), [](const auto& c) { return c.second.active; });
}

std::string OccupancyMap::Serialize(OctreeFormat format) const {
  std::ostringstream out;
  if (format == OctreeFormat::kBinary) {
    tree_->writeBinaryConst(out);
  } else {
    tree_->write(out);
  }
  return out.str();
}

}  // namespace sitenav::mapping
