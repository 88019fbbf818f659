// The object detectors of the object-search agents (agent.detector.kind), behind one interface,
// TargetDetector:
//   - SimulatedDetector (DETECTOR_KIND_SIMULATED, the default) reads the simulator's ground truth of a
//     frame (visible instances with their pixel counts) and reports the target category's instances with
//     a configurable miss rate, and now and then a visible non-target instance as the target with a
//     configurable false-positive rate (DetectorConfig). It stands in for the detector quality levels of
//     seed 001 (P2: YOLO/GroundingDINO + MobileSAM, P3: SAM3) without running a model.
//   - VlmDetector (DETECTOR_KIND_VLM) asks the VLM proxy's DetectTarget for the frame's RGB image (the
//     proxy's baseline backend answers from the semantic image in the structured context) and places each
//     box at the nearest depth inside it.
//
//   auto detector = MakeTargetDetector(agent.detector(), "fire extinguisher", spec.seed(), world_classes, call);
//   SITENAV_ASSIGN_OR_RETURN(auto detections, (*detector)->Detect(frame, step.ground_truth(0)));
//
// Simulated detector rates, per frame (ValidateDetectorConfig checks that they are probabilities):
//   - each visible target instance of at least min_pixel_count pixels is missed with miss_rate;
//   - when some visible non-target instance of a confusable category has at least min_pixel_count
//     pixels, with false_positive_rate one of them (uniformly) is reported as the target.
// category_rates are keyed by the target category (seed 001 table 2 varies them per target) and override
// `rates`. Deterministic: the same seed and frames give the same detections.
//
// VLM detector: detections below the confidence threshold (coco_threshold 0.8 for COCO categories,
// other_threshold 0.4 for others; seed 001) are dropped by the proxy. Each box is matched to the visible
// instance of the frame's ground truth it overlaps most (IoU >= 0.3), for evaluation and to follow one
// object across frames: a box matching no instance, or one of another category, is a false positive.
// Detectors are not thread-safe: one per episode.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_DETECTOR_H_
#define SITENAV_SERVICES_ORCHESTRATOR_DETECTOR_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "sitenav/v1/orchestrator.pb.h"
#include "sitenav/v1/sim.pb.h"
#include "sitenav/v1/vlm.pb.h"

namespace sitenav::orchestrator {

// One detection the agent receives: the instance it points at (box, pixels, nearest depth) and, for
// evaluation only, whether it is a non-target reported as the target.
struct TargetDetection {
  v1::VisibleInstance instance;
  bool false_positive = false;
};

// INVALID_ARGUMENT naming the field when a rate or threshold is not in [0, 1] or the kind is unknown.
absl::Status ValidateDetectorConfig(const v1::DetectorConfig& config);

// True when two category names denote the same category (case-insensitive).
bool SameCategory(const std::string& a, const std::string& b);

// True for the 80 COCO categories (seed 001 thresholds them at 0.8, others at 0.4).
bool IsCocoCategory(const std::string& category);

class TargetDetector {
 public:
  virtual ~TargetDetector() = default;

  // The detections of one frame (its images and the simulator's ground truth of it), true ones first.
  // Errors are those of the calls the detector makes.
  virtual absl::StatusOr<std::vector<TargetDetection>> Detect(const v1::CameraFrame& frame,
                                                              const v1::FrameGroundTruth& truth) = 0;
  // The images Detect reads from the frame besides depth (none for the simulated detector).
  virtual std::vector<v1::Modality> Modalities() const { return {}; }

  // Smallest detectable area, in pixels (default 100).
  uint32_t min_pixel_count() const { return min_pixel_count_; }
  // True when `instance` is a target instance the detector could see (large enough); for evaluation.
  bool Detectable(const v1::VisibleInstance& instance) const;
  const std::string& target() const { return target_; }

 protected:
  TargetDetector(const v1::DetectorConfig& config, std::string target_category);

 private:
  std::string target_;
  uint32_t min_pixel_count_ = 100;
};

class SimulatedDetector final : public TargetDetector {
 public:
  // `confusable`: categories a false positive may come from (the world's object categories); empty =
  // every category but the target.
  SimulatedDetector(const v1::DetectorConfig& config, std::string target_category, uint64_t seed,
                    std::vector<std::string> confusable = {});

  // The detections of one frame, true ones first.
  std::vector<TargetDetection> Detect(const v1::FrameGroundTruth& frame);
  absl::StatusOr<std::vector<TargetDetection>> Detect(const v1::CameraFrame& frame,
                                                      const v1::FrameGroundTruth& truth) override;

  double miss_rate() const { return miss_rate_; }
  double false_positive_rate() const { return false_positive_rate_; }

 private:
  double Uniform();  // in [0, 1)
  bool Confusable(const std::string& category) const;

  std::vector<std::string> confusable_;
  double miss_rate_ = 0.0;
  double false_positive_rate_ = 0.0;
  std::mt19937_64 rng_;
};

// Sends one DetectTarget request to the VLM proxy and returns its answer; the caller adds the deadline,
// cancellation, call options and call record (the object-search policy sends it through the episode).
using DetectTargetCall = std::function<absl::StatusOr<v1::DetectTargetResponse>(v1::DetectTargetRequest& request)>;

class VlmDetector final : public TargetDetector {
 public:
  // `classes`: what the frame's semantic ids mean (the world's classes), for the baseline backend.
  VlmDetector(const v1::DetectorConfig& config, std::string target_category, std::vector<v1::SemanticClass> classes,
              DetectTargetCall call);

  // FAILED_PRECONDITION naming frame.rgb when the frame has no colour image; INVALID_ARGUMENT naming
  // frame.depth for an undecodable depth image; the call's error otherwise.
  absl::StatusOr<std::vector<TargetDetection>> Detect(const v1::CameraFrame& frame,
                                                      const v1::FrameGroundTruth& truth) override;
  // RGB for the model; semantics and instances for the baseline backend's context.
  std::vector<v1::Modality> Modalities() const override;

  // The confidence threshold sent as min_confidence.
  double min_confidence() const { return min_confidence_; }

 private:
  std::vector<v1::SemanticClass> classes_;
  DetectTargetCall call_;
  double min_confidence_ = 0.4;
};

// The detector `config.kind` names for `target_category`. `classes`: the world's semantic classes (the
// simulated detector's confusable categories are its object categories); `call` reaches the VLM proxy
// (required for DETECTOR_KIND_VLM: FAILED_PRECONDITION naming agent.detector.kind without one).
absl::StatusOr<std::unique_ptr<TargetDetector>> MakeTargetDetector(const v1::DetectorConfig& config,
                                                                   const std::string& target_category, uint64_t seed,
                                                                   const std::vector<v1::SemanticClass>& classes,
                                                                   DetectTargetCall call);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_DETECTOR_H_
