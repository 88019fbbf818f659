// The 3-D occupancy map of a session: an octomap::OcTree with octomap_server's sensor model, filled from
// scans by OctoMap's own insertPointCloud (kNaive) or by SiteNav's fast path (kFast: same occupied/free
// classification on >= 99% of the cells either marks, ~10-50x faster; internal/scan_inserter.h), with
// optional decay of stale occupied voxels and the modality-guided update of seed 002 eq. (4).
//
//   OccupancyMap map(0.05, SensorModel{});
//   map.Insert(scan, InsertionMethod::kFast, episode_time_s);
//   map.ApplyClearance("door-1", {camera_position, 1.5, std::nullopt}, /*keep_free=*/true);
//
// Not thread-safe: a session serialises its calls.
#ifndef SITENAV_SERVICES_MAPPING_OCCUPANCY_MAP_H_
#define SITENAV_SERVICES_MAPPING_OCCUPANCY_MAP_H_

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "octomap/OcTree.h"
#include "services/mapping/depth_scan.h"

namespace sitenav::mapping {

namespace internal {
class BatchOcTree;
class ScanInserter;
}  // namespace internal

// Probabilistic sensor model; the defaults are octomap_server's.
struct SensorModel {
  // Probability of occupancy integrated for a hit.
  double prob_hit = 0.7;
  // Probability of occupancy integrated for a miss (a voxel a ray crosses).
  double prob_miss = 0.4;
  // Clamping thresholds of the occupancy probability.
  double clamp_min = 0.12;
  double clamp_max = 0.97;
  // Above this probability a voxel counts as occupied.
  double occupancy_threshold = 0.5;
};

enum class InsertionMethod {
  // One ray per distinct end voxel, keys marked once per scan, one sorted batch update.
  kFast,
  // octomap::OcTree::insertPointCloud (one ray per point).
  kNaive,
};

struct InsertionStats {
  // Distinct voxels updated as hits and as misses (kFast; kNaive does not count them: 0).
  uint64_t hit_voxels = 0;
  uint64_t miss_voxels = 0;
  // Occupied voxels that decayed to unknown after this scan.
  uint64_t decayed_voxels = 0;
};

// The region of a traversability update: the voxels whose centre is within radius_m of centre, and inside
// box when one is given (seed 002 eq. 4: ||p_v - p_cam|| <= d_clear).
struct ClearanceRegion {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius_m = 0.0;
  std::optional<Eigen::AlignedBox3d> box;
  bool Contains(const Eigen::Vector3d& p) const;
};

enum class OctreeFormat { kBinary, kFull };

class OccupancyMap {
 public:
  OccupancyMap(double resolution_m, const SensorModel& model);
  ~OccupancyMap();
  OccupancyMap(const OccupancyMap&) = delete;
  OccupancyMap& operator=(const OccupancyMap&) = delete;

  // Occupied voxels not hit again for `decay_s` seconds of episode time are deleted (turn unknown) after
  // each insertion; nullopt (the default) = never.
  void set_occupied_decay(std::optional<double> decay_s) { decay_s_ = decay_s; }

  // Integrates a scan: hits at its points within max range, misses along the rays. Voxels of regions kept
  // free by ApplyClearance stay free whatever the scan says.
  InsertionStats Insert(const Scan& scan, InsertionMethod method, double episode_time_s);

  // Seed 002 eq. (4): every voxel of `region` becomes free (clamped minimum). With `keep_free`, later hits
  // in the region are ignored until Revoke(id). Returns the voxels that were unknown or occupied before.
  // Applying an id that is already active changes nothing and returns 0.
  uint64_t ApplyClearance(const std::string& id, const ClearanceRegion& region, bool keep_free);
  // Lets the region of `id` obey normal updates again; false when it was not active.
  bool Revoke(const std::string& id);
  bool IsApplied(const std::string& id) const { return clearances_.count(id) > 0; }
  // Updates applied and not revoked.
  size_t active_clearances() const;

  // Voxels in `region` (for size checks before ApplyClearance).
  uint64_t RegionVoxelCount(const ClearanceRegion& region) const;

  // Whether `p` lies inside the octree's key space.
  bool InBounds(const Eigen::Vector3d& p) const;

  // The file bytes of the tree in OctoMap's .bt (binary, maximum likelihood) or .ot (full) format.
  std::string Serialize(OctreeFormat format) const;

  const octomap::OcTree& tree() const;
  double resolution() const;
  const SensorModel& sensor_model() const { return model_; }

 private:
  // Voxel updates of `keys` applied in one sorted batch.
  void SetFree(const std::vector<octomap::OcTreeKey>& keys);
  std::vector<octomap::OcTreeKey> RegionKeys(const ClearanceRegion& region) const;
  uint64_t DecayStale(double now_s);

  SensorModel model_;
  std::unique_ptr<internal::BatchOcTree> tree_;
  std::unique_ptr<internal::ScanInserter> inserter_;
  std::vector<uint64_t> updates_;
  std::vector<octomap::OcTreeKey> hit_keys_;
  std::optional<double> decay_s_;
  // Episode time of the last hit of each voxel that was hit (only while decay is on).
  std::unordered_map<octomap::OcTreeKey, double, octomap::OcTreeKey::KeyHash> last_hit_s_;
  struct Clearance {
    ClearanceRegion region;
    bool keep_free = false;
    bool active = true;
  };
  // Every update id ever applied (ids are not reused: applying one again changes nothing).
  std::map<std::string, Clearance> clearances_;
};

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_OCCUPANCY_MAP_H_
