// The simulated detector's rates over many frames, its pixel threshold, per-category overrides,
// determinism per seed and config validation; the VLM detector against a real sitenav-vlm (baseline
// backend, which answers DetectTarget from the semantic image): boxes matched to the ground truth,
// placed at the depth inside them, false positives, thresholds and errors naming the field.
#include "services/orchestrator/detector.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <thread>

#include "common/image_proto.h"
#include "grpcpp/client_context.h"
#include "grpcpp/create_channel.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "sitenav/v1/vlm.grpc.pb.h"
#include "tests/support/service_process.h"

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
  EXPECT_TRUE(ValidateDetectorConfig(config).ok());
  config.set_other_threshold(1.2);
  EXPECT_NE(ValidateDetectorConfig(config).message().find("agent.detector.other_threshold"), std::string::npos);
  config.Clear();
  config.set_kind(static_cast<v1::DetectorKind>(9));
  EXPECT_NE(ValidateDetectorConfig(config).message().find("agent.detector.kind"), std::string::npos);
}

TEST(MakeTargetDetectorTest, KindPicksTheDetector) {
  std::vector<v1::SemanticClass> classes(2);
  classes[0].set_class_id(1);
  classes[0].set_name("wall");
  classes[1].set_class_id(2);
  classes[1].set_name("oil barrel");
  classes[1].set_is_object_category(true);
  auto simulated = MakeTargetDetector(Rates(1.0, 1.0), "fire extinguisher", 1, classes, nullptr);
  ASSERT_TRUE(simulated.ok()) << simulated.status();
  auto detections = (*simulated)->Detect(v1::CameraFrame(), Frame());
  ASSERT_TRUE(detections.ok());
  ASSERT_EQ(detections->size(), 1u) << "the barrel, an object category of the world, is confusable";
  EXPECT_TRUE(detections->front().false_positive);
  EXPECT_TRUE((*simulated)->Modalities().empty());
  v1::DetectorConfig vlm;
  vlm.set_kind(v1::DETECTOR_KIND_VLM);
  const auto without_proxy = MakeTargetDetector(vlm, "fire extinguisher", 1, classes, nullptr);
  EXPECT_EQ(without_proxy.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(without_proxy.status().message().find("agent.detector.kind"), std::string::npos);
  EXPECT_EQ(MakeTargetDetector(Rates(3, 0), "rebar", 1, classes, nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(VlmDetectorTest, ThresholdsFollowSeed001) {
  EXPECT_TRUE(IsCocoCategory("Chair"));
  EXPECT_FALSE(IsCocoCategory("fire extinguisher"));
  v1::DetectorConfig config;
  config.set_kind(v1::DETECTOR_KIND_VLM);
  auto call = [](v1::DetectTargetRequest&) -> absl::StatusOr<v1::DetectTargetResponse> {
    return v1::DetectTargetResponse();
  };
  EXPECT_EQ(VlmDetector(config, "chair", {}, call).min_confidence(), 0.8);
  EXPECT_EQ(VlmDetector(config, "rebar", {}, call).min_confidence(), 0.4);
  config.set_other_threshold(0.25);
  config.set_coco_threshold(0.9);
  EXPECT_EQ(VlmDetector(config, "rebar", {}, call).min_confidence(), 0.25);
  EXPECT_EQ(VlmDetector(config, "chair", {}, call).min_confidence(), 0.9);
}

// A 64 x 48 frame: a fire extinguisher (class 7, instance 11) at 2 m in x 20-40, y 10-30, an oil barrel
// (class 8, instance 12) at 2.5 m in x 44-60, y 4-20, the rest a wall (class 1) at 4 m.
constexpr int kW = 64, kH = 48;

v1::Image Encoded(const cv::Mat& mat, v1::ImageEncoding encoding) {
  absl::StatusOr<v1::Image> image = MatToImage(mat, encoding);
  EXPECT_TRUE(image.ok()) << image.status();
  return image.ok() ? *image : v1::Image();
}

v1::CameraFrame SyntheticFrame() {
  cv::Mat rgb(kH, kW, CV_8UC3, cv::Scalar(120, 120, 120));
  cv::Mat semantic(kH, kW, CV_16UC1, cv::Scalar(1));
  cv::Mat instance(kH, kW, CV_32SC1, cv::Scalar(0));
  cv::Mat depth(kH, kW, CV_16UC1, cv::Scalar(4000));
  const cv::Rect extinguisher(20, 10, 20, 20), barrel(44, 4, 16, 16);
  semantic(extinguisher).setTo(7);
  instance(extinguisher).setTo(11);
  depth(extinguisher).setTo(2000);
  semantic(barrel).setTo(8);
  instance(barrel).setTo(12);
  depth(barrel).setTo(2500);
  v1::CameraFrame frame;
  frame.set_camera_name("rgbd");
  *frame.mutable_rgb() = Encoded(rgb, v1::IMAGE_ENCODING_RGB8);
  *frame.mutable_semantic() = Encoded(semantic, v1::IMAGE_ENCODING_LABEL_U16);
  *frame.mutable_instance() = Encoded(instance, v1::IMAGE_ENCODING_LABEL_U32);
  *frame.mutable_depth() = Encoded(depth, v1::IMAGE_ENCODING_DEPTH_U16_MM);
  v1::CameraIntrinsics* k = frame.mutable_intrinsics();
  k->set_width_px(kW);
  k->set_height_px(kH);
  k->set_fx_px(40);
  k->set_fy_px(40);
  k->set_cx_px(32);
  k->set_cy_px(24);
  return frame;
}

v1::VisibleInstance Visible(uint32_t id, const std::string& category, uint32_t x0, uint32_t y0, uint32_t x1,
                            uint32_t y1, double depth_m) {
  v1::VisibleInstance v = Instance(id, category, (x1 - x0) * (y1 - y0));
  v.mutable_box()->set_x_min_px(x0);
  v.mutable_box()->set_y_min_px(y0);
  v.mutable_box()->set_x_max_px(x1);
  v.mutable_box()->set_y_max_px(y1);
  v.set_min_depth_m(depth_m);
  return v;
}

v1::FrameGroundTruth SyntheticTruth() {
  v1::FrameGroundTruth truth;
  truth.set_camera_name("rgbd");
  *truth.add_visible() = Visible(11, "fire extinguisher", 20, 10, 40, 30, 2.0);
  *truth.add_visible() = Visible(12, "oil barrel", 44, 4, 60, 20, 2.5);
  return truth;
}

std::vector<v1::SemanticClass> SyntheticClasses() {
  std::vector<v1::SemanticClass> classes(3);
  classes[0].set_class_id(1);
  classes[0].set_name("wall");
  classes[1].set_class_id(7);
  classes[1].set_name("Fire_Extinguisher");
  classes[1].set_is_object_category(true);
  classes[2].set_class_id(8);
  classes[2].set_name("oil barrel");
  classes[2].set_is_object_category(true);
  return classes;
}

class VlmDetectorProxyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    vlm_ = new sitenav::testing::ServiceProcess();
    ASSERT_TRUE(vlm_->Start("sitenav-vlm").ok()) << vlm_->Stderr();
    // It serves before its backends are ready (UNAVAILABLE until then).
    auto stub = v1::VlmService::NewStub(grpc::CreateChannel(vlm_->grpc_address(), grpc::InsecureChannelCredentials()));
    grpc::Status status;
    for (int attempt = 0; attempt < 100; ++attempt) {
      grpc::ClientContext context;
      v1::ListVlmBackendsResponse response;
      status = stub->ListVlmBackends(&context, v1::ListVlmBackendsRequest(), &response);
      if (status.error_code() != grpc::StatusCode::UNAVAILABLE) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  static void TearDownTestSuite() { delete vlm_; }

  // Calls the proxy as the policy does, counting the calls and keeping the last answer.
  DetectTargetCall Call() {
    auto stub = std::shared_ptr<v1::VlmService::Stub>(
        v1::VlmService::NewStub(grpc::CreateChannel(vlm_->grpc_address(), grpc::InsecureChannelCredentials())));
    return [this, stub](v1::DetectTargetRequest& request) -> absl::StatusOr<v1::DetectTargetResponse> {
      ++calls_;
      last_request_ = request;
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
      v1::DetectTargetResponse response;
      const grpc::Status status = stub->DetectTarget(&context, request, &response);
      if (!status.ok()) return absl::UnavailableError(status.error_message());
      last_ = response;
      return response;
    };
  }

  static v1::DetectorConfig Vlm() {
    v1::DetectorConfig config;
    config.set_kind(v1::DETECTOR_KIND_VLM);
    return config;
  }

  static sitenav::testing::ServiceProcess* vlm_;
  int calls_ = 0;
  v1::DetectTargetRequest last_request_;
  v1::DetectTargetResponse last_;
};

sitenav::testing::ServiceProcess* VlmDetectorProxyTest::vlm_ = nullptr;

TEST_F(VlmDetectorProxyTest, BaselineFindsTheTargetAndPlacesItAtItsDepth) {
  VlmDetector detector(Vlm(), "fire extinguisher", SyntheticClasses(), Call());
  const auto detections = detector.Detect(SyntheticFrame(), SyntheticTruth());
  ASSERT_TRUE(detections.ok()) << detections.status();
  EXPECT_EQ(calls_, 1);
  EXPECT_EQ(last_.call().backend_kind(), v1::VLM_BACKEND_KIND_BASELINE);
  EXPECT_EQ(last_request_.min_confidence(), 0.4);
  EXPECT_FALSE(last_request_.context().latest_frame().has_rgb()) << "the image goes once, as the request's image";
  ASSERT_EQ(detections->size(), 1u) << "the barrel is not the target";
  const TargetDetection& d = detections->front();
  EXPECT_FALSE(d.false_positive);
  EXPECT_EQ(d.instance.instance_id(), 11u);
  EXPECT_EQ(d.instance.category(), "fire extinguisher");
  EXPECT_NEAR(d.instance.box().x_min_px(), 20, 1);
  EXPECT_NEAR(d.instance.box().x_max_px(), 40, 1);
  EXPECT_NEAR(d.instance.box().y_min_px(), 10, 1);
  EXPECT_NEAR(d.instance.box().y_max_px(), 30, 1);
  EXPECT_NEAR(d.instance.min_depth_m(), 2.0, 0.01);
  EXPECT_GE(d.instance.pixel_count(), 380u);
  const std::vector<v1::Modality> modalities = detector.Modalities();
  EXPECT_NE(std::find(modalities.begin(), modalities.end(), v1::MODALITY_SEMANTIC), modalities.end());
}

TEST_F(VlmDetectorProxyTest, BoxesWithoutAMatchingTargetInstanceAreFalsePositives) {
  // The ground truth says instance 12 is rebar: the proxy's "oil barrel" box is a confusion.
  v1::FrameGroundTruth truth = SyntheticTruth();
  truth.mutable_visible(1)->set_category("rebar");
  VlmDetector barrel(Vlm(), "oil barrel", SyntheticClasses(), Call());
  auto detections = barrel.Detect(SyntheticFrame(), truth);
  ASSERT_TRUE(detections.ok()) << detections.status();
  ASSERT_EQ(detections->size(), 1u);
  EXPECT_TRUE(detections->front().false_positive);
  EXPECT_NEAR(detections->front().instance.min_depth_m(), 2.5, 0.01);
  // Nothing of the ground truth under the box at all.
  truth.clear_visible();
  detections = barrel.Detect(SyntheticFrame(), truth);
  ASSERT_TRUE(detections.ok());
  ASSERT_EQ(detections->size(), 1u);
  EXPECT_TRUE(detections->front().false_positive);
  EXPECT_EQ(detections->front().instance.instance_id(), 0u);
}

TEST_F(VlmDetectorProxyTest, UnknownTargetFindsNothingAndMissingImagesAreErrors) {
  VlmDetector rebar(Vlm(), "rebar", SyntheticClasses(), Call());
  auto detections = rebar.Detect(SyntheticFrame(), SyntheticTruth());
  ASSERT_TRUE(detections.ok()) << detections.status();
  EXPECT_TRUE(detections->empty());
  EXPECT_EQ(calls_, 1) << "asked, and the baseline knows no such class";

  v1::CameraFrame no_rgb = SyntheticFrame();
  no_rgb.clear_rgb();
  detections = rebar.Detect(no_rgb, SyntheticTruth());
  EXPECT_EQ(detections.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(detections.status().message().find("frame.rgb"), std::string::npos) << detections.status();
  EXPECT_EQ(calls_, 1) << "not asked without an image";

  v1::CameraFrame bad_depth = SyntheticFrame();
  bad_depth.mutable_depth()->set_data("xx");
  detections = rebar.Detect(bad_depth, SyntheticTruth());
  EXPECT_EQ(detections.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(detections.status().message().find("frame.depth"), std::string::npos) << detections.status();

  // A proxy error is the detector's error.
  v1::CameraFrame bad_semantic = SyntheticFrame();
  bad_semantic.mutable_semantic()->set_width_px(7);
  VlmDetector extinguisher(Vlm(), "fire extinguisher", SyntheticClasses(), Call());
  detections = extinguisher.Detect(bad_semantic, SyntheticTruth());
  EXPECT_FALSE(detections.ok());
  EXPECT_NE(detections.status().message().find("context.latest_frame.semantic"), std::string::npos)
      << detections.status();
}

}  // namespace
}  // namespace sitenav::orchestrator
