#include "services/bim_ingest/floor_plan.h"

#include <fstream>
#include <random>
#include <sstream>

#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "services/bim_ingest/step_reader.h"

namespace sitenav::bim {
namespace {

struct Loaded {
  BuildingModel model;
  SceneGraph graph;
};

Loaded Load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  auto step = StepFile::Parse(bytes.str());
  EXPECT_TRUE(step.ok()) << path << ": " << step.status();
  auto model = ReadBuildingModel(*step);
  EXPECT_TRUE(model.ok()) << model.status();
  SceneGraph graph = BuildSceneGraph(*model);
  return {std::move(*model), std::move(graph)};
}

cv::Mat Decode(const FloorPlan& plan) {
  cv::Mat bytes(1, static_cast<int>(plan.png.size()), CV_8UC1, const_cast<char*>(plan.png.data()));
  return cv::imdecode(bytes, cv::IMREAD_COLOR);
}

cv::Point Pixel(const FloorPlan& plan, const Eigen::Vector2d& p) {
  return {static_cast<int>(std::lround((p.x() - plan.origin_m.x()) / plan.metres_per_pixel)),
          static_cast<int>(std::lround((plan.origin_m.y() - p.y()) / plan.metres_per_pixel))};
}

int CountColour(const cv::Mat& image, const cv::Vec3b& lo, const cv::Vec3b& hi) {
  cv::Mat mask;
  cv::inRange(image, lo, hi, mask);
  return cv::countNonZero(mask);
}

TEST(FloorPlanTest, SampleBuildingPlansAreToScaleWithCodes) {
  Loaded b = Load(SITENAV_SAMPLE_BUILDING);
  std::mt19937 rng(7);
  for (int storey = 0; storey < 3; ++storey) {
    auto plan = RenderFloorPlan(b.model, b.graph, storey);
    ASSERT_TRUE(plan.ok()) << plan.status();
    cv::Mat image = Decode(*plan);
    ASSERT_FALSE(image.empty());
    EXPECT_EQ(image.cols, plan->width_px);
    EXPECT_EQ(image.rows, plan->height_px);
    EXPECT_DOUBLE_EQ(plan->metres_per_pixel, 0.04);
    // The building is 50 m wide with a 15 m wing: about 1250 x 675 px at 4 cm a pixel, plus margins.
    EXPECT_NEAR(image.cols, 50 / 0.04 + 48, 30);
    EXPECT_GT(CountColour(image, {0, 0, 170}, {80, 80, 255}), 200) << "red codes";
    EXPECT_GT(CountColour(image, {55, 55, 55}, {65, 65, 65}), 5000) << "walls";
    // Points inside each space show its shading: scale and origin are what the plan says.
    for (size_t i = 0; i < b.model.spaces.size(); ++i) {
      const Space& space = b.model.spaces[i];
      if (space.storey != storey) continue;
      const cv::Vec3b expected = b.graph.space_kinds[i] == SpaceKind::kHallway     ? cv::Vec3b(245, 228, 205)
                                 : b.graph.space_kinds[i] == SpaceKind::kStaircase ? cv::Vec3b(200, 240, 250)
                                                                                   : cv::Vec3b(225, 225, 225);
      Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
      for (const auto& polygon : space.solid.footprint.polygons) {
        for (const auto& v : polygon.outer) {
          lo = lo.cwiseMin(v);
          hi = hi.cwiseMax(v);
        }
      }
      int inside = 0;
      int shaded = 0;
      std::uniform_real_distribution<double> ux(lo.x(), hi.x()), uy(lo.y(), hi.y());
      for (int k = 0; k < 400 && inside < 60; ++k) {
        Eigen::Vector2d p(ux(rng), uy(rng));
        if (!space.solid.footprint.Contains(p)) continue;
        ++inside;
        cv::Point px = Pixel(*plan, p);
        ASSERT_TRUE(px.x >= 0 && px.y >= 0 && px.x < image.cols && px.y < image.rows);
        shaded += image.at<cv::Vec3b>(px) == expected ? 1 : 0;
      }
      ASSERT_GT(inside, 10) << b.graph.space_codes[i];
      // Columns, text and walls cover some of a space, stair treads much of a staircase; the rest shows
      // the shading.
      const int percent = b.graph.space_kinds[i] == SpaceKind::kStaircase ? 30 : 50;
      EXPECT_GE(shaded * 100, inside * percent) << b.graph.space_codes[i] << ": " << shaded << " of " << inside;
    }
  }
}

TEST(FloorPlanTest, EveryStoreyOfTheSharedFilesWithSpacesRenders) {
  for (const char* name : {"AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"}) {
    Loaded b = Load(std::string(SITENAV_IFC_DATA_DIR) + "/" + name);
    for (int storey = 0; storey < static_cast<int>(b.model.storeys.size()); ++storey) {
      bool has_space = false;
      for (const Space& s : b.model.spaces) has_space = has_space || s.storey == storey;
      if (!has_space) continue;
      auto plan = RenderFloorPlan(b.model, b.graph, storey);
      ASSERT_TRUE(plan.ok()) << name << " storey " << storey << ": " << plan.status();
      cv::Mat image = Decode(*plan);
      ASSERT_FALSE(image.empty());
      EXPECT_GT(CountColour(image, {0, 0, 170}, {80, 80, 255}), 50) << name << " storey " << storey;
      EXPECT_GT(CountColour(image, {55, 55, 55}, {65, 65, 65}), 500) << name << " storey " << storey;
    }
  }
}

TEST(FloorPlanTest, BadArgumentsAreErrorsAndHugeBuildingsAreScaledDown) {
  Loaded b = Load(SITENAV_SAMPLE_BUILDING);
  EXPECT_EQ(RenderFloorPlan(b.model, b.graph, 3).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RenderFloorPlan(b.model, b.graph, -1).status().code(), absl::StatusCode::kInvalidArgument);
  FloorPlanOptions options;
  options.metres_per_pixel = 0;
  EXPECT_FALSE(RenderFloorPlan(b.model, b.graph, 0, options).ok());
  options.metres_per_pixel = 0.001;  // 50 m would be 50000 px: capped at max_side_px
  options.max_side_px = 1000;
  auto plan = RenderFloorPlan(b.model, b.graph, 0, options);
  ASSERT_TRUE(plan.ok());
  EXPECT_LE(std::max(plan->width_px, plan->height_px), 1000);
  EXPECT_GT(plan->metres_per_pixel, 0.04);
}

}  // namespace
}  // namespace sitenav::bim
