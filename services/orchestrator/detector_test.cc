// The simulated detector's rates over many frames, its pixel threshold, per-category overrides,
// determinism per seed and config validation.
#include "services/orchestrator/detector.h"

#include "gtest/gtest.h"

namespace sitenav::orchestrator {
namespace {

v1::VisibleInstance Instance(uint32_t id, const std::string& category, uint32_t pixels) {
  v1::VisibleInstance v;
  v.set_instance_id(id);
  v.set_category(category);
  v.set_pixel_count(pixels);
  return v;
}

// A frame with one target (id 1) and one non-target (id 2) in view.
v1::FrameGroundTruth Frame(uint32_t target_pixels = 500, uint32_t other_pixels = 500) {
  v1::FrameGroundTruth frame;
  frame.set_camera_name("rgbd");
  *frame.add_visible() = Instance(1, "Fire Extinguisher", target_pixels);
  *frame.add_visible() = Instance(2, "oil barrel", other_pixels);
  return frame;
}

v1::DetectorConfig Rates(double miss, double fp) {
  v1::DetectorConfig config;
  config.mutable_rates()->set_miss_rate(miss);
  config.mutable_rates()->set_false_positive_rate(fp);
  return config;
}

struct Counts {
  int hits = 0, false_positives = 0;
};

Counts CountDetections(SimulatedDetector& detector, const v1::FrameGroundTruth& frame, int frames) {
  Counts c;
  for (int i = 0; i < frames; ++i) {
    for (const TargetDetection& d : detector.Detect(frame)) {
      if (d.false_positive) {
        EXPECT_EQ(d.instance.instance_id(), 2u);
        ++c.false_positives;
      } else {
        EXPECT_EQ(d.instance.instance_id(), 1u);
        ++c.hits;
      }
    }
  }
  return c;
}

TEST(SimulatedDetectorTest, MissAndFalsePositiveRatesHoldOverManyFrames) {
  constexpr int kFrames = 20000;
  SimulatedDetector detector(Rates(0.3, 0.1), "fire extinguisher", 7);
  const Counts c = CountDetections(detector, Frame(), kFrames);
  // Binomial standard deviations are about 0.003 and 0.002: 0.015 is five of them.
  EXPECT_NEAR(c.hits / double(kFrames), 0.7, 0.015);
  EXPECT_NEAR(c.false_positives / double(kFrames), 0.1, 0.015);
}

TEST(SimulatedDetectorTest, PerfectAndBlindExtremes) {
  SimulatedDetector perfect(Rates(0.0, 0.0), "fire extinguisher", 1);
  Counts c = CountDetections(perfect, Frame(), 500);
  EXPECT_EQ(c.hits, 500);
  EXPECT_EQ(c.false_positives, 0);
  SimulatedDetector blind(Rates(1.0, 1.0), "fire extinguisher", 1);
  c = CountDetections(blind, Frame(), 500);
  EXPECT_EQ(c.hits, 0);
  EXPECT_EQ(c.false_positives, 500);
}

TEST(SimulatedDetectorTest, SmallInstancesAreNeverDetectedNorConfused) {
  v1::DetectorConfig config = Rates(0.0, 1.0);
  config.set_min_pixel_count(200);
  SimulatedDetector detector(config, "fire extinguisher", 3);
  EXPECT_TRUE(detector.Detect(Frame(199, 199)).empty());
  EXPECT_EQ(detector.Detect(Frame(200, 199)).size(), 1u);
  EXPECT_FALSE(detector.Detectable(Instance(1, "fire extinguisher", 199)));
  EXPECT_TRUE(detector.Detectable(Instance(1, "fire extinguisher", 200)));
  EXPECT_FALSE(detector.Detectable(Instance(2, "oil barrel", 5000)));
}

TEST(SimulatedDetectorTest, CategoryRatesOverrideTheDefault) {
  v1::DetectorConfig config = Rates(0.0, 0.0);
  (*config.mutable_category_rates())["FIRE EXTINGUISHER"].set_miss_rate(1.0);
  SimulatedDetector overridden(config, "fire extinguisher", 5);
  EXPECT_EQ(overridden.miss_rate(), 1.0);
  EXPECT_EQ(CountDetections(overridden, Frame(), 200).hits, 0);
  SimulatedDetector other(config, "oil barrel", 5);
  EXPECT_EQ(other.miss_rate(), 0.0) << "rates of another target category do not apply";
}

TEST(SimulatedDetectorTest, FalsePositivesComeOnlyFromConfusableCategories) {
  SimulatedDetector detector(Rates(1.0, 1.0), "fire extinguisher", 9, {"rebar"});
  EXPECT_TRUE(detector.Detect(Frame()).empty()) << "an oil barrel is not confusable here";
  SimulatedDetector barrels(Rates(1.0, 1.0), "fire extinguisher", 9, {"Oil Barrel"});
  EXPECT_EQ(barrels.Detect(Frame()).size(), 1u);
}

TEST(SimulatedDetectorTest, SameSeedSameDetections) {
  SimulatedDetector a(Rates(0.5, 0.5), "fire extinguisher", 42);
  SimulatedDetector b(Rates(0.5, 0.5), "fire extinguisher", 42);
  SimulatedDetector c(Rates(0.5, 0.5), "fire extinguisher", 43);
  int differ = 0;
  for (int i = 0; i < 200; ++i) {
    const auto da = a.Detect(Frame()), db = b.Detect(Frame()), dc = c.Detect(Frame());
    ASSERT_EQ(da.size(), db.size());
    for (size_t k = 0; k < da.size(); ++k) EXPECT_EQ(da[k].false_positive, db[k].false_positive);
    if (da.size() != dc.size()) ++differ;
  }
  EXPECT_GT(differ, 0) << "another seed gives another sequence";
}

TEST(SimulatedDetectorTest, ValidationNamesTheField) {
  EXPECT_TRUE(ValidateDetectorConfig(Rates(0.2, 0.1)).ok());
  const absl::Status bad = ValidateDetectorConfig(Rates(1.5, 0.0));
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("agent.detector.rates.miss_rate"), std::string::npos) << bad;
  v1::DetectorConfig config;
  (*config.mutable_category_rates())["rebar"].set_false_positive_rate(-0.1);
  EXPECT_NE(ValidateDetectorConfig(config).message().find("category_rates[\"rebar\"].false_positive_rate"),
            std::string::npos);
  config.Clear();
  config.set_kind(v1::DETECTOR_KIND_VLM);
  EXPECT_EQ(ValidateDetectorConfig(config).code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sitenav::orchestrator
