#include "services/bim_ingest/floor_plan.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/image_proto.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav::bim {
namespace {

// Colours, BGR.
const cv::Scalar kBackground(255, 255, 255);
const cv::Scalar kRoom(225, 225, 225);
const cv::Scalar kHallway(245, 228, 205);
const cv::Scalar kStaircase(200, 240, 250);
const cv::Scalar kWall(60, 60, 60);
const cv::Scalar kColumn(0, 0, 0);
const cv::Scalar kWindow(230, 160, 40);
const cv::Scalar kDoor(40, 150, 40);
const cv::Scalar kStair(90, 90, 90);
const cv::Scalar kCode(0, 0, 220);

class Canvas {
 public:
  Canvas(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, const FloorPlanOptions& options) {
    mpp_ = options.metres_per_pixel;
    const Eigen::Vector2d size = hi - lo;
    const double longest = std::max(size.x(), size.y());
    const int usable = std::max(64, options.max_side_px - 2 * options.margin_px);
    if (longest / mpp_ > usable) mpp_ = longest / usable;
    margin_ = options.margin_px;
    origin_ = Eigen::Vector2d(lo.x() - margin_ * mpp_, hi.y() + margin_ * mpp_);
    const int width = static_cast<int>(std::ceil(size.x() / mpp_)) + 2 * margin_;
    const int height = static_cast<int>(std::ceil(size.y() / mpp_)) + 2 * margin_;
    image_ = cv::Mat(height, width, CV_8UC3, kBackground);
  }

  cv::Point Px(const Eigen::Vector2d& p) const {
    return {static_cast<int>(std::lround((p.x() - origin_.x()) / mpp_)),
            static_cast<int>(std::lround((origin_.y() - p.y()) / mpp_))};
  }

  void Fill(const Footprint& footprint, const cv::Scalar& colour) {
    for (const Polygon2& polygon : footprint.polygons) {
      std::vector<std::vector<cv::Point>> rings = {Ring(polygon.outer)};
      cv::fillPoly(image_, rings, colour, cv::LINE_AA);
      if (!polygon.holes.empty()) {
        std::vector<std::vector<cv::Point>> holes;
        for (const auto& hole : polygon.holes) holes.push_back(Ring(hole));
        cv::fillPoly(image_, holes, kBackground, cv::LINE_AA);
      }
    }
  }

  void Outline(const Footprint& footprint, const cv::Scalar& colour, int thickness) {
    for (const Polygon2& polygon : footprint.polygons) {
      std::vector<std::vector<cv::Point>> rings = {Ring(polygon.outer)};
      for (const auto& hole : polygon.holes) rings.push_back(Ring(hole));
      cv::polylines(image_, rings, true, colour, thickness, cv::LINE_AA);
    }
  }

  void Line(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const cv::Scalar& colour, int thickness) {
    cv::line(image_, Px(a), Px(b), colour, thickness, cv::LINE_AA);
  }

  void Text(const std::string& text, const Eigen::Vector2d& at, double scale) {
    int baseline = 0;
    cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
    cv::Point p = Px(at);
    cv::putText(image_, text, {p.x - size.width / 2, p.y + size.height / 2}, cv::FONT_HERSHEY_SIMPLEX, scale, kCode, 1,
                cv::LINE_AA);
  }

  // Pixels per metre, for sizing strokes and text.
  double ppm() const { return 1.0 / mpp_; }
  double mpp() const { return mpp_; }
  const Eigen::Vector2d& origin() const { return origin_; }
  cv::Mat& image() { return image_; }

 private:
  std::vector<cv::Point> Ring(const std::vector<Eigen::Vector2d>& ring) const {
    std::vector<cv::Point> out;
    out.reserve(ring.size());
    for (const Eigen::Vector2d& p : ring) out.push_back(Px(p));
    return out;
  }

  double mpp_ = 0.04;
  int margin_ = 0;
  Eigen::Vector2d origin_;
  cv::Mat image_;
};

void Extend(const Footprint& footprint, Eigen::Vector2d* lo, Eigen::Vector2d* hi) {
  for (const Polygon2& polygon : footprint.polygons) {
    for (const Eigen::Vector2d& p : polygon.outer) {
      if (!std::isfinite(p.x()) || !std::isfinite(p.y())) continue;
      *lo = lo->cwiseMin(p);
      *hi = hi->cwiseMax(p);
    }
  }
}

// Stair treads: lines across the footprint's bounding box along its long side, every 0.3 m.
void DrawStair(Canvas& canvas, const Footprint& footprint) {
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  Extend(footprint, &lo, &hi);
  if (lo.x() > hi.x()) return;
  canvas.Outline(footprint, kStair, 1);
  const bool along_x = hi.x() - lo.x() >= hi.y() - lo.y();
  for (double t = (along_x ? lo.x() : lo.y()) + 0.3; t < (along_x ? hi.x() : hi.y()); t += 0.3) {
    const Eigen::Vector2d a = along_x ? Eigen::Vector2d(t, lo.y()) : Eigen::Vector2d(lo.x(), t);
    const Eigen::Vector2d b = along_x ? Eigen::Vector2d(t, hi.y()) : Eigen::Vector2d(hi.x(), t);
    // Only the parts inside the footprint: sample the tread and draw the covered pieces.
    const int steps = 20;
    for (int k = 0; k < steps; ++k) {
      const Eigen::Vector2d p = a + (b - a) * (k / double(steps));
      const Eigen::Vector2d q = a + (b - a) * ((k + 1) / double(steps));
      if (footprint.Contains((p + q) / 2)) canvas.Line(p, q, kStair, 1);
    }
  }
}

void DrawOpening(Canvas& canvas, const Opening& opening, const cv::Scalar& colour, double thickness_m) {
  Eigen::Vector2d n = opening.normal.norm() > 1e-9 ? opening.normal.normalized() : Eigen::Vector2d::UnitX();
  const Eigen::Vector2d along(-n.y(), n.x());
  const Eigen::Vector2d c = opening.position.head<2>();
  const double half = std::max(0.1, opening.width_m / 2);
  // Clear the wall where the opening is, then draw the opening across it.
  const double half_t = std::max(0.05, thickness_m / 2);
  const std::vector<cv::Point> gap = {canvas.Px(c - along * half - n * half_t), canvas.Px(c + along * half - n * half_t),
                                      canvas.Px(c + along * half + n * half_t), canvas.Px(c - along * half + n * half_t)};
  cv::fillConvexPoly(canvas.image(), gap, kBackground, cv::LINE_AA);
  const int stroke = std::max(2, static_cast<int>(std::lround(0.06 * canvas.ppm())));
  canvas.Line(c - along * half, c + along * half, colour, stroke);
}

}  // namespace

absl::StatusOr<FloorPlan> RenderFloorPlan(const BuildingModel& model, const SceneGraph& graph, int storey,
                                          const FloorPlanOptions& options) {
  if (storey < 0 || storey >= static_cast<int>(model.storeys.size())) {
    return absl::InvalidArgumentError(absl::StrCat("storey: ", storey, " is not an index of the ", model.storeys.size(),
                                                   " storeys"));
  }
  if (!(options.metres_per_pixel > 0) || options.max_side_px < 64 || options.margin_px < 0) {
    return absl::InvalidArgumentError("floor plan options: metres_per_pixel > 0, max_side_px >= 64, margin_px >= 0");
  }
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const Space& s : model.spaces) {
    if (s.storey == storey && s.solid.has_geometry) Extend(s.solid.footprint, &lo, &hi);
  }
  for (const Element& w : model.walls) {
    if (w.storey == storey && w.solid.has_geometry) Extend(w.solid.footprint, &lo, &hi);
  }
  if (lo.x() > hi.x() || lo.y() > hi.y()) {
    return absl::InvalidArgumentError(absl::StrCat("storey ", storey, " (", model.storeys[storey].id.name,
                                                   ") has no spaces or walls with geometry to draw"));
  }
  Canvas canvas(lo, hi, options);

  for (size_t i = 0; i < model.spaces.size(); ++i) {
    const Space& s = model.spaces[i];
    if (s.storey != storey || !s.solid.has_geometry) continue;
    const SpaceKind kind = graph.space_kinds[i];
    canvas.Fill(s.solid.footprint, kind == SpaceKind::kHallway     ? kHallway
                                   : kind == SpaceKind::kStaircase ? kStaircase
                                                                   : kRoom);
  }
  for (const Stair& stair : model.stairs) {
    if (stair.storey != storey) continue;
    if (!stair.flights.empty()) {
      for (const Element& flight : stair.flights) {
        if (flight.solid.has_geometry) DrawStair(canvas, flight.solid.footprint);
      }
    } else if (stair.solid.has_geometry) {
      DrawStair(canvas, stair.solid.footprint);
    }
  }
  for (const Element& w : model.walls) {
    if (w.storey == storey && w.solid.has_geometry) canvas.Fill(w.solid.footprint, kWall);
  }
  for (const Element& c : model.columns) {
    if (c.storey == storey && c.solid.has_geometry) canvas.Fill(c.solid.footprint, kColumn);
  }
  auto wall_thickness = [&model](const Opening& o) {
    return o.host_wall >= 0 ? model.walls[o.host_wall].thickness_m : 0.2;
  };
  for (const Opening& w : model.windows) {
    if (w.storey == storey) DrawOpening(canvas, w, kWindow, wall_thickness(w));
  }
  for (const Opening& d : model.doors) {
    if (d.storey == storey) DrawOpening(canvas, d, kDoor, wall_thickness(d));
  }

  if (options.draw_codes) {
    // Text about 0.45 m tall for spaces, 0.25 m for components, but never below legibility.
    const double space_scale = std::max(0.35, 0.45 * canvas.ppm() / 22.0);
    const double small_scale = std::max(0.3, 0.25 * canvas.ppm() / 22.0);
    for (size_t i = 0; i < model.spaces.size(); ++i) {
      const Space& s = model.spaces[i];
      // Nodes of spaces come first, in space order; their centre lies inside the space.
      if (s.storey == storey && s.solid.has_geometry) canvas.Text(graph.space_codes[i], graph.nodes[i].centre.head<2>(), space_scale);
    }
    for (size_t i = 0; i < model.doors.size(); ++i) {
      const Opening& d = model.doors[i];
      if (d.storey != storey) continue;
      Eigen::Vector2d n = d.normal.norm() > 1e-9 ? d.normal.normalized() : Eigen::Vector2d::UnitX();
      canvas.Text(graph.door_codes[i], d.position.head<2>() + n * 0.45, small_scale);
    }
    for (size_t i = 0; i < model.windows.size(); ++i) {
      const Opening& w = model.windows[i];
      if (w.storey != storey) continue;
      Eigen::Vector2d n = w.normal.norm() > 1e-9 ? w.normal.normalized() : Eigen::Vector2d::UnitX();
      canvas.Text(graph.window_codes[i], w.position.head<2>() + n * 0.5, small_scale);
    }
    for (size_t i = 0; i < model.columns.size(); ++i) {
      const Element& c = model.columns[i];
      if (c.storey == storey && c.solid.has_geometry) {
        canvas.Text(graph.column_codes[i], c.solid.footprint.Centroid() + Eigen::Vector2d(0, 0.45), small_scale);
      }
    }
  }

  FloorPlan plan;
  plan.storey = storey;
  plan.width_px = canvas.image().cols;
  plan.height_px = canvas.image().rows;
  plan.metres_per_pixel = canvas.mpp();
  plan.origin_m = canvas.origin();
  auto png = MatToImage(canvas.image(), v1::IMAGE_ENCODING_PNG);
  if (!png.ok()) return png.status();
  plan.png = std::move(*png->mutable_data());
  return plan;
}

}  // namespace sitenav::bim
