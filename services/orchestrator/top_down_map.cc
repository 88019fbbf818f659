#include "services/orchestrator/top_down_map.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "common/image_proto.h"
#include "common/status.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav::orchestrator {
namespace {

// A point belongs to a storey when it is at most this far below the storey's floor (poses sit on the
// floor; stair landings sit between floors).
constexpr double kFloorSlackM = 0.5;
constexpr double kCanvasMarginM = 2.0;

const cv::Scalar kCandidate(200, 170, 150);
const cv::Scalar kChosen(200, 90, 20);
const cv::Scalar kTrajectory(30, 30, 220);
const cv::Scalar kStart(40, 170, 40);
const cv::Scalar kGoal(0, 0, 200);

struct Frame {
  v1::GridGeometry geometry;
  cv::Point ToPixel(const v1::Point3& p) const {
    return {static_cast<int>(std::lround((p.x_m() - geometry.top_left().x_m()) / geometry.resolution_m())),
            static_cast<int>(std::lround((geometry.top_left().y_m() - p.y_m()) / geometry.resolution_m()))};
  }
};

// Draws the parts of `points` on `storey` as polylines (a part ends where the path leaves the storey).
void DrawPath(cv::Mat& image, const Frame& frame, const TopDownMapScene& scene, int storey,
              const std::vector<v1::Point3>& points, const cv::Scalar& colour, int thickness) {
  std::vector<cv::Point> part;
  auto flush = [&] {
    if (part.size() >= 2) cv::polylines(image, part, false, colour, thickness, cv::LINE_AA);
    part.clear();
  };
  for (const v1::Point3& p : points) {
    if (StoreyOf(scene, p.z_m()) != storey) {
      flush();
      continue;
    }
    part.push_back(frame.ToPixel(p));
  }
  flush();
}

// A white canvas around every point of the scene, with a grey line every metre.
Frame BlankCanvas(const TopDownMapScene& scene, double resolution_m, cv::Mat* image) {
  double min_x = std::numeric_limits<double>::max(), min_y = min_x;
  double max_x = std::numeric_limits<double>::lowest(), max_y = max_x;
  auto extend = [&](const v1::Point3& p) {
    min_x = std::min(min_x, p.x_m());
    max_x = std::max(max_x, p.x_m());
    min_y = std::min(min_y, p.y_m());
    max_y = std::max(max_y, p.y_m());
  };
  for (const v1::Point3& p : scene.trajectory) extend(p);
  for (const v1::Point3& p : scene.goals) extend(p);
  for (const auto& route : scene.candidate_routes) {
    for (const v1::Point3& p : route) extend(p);
  }
  if (min_x > max_x) min_x = max_x = min_y = max_y = 0;
  min_x = std::floor(min_x - kCanvasMarginM);
  min_y = std::floor(min_y - kCanvasMarginM);
  max_x = std::ceil(max_x + kCanvasMarginM);
  max_y = std::ceil(max_y + kCanvasMarginM);
  Frame frame;
  frame.geometry.mutable_top_left()->set_x_m(min_x);
  frame.geometry.mutable_top_left()->set_y_m(max_y);
  frame.geometry.set_resolution_m(resolution_m);
  const int width = std::min<int>(kMaxImageSidePx, static_cast<int>(std::ceil((max_x - min_x) / resolution_m)));
  const int height = std::min<int>(kMaxImageSidePx, static_cast<int>(std::ceil((max_y - min_y) / resolution_m)));
  frame.geometry.set_width_cells(width);
  frame.geometry.set_height_cells(height);
  *image = cv::Mat(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int step_px = std::max(1, static_cast<int>(std::lround(1.0 / resolution_m)));
  for (int x = 0; x < width; x += step_px) cv::line(*image, {x, 0}, {x, height - 1}, cv::Scalar(235, 235, 235));
  for (int y = 0; y < height; y += step_px) cv::line(*image, {0, y}, {width - 1, y}, cv::Scalar(235, 235, 235));
  return frame;
}

}  // namespace

int StoreyOf(const TopDownMapScene& scene, double z_m) {
  int storey = 0;
  for (size_t i = 0; i < scene.storey_elevations_m.size(); ++i) {
    if (scene.storey_elevations_m[i] <= z_m + kFloorSlackM) storey = static_cast<int>(i);
  }
  return storey;
}

std::vector<int> StoreysVisited(const TopDownMapScene& scene) {
  std::set<int> storeys;
  for (const v1::Point3& p : scene.trajectory) storeys.insert(StoreyOf(scene, p.z_m()));
  for (const v1::Point3& p : scene.goals) storeys.insert(StoreyOf(scene, p.z_m()));
  return {storeys.begin(), storeys.end()};
}

absl::StatusOr<v1::TopDownImage> DrawTopDownMap(const TopDownMapScene& scene, int storey,
                                                const v1::TopDownImage* floor_plan, double canvas_resolution_m) {
  cv::Mat image;
  Frame frame;
  if (floor_plan != nullptr && floor_plan->geometry().resolution_m() > 0) {
    SITENAV_ASSIGN_OR_RETURN(cv::Mat plan, ImageToMat(floor_plan->image(), "floor_plan.image"));
    if (plan.depth() != CV_8U) return absl::InvalidArgumentError("floor_plan.image: expected an 8-bit image");
    if (plan.channels() == 1) {
      cv::cvtColor(plan, image, cv::COLOR_GRAY2BGR);
    } else if (plan.channels() == 4) {
      cv::cvtColor(plan, image, cv::COLOR_BGRA2BGR);
    } else {
      image = plan.clone();
    }
    frame.geometry = floor_plan->geometry();
    frame.geometry.set_width_cells(image.cols);
    frame.geometry.set_height_cells(image.rows);
  } else {
    if (!(canvas_resolution_m > 0)) return absl::InvalidArgumentError("canvas_resolution_m: must be positive");
    frame = BlankCanvas(scene, canvas_resolution_m, &image);
  }
  const double px_per_m = 1.0 / frame.geometry.resolution_m();
  const int thin = std::max(1, static_cast<int>(std::lround(0.04 * px_per_m)));
  for (size_t i = 0; i < scene.candidate_routes.size(); ++i) {
    if (static_cast<int>(i) == scene.chosen_route) continue;
    DrawPath(image, frame, scene, storey, scene.candidate_routes[i], kCandidate, thin);
  }
  if (scene.chosen_route >= 0 && scene.chosen_route < static_cast<int>(scene.candidate_routes.size())) {
    DrawPath(image, frame, scene, storey, scene.candidate_routes[scene.chosen_route], kChosen, 3 * thin);
  }
  DrawPath(image, frame, scene, storey, scene.trajectory, kTrajectory, 2 * thin);
  const int dot = std::max(3, static_cast<int>(std::lround(0.25 * px_per_m)));
  for (const v1::Point3& goal : scene.goals) {
    if (StoreyOf(scene, goal.z_m()) != storey) continue;
    const cv::Point centre = frame.ToPixel(goal);
    const int ring = std::max(dot + 1, static_cast<int>(std::lround(scene.success_distance_m * px_per_m)));
    cv::circle(image, centre, ring, kGoal, 2 * thin, cv::LINE_AA);
    cv::circle(image, centre, dot, kGoal, cv::FILLED, cv::LINE_AA);
  }
  if (!scene.trajectory.empty() && StoreyOf(scene, scene.trajectory.front().z_m()) == storey) {
    cv::circle(image, frame.ToPixel(scene.trajectory.front()), dot, kStart, cv::FILLED, cv::LINE_AA);
  }
  v1::TopDownImage out;
  out.set_storey_index(storey);
  *out.mutable_geometry() = frame.geometry;
  SITENAV_ASSIGN_OR_RETURN(*out.mutable_image(), MatToImage(image, v1::IMAGE_ENCODING_PNG));
  return out;
}

}  // namespace sitenav::orchestrator
