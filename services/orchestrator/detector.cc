#include "services/orchestrator/detector.h"

#include <algorithm>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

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

}  // namespace

absl::Status ValidateDetectorConfig(const v1::DetectorConfig& config) {
  if (config.kind() != v1::DETECTOR_KIND_UNSPECIFIED && config.kind() != v1::DETECTOR_KIND_SIMULATED) {
    return absl::InvalidArgumentError(absl::StrCat("agent.detector.kind: ", v1::DetectorKind_Name(config.kind()),
                                                   " is not supported by the object-search agents (SIMULATED is)"));
  }
  absl::Status status = CheckRates(config.rates(), "agent.detector.rates");
  if (!status.ok()) return status;
  for (const auto& [category, rates] : config.category_rates()) {
    status = CheckRates(rates, absl::StrCat("agent.detector.category_rates[\"", category, "\"]"));
    if (!status.ok()) return status;
  }
  return absl::OkStatus();
}

bool SameCategory(const std::string& a, const std::string& b) { return absl::EqualsIgnoreCase(a, b); }

SimulatedDetector::SimulatedDetector(const v1::DetectorConfig& config, std::string target_category, uint64_t seed,
                                     std::vector<std::string> confusable)
    : target_(std::move(target_category)),
      confusable_(std::move(confusable)),
      // A fixed odd constant keeps the detector's stream apart from other users of the episode seed.
      rng_(seed ^ 0x9E3779B97F4A7C15ull) {
  const v1::DetectorRates* rates = &config.rates();
  for (const auto& [category, r] : config.category_rates()) {
    if (SameCategory(category, target_)) rates = &r;
  }
  miss_rate_ = rates->miss_rate();
  false_positive_rate_ = rates->false_positive_rate();
  if (config.has_min_pixel_count()) min_pixel_count_ = config.min_pixel_count();
}

double SimulatedDetector::Uniform() {
  // 53 random bits: the same sequence on every standard library, unlike uniform_real_distribution.
  return static_cast<double>(rng_() >> 11) * 0x1.0p-53;
}

bool SimulatedDetector::Confusable(const std::string& category) const {
  if (SameCategory(category, target_)) return false;
  if (confusable_.empty()) return true;
  return std::any_of(confusable_.begin(), confusable_.end(),
                     [&](const std::string& c) { return SameCategory(c, category); });
}

bool SimulatedDetector::Detectable(const v1::VisibleInstance& instance) const {
  return instance.pixel_count() >= min_pixel_count_ && SameCategory(instance.category(), target_);
}

std::vector<TargetDetection> SimulatedDetector::Detect(const v1::FrameGroundTruth& frame) {
  std::vector<TargetDetection> out;
  std::vector<const v1::VisibleInstance*> decoys;
  for (const v1::VisibleInstance& v : frame.visible()) {
    if (v.pixel_count() < min_pixel_count_) continue;
    if (SameCategory(v.category(), target_)) {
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

}  // namespace sitenav::orchestrator
