#include "services/orchestrator/detector.h"

#include <algorithm>
#include <array>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "opencv2/core.hpp"

namespace sitenav::orchestrator {
namespace {

absl::Status CheckRate(double rate, const std::string& field) {
  if (!(rate >= 0.0 && rate <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", rate, " is not a probability in [0, 1]"));
  }
  return absl::OkStatus();
}

absl::Status CheckRates(const v1::DetectorRates& rates, const std::string& field) {
  absl::Status status = CheckRate(rates.miss_rate(), field + ".miss_rate");
  if (!status.ok()) return status;
  return CheckRate(rates.false_positive_rate(), field + ".false_positive_rate");
}

// Seed 001's confidence thresholds.
constexpr double kCocoThreshold = 0.8;
constexpr double kOtherThreshold = 0.4;
// A box matches a visible instance whose box it overlaps at least this much (intersection over union).
constexpr double kMatchIou = 0.3;
// The depth a box is placed at: this quantile of the returns inside it (the nearest, robust to a few
// stray pixels).
constexpr double kDepthQuantile = 0.05;

constexpr std::array<const char*, 80> kCocoCategories = {
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat", "traffic light",
    "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog", "horse", "sheep", "cow",
    "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee",
    "skis", "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard", "surfboard",
    "tennis racket", "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch",
    "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase", "scissors",
    "teddy bear", "hair drier", "toothbrush"};

double Iou(const v1::PixelBox& a, const v1::PixelBox& b) {
  const double w = std::max(0.0, double(std::min(a.x_max_px(), b.x_max_px())) - std::max(a.x_min_px(), b.x_min_px()));
  const double h = std::max(0.0, double(std::min(a.y_max_px(), b.y_max_px())) - std::max(a.y_min_px(), b.y_min_px()));
  auto area = [](const v1::PixelBox& p) {
    return std::max(0.0, double(p.x_max_px()) - p.x_min_px()) * std::max(0.0, double(p.y_max_px()) - p.y_min_px());
  };
  const double inter = w * h, uni = area(a) + area(b) - inter;
  return uni > 0 ? inter / uni : 0.0;
}

// The kDepthQuantile of the depth returns inside `box` (in the pixels of an image `image_w` x `image_h`),
// in metres; 0 when there is none.
double NearestDepthIn(const cv::Mat& depth_m, const v1::PixelBox& box, uint32_t image_w, uint32_t image_h) {
  if (depth_m.empty() || image_w == 0 || image_h == 0) return 0.0;
  const double sx = double(depth_m.cols) / image_w, sy = double(depth_m.rows) / image_h;
  const int x0 = std::clamp(int(box.x_min_px() * sx), 0, depth_m.cols), x1 = std::clamp(int(box.x_max_px() * sx), 0, depth_m.cols);
  const int y0 = std::clamp(int(box.y_min_px() * sy), 0, depth_m.rows), y1 = std::clamp(int(box.y_max_px() * sy), 0, depth_m.rows);
  std::vector<float> returns;
  for (int r = y0; r < y1; ++r) {
    const float* row = depth_m.ptr<float>(r);
    for (int c = x0; c < x1; ++c) {
      if (row[c] > 0) returns.push_back(row[c]);
    }
  }
  if (returns.empty()) return 0.0;
  const size_t k = static_cast<size_t>(kDepthQuantile * double(returns.size() - 1));
  std::nth_element(returns.begin(), returns.begin() + k, returns.end());
  return returns[k];
}

}  // namespace

absl::Status ValidateDetectorConfig(const v1::DetectorConfig& config) {
  if (!v1::DetectorKind_IsValid(config.kind())) {
    return absl::InvalidArgumentError(absl::StrCat("agent.detector.kind: ", config.kind(), " is not a DetectorKind"));
  }
  absl::Status status = CheckRates(config.rates(), "agent.detector.rates");
  if (!status.ok()) return status;
  for (const auto& [category, rates] : config.category_rates()) {
    status = CheckRates(rates, absl::StrCat("agent.detector.category_rates[\"", category, "\"]"));
    if (!status.ok()) return status;
  }
  if (config.has_coco_threshold()) {
    SITENAV_RETURN_IF_ERROR(CheckRate(config.coco_threshold(), "agent.detector.coco_threshold"));
  }
  if (config.has_other_threshold()) {
    SITENAV_RETURN_IF_ERROR(CheckRate(config.other_threshold(), "agent.detector.other_threshold"));
  }
  return absl::OkStatus();
}

bool SameCategory(const std::string& a, const std::string& b) { return absl::EqualsIgnoreCase(a, b); }

bool IsCocoCategory(const std::string& category) {
  return std::any_of(kCocoCategories.begin(), kCocoCategories.end(),
                     [&](const char* c) { return absl::EqualsIgnoreCase(c, category); });
}

TargetDetector::TargetDetector(const v1::DetectorConfig& config, std::string target_category)
    : target_(std::move(target_category)) {
  if (config.has_min_pixel_count()) min_pixel_count_ = config.min_pixel_count();
}

bool TargetDetector::Detectable(const v1::VisibleInstance& instance) const {
  return instance.pixel_count() >= min_pixel_count_ && SameCategory(instance.category(), target_);
}

SimulatedDetector::SimulatedDetector(const v1::DetectorConfig& config, std::string target_category, uint64_t seed,
                                     std::vector<std::string> confusable)
    : TargetDetector(config, std::move(target_category)),
      confusable_(std::move(confusable)),
      // A fixed odd constant keeps the detector's stream apart from other users of the episode seed.
      rng_(seed ^ 0x9E3779B97F4A7C15ull) {
  const v1::DetectorRates* rates = &config.rates();
  for (const auto& [category, r] : config.category_rates()) {
    if (SameCategory(category, target())) rates = &r;
  }
  miss_rate_ = rates->miss_rate();
  false_positive_rate_ = rates->false_positive_rate();
}

double SimulatedDetector::Uniform() {
  // 53 random bits: the same sequence on every standard library, unlike uniform_real_distribution.
  return static_cast<double>(rng_() >> 11) * 0x1.0p-53;
}

bool SimulatedDetector::Confusable(const std::string& category) const {
  if (SameCategory(category, target())) return false;
  if (confusable_.empty()) return true;
  return std::any_of(confusable_.begin(), confusable_.end(),
                     [&](const std::string& c) { return SameCategory(c, category); });
}

std::vector<TargetDetection> SimulatedDetector::Detect(const v1::FrameGroundTruth& frame) {
  std::vector<TargetDetection> out;
  std::vector<const v1::VisibleInstance*> decoys;
  for (const v1::VisibleInstance& v : frame.visible()) {
    if (v.pixel_count() < min_pixel_count()) continue;
    if (SameCategory(v.category(), target())) {
      if (Uniform() >= miss_rate_) out.push_back({v, false});
    } else if (Confusable(v.category())) {
      decoys.push_back(&v);
    }
  }
  if (!decoys.empty() && Uniform() < false_positive_rate_) {
    const size_t i = std::min(decoys.size() - 1, static_cast<size_t>(Uniform() * static_cast<double>(decoys.size())));
    out.push_back({*decoys[i], true});
  }
  return out;
}

absl::StatusOr<std::vector<TargetDetection>> SimulatedDetector::Detect(const v1::CameraFrame&,
                                                                       const v1::FrameGroundTruth& truth) {
  return Detect(truth);
}

VlmDetector::VlmDetector(const v1::DetectorConfig& config, std::string target_category,
                         std::vector<v1::SemanticClass> classes, DetectTargetCall call)
    : TargetDetector(config, std::move(target_category)), classes_(std::move(classes)), call_(std::move(call)) {
  min_confidence_ = IsCocoCategory(target()) ? (config.has_coco_threshold() ? config.coco_threshold() : kCocoThreshold)
                                             : (config.has_other_threshold() ? config.other_threshold() : kOtherThreshold);
}

std::vector<v1::Modality> VlmDetector::Modalities() const {
  return {v1::MODALITY_RGB, v1::MODALITY_SEMANTIC, v1::MODALITY_INSTANCE};
}

absl::StatusOr<std::vector<TargetDetection>> VlmDetector::Detect(const v1::CameraFrame& frame,
                                                                 const v1::FrameGroundTruth& truth) {
  if (!frame.has_rgb()) {
    return absl::FailedPreconditionError(
        absl::StrCat("frame.rgb: the VLM detector needs the colour image of camera ", frame.camera_name()));
  }
  cv::Mat depth_m;
  if (frame.has_depth()) {
    SITENAV_ASSIGN_OR_RETURN(depth_m, DepthToMetres(frame.depth(), "frame.depth"));
  }
  v1::DetectTargetRequest request;
  *request.mutable_image() = frame.rgb();
  request.set_target(target());
  request.set_min_confidence(min_confidence_);
  v1::CameraFrame* context = request.mutable_context()->mutable_latest_frame();
  *context = frame;
  context->clear_rgb();
  context->clear_depth();
  *request.mutable_context()->mutable_semantic_classes() = {classes_.begin(), classes_.end()};
  SITENAV_ASSIGN_OR_RETURN(const v1::DetectTargetResponse response, call_(request));
  const uint32_t w = frame.rgb().width_px() ? frame.rgb().width_px() : frame.intrinsics().width_px();
  const uint32_t h = frame.rgb().height_px() ? frame.rgb().height_px() : frame.intrinsics().height_px();
  std::vector<TargetDetection> out;
  for (const v1::Detection& d : response.detections()) {
    TargetDetection detection;
    const v1::VisibleInstance* match = nullptr;
    double best = kMatchIou;
    for (const v1::VisibleInstance& v : truth.visible()) {
      const double iou = Iou(d.box(), v.box());
      if (iou >= best) {
        best = iou;
        match = &v;
      }
    }
    if (match != nullptr) {
      detection.instance.set_instance_id(match->instance_id());
      detection.instance.set_class_id(match->class_id());
      detection.instance.set_category(match->category());
    } else {
      detection.instance.set_category(d.label());
    }
    detection.false_positive = match == nullptr || !SameCategory(match->category(), target());
    *detection.instance.mutable_box() = d.box();
    const v1::PixelBox& b = d.box();
    detection.instance.set_pixel_count((b.x_max_px() - std::min(b.x_min_px(), b.x_max_px())) *
                                       (b.y_max_px() - std::min(b.y_min_px(), b.y_max_px())));
    detection.instance.set_min_depth_m(NearestDepthIn(depth_m, b, w, h));
    out.push_back(std::move(detection));
  }
  std::stable_partition(out.begin(), out.end(), [](const TargetDetection& d) { return !d.false_positive; });
  return out;
}

absl::StatusOr<std::unique_ptr<TargetDetector>> MakeTargetDetector(const v1::DetectorConfig& config,
                                                                   const std::string& target_category, uint64_t seed,
                                                                   const std::vector<v1::SemanticClass>& classes,
                                                                   DetectTargetCall call) {
  SITENAV_RETURN_IF_ERROR(ValidateDetectorConfig(config));
  if (config.kind() == v1::DETECTOR_KIND_VLM) {
    if (!call) {
      return absl::FailedPreconditionError("agent.detector.kind: DETECTOR_KIND_VLM needs the VLM proxy (--vlm_addr)");
    }
    return std::make_unique<VlmDetector>(config, target_category, classes, std::move(call));
  }
  std::vector<std::string> objects;
  for (const v1::SemanticClass& c : classes) {
    if (c.is_object_category()) objects.push_back(c.name());
  }
  return std::make_unique<SimulatedDetector>(config, target_category, seed, std::move(objects));
}

}  // namespace sitenav::orchestrator
