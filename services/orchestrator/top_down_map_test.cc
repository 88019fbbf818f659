// Top-down maps: storeys from elevations, drawing over a floor plan at its georeference, the blank
// canvas around the scene when there is none.
#include "services/orchestrator/top_down_map.h"

#include "common/image_proto.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"

namespace sitenav::orchestrator {
namespace {

v1::Point3 P(double x, double y, double z = 0) {
  v1::Point3 p;
  p.set_x_m(x);
  p.set_y_m(y);
  p.set_z_m(z);
  return p;
}

TopDownMapScene TwoStoreys() {
  TopDownMapScene scene;
  scene.storey_elevations_m = {0.0, 3.6};
  scene.trajectory = {P(1, 1), P(5, 1), P(5, 4, 1.8), P(5, 5, 3.6), P(8, 5, 3.6)};
  scene.goals = {P(8, 5, 3.6)};
  return scene;
}

TEST(TopDownMapTest, StoreysFollowElevations) {
  const TopDownMapScene scene = TwoStoreys();
  EXPECT_EQ(StoreyOf(scene, 0.0), 0);
  EXPECT_EQ(StoreyOf(scene, 1.8), 0);
  EXPECT_EQ(StoreyOf(scene, 3.3), 1);
  EXPECT_EQ(StoreysVisited(scene), (std::vector<int>{0, 1}));
  TopDownMapScene flat;
  flat.trajectory = {P(0, 0, 7)};
  EXPECT_EQ(StoreysVisited(flat), (std::vector<int>{0}));
}

TEST(TopDownMapTest, DrawsOverTheFloorPlanAtItsGeoreference) {
  // A 10 m x 10 m grey plan, 0.1 m per pixel, top-left corner at (0, 10).
  v1::TopDownImage plan;
  plan.set_storey_index(0);
  plan.mutable_geometry()->mutable_top_left()->set_y_m(10);
  plan.mutable_geometry()->set_resolution_m(0.1);
  auto png = MatToImage(cv::Mat(100, 100, CV_8UC1, cv::Scalar(255)), v1::IMAGE_ENCODING_PNG);
  ASSERT_TRUE(png.ok());
  *plan.mutable_image() = *png;
  auto map = DrawTopDownMap(TwoStoreys(), 0, &plan);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->storey_index(), 0);
  auto image = ImageToMat(map->image());
  ASSERT_TRUE(image.ok());
  ASSERT_EQ(image->cols, 100);
  ASSERT_EQ(image->type(), CV_8UC3);
  // The start (1, 1) is green: pixel column 10, row 90.
  const cv::Vec3b start = image->at<cv::Vec3b>(90, 10);
  EXPECT_GT(start[1], 120);
  EXPECT_LT(start[2], 100);
  // The trajectory along y = 1 is red at x = 3 m.
  const cv::Vec3b path = image->at<cv::Vec3b>(90, 30);
  EXPECT_GT(path[2], 150);
  EXPECT_LT(path[1], 120);
  // The goal is on the upper storey: nothing drawn at (8, 5) here.
  EXPECT_EQ(image->at<cv::Vec3b>(50, 80), cv::Vec3b(255, 255, 255));
  // ... and drawn there.
  auto upper = DrawTopDownMap(TwoStoreys(), 1, &plan);
  ASSERT_TRUE(upper.ok());
  auto upper_image = ImageToMat(upper->image());
  ASSERT_TRUE(upper_image.ok());
  EXPECT_GT(upper_image->at<cv::Vec3b>(50, 80)[2], 150);
}

TEST(TopDownMapTest, BlankCanvasCoversTheSceneWithAMargin) {
  auto map = DrawTopDownMap(TwoStoreys(), 0, nullptr, 0.1);
  ASSERT_TRUE(map.ok()) << map.status();
  const v1::GridGeometry& g = map->geometry();
  EXPECT_LE(g.top_left().x_m(), 1 - 2);
  EXPECT_GE(g.top_left().y_m(), 5 + 2);
  EXPECT_GE(g.width_cells() * g.resolution_m(), 7 + 4 - 0.1);
  auto image = ImageToMat(map->image());
  ASSERT_TRUE(image.ok());
  EXPECT_EQ(static_cast<uint32_t>(image->cols), g.width_cells());
  EXPECT_EQ(static_cast<uint32_t>(image->rows), g.height_cells());
}

TEST(TopDownMapTest, UndecodableFloorPlanIsAnError) {
  v1::TopDownImage plan;
  plan.mutable_geometry()->set_resolution_m(0.1);
  plan.mutable_image()->set_encoding(v1::IMAGE_ENCODING_PNG);
  plan.mutable_image()->set_data("not a png");
  EXPECT_EQ(DrawTopDownMap(TwoStoreys(), 0, &plan).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sitenav::orchestrator
