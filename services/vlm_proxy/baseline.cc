#include "services/vlm_proxy/baseline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "absl/strings/ascii.h"

#include "absl/strings/str_format.h"

namespace sitenav::vlm {
namespace {

bool Allowed(const DecideActionsInput& input, NavAction action) {
  return std::find(input.allowed_actions.begin(), input.allowed_actions.end(), action) != input.allowed_actions.end();
}

// Mean depth over the middle band of rows of the left or right half of the image, no return counting as
// far (10 m): which side is more open.
double MeanDepthOfHalf(const DepthView& depth, bool left) {
  constexpr double kFar = 10.0;
  double sum = 0;
  int n = 0;
  const int u0 = left ? 0 : depth.width_px / 2;
  const int u1 = left ? depth.width_px / 2 : depth.width_px;
  for (int v = depth.height_px / 3; v < 2 * depth.height_px / 3; ++v) {
    for (int u = u0; u < u1; ++u) {
      const float z = depth.depth_m[static_cast<size_t>(v) * depth.width_px + u];
      sum += z > 0 ? std::min<double>(z, kFar) : kFar;
      ++n;
    }
  }
  return n > 0 ? sum / n : 0.0;
}

// Lower case, '_' and '-' as spaces, surrounding spaces and a final plural 's' dropped.
std::string ClassKey(std::string_view name) {
  std::string key = absl::AsciiStrToLower(absl::StripAsciiWhitespace(std::string(name)));
  std::replace_if(key.begin(), key.end(), [](char c) { return c == '_' || c == '-'; }, ' ');
  if (key.size() > 1 && key.back() == 's') key.pop_back();
  return key;
}

}  // namespace

std::vector<uint32_t> MatchingClassIds(const std::vector<std::pair<uint32_t, std::string>>& classes,
                                       std::string_view target) {
  const std::string wanted = ClassKey(target);
  std::vector<uint32_t> ids;
  for (const auto& [id, name] : classes) {
    if (id != 0 && !wanted.empty() && ClassKey(name) == wanted) ids.push_back(id);
  }
  return ids;
}

DetectTargetAnswer BaselineDetectTarget(const BaselineDetectInput& input) {
  DetectTargetAnswer answer;
  const LabelView& semantic = input.semantic;
  const int w = semantic.width_px;
  const int h = semantic.height_px;
  if (w <= 0 || h <= 0 || semantic.labels.size() != static_cast<size_t>(w) * h || input.target_class_ids.empty()) {
    return answer;
  }
  const LabelView* instance = input.instance && input.instance->width_px == w && input.instance->height_px == h &&
                                      input.instance->labels.size() == semantic.labels.size()
                                  ? &*input.instance
                                  : nullptr;
  const std::set<uint32_t> targets(input.target_class_ids.begin(), input.target_class_ids.end());
  auto is_target = [&](size_t i) { return targets.count(semantic.labels[i]) > 0; };
  auto group = [&](size_t i) { return instance != nullptr ? instance->labels[i] : 0u; };
  const size_t min_pixels = std::max<size_t>(16, semantic.labels.size() / 5000);
  const double sx = input.image_width_px > 0 ? static_cast<double>(input.image_width_px) / w : 1.0;
  const double sy = input.image_height_px > 0 ? static_cast<double>(input.image_height_px) / h : 1.0;

  // Connected regions (4-neighbours) of target pixels; with instance ids, of one instance each.
  std::vector<bool> seen(semantic.labels.size(), false);
  std::vector<std::pair<size_t, DetectedBox>> regions;  // pixel count, box
  std::vector<size_t> stack;
  for (size_t start = 0; start < semantic.labels.size(); ++start) {
    if (seen[start] || !is_target(start)) continue;
    seen[start] = true;
    stack.assign(1, start);
    size_t count = 0;
    int x0 = w, y0 = h, x1 = -1, y1 = -1;
    while (!stack.empty()) {
      const size_t i = stack.back();
      stack.pop_back();
      ++count;
      const int x = static_cast<int>(i % w);
      const int y = static_cast<int>(i / w);
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
      auto visit = [&](int nx, int ny) {
        if (nx < 0 || ny < 0 || nx >= w || ny >= h) return;
        const size_t j = static_cast<size_t>(ny) * w + nx;
        if (seen[j] || !is_target(j) || group(j) != group(i)) return;
        seen[j] = true;
        stack.push_back(j);
      };
      visit(x - 1, y);
      visit(x + 1, y);
      visit(x, y - 1);
      visit(x, y + 1);
    }
    if (count < min_pixels) continue;
    DetectedBox box;
    // Boxes are exclusive at the far edges (sitenav.v1.PixelBox).
    box.box = PixelBox{static_cast<uint32_t>(std::floor(x0 * sx)), static_cast<uint32_t>(std::floor(y0 * sy)),
                       static_cast<uint32_t>(std::ceil((x1 + 1) * sx)), static_cast<uint32_t>(std::ceil((y1 + 1) * sy))};
    box.confidence = 1.0;
    box.label = input.label;
    regions.emplace_back(count, std::move(box));
  }
  std::stable_sort(regions.begin(), regions.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (auto& region : regions) answer.detections.push_back(std::move(region.second));
  return answer;
}

double FreeDepthAhead(const DepthView& depth, double half_width_m, double offset_m) {
  if (depth.width_px <= 0 || depth.height_px <= 0 || depth.hfov_rad <= 0 ||
      depth.depth_m.size() != static_cast<size_t>(depth.width_px) * depth.height_px) {
    return std::numeric_limits<double>::infinity();
  }
  const double f = (depth.width_px / 2.0) / std::tan(depth.hfov_rad / 2.0);
  double nearest = std::numeric_limits<double>::infinity();
  // The middle third of the rows: what stands in the way at body height, not the floor or ceiling.
  for (int v = depth.height_px / 3; v < 2 * depth.height_px / 3; ++v) {
    for (int u = 0; u < depth.width_px; ++u) {
      const float z = depth.depth_m[static_cast<size_t>(v) * depth.width_px + u];
      if (!(z > 0)) continue;
      // Lateral offset of the point (camera x right -> body y left is its negative).
      const double lateral = -(u + 0.5 - depth.width_px / 2.0) / f * z;
      if (std::abs(lateral - offset_m) <= half_width_m) nearest = std::min(nearest, static_cast<double>(z));
    }
  }
  return nearest;
}

DecideActionsAnswer BaselineDecideActions(const DecideActionsInput& input, const BaselineContext& context) {
  DecideActionsAnswer answer;
  const double turn = input.turn_angle_deg * M_PI / 180.0;
  const double step = input.forward_step_m;
  const uint32_t budget = std::max<uint32_t>(1, input.max_actions);
  auto add = [&](NavAction a) {
    if (answer.actions.size() < budget && Allowed(input, a)) answer.actions.push_back(a);
  };
  double bearing = 0.0;
  double distance = std::numeric_limits<double>::infinity();
  if (context.goal_in_body) {
    distance = context.goal_in_body->norm();
    bearing = std::atan2(context.goal_in_body->y(), context.goal_in_body->x());
    if (distance <= context.goal_radius_m) {
      answer.subtask_done = true;
      answer.rationale = absl::StrFormat("baseline: the goal is %.2f m away, within %.2f m: sub-task done.", distance,
                                         context.goal_radius_m);
      return answer;
    }
  }
  if (std::abs(bearing) > turn / 2) {
    const NavAction toward = bearing > 0 ? NavAction::kTurnLeft : NavAction::kTurnRight;
    const int turns = std::max(1, static_cast<int>(std::lround(std::abs(bearing) / turn)));
    for (int i = 0; i < turns; ++i) add(toward);
    answer.rationale = absl::StrFormat("baseline: the goal lies %.0f deg to the %s; turning toward it.",
                                       std::abs(bearing) * 180 / M_PI, bearing > 0 ? "left" : "right");
    return answer;
  }
  const double clear = context.depth ? FreeDepthAhead(*context.depth, context.body_radius_m)
                                     : std::numeric_limits<double>::infinity();
  const double margin = context.body_radius_m + 0.05;
  if (clear > step + margin) {
    const int steps = static_cast<int>(std::floor(std::min(distance, clear - margin) / step));
    for (int i = 0; i < std::max(1, steps); ++i) add(NavAction::kMoveForward);
    answer.rationale = absl::StrFormat("baseline: the way ahead is clear for %.2f m; moving forward.", clear);
    return answer;
  }
  // Blocked: turn toward the half of the view with more free space (a doorway, the open end of a corridor).
  const double left = MeanDepthOfHalf(*context.depth, true);
  const double right = MeanDepthOfHalf(*context.depth, false);
  add(left >= right ? NavAction::kTurnLeft : NavAction::kTurnRight);
  answer.rationale = absl::StrFormat("baseline: blocked %.2f m ahead; turning %s, the more open side (mean depth %.1f m "
                                     "against %.1f m).", clear, left >= right ? "left" : "right", std::max(left, right),
                                     std::min(left, right));
  return answer;
}

}  // namespace sitenav::vlm
