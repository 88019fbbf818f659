#include "sim/spaces.h"

namespace sitenav::sim {
namespace {

// Crossing rule; points on an edge may go either way.
bool RingContains(const std::vector<Eigen::Vector2d>& ring, const Eigen::Vector2d& p) {
  bool inside = false;
  for (size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
    const Eigen::Vector2d& a = ring[i];
    const Eigen::Vector2d& b = ring[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x()) {
      inside = !inside;
    }
  }
  return inside;
}

}  // namespace

const SpaceArea* SpaceAt(const std::vector<SpaceArea>& spaces, const Eigen::Vector3d& point) {
  const Eigen::Vector2d xy = point.head<2>();
  for (const SpaceArea& space : spaces) {
    if (space.outline.size() < 3) continue;
    if (point.z() < space.floor_z_m - 0.5 || point.z() > space.ceiling_z_m) continue;
    if (!RingContains(space.outline, xy)) continue;
    bool in_hole = false;
    for (const auto& hole : space.holes) in_hole = in_hole || (hole.size() >= 3 && RingContains(hole, xy));
    if (!in_hole) return &space;
  }
  return nullptr;
}

}  // namespace sitenav::sim
