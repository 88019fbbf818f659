#include "services/route_planner/cost_map.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "common/image_proto.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "sitenav/v1/image.pb.h"

namespace sitenav::planner {

Eigen::Vector2d GridFrame::WorldToGrid(const Eigen::Vector2d& world) const {
  return {(world.x() - top_left.x()) / resolution_m, (top_left.y() - world.y()) / resolution_m};
}

Eigen::Vector2d GridFrame::GridToWorld(const Eigen::Vector2d& grid) const {
  return {top_left.x() + grid.x() * resolution_m, top_left.y() - grid.y() * resolution_m};
}

bool GridFrame::WorldToCell(const Eigen::Vector2d& world, int* col, int* row) const {
  const Eigen::Vector2d g = WorldToGrid(world);
  if (!(g.x() >= 0 && g.y() >= 0 && g.x() < width && g.y() < height)) return false;  // also NaN
  *col = static_cast<int>(g.x());
  *row = static_cast<int>(g.y());
  return true;
}

namespace {

// Distance in cells from every cell centre to the nearest cell where `lethal` is set; +inf without one.
std::vector<float> DistanceFieldCells(const GridFrame& frame, const std::vector<uint8_t>& costs) {
  const size_t n = frame.cell_count();
  std::vector<float> out(n, std::numeric_limits<float>::infinity());
  if (n == 0) return out;
  cv::Mat not_lethal(frame.height, frame.width, CV_8UC1);
  bool any_lethal = false;
  for (size_t i = 0; i < n; ++i) {
    const bool lethal = costs[i] == kLethalCost;
    not_lethal.data[i] = lethal ? 0 : 1;
    any_lethal |= lethal;
  }
  if (!any_lethal) return out;
  // DIST_MASK_PRECISE is the exact Euclidean transform (Felzenszwalb-Huttenlocher), linear in the cells.
  cv::Mat distance(frame.height, frame.width, CV_32FC1, out.data());
  cv::distanceTransform(not_lethal, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  return out;
}

}  // namespace

CostMap::CostMap(const GridFrame& frame, std::vector<uint8_t> costs)
    : frame_(frame), costs_(std::move(costs)), distance_m_(DistanceFieldCells(frame_, costs_)) {
  const float r = static_cast<float>(frame_.resolution_m);
  for (float& d : distance_m_) d *= r;
}

uint8_t CostMap::CostAt(const Eigen::Vector2d& world) const {
  int col = 0, row = 0;
  if (!frame_.WorldToCell(world, &col, &row)) return kUnknownCost;
  return cost(col, row);
}

double CostMap::ObstacleDistanceM(const Eigen::Vector2d& world) const {
  Eigen::Vector2d unused;
  return ObstacleDistanceM(world, &unused);
}

double CostMap::ObstacleDistanceM(const Eigen::Vector2d& world, Eigen::Vector2d* gradient) const {
  gradient->setZero();
  if (distance_m_.empty()) return std::numeric_limits<double>::infinity();
  // Bilinear between the four nearest cell centres.
  const Eigen::Vector2d g = frame_.WorldToGrid(world) - Eigen::Vector2d(0.5, 0.5);
  const double gx = std::clamp(g.x(), 0.0, static_cast<double>(frame_.width - 1));
  const double gy = std::clamp(g.y(), 0.0, static_cast<double>(frame_.height - 1));
  const int c0 = std::min(static_cast<int>(gx), frame_.width - 1);
  const int r0 = std::min(static_cast<int>(gy), frame_.height - 1);
  const int c1 = std::min(c0 + 1, frame_.width - 1);
  const int r1 = std::min(r0 + 1, frame_.height - 1);
  const double fx = gx - c0;
  const double fy = gy - r0;
  const double d00 = distance_m_[frame_.Index(c0, r0)];
  const double d10 = distance_m_[frame_.Index(c1, r0)];
  const double d01 = distance_m_[frame_.Index(c0, r1)];
  const double d11 = distance_m_[frame_.Index(c1, r1)];
  if (std::isinf(d00) || std::isinf(d10) || std::isinf(d01) || std::isinf(d11)) {
    return std::numeric_limits<double>::infinity();
  }
  const double top = d00 + fx * (d10 - d00);
  const double bottom = d01 + fx * (d11 - d01);
  const double d = top + fy * (bottom - top);
  // d/dgx and d/dgy; world x = +grid x, world y = -grid y, both scaled by the resolution.
  const bool inside_x = g.x() > 0 && g.x() < frame_.width - 1;
  const bool inside_y = g.y() > 0 && g.y() < frame_.height - 1;
  const double ddx = inside_x ? (1 - fy) * (d10 - d00) + fy * (d11 - d01) : 0.0;
  const double ddy = inside_y ? bottom - top : 0.0;
  *gradient = Eigen::Vector2d(ddx, -ddy) / frame_.resolution_m;
  return d;
}

uint8_t InflatedCost(double distance_m, const InflationOptions& options) {
  const double inflation_radius =
      options.inflation_radius_m < 0 ? options.inscribed_radius_m + 0.55 : options.inflation_radius_m;
  // Distances come from a float field: compare up to its rounding, as Nav2 compares whole cells.
  constexpr double kSlack = 1e-6;
  if (distance_m <= 0) return kLethalCost;
  if (distance_m <= options.inscribed_radius_m + kSlack) return kInscribedCost;
  if (distance_m > inflation_radius + kSlack) return kFreeCost;
  // Nav2 InflationLayer::computeCost.
  const double factor = std::exp(-options.cost_scaling_factor_per_m * (distance_m - options.inscribed_radius_m));
  return static_cast<uint8_t>((kInscribedCost - 1) * factor);
}

CostMap Inflate(const CostMap& occupancy, const InflationOptions& options) {
  std::vector<uint8_t> costs = occupancy.costs();
  for (size_t i = 0; i < costs.size(); ++i) {
    const uint8_t inflated = InflatedCost(occupancy.ObstacleDistanceM(static_cast<int>(i)), options);
    uint8_t& cell = costs[i];
    if (cell == kUnknownCost) {
      if (inflated >= kInscribedCost) cell = inflated;
    } else {
      cell = std::max(cell, inflated);
    }
  }
  return CostMap(occupancy.frame(), std::move(costs));
}

absl::StatusOr<CostMap> ReadOccupancyPng(const std::string& png_bytes, GridFrame frame) {
  if (!(frame.resolution_m > 0) || !std::isfinite(frame.resolution_m)) {
    return absl::InvalidArgumentError(absl::StrCat("resolution: must be a positive number of metres, got ",
                                                   frame.resolution_m));
  }
  v1::Image image;
  image.set_encoding(v1::IMAGE_ENCODING_PNG);
  image.set_data(png_bytes);
  absl::StatusOr<cv::Mat> decoded = ImageToMat(image, "grid");
  if (!decoded.ok()) return decoded.status();
  cv::Mat mat = *decoded;
  if (mat.depth() == CV_16U) mat.convertTo(mat, CV_8U, 1.0 / 257.0);
  cv::Mat grey;
  if (mat.channels() == 1) {
    grey = mat;
  } else if (mat.channels() == 2) {
    cv::extractChannel(mat, grey, 0);  // grey + alpha
  } else {
    cv::cvtColor(mat, grey, cv::COLOR_BGR2GRAY);
  }
  frame.width = grey.cols;
  frame.height = grey.rows;
  std::vector<uint8_t> costs(frame.cell_count());
  for (int row = 0; row < grey.rows; ++row) {
    const uint8_t* line = grey.ptr<uint8_t>(row);
    for (int col = 0; col < grey.cols; ++col) {
      const double occupancy = (255.0 - line[col]) / 255.0;
      uint8_t cost = kUnknownCost;
      if (occupancy > 0.65) cost = kLethalCost;
      if (occupancy < 0.25) cost = kFreeCost;
      costs[frame.Index(col, row)] = cost;
    }
  }
  return CostMap(frame, std::move(costs));
}

}  // namespace sitenav::planner
