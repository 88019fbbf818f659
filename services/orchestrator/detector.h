// The simulated object detector of the object-search agents: it reads the simulator's ground truth of a
// frame (visible instances with their pixel counts) and reports the target category's instances with a
// configurable miss rate, and now and then a visible non-target instance as the target with a configurable
// false-positive rate (DetectorConfig). It stands in for the detector quality levels of seed 001 (P2:
// YOLO/GroundingDINO + MobileSAM, P3: SAM3) without running a model.
//
//   SimulatedDetector detector(agent.detector(), "fire extinguisher", spec.seed(), object_categories);
//   for (const TargetDetection& d : detector.Detect(step.ground_truth(0))) { ... d.instance.box() ... }
//
// Rates, per frame (ValidateDetectorConfig checks that they are probabilities):
//   - each visible target instance of at least min_pixel_count pixels is missed with miss_rate;
//   - when some visible non-target instance of a confusable category has at least min_pixel_count
//     pixels, with false_positive_rate one of them (uniformly) is reported as the target.
// category_rates are keyed by the target category (seed 001 table 2 varies them per target) and override
// `rates`. Deterministic: the same seed and frames give the same detections. Not thread-safe.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_DETECTOR_H_
#define SITENAV_SERVICES_ORCHESTRATOR_DETECTOR_H_

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "sitenav/v1/orchestrator.pb.h"
#include "sitenav/v1/sim.pb.h"

namespace sitenav::orchestrator {

// One detection the agent receives: the instance it points at (box, pixels, nearest depth) and, for
// evaluation only, whether it is a non-target reported as the target.
struct TargetDetection {
  v1::VisibleInstance instance;
  bool false_positive = false;
};

// INVALID_ARGUMENT naming the field when a rate is not in [0, 1] or the kind is not SIMULATED.
absl::Status ValidateDetectorConfig(const v1::DetectorConfig& config);

// True when two category names denote the same category (case-insensitive).
bool SameCategory(const std::string& a, const std::string& b);

class SimulatedDetector {
 public:
  // `confusable`: categories a false positive may come from (the world's object categories); empty =
  // every category but the target.
  SimulatedDetector(const v1::DetectorConfig& config, std::string target_category, uint64_t seed,
                    std::vector<std::string> confusable = {});

  // The detections of one frame, true ones first.
  std::vector<TargetDetection> Detect(const v1::FrameGroundTruth& frame);

  // Smallest detectable area, in pixels (default 100).
  uint32_t min_pixel_count() const { return min_pixel_count_; }
  double miss_rate() const { return miss_rate_; }
  double false_positive_rate() const { return false_positive_rate_; }
  // True when `instance` is a target instance the detector could see (large enough).
  bool Detectable(const v1::VisibleInstance& instance) const;

 private:
  double Uniform();  // in [0, 1)
  bool Confusable(const std::string& category) const;

  std::string target_;
  std::vector<std::string> confusable_;
  double miss_rate_ = 0.0;
  double false_positive_rate_ = 0.0;
  uint32_t min_pixel_count_ = 100;
  std::mt19937_64 rng_;
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_DETECTOR_H_
