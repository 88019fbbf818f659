#include "services/vlm_proxy/baseline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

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

// Markers of a detour in the rationale, read back from the text memory.
constexpr char kDetourLeft[] = "[detour left]";
constexpr char kDetourRight[] = "[detour right]";
// Answers a detour lasts at most before the goal's bearing rules again.
constexpr int kMaxDetourAnswers = 4;

// +1 / -1 when the latest answers were a detour to the left / right (and it has not lasted too long), else 0.
int DetourOf(const std::vector<std::string>& memory) {
  if (memory.empty()) return 0;
  const int side = absl::StrContains(memory.back(), kDetourLeft) ? 1 : absl::StrContains(memory.back(), kDetourRight) ? -1 : 0;
  if (side == 0) return 0;
  int run = 0;
  for (auto it = memory.rbegin(); it != memory.rend() && absl::StrContains(*it, side > 0 ? kDetourLeft : kDetourRight); ++it) {
    ++run;
  }
  return run >= kMaxDetourAnswers ? 0 : side;
}

// Whole turns toward `angle` (left positive), at least one.
template <typename Add>
void TurnToward(double angle, double turn, Add& add) {
  const int turns = std::max(1, static_cast<int>(std::lround(std::abs(angle) / turn)));
  for (int i = 0; i < turns; ++i) add(angle > 0 ? NavAction::kTurnLeft : NavAction::kTurnRight);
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

namespace {

// Calls `visit(z, lateral)` for each return of the middle third of the rows (what stands in the way at
// body height, not the floor or ceiling): its z-depth and lateral offset, left positive (camera x right
// -> body y left is its negative). False when the view is unusable.
template <typename Visit>
bool ForEachBodyHeightReturn(const DepthView& depth, Visit visit) {
  if (depth.width_px <= 0 || depth.height_px <= 0 || depth.hfov_rad <= 0 ||
      depth.depth_m.size() != static_cast<size_t>(depth.width_px) * depth.height_px) {
    return false;
  }
  const double f = (depth.width_px / 2.0) / std::tan(depth.hfov_rad / 2.0);
  for (int v = depth.height_px / 3; v < 2 * depth.height_px / 3; ++v) {
    for (int u = 0; u < depth.width_px; ++u) {
      const float z = depth.depth_m[static_cast<size_t>(v) * depth.width_px + u];
      if (z > 0) visit(static_cast<double>(z), -(u + 0.5 - depth.width_px / 2.0) / f * z);
    }
  }
  return true;
}

}  // namespace

double FreeDepthAhead(const DepthView& depth, double half_width_m, double offset_m) {
  double nearest = std::numeric_limits<double>::infinity();
  ForEachBodyHeightReturn(depth, [&](double z, double lateral) {
    if (std::abs(lateral - offset_m) <= half_width_m) nearest = std::min(nearest, z);
  });
  return nearest;
}

double FreeDepthToward(const DepthView& depth, double half_width_m, double heading_rad) {
  const double c = std::cos(heading_rad), s = std::sin(heading_rad);
  double nearest = std::numeric_limits<double>::infinity();
  ForEachBodyHeightReturn(depth, [&](double z, double lateral) {
    const double along = c * z + s * lateral;
    if (along > 0 && std::abs(-s * z + c * lateral) <= half_width_m) nearest = std::min(nearest, along);
  });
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
  const bool has_depth = context.depth && context.depth->hfov_rad > 0;
  if (!has_depth) {
    if (std::abs(bearing) > turn / 2) {
      TurnToward(bearing, turn, add);
      answer.rationale = absl::StrFormat("baseline: the goal lies %.0f deg to the %s; turning toward it.",
                                         std::abs(bearing) * 180 / M_PI, bearing > 0 ? "left" : "right");
      return answer;
    }
    const int steps = static_cast<int>(std::floor(distance / step));
    for (int i = 0; i < std::max(1, steps); ++i) add(NavAction::kMoveForward);
    answer.rationale = "baseline: the goal is ahead (no depth); moving forward.";
    return answer;
  }
  // Headings the depth view covers with its corridor: whole turns within half the view less half a turn.
  const int reach = turn > 0 ? static_cast<int>(std::floor((context.depth->hfov_rad / 2 - turn / 2) / turn)) : 0;
  const double margin = context.body_radius_m + 0.05;
  const double clear_ahead = FreeDepthToward(*context.depth, context.body_radius_m, 0.0);
  auto clear = [&](double d) { return d > step + margin; };
  auto forward = [&](double free_m) {
    const int steps = static_cast<int>(std::floor(std::min(distance, free_m - margin) / step));
    for (int i = 0; i < std::max(1, steps); ++i) add(NavAction::kMoveForward);
  };
  // A detour around an obstacle keeps its side for a few answers (read back from the memory), so that
  // it does not swing between headings that each look clear from the other (the view is blind beside
  // the body).
  const int detour = DetourOf(input.memory);
  const char* tag = detour > 0 ? kDetourLeft : kDetourRight;
  if (std::abs(bearing) > reach * turn + turn / 2) {
    if (detour != 0 && (bearing > 0) != (detour > 0)) {
      // Around the obstacle first: on along the clear heading, or further along the detour.
      const bool go = clear(clear_ahead);
      if (go) {
        forward(clear_ahead);
      } else {
        add(detour > 0 ? NavAction::kTurnLeft : NavAction::kTurnRight);
      }
      answer.rationale = absl::StrFormat("baseline: %s the goal lies %.0f deg to the %s behind the obstacle; %s.", tag,
                                         std::abs(bearing) * 180 / M_PI, bearing > 0 ? "left" : "right",
                                         go ? "keeping the clear heading, moving forward" : "turning on along the detour");
      return answer;
    }
    TurnToward(bearing, turn, add);
    answer.rationale = absl::StrFormat("baseline: the goal lies %.0f deg to the %s; turning toward it.",
                                       std::abs(bearing) * 180 / M_PI, bearing > 0 ? "left" : "right");
    return answer;
  }
  // The clear heading nearest the goal's bearing (on the detour's side, during one).
  int best = 0;
  double best_clear = -1, best_cost = std::numeric_limits<double>::infinity();
  for (int k = -reach; k <= reach; ++k) {
    const double free_m = k == 0 ? clear_ahead : FreeDepthToward(*context.depth, context.body_radius_m, k * turn);
    const double cost = std::abs(k * turn - bearing) + 1e-3 * std::abs(k);
    if (clear(free_m) && cost < best_cost && k * detour >= 0) {
      best = k;
      best_clear = free_m;
      best_cost = cost;
    }
  }
  if (best_clear > 0 && best == 0) {
    forward(best_clear);
    const bool off = detour != 0 && std::abs(bearing) > turn / 2;
    answer.rationale = absl::StrFormat("baseline: %sthe way ahead is clear for %.2f m; moving forward.",
                                       off ? absl::StrCat(tag, " ") : "", best_clear);
    return answer;
  }
  if (best_clear > 0) {
    TurnToward(best * turn, turn, add);
    answer.rationale = absl::StrFormat("baseline: %s the way toward the goal is blocked; turning %.0f deg %s to a "
                                       "heading clear for %.2f m.", best > 0 ? kDetourLeft : kDetourRight,
                                       std::abs(best) * turn * 180 / M_PI, best > 0 ? "left" : "right", best_clear);
    return answer;
  }
  // Blocked: turn toward the half of the view with more free space (a doorway, the open end of a corridor),
  // or on along the detour.
  const double left = MeanDepthOfHalf(*context.depth, true);
  const double right = MeanDepthOfHalf(*context.depth, false);
  const bool go_left = detour != 0 ? detour > 0 : left >= right;
  add(go_left ? NavAction::kTurnLeft : NavAction::kTurnRight);
  answer.rationale = absl::StrFormat("baseline: %s blocked %.2f m ahead; turning %s (mean depth %.1f m left, %.1f m "
                                     "right).", go_left ? kDetourLeft : kDetourRight, clear_ahead,
                                     go_left ? "left" : "right", left, right);
  return answer;
}

}  // namespace sitenav::vlm
