#include "services/route_planner/cost_map.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "services/route_planner/grid_testing.h"

namespace sitenav::planner {
namespace {

// Nav2's formula written out again, independently of the library.
uint8_t ExpectedCost(double d, double inscribed, double inflation, double scaling) {
  if (d == 0) return 254;
  if (d <= inscribed) return 253;
  if (d > inflation) return 0;
  return static_cast<uint8_t>(252.0 * std::exp(-scaling * (d - inscribed)));
}

TEST(InflatedCostTest, FollowsNav2Formula) {
  InflationOptions options;
  options.inscribed_radius_m = 0.3;
  options.inflation_radius_m = 1.0;
  options.cost_scaling_factor_per_m = 2.5;
  EXPECT_EQ(InflatedCost(0.0, options), kLethalCost);
  EXPECT_EQ(InflatedCost(0.1, options), kInscribedCost);
  EXPECT_EQ(InflatedCost(0.3, options), kInscribedCost);
  EXPECT_EQ(InflatedCost(1.01, options), kFreeCost);
  for (double d = 0.31; d <= 1.0; d += 0.037) {
    EXPECT_EQ(InflatedCost(d, options), ExpectedCost(d, 0.3, 1.0, 2.5)) << d;
  }
  // 252 * exp(-2.5 * 0.4) = 92.7
  EXPECT_EQ(InflatedCost(0.7, options), 92);
}

TEST(InflatedCostTest, DefaultInflationRadiusIsInscribedPlus055) {
  InflationOptions options;
  options.inscribed_radius_m = 0.2;
  EXPECT_GT(InflatedCost(0.74, options), 0);
  EXPECT_EQ(InflatedCost(0.76, options), 0);
}

TEST(InflateTest, MatchesBruteForceDistancesOnRandomGrids) {
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    const double res = 0.05 + 0.01 * seed;
    CostMap grid = testing::RandomGrid(37, 23, 0.03, seed, res);
    InflationOptions options;
    options.inscribed_radius_m = 0.12 + 0.02 * seed;
    options.inflation_radius_m = 0.93;
    options.cost_scaling_factor_per_m = 4.0;
    const CostMap inflated = Inflate(grid, options);
    std::vector<std::pair<int, int>> lethal;
    for (int r = 0; r < grid.height(); ++r) {
      for (int c = 0; c < grid.width(); ++c) {
        if (grid.cost(c, r) == kLethalCost) lethal.push_back({c, r});
      }
    }
    ASSERT_FALSE(lethal.empty());
    for (int r = 0; r < grid.height(); ++r) {
      for (int c = 0; c < grid.width(); ++c) {
        double best = std::numeric_limits<double>::infinity();
        for (auto [lc, lr] : lethal) best = std::min(best, std::hypot(c - lc, r - lr) * res);
        EXPECT_NEAR(inflated.ObstacleDistanceM(grid.frame().Index(c, r)), best, 1e-4);
        const int expected = ExpectedCost(best, options.inscribed_radius_m, 0.93, 4.0);
        // Float rounding of the distance may move a cell across an integer boundary.
        EXPECT_NEAR(inflated.cost(c, r), expected, 1) << "seed " << seed << " cell " << c << "," << r;
      }
    }
  }
}

TEST(InflateTest, UnknownStaysUnknownUnlessInscribed) {
  CostMap grid = testing::GridFromText({"#??.......?"}, 0.1);
  InflationOptions options;
  options.inscribed_radius_m = 0.15;
  const CostMap inflated = Inflate(grid, options);
  EXPECT_EQ(inflated.cost(0, 0), kLethalCost);
  EXPECT_EQ(inflated.cost(1, 0), kInscribedCost);  // 0.1 m from the obstacle
  EXPECT_EQ(inflated.cost(2, 0), kUnknownCost);    // 0.2 m: inflated, but unknown is kept
  EXPECT_EQ(inflated.cost(10, 0), kUnknownCost);
  EXPECT_GT(inflated.cost(3, 0), 0);
  EXPECT_LT(inflated.cost(3, 0), kInscribedCost);
}

TEST(InflateTest, KeepsHigherExistingCosts) {
  std::vector<uint8_t> costs(10, 0);
  costs[9] = 200;  // a prior cost far from the obstacle
  costs[0] = kLethalCost;
  GridFrame frame;
  frame.width = 10;
  frame.height = 1;
  frame.resolution_m = 0.1;
  const CostMap inflated = Inflate(CostMap(frame, costs), InflationOptions{});
  EXPECT_EQ(inflated.cost(9, 0), 200);
}

TEST(InflateTest, NoObstacleMeansInfiniteDistanceAndFreeCells) {
  CostMap grid = testing::GridFromText({"....", "...."}, 0.1);
  const CostMap inflated = Inflate(grid, InflationOptions{});
  EXPECT_TRUE(std::isinf(inflated.ObstacleDistanceM(0)));
  for (uint8_t c : inflated.costs()) EXPECT_EQ(c, kFreeCost);
}

TEST(CostMapTest, DistanceGradientMatchesFiniteDifferences) {
  CostMap grid = testing::RandomGrid(40, 40, 0.02, 9, 0.1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.5, 3.5);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector2d p(u(rng), u(rng));
    Eigen::Vector2d grad;
    const double d = grid.ObstacleDistanceM(p, &grad);
    const double h = 1e-5;
    const double gx = (grid.ObstacleDistanceM(p + Eigen::Vector2d(h, 0)) - grid.ObstacleDistanceM(p - Eigen::Vector2d(h, 0))) / (2 * h);
    const double gy = (grid.ObstacleDistanceM(p + Eigen::Vector2d(0, h)) - grid.ObstacleDistanceM(p - Eigen::Vector2d(0, h))) / (2 * h);
    if (!std::isfinite(d)) continue;
    EXPECT_NEAR(grad.x(), gx, 1e-3);
    EXPECT_NEAR(grad.y(), gy, 1e-3);
  }
}

TEST(GridFrameTest, RowsGrowSouth) {
  GridFrame frame;
  frame.top_left = {2.0, 5.0};
  frame.resolution_m = 0.5;
  frame.width = 4;
  frame.height = 3;
  EXPECT_TRUE(frame.CellCentre(0, 0).isApprox(Eigen::Vector2d(2.25, 4.75)));
  int col = -1, row = -1;
  ASSERT_TRUE(frame.WorldToCell({3.9, 3.6}, &col, &row));
  EXPECT_EQ(col, 3);
  EXPECT_EQ(row, 2);
  EXPECT_FALSE(frame.WorldToCell({1.99, 4}, &col, &row));
  EXPECT_FALSE(frame.WorldToCell({3, 5.01}, &col, &row));
  EXPECT_FALSE(frame.WorldToCell({std::nan(""), 4}, &col, &row));
}

TEST(ReadOccupancyPngTest, TrinaryThresholdsAndOrientation) {
  cv::Mat image(2, 3, CV_8UC1);
  image.at<uint8_t>(0, 0) = 0;    // occupied
  image.at<uint8_t>(0, 1) = 255;  // free
  image.at<uint8_t>(0, 2) = 128;  // unknown
  image.at<uint8_t>(1, 0) = 80;   // (255-80)/255 = 0.69 > 0.65: occupied
  image.at<uint8_t>(1, 1) = 200;  // 0.22 < 0.25: free
  image.at<uint8_t>(1, 2) = 100;  // 0.61: unknown
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", image, png));
  GridFrame frame;
  frame.resolution_m = 0.1;
  frame.top_left = {0, 0.2};
  absl::StatusOr<CostMap> grid = ReadOccupancyPng(std::string(png.begin(), png.end()), frame);
  ASSERT_TRUE(grid.ok()) << grid.status();
  EXPECT_EQ(grid->width(), 3);
  EXPECT_EQ(grid->height(), 2);
  const std::vector<uint8_t> expected = {254, 0, 255, 254, 0, 255};
  EXPECT_EQ(grid->costs(), expected);
  // Pixel (0, 0) is the north-west cell.
  EXPECT_EQ(grid->CostAt({0.05, 0.15}), kLethalCost);
  EXPECT_EQ(grid->CostAt({0.15, 0.05}), kFreeCost);
}

TEST(ReadOccupancyPngTest, ColourIsReducedToGrey) {
  cv::Mat image(1, 3, CV_8UC3, cv::Scalar(255, 255, 255));
  image.at<cv::Vec3b>(0, 1) = cv::Vec3b(20, 30, 40);     // dark: occupied
  image.at<cv::Vec3b>(0, 2) = cv::Vec3b(120, 130, 140);  // grey: unknown
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", image, png));
  absl::StatusOr<CostMap> grid = ReadOccupancyPng(std::string(png.begin(), png.end()), GridFrame{});
  ASSERT_TRUE(grid.ok()) << grid.status();
  EXPECT_EQ(grid->cost(0, 0), kFreeCost);
  EXPECT_EQ(grid->cost(1, 0), kLethalCost);
  EXPECT_EQ(grid->cost(2, 0), kUnknownCost);
}

TEST(ReadOccupancyPngTest, RejectsGarbageAndBadResolution) {
  EXPECT_EQ(ReadOccupancyPng("not a png", GridFrame{}).status().code(), absl::StatusCode::kInvalidArgument);
  GridFrame frame;
  frame.resolution_m = 0;
  EXPECT_EQ(ReadOccupancyPng("x", frame).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sitenav::planner
