#include "sim/clutter.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"

namespace sitenav::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kGapM = 0.05;           // kept between generated objects
constexpr double kFloorToleranceM = 0.02;
constexpr int kTriesPerObject = 60;
constexpr int kFreeFloorProbes = 400;

// ---- catalogue ----

// A box from `lo` to `hi` in fractions of the size: x and y in [-0.5, 0.5], z in [0, 1].
BoxSpec Part(const Vector3d& size, const Vector3d& lo, const Vector3d& hi, double yaw_rad = 0.0) {
  BoxSpec b;
  b.center = size.cwiseProduct(0.5 * (lo + hi));
  b.half_extents = size.cwiseProduct(0.5 * (hi - lo));
  b.yaw_rad = yaw_rad;
  return b;
}

// An upright octagonal prism inscribed in the footprint's x extent, from z0 to z1 (fractions): four
// strips at 0, 45, 90 and 135 degrees, each as long as the octagon is wide and as wide as one side,
// whose union is exactly the octagon (a barrel, a cylinder, a drum).
void AddOctagon(const Vector3d& size, double cx, double cy, double radius_fraction, double z0, double z1,
                std::vector<BoxSpec>* boxes) {
  const double r = radius_fraction * size.x();
  for (int k = 0; k < 4; ++k) {
    BoxSpec b;
    b.center = Vector3d(cx * size.x(), cy * size.y(), 0.5 * (z0 + z1) * size.z());
    b.half_extents = Vector3d(r, r * std::tan(kPi / 8), 0.5 * (z1 - z0) * size.z());
    b.yaw_rad = k * kPi / 4;
    boxes->push_back(b);
  }
}

// Four legs of `thickness` (fraction) at the corners, up to height z1.
void AddLegs(const Vector3d& size, double thickness, double z1, std::vector<BoxSpec>* boxes) {
  for (double sx : {-1.0, 1.0}) {
    for (double sy : {-1.0, 1.0}) {
      const double x0 = sx < 0 ? -0.5 : 0.5 - thickness, y0 = sy < 0 ? -0.5 : 0.5 - thickness;
      boxes->push_back(Part(size, {x0, y0, 0}, {x0 + thickness, y0 + thickness, z1}));
    }
  }
}

using AK = AreaKind;

std::vector<ObjectCategory> BuildCatalogue() {
  std::vector<ObjectCategory> all;
  auto add = [&](std::string name, Vector3d size, std::vector<AreaKind> areas, bool seed_001 = true) -> ObjectCategory& {
    ObjectCategory c;
    c.name = std::move(name);
    c.class_id = static_cast<uint16_t>(kFirstObjectClassId + all.size());
    c.size_m = size;
    c.areas = std::move(areas);
    c.in_seed_001 = seed_001;
    all.push_back(std::move(c));
    return all.back();
  };
  // Seed 001 table 2 names 12 of its 26 categories; the other 14 are common objects of the same
  // functional areas, chosen here.
  {
    ObjectCategory& c = add("electrical box", {0.6, 0.3, 1.2}, {AK::kCorridor, AK::kMepRoom});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.35}, {0.5, 0.5, 1}), Part(c.size_m, {-0.4, -0.3, 0}, {0.4, 0.3, 0.35})};
  }
  {
    ObjectCategory& c = add("fire extinguisher", {0.2, 0.2, 0.6}, {AK::kCorridor, AK::kMepRoom, AK::kTemporaryOffice});
    AddOctagon(c.size_m, 0, 0, 0.5, 0, 0.85, &c.boxes);
    c.boxes.push_back(Part(c.size_m, {-0.15, -0.15, 0.85}, {0.3, 0.15, 1}));
  }
  {
    ObjectCategory& c = add("toilet", {0.7, 0.4, 0.8}, {AK::kRestroom});
    c.boxes = {Part(c.size_m, {-0.5, -0.45, 0}, {0.3, 0.45, 0.5}), Part(c.size_m, {0.3, -0.5, 0}, {0.5, 0.5, 1})};
  }
  {
    ObjectCategory& c = add("office table", {1.4, 0.7, 0.75}, {AK::kTemporaryOffice});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.94}, {0.5, 0.5, 1})};
    AddLegs(c.size_m, 0.04, 0.94, &c.boxes);
  }
  {
    ObjectCategory& c = add("chair", {0.45, 0.45, 0.9}, {AK::kTemporaryOffice});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.47}, {0.5, 0.5, 0.52}), Part(c.size_m, {0.4, -0.5, 0.52}, {0.5, 0.5, 1})};
    AddLegs(c.size_m, 0.08, 0.47, &c.boxes);
  }
  {
    ObjectCategory& c = add("filing cabinet", {0.47, 0.62, 1.32}, {AK::kTemporaryOffice});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0}, {0.5, 0.5, 1})};
  }
  {
    // A step ladder: front and back frames of two rails, rungs on the front, a top cap.
    ObjectCategory& c = add("ladder", {0.55, 0.8, 1.8}, {AK::kCorridor, AK::kMepRoom, AK::kLaydownArea});
    for (double y0 : {-0.5, 0.42}) {
      for (double x0 : {-0.5, 0.42}) c.boxes.push_back(Part(c.size_m, {x0, y0, 0}, {x0 + 0.08, y0 + 0.08, 0.97}));
    }
    for (double z : {0.2, 0.4, 0.6, 0.8}) c.boxes.push_back(Part(c.size_m, {-0.42, -0.5, z}, {0.42, -0.44, z + 0.02}));
    c.boxes.push_back(Part(c.size_m, {-0.5, -0.5, 0.97}, {0.5, 0.5, 1}));
  }
  {
    ObjectCategory& c = add("bricks pile", {1.0, 0.8, 0.6}, {AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0}, {0.5, 0.5, 0.4}), Part(c.size_m, {-0.4, -0.45, 0.4}, {0.45, 0.4, 0.75}),
               Part(c.size_m, {-0.3, -0.35, 0.75}, {0.25, 0.3, 1})};
  }
  {
    // Bars lying on two timbers.
    ObjectCategory& c = add("rebar", {3.0, 0.4, 0.15}, {AK::kLaydownArea});
    for (double y : {-0.5, -0.1, 0.3}) c.boxes.push_back(Part(c.size_m, {-0.5, y, 0.4}, {0.5, y + 0.2, 1}));
    for (double x : {-0.35, 0.3}) c.boxes.push_back(Part(c.size_m, {x, -0.5, 0}, {x + 0.05, 0.5, 0.4}));
  }
  {
    ObjectCategory& c = add("oil barrel", {0.6, 0.6, 0.9}, {AK::kMepRoom, AK::kLaydownArea});
    AddOctagon(c.size_m, 0, 0, 0.5, 0, 1, &c.boxes);
  }
  {
    ObjectCategory& c = add("concrete mixer", {1.4, 0.8, 1.3}, {AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0}, {0.5, 0.5, 0.25}), Part(c.size_m, {-0.5, -0.05, 0.25}, {-0.4, 0.05, 0.9})};
    AddOctagon(c.size_m, 0.1, 0, 0.28, 0.3, 1, &c.boxes);
  }
  {
    ObjectCategory& c = add("handling cart", {1.0, 0.6, 0.95}, {AK::kCorridor, AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.15}, {0.5, 0.5, 0.25}), Part(c.size_m, {0.44, -0.5, 0.25}, {0.5, 0.5, 1})};
    AddLegs(c.size_m, 0.1, 0.15, &c.boxes);  // wheels
  }
  {
    ObjectCategory& c = add("traffic cone", {0.35, 0.35, 0.7}, {AK::kCorridor, AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0}, {0.5, 0.5, 0.05}), Part(c.size_m, {-0.3, -0.3, 0.05}, {0.3, 0.3, 0.4}),
               Part(c.size_m, {-0.2, -0.2, 0.4}, {0.2, 0.2, 0.75}), Part(c.size_m, {-0.1, -0.1, 0.75}, {0.1, 0.1, 1})};
  }
  {
    ObjectCategory& c = add("safety barrier", {2.0, 0.5, 1.0}, {AK::kCorridor, AK::kLaydownArea});
    for (double x : {-0.5, 0.47}) {
      c.boxes.push_back(Part(c.size_m, {x, -0.5, 0}, {x + 0.03, 0.5, 0.05}));
      c.boxes.push_back(Part(c.size_m, {x, -0.05, 0.05}, {x + 0.03, 0.05, 1}));
    }
    for (double z : {0.5, 0.9}) c.boxes.push_back(Part(c.size_m, {-0.47, -0.05, z}, {0.47, 0.05, z + 0.1}));
  }
  {
    // Axis along y: two square flanges and the core.
    ObjectCategory& c = add("cable drum", {1.0, 0.6, 1.0}, {AK::kMepRoom, AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0}, {0.5, -0.42, 1}), Part(c.size_m, {-0.5, 0.42, 0}, {0.5, 0.5, 1}),
               Part(c.size_m, {-0.3, -0.42, 0.2}, {0.3, 0.42, 0.8})};
  }
  {
    ObjectCategory& c = add("pallet", {1.2, 0.8, 0.15}, {AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.75}, {0.5, 0.5, 1})};
    for (double y : {-0.5, -0.06, 0.38}) c.boxes.push_back(Part(c.size_m, {-0.5, y, 0}, {0.5, y + 0.12, 0.75}));
  }
  {
    ObjectCategory& c = add("cement bags", {1.2, 0.8, 0.5}, {AK::kLaydownArea});
    for (double x : {-0.5, 0.0}) {
      for (double y : {-0.5, 0.0}) c.boxes.push_back(Part(c.size_m, {x, y, 0}, {x + 0.49, y + 0.49, 0.5}));
    }
    c.boxes.push_back(Part(c.size_m, {-0.45, -0.4, 0.5}, {0.45, 0.4, 1}));
  }
  {
    ObjectCategory& c = add("scaffolding", {2.5, 0.8, 2.0}, {AK::kLaydownArea, AK::kCorridor});
    AddLegs(c.size_m, 0.03, 1, &c.boxes);
    for (double z : {0.45, 0.97}) c.boxes.push_back(Part(c.size_m, {-0.47, -0.47, z}, {0.47, 0.47, z + 0.03}));
  }
  {
    ObjectCategory& c = add("wheelbarrow", {1.4, 0.6, 0.6}, {AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.3, -0.5, 0.45}, {0.35, 0.5, 1}), Part(c.size_m, {0.35, -0.1, 0}, {0.5, 0.1, 0.6}),
               Part(c.size_m, {-0.5, -0.45, 0.6}, {-0.3, -0.35, 0.7}), Part(c.size_m, {-0.5, 0.35, 0.6}, {-0.3, 0.45, 0.7}),
               Part(c.size_m, {-0.3, -0.4, 0}, {-0.25, -0.3, 0.45}), Part(c.size_m, {-0.3, 0.3, 0}, {-0.25, 0.4, 0.45})};
  }
  {
    ObjectCategory& c = add("generator", {1.0, 0.6, 0.7}, {AK::kMepRoom, AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.45, -0.45, 0.1}, {0.45, 0.45, 0.9})};
    for (double y : {-0.5, 0.45}) c.boxes.push_back(Part(c.size_m, {-0.5, y, 0}, {0.5, y + 0.05, 1}));
  }
  {
    ObjectCategory& c = add("gas cylinder", {0.25, 0.25, 1.4}, {AK::kMepRoom});
    AddOctagon(c.size_m, 0, 0, 0.5, 0, 0.93, &c.boxes);
    c.boxes.push_back(Part(c.size_m, {-0.2, -0.2, 0.93}, {0.2, 0.2, 1}));
  }
  {
    ObjectCategory& c = add("pipe bundle", {3.0, 0.5, 0.3}, {AK::kMepRoom, AK::kLaydownArea});
    for (double y : {-0.5, -0.15, 0.2}) c.boxes.push_back(Part(c.size_m, {-0.5, y, 0}, {0.5, y + 0.3, 0.5}));
    c.boxes.push_back(Part(c.size_m, {-0.5, -0.3, 0.5}, {0.5, 0.05, 1}));
  }
  {
    ObjectCategory& c = add("plasterboard stack", {2.4, 1.2, 0.4}, {AK::kLaydownArea});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.25}, {0.5, 0.5, 1})};
    for (double x : {-0.4, 0.3}) c.boxes.push_back(Part(c.size_m, {x, -0.5, 0}, {x + 0.1, 0.5, 0.25}));
  }
  {
    ObjectCategory& c = add("sink", {0.6, 0.45, 0.85}, {AK::kRestroom});
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.75}, {0.5, 0.5, 1}), Part(c.size_m, {-0.15, 0.1, 0}, {0.15, 0.5, 0.75})};
  }
  {
    // Carcass, and a door leaf on the front (+y) hinged at the -x edge that swings out by 90 degrees.
    ObjectCategory& c = add("cabinet", {0.8, 0.45, 1.8}, {AK::kTemporaryOffice, AK::kMepRoom});
    c.role = ObjectRole::kContainer;
    const Vector3d& s = c.size_m;
    c.boxes = {Part(s, {-0.5, -0.5, 0}, {0.5, -0.42, 1}),     Part(s, {-0.5, -0.42, 0}, {-0.45, 0.42, 1}),
               Part(s, {0.45, -0.42, 0}, {0.5, 0.42, 1}),     Part(s, {-0.45, -0.42, 0}, {0.45, 0.42, 0.03}),
               Part(s, {-0.45, -0.42, 0.97}, {0.45, 0.42, 1}), Part(s, {-0.5, 0.42, 0}, {0.5, 0.5, 1})};
    c.moving_box = 5;
    const BoxSpec& leaf = c.boxes[5];
    c.moving_box_open = leaf;
    c.moving_box_open.center = Vector3d(-0.5 * s.x() + leaf.half_extents.y(), 0.5 * s.y() + leaf.half_extents.x(), leaf.center.z());
    c.moving_box_open.yaw_rad = kPi / 2;
    c.inside_center = Vector3d(0, 0, 0.5 * s.z());
    c.inside_half_extents = Vector3d(0.45 * s.x(), 0.42 * s.y(), 0.47 * s.z());
  }
  {
    // Tray and lid; the open lid stands up behind the back edge.
    ObjectCategory& c = add("toolbox", {0.5, 0.25, 0.25}, {AK::kMepRoom, AK::kLaydownArea, AK::kTemporaryOffice});
    c.role = ObjectRole::kContainer;
    const Vector3d& s = c.size_m;
    c.boxes = {Part(s, {-0.5, -0.5, 0}, {0.5, 0.5, 0.08}),    Part(s, {-0.5, -0.5, 0.08}, {0.5, -0.42, 0.8}),
               Part(s, {-0.5, 0.42, 0.08}, {0.5, 0.5, 0.8}),  Part(s, {-0.5, -0.42, 0.08}, {-0.44, 0.42, 0.8}),
               Part(s, {0.44, -0.42, 0.08}, {0.5, 0.42, 0.8}), Part(s, {-0.5, -0.5, 0.8}, {0.5, 0.5, 1})};
    c.moving_box = 5;
    const BoxSpec& lid = c.boxes[5];
    c.moving_box_open = lid;
    c.moving_box_open.half_extents = Vector3d(lid.half_extents.x(), lid.half_extents.z(), lid.half_extents.y());
    c.moving_box_open.center = Vector3d(0, -0.5 * s.y() - lid.half_extents.z(), 0.8 * s.z() + lid.half_extents.y());
    c.inside_center = Vector3d(0, 0, 0.44 * s.z());
    c.inside_half_extents = Vector3d(0.44 * s.x(), 0.42 * s.y(), 0.36 * s.z());
  }
  // Seed 002's soft obstacles: sheets hanging from 6 cm above the floor.
  for (auto [name, size] : {std::pair<const char*, Vector3d>{"curtain", {1.4, 0.04, 2.0}}, {"tarp", {3.0, 0.04, 2.2}}}) {
    ObjectCategory& c = add(name, size, {}, false);
    c.role = ObjectRole::kSheet;
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.03}, {0.5, 0.5, 1})};
  }
  {
    // Seed 003's doors: a leaf for a door opening (the BIM mesh leaves doors as holes), hinged at its -x
    // edge; x along the wall, y through it. Sized for the narrowest door (0.9 m x 2.1 m) with 1 cm play.
    ObjectCategory& c = add("door panel", {0.88, 0.04, 2.08}, {}, false);
    c.role = ObjectRole::kDoorPanel;
    c.boxes = {Part(c.size_m, {-0.5, -0.5, 0.005}, {0.5, 0.5, 1})};
    c.moving_box = 0;
    c.moving_box_open = c.boxes[0];
    c.moving_box_open.center = Vector3d(-0.5 * c.size_m.x(), -0.5 * c.size_m.x(), c.boxes[0].center.z());
    c.moving_box_open.yaw_rad = -kPi / 2;
  }
  return all;
}

bool Contains(const std::vector<AreaKind>& kinds, AreaKind k) { return std::find(kinds.begin(), kinds.end(), k) != kinds.end(); }

// ---- geometry ----

Vector3d RotateZ(double yaw, const Vector3d& v) { return Eigen::AngleAxisd(yaw, Vector3d::UnitZ()) * v; }

BoxSpec ToWorld(const BoxSpec& local, const Pose& base, double scale) {
  BoxSpec b = local;
  b.center = base.position + RotateZ(base.yaw_rad, scale * local.center);
  b.half_extents = scale * local.half_extents;
  b.yaw_rad = base.yaw_rad + local.yaw_rad;
  return b;
}

// An oriented rectangle in XY.
struct Rect {
  Vector2d center;
  Vector2d half;
  double yaw;
  Vector2d Axis(int i) const { return i == 0 ? Vector2d(std::cos(yaw), std::sin(yaw)) : Vector2d(-std::sin(yaw), std::cos(yaw)); }
  std::array<Vector2d, 4> Corners() const {
    const Vector2d u = half.x() * Axis(0), v = half.y() * Axis(1);
    return {center - u - v, center + u - v, center + u + v, center - u + v};
  }
};

// Whether two rectangles grown by `gap` / 2 each overlap (separating axis test).
bool Overlap(const Rect& a, const Rect& b, double gap) {
  for (const Rect* r : {&a, &b}) {
    for (int i = 0; i < 2; ++i) {
      const Vector2d axis = r->Axis(i);
      auto radius = [&](const Rect& q) {
        return q.half.x() * std::abs(axis.dot(q.Axis(0))) + q.half.y() * std::abs(axis.dot(q.Axis(1)));
      };
      if (std::abs(axis.dot(a.center - b.center)) >= radius(a) + radius(b) + gap) return false;
    }
  }
  return true;
}

double Distance(const Rect& r, const Vector2d& p) {
  const Vector2d d = p - r.center;
  const double x = std::max(0.0, std::abs(d.dot(r.Axis(0))) - r.half.x());
  const double y = std::max(0.0, std::abs(d.dot(r.Axis(1))) - r.half.y());
  return std::hypot(x, y);
}

// What an object claims of the floor: its boxes, and the swing of what opens.
Eigen::AlignedBox3d ClaimedBounds(const ObjectCategory& c, double scale) {
  std::vector<BoxSpec> boxes = c.boxes;
  if (c.moving_box >= 0) boxes.push_back(c.moving_box_open);
  Eigen::AlignedBox3d b = BoxBounds(boxes);
  return Eigen::AlignedBox3d(scale * b.min(), scale * b.max());
}

Rect Footprint(const Eigen::AlignedBox3d& local, const Pose& base) {
  const Vector2d c = 0.5 * (local.min() + local.max()).head<2>();
  return {base.position.head<2>() + RotateZ(base.yaw_rad, Vector3d(c.x(), c.y(), 0)).head<2>(),
          0.5 * (local.max() - local.min()).head<2>(), base.yaw_rad};
}

PlacedObject MakeObject(const ObjectCategory& c, const Pose& pose, double scale, bool soft, bool openable,
                        uint32_t instance_id) {
  PlacedObject o;
  o.category = c.name;
  o.class_id = c.class_id;
  o.instance_id = instance_id;
  o.pose = pose;
  o.scale = scale;
  o.soft = soft;
  o.openable = openable;
  o.moving_box = openable ? c.moving_box : -1;
  for (const BoxSpec& local : c.boxes) {
    BoxSpec b = ToWorld(local, pose, scale);
    b.class_id = c.class_id;
    b.instance_id = instance_id;
    b.passable = soft;
    o.boxes.push_back(b);
  }
  return o;
}

int StoreyUnder(const World& world, const Vector3d& base) {
  std::optional<WorldHit> hit = world.CastRay(base + Vector3d(0, 0, 0.1), base - Vector3d(0, 0, 1.0));
  const auto& instances = world.mesh().instances;
  if (!hit || hit->body != kStaticMeshBody || hit->instance_id == 0 || hit->instance_id > instances.size()) return -1;
  return instances[hit->instance_id - 1].storey;
}

// Contents of `container`: each category scaled to fit the inside, stacked from its bottom.
void AddContents(const std::vector<const ObjectCategory*>& contents, PlacedObject* container, uint32_t* next_id,
                 std::vector<PlacedObject>* out) {
  const ObjectCategory& c = *FindObjectCategory(container->category);
  const Vector3d inside = 2 * container->scale * c.inside_half_extents;
  const Vector3d bottom = container->scale * (c.inside_center - Vector3d(0, 0, c.inside_half_extents.z()));
  double z = 0;
  for (const ObjectCategory* item : contents) {
    const Vector3d fit = inside.cwiseQuotient(item->size_m);
    const double scale = std::min({1.0, 0.9 * fit.x(), 0.9 * fit.y(), 0.9 * (inside.z() - z) / item->size_m.z()});
    if (scale < 0.05) break;
    Pose pose = container->pose;
    pose.position += RotateZ(pose.yaw_rad, bottom + Vector3d(0, 0, z));
    PlacedObject o = MakeObject(*item, pose, scale, false, false, (*next_id)++);
    o.container_id = container->instance_id;
    o.storey = container->storey;
    o.area = container->area;
    container->contents.push_back(o.instance_id);
    z += scale * item->size_m.z() + 0.01;
    out->push_back(std::move(o));
  }
}

// Uniform doubles in [0, 1) from 53 bits: the same on every standard library, unlike the distributions.
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

double PolygonArea(const std::vector<Vector2d>& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const Vector2d& u = p[i];
    const Vector2d& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - v.x() * u.y();
  }
  return std::abs(0.5 * a);
}

bool InPolygon(const std::vector<Vector2d>& p, const Vector2d& q) {
  bool inside = false;
  for (size_t i = 0, j = p.size() - 1; i < p.size(); j = i++) {
    if ((p[i].y() > q.y()) != (p[j].y() > q.y()) &&
        q.x() < (p[j].x() - p[i].x()) * (q.y() - p[i].y()) / (p[j].y() - p[i].y()) + p[i].x()) {
      inside = !inside;
    }
  }
  return inside;
}

class LayoutGenerator {
 public:
  LayoutGenerator(const World& world, const LayoutInput& input, uint64_t seed)
      : world_(world), input_(input), rng_(seed) {
    for (const FunctionalArea& a : input.areas) {
      area_m2_.push_back(a.polygon.size() >= 3 ? PolygonArea(a.polygon) : 0.0);
    }
    for (const PlacedObject& o : input.existing) {
      const ObjectCategory* c = FindObjectCategory(o.category);
      if (c != nullptr) taken_.push_back(Footprint(ClaimedBounds(*c, o.scale), o.pose));
    }
  }

  // Plan area of the areas where a small body finds floor and room, estimated by probes.
  double FreeFloorArea(const std::vector<double>& weights) {
    double total = 0;
    for (double w : weights) total += w;
    if (total <= 0) return 0;
    int free = 0;
    for (int i = 0; i < kFreeFloorProbes; ++i) {
      const int area = PickArea(weights, total);
      const Vector2d xy = PointIn(input_.areas[area]);
      if (Floor(xy, input_.areas[area].floor_z_m) &&
          world_.Overlaps(Cylinder{0.25, 0.5}, Vector3d(xy.x(), xy.y(), input_.areas[area].floor_z_m + 0.55)).empty()) {
        ++free;
      }
    }
    return total * free / kFreeFloorProbes;
  }

  // An object of `category` somewhere in the areas of positive weight; nullopt after kTriesPerObject.
  std::optional<PlacedObject> Place(const ObjectCategory& c, const std::vector<double>& weights, double total,
                                    bool soft, bool openable, uint32_t instance_id) {
    const Eigen::AlignedBox3d claimed = ClaimedBounds(c, 1.0);
    for (int t = 0; t < kTriesPerObject; ++t) {
      const int a = PickArea(weights, total);
      const FunctionalArea& area = input_.areas[a];
      const Vector2d xy = PointIn(area);
      const double yaw = 2 * kPi * Uniform(rng_);
      std::optional<double> z = Floor(xy, area.floor_z_m);
      if (!z) continue;
      const Pose pose{Vector3d(xy.x(), xy.y(), *z), yaw};
      const Rect rect = Footprint(claimed, pose);
      if (!Fits(rect, claimed, pose)) continue;
      PlacedObject o = MakeObject(c, pose, 1.0, soft, openable, instance_id);
      o.storey = StoreyUnder(world_, pose.position);
      o.area = area.name;
      taken_.push_back(rect);
      return o;
    }
    return std::nullopt;
  }

  int PickArea(const std::vector<double>& weights, double total) {
    double r = Uniform(rng_) * total;
    for (size_t i = 0; i < weights.size(); ++i) {
      if (weights[i] <= 0) continue;
      if (r < weights[i]) return static_cast<int>(i);
      r -= weights[i];
    }
    for (size_t i = weights.size(); i-- > 0;) {
      if (weights[i] > 0) return static_cast<int>(i);
    }
    return 0;
  }

  std::mt19937_64& rng() { return rng_; }
  const std::vector<double>& area_m2() const { return area_m2_; }

 private:
  Vector2d PointIn(const FunctionalArea& area) {
    Eigen::AlignedBox2d box;
    for (const Vector2d& p : area.polygon) box.extend(p);
    for (int i = 0; i < 100; ++i) {
      const Vector2d q = box.min() + Vector2d(Uniform(rng_), Uniform(rng_)).cwiseProduct(box.sizes());
      if (InPolygon(area.polygon, q)) return q;
    }
    return box.center();
  }

  // Height of the floor at `xy` near `floor_z`: the first upward surface below a metre above it.
  std::optional<double> Floor(const Vector2d& xy, double floor_z) const {
    std::optional<WorldHit> hit =
        world_.CastRay(Vector3d(xy.x(), xy.y(), floor_z + 1.0), Vector3d(xy.x(), xy.y(), floor_z - 0.5));
    if (!hit || hit->normal.z() < 0.9 || std::abs(hit->point.z() - floor_z) > 0.1) return std::nullopt;
    return hit->point.z();
  }

  bool Fits(const Rect& rect, const Eigen::AlignedBox3d& claimed, const Pose& pose) const {
    for (const Rect& other : taken_) {
      if (Overlap(rect, other, kGapM)) return false;
    }
    for (const KeepClearDisc& d : input_.keep_clear) {
      if (std::abs(d.center.z() - pose.position.z()) < 1.0 && Distance(rect, d.center.head<2>()) < d.radius_m) return false;
    }
    // Level floor under the whole footprint (no overhang over a stair or a ledge).
    for (const Vector2d& corner : rect.Corners()) {
      std::optional<double> z = Floor(corner, pose.position.z());
      if (!z || std::abs(*z - pose.position.z()) > kFloorToleranceM) return false;
    }
    // Discs along the long side covering the footprint, lifted off the floor, must touch no wall,
    // column or ceiling; the middle must not be inside a solid (a column thicker than the object).
    const int long_axis = rect.half.x() >= rect.half.y() ? 0 : 1;
    const double half_long = rect.half[long_axis], half_short = rect.half[1 - long_axis];
    const int discs = std::max(1, static_cast<int>(std::ceil(half_long / std::max(half_short, 0.05))));
    const double step = 2 * half_long / discs;
    const double radius = std::hypot(0.5 * step, half_short);
    const double z0 = std::max(claimed.min().z(), kFloorToleranceM), z1 = claimed.max().z();
    const Cylinder body{radius, 0.5 * (z1 - z0)};
    for (int i = 0; i < discs; ++i) {
      const Vector2d xy = rect.center + (-half_long + (i + 0.5) * step) * rect.Axis(long_axis);
      const Vector3d centre(xy.x(), xy.y(), pose.position.z() + 0.5 * (z0 + z1));
      if (!world_.Overlaps(body, centre).empty() || world_.InsideSolid(centre)) return false;
    }
    return true;
  }

  const World& world_;
  const LayoutInput& input_;
  std::mt19937_64 rng_;
  std::vector<double> area_m2_;
  std::vector<Rect> taken_;
};

const std::vector<const char*>& ContentCandidates() {
  static const std::vector<const char*> names = {"fire extinguisher", "toolbox", "electrical box", "gas cylinder",
                                                 "traffic cone"};
  return names;
}

}  // namespace

const std::vector<ObjectCategory>& ObjectCatalogue() {
  static const std::vector<ObjectCategory>* catalogue = new std::vector<ObjectCategory>(BuildCatalogue());
  return *catalogue;
}

const ObjectCategory* FindObjectCategory(std::string_view name) {
  for (const ObjectCategory& c : ObjectCatalogue()) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

Eigen::AlignedBox3d BoxBounds(const std::vector<BoxSpec>& boxes) {
  Eigen::AlignedBox3d bounds;
  for (const BoxSpec& b : boxes) {
    const double c = std::abs(std::cos(b.yaw_rad)), s = std::abs(std::sin(b.yaw_rad));
    const Vector3d h(c * b.half_extents.x() + s * b.half_extents.y(), s * b.half_extents.x() + c * b.half_extents.y(),
                     b.half_extents.z());
    bounds.extend(b.center - h);
    bounds.extend(b.center + h);
  }
  return bounds;
}

std::vector<MeshClass> ObjectClasses() {
  std::vector<MeshClass> classes;
  for (const ObjectCategory& c : ObjectCatalogue()) classes.push_back({c.class_id, c.name, 0});
  return classes;
}

absl::Status ValidateClutterConfig(const ClutterConfig& config) {
  for (size_t i = 0; i < config.categories.size(); ++i) {
    const ObjectCategory* c = FindObjectCategory(config.categories[i]);
    if (c == nullptr || !c->in_seed_001) {
      return absl::InvalidArgumentError(absl::StrCat("clutter.categories[", i, "]: unknown category '",
                                                     config.categories[i].substr(0, 100),
                                                     "' (the 26 of seed 001, e.g. 'fire extinguisher')"));
    }
  }
  if (!(config.density_per_m2 > 0 && config.density_per_m2 <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("clutter.density_per_m2: ", config.density_per_m2, " is outside (0, 1] objects per m2"));
  }
  for (auto [name, count] : {std::pair<const char*, uint32_t>{"soft_obstacle_count", config.soft_obstacle_count},
                             {"rigid_lookalike_count", config.rigid_lookalike_count},
                             {"openable_container_count", config.openable_container_count}}) {
    if (count > kMaxSpecialObjects) {
      return absl::InvalidArgumentError(absl::StrCat("clutter.", name, ": ", count, " is more than ", kMaxSpecialObjects));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<PlacedObject>> PlaceObjects(const World& world, const std::vector<ObjectPlacement>& placements,
                                                       uint32_t first_instance_id) {
  std::vector<PlacedObject> out;
  uint32_t next_id = first_instance_id;
  for (size_t i = 0; i < placements.size(); ++i) {
    const ObjectPlacement& p = placements[i];
    const std::string field = absl::StrCat("placements[", i, "]");
    const ObjectCategory* c = FindObjectCategory(p.category);
    if (c == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".category: unknown category '", p.category.substr(0, 100), "'"));
    }
    if (!p.pose.position.allFinite() || !std::isfinite(p.pose.yaw_rad)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".pose: not finite"));
    }
    if (!(p.scale > 0 && p.scale <= 10)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".scale: ", p.scale, " is outside (0, 10]"));
    }
    if (p.soft && c->role != ObjectRole::kSheet) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".soft: a '", c->name, "' is not a soft sheet (curtain, tarp)"));
    }
    if (p.openable && c->moving_box < 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".openable: a '", c->name, "' does not open"));
    }
    std::vector<const ObjectCategory*> contents;
    for (size_t k = 0; k < p.contents.size(); ++k) {
      const ObjectCategory* item = FindObjectCategory(p.contents[k]);
      if (item == nullptr) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".contents[", k, "]: unknown category '", p.contents[k].substr(0, 100), "'"));
      }
      contents.push_back(item);
    }
    if (!contents.empty() && c->role != ObjectRole::kContainer) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".contents: a '", c->name, "' holds nothing (cabinet, toolbox do)"));
    }
    PlacedObject o = MakeObject(*c, p.pose, p.scale, p.soft, p.openable, next_id++);
    o.storey = StoreyUnder(world, p.pose.position);
    std::vector<PlacedObject> inside;
    AddContents(contents, &o, &next_id, &inside);
    out.push_back(std::move(o));
    for (PlacedObject& item : inside) out.push_back(std::move(item));
  }
  return out;
}

std::vector<PlacedObject> GenerateLayout(const World& world, const LayoutInput& input, const ClutterConfig& config,
                                         uint32_t first_instance_id) {
  std::vector<PlacedObject> out;
  if (!config.enabled || input.areas.empty()) return out;
  LayoutGenerator gen(world, input, config.layout_seed);
  uint32_t next_id = first_instance_id;

  // Clutter: per area, the categories its kind admits (and the config asks for).
  std::vector<std::vector<const ObjectCategory*>> admitted(input.areas.size());
  std::vector<double> clutter_weights(input.areas.size(), 0.0);
  for (size_t a = 0; a < input.areas.size(); ++a) {
    for (const ObjectCategory& c : ObjectCatalogue()) {
      if (!c.in_seed_001) continue;
      if (input.areas[a].kind != AreaKind::kOther && !Contains(c.areas, input.areas[a].kind)) continue;
      if (!config.categories.empty() &&
          std::find(config.categories.begin(), config.categories.end(), c.name) == config.categories.end()) {
        continue;
      }
      admitted[a].push_back(&c);
    }
    if (!admitted[a].empty()) clutter_weights[a] = gen.area_m2()[a];
  }
  double clutter_total = 0;
  for (double w : clutter_weights) clutter_total += w;
  const int clutter_count = static_cast<int>(std::lround(config.density_per_m2 * gen.FreeFloorArea(clutter_weights)));
  for (int i = 0; i < clutter_count && clutter_total > 0; ++i) {
    // The area first (by area), then a category it admits.
    const int a = gen.PickArea(clutter_weights, clutter_total);
    const ObjectCategory& c = *admitted[a][gen.rng()() % admitted[a].size()];
    std::vector<double> only(input.areas.size(), 0.0);
    only[a] = 1.0;
    if (auto o = gen.Place(c, only, 1.0, false, false, next_id)) {
      ++next_id;
      out.push_back(std::move(*o));
    }
  }

  // Sheets and containers anywhere.
  const std::vector<double>& all = gen.area_m2();
  double all_total = 0;
  for (double w : all) all_total += w;
  const ObjectCategory* sheets[] = {FindObjectCategory("curtain"), FindObjectCategory("tarp")};
  for (bool soft : {true, false}) {
    const uint32_t count = soft ? config.soft_obstacle_count : config.rigid_lookalike_count;
    for (uint32_t i = 0; i < count; ++i) {
      const ObjectCategory& c = *sheets[gen.rng()() % 2];
      if (auto o = gen.Place(c, all, all_total, soft, false, next_id)) {
        ++next_id;
        out.push_back(std::move(*o));
      }
    }
  }
  const ObjectCategory* containers[] = {FindObjectCategory("cabinet"), FindObjectCategory("toolbox")};
  for (uint32_t i = 0; i < config.openable_container_count; ++i) {
    const ObjectCategory& c = *containers[gen.rng()() % 2];
    const ObjectCategory* item = FindObjectCategory(ContentCandidates()[gen.rng()() % ContentCandidates().size()]);
    if (auto o = gen.Place(c, all, all_total, false, true, next_id)) {
      ++next_id;
      std::vector<PlacedObject> inside;
      AddContents({item}, &*o, &next_id, &inside);
      out.push_back(std::move(*o));
      for (PlacedObject& x : inside) out.push_back(std::move(x));
    }
  }
  return out;
}

std::vector<FunctionalArea> AreasFromSpaces(const std::vector<SpaceArea>& spaces) {
  // Lower-case words that name an area kind (English, German, Russian as the shared exports use).
  static const std::vector<std::pair<AreaKind, std::vector<std::string>>> kWords = {
      {AreaKind::kMepRoom, {"mep", "mechanical", "electrical", "technik", "hvac", "plant", "server", "техн"}},
      {AreaKind::kRestroom, {"toilet", "restroom", "wc", "bath", "washroom", "sanit", "санузел", "туалет"}},
      {AreaKind::kTemporaryOffice, {"office", "büro", "buero", "site office", "кабинет", "офис"}},
      {AreaKind::kLaydownArea, {"storage", "store", "laydown", "lager", "depot", "garage", "склад"}},
  };
  std::vector<FunctionalArea> areas;
  for (const SpaceArea& space : spaces) {
    if (space.outline.size() < 3 || space.kind == 'S') continue;  // no clutter on stairs
    FunctionalArea area;
    area.name = space.code;
    area.polygon = space.outline;
    area.floor_z_m = space.floor_z_m;
    area.kind = space.kind == 'H' ? AreaKind::kCorridor : AreaKind::kOther;
    std::string text = space.name + " " + space.long_name;
    for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));  // ASCII only
    for (const auto& [kind, words] : kWords) {
      if (area.kind != AreaKind::kOther) break;
      for (const std::string& word : words) {
        if (text.find(word) != std::string::npos) {
          area.kind = kind;
          break;
        }
      }
    }
    areas.push_back(std::move(area));
  }
  return areas;
}

std::vector<FunctionalArea> AreasFromMesh(const WorldMesh& mesh) {
  const uint16_t floor_class = mesh.ClassId("floor");
  std::vector<FunctionalArea> areas;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (floor_class != 0 && mesh.triangle_class[t] != floor_class) continue;
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const Vector3d a = mesh.vertices[tri[0]].cast<double>(), b = mesh.vertices[tri[1]].cast<double>(),
                   c = mesh.vertices[tri[2]].cast<double>();
    const Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 0.02 || n.z() < 0.9 * n.norm()) continue;  // < 0.01 m2, or not facing up
    FunctionalArea area;
    const uint32_t instance = mesh.triangle_instance[t];
    if (instance > 0 && instance <= mesh.instances.size()) {
      const MeshInstance& m = mesh.instances[instance - 1];
      area.name = !m.code.empty() ? m.code : m.name;
    }
    area.polygon = {a.head<2>(), b.head<2>(), c.head<2>()};
    area.floor_z_m = (a.z() + b.z() + c.z()) / 3;
    areas.push_back(std::move(area));
  }
  return areas;
}

std::vector<KeepClearDisc> DoorwaysFromMesh(const World& world, double radius_m) {
  const WorldMesh& mesh = world.mesh();
  const uint16_t wall = mesh.ClassId("wall");
  std::vector<KeepClearDisc> discs;
  if (wall == 0) return discs;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (mesh.triangle_class[t] != wall) continue;
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const Vector3d a = mesh.vertices[tri[0]].cast<double>(), b = mesh.vertices[tri[1]].cast<double>(),
                   c = mesh.vertices[tri[2]].cast<double>();
    const Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6 || n.z() > -0.9 * n.norm()) continue;  // not facing down
    const Vector3d centroid = (a + b + c) / 3;
    std::optional<WorldHit> below = world.CastRay(centroid - Vector3d(0, 0, 0.01), centroid - Vector3d(0, 0, 3.0));
    if (!below || below->class_id == wall || below->normal.z() < 0.9) continue;  // a window sill or pane
    const double height = centroid.z() - below->point.z();
    if (height < 1.8 || height > 2.6) continue;
    const bool known = std::any_of(discs.begin(), discs.end(), [&](const KeepClearDisc& d) {
      return (d.center - below->point).norm() < 0.6;
    });
    if (!known) discs.push_back({below->point, radius_m});
  }
  return discs;
}

std::vector<BoxSpec> OpenedBoxes(const PlacedObject& object, const Eigen::Vector2d& opener_xy) {
  std::vector<BoxSpec> boxes = object.boxes;
  const ObjectCategory* c = FindObjectCategory(object.category);
  if (!object.openable || c == nullptr || object.moving_box < 0) return boxes;
  BoxSpec open = c->moving_box_open;
  if (c->role == ObjectRole::kDoorPanel) {
    // The leaf swings away from the opener: to -y as catalogued when the opener is in front (+y).
    const Vector3d local = RotateZ(-object.pose.yaw_rad, Vector3d(opener_xy.x(), opener_xy.y(), 0) - object.pose.position);
    if (local.y() < 0) {
      open.center.y() = -open.center.y();
      open.yaw_rad = -open.yaw_rad;
    }
  }
  BoxSpec world = ToWorld(open, object.pose, object.scale);
  world.class_id = object.class_id;
  world.instance_id = object.instance_id;
  world.passable = object.soft;
  boxes[object.moving_box] = world;
  return boxes;
}

int OpenableInReach(const std::vector<PlacedObject>& objects, const std::vector<bool>& open, const Pose& pose,
                    double reach_m, double max_bearing_rad) {
  const Vector2d p = pose.position.head<2>();
  const Vector2d heading(std::cos(pose.yaw_rad), std::sin(pose.yaw_rad));
  int best = -1;
  double best_distance = reach_m;
  for (size_t i = 0; i < objects.size(); ++i) {
    const PlacedObject& o = objects[i];
    if (!o.openable || o.moving_box < 0 || (i < open.size() && open[i])) continue;
    const BoxSpec& b = o.boxes[o.moving_box];
    if (b.center.z() + b.half_extents.z() < pose.position.z() - 1.0 || b.center.z() - b.half_extents.z() > pose.position.z() + 2.0) {
      continue;  // another storey
    }
    const Rect rect{b.center.head<2>(), b.half_extents.head<2>(), b.yaw_rad};
    const double d = Distance(rect, p);
    if (d > best_distance) continue;
    // Bearing of the nearest footprint point (the centre when the robot stands over it).
    const Vector2d local(std::clamp((p - rect.center).dot(rect.Axis(0)), -rect.half.x(), rect.half.x()),
                         std::clamp((p - rect.center).dot(rect.Axis(1)), -rect.half.y(), rect.half.y()));
    const Vector2d nearest = rect.center + local.x() * rect.Axis(0) + local.y() * rect.Axis(1);
    const Vector2d to = (d > 1e-6 ? nearest : rect.center) - p;
    if (to.norm() > 1e-6 && heading.dot(to.normalized()) < std::cos(max_bearing_rad)) continue;
    best = static_cast<int>(i);
    best_distance = d;
  }
  return best;
}

void AppendBoxTriangles(const std::vector<BoxSpec>& boxes, WorldMesh* mesh) {
  // Corner k has x = bit 0, y = bit 1, z = bit 2; each face as two counter-clockwise triangles seen from outside.
  static constexpr int kFaces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const BoxSpec& b : boxes) {
    const int base = static_cast<int>(mesh->vertices.size());
    for (int k = 0; k < 8; ++k) {
      const Vector3d corner((k & 1 ? 1 : -1) * b.half_extents.x(), (k & 2 ? 1 : -1) * b.half_extents.y(),
                            (k & 4 ? 1 : -1) * b.half_extents.z());
      mesh->vertices.push_back((b.center + RotateZ(b.yaw_rad, corner)).cast<float>());
    }
    for (const auto& q : kFaces) {
      mesh->triangles.emplace_back(base + q[0], base + q[1], base + q[2]);
      mesh->triangles.emplace_back(base + q[0], base + q[2], base + q[3]);
      for (int k = 0; k < 2; ++k) {
        mesh->triangle_class.push_back(b.class_id);
        mesh->triangle_instance.push_back(b.instance_id);
      }
    }
  }
}

void AppendObjects(const std::vector<PlacedObject>& objects, WorldMesh* mesh) {
  for (const MeshClass& c : ObjectClasses()) {
    const bool known = std::any_of(mesh->classes.begin(), mesh->classes.end(), [&](const MeshClass& m) { return m.id == c.id; });
    if (!known) mesh->classes.push_back(c);
  }
  for (const PlacedObject& o : objects) {
    AppendBoxTriangles(o.boxes, mesh);
    MeshInstance instance;
    instance.class_id = o.class_id;
    instance.name = o.category;
    instance.storey = o.storey;
    if (mesh->instances.size() < o.instance_id) mesh->instances.resize(o.instance_id);
    mesh->instances[o.instance_id - 1] = instance;
  }
}

}  // namespace sitenav::sim
