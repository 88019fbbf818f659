#include "services/bim_ingest/scene_graph.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <queue>
#include <set>
#include <tuple>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "Eigen/Eigenvalues"
#include "absl/strings/str_format.h"

namespace sitenav::bim {
namespace {

// Default wall thickness when a door's host wall is unknown, in metres.
constexpr double kDefaultWallThicknessM = 0.3;
// Corridors recognised by shape are at most this wide (metres).
constexpr double kMaxCorridorWidthM = 3.5;
// Open passages whose virtual boundaries name no element (Revit writes $) are found by geometry: two
// spaces with such boundaries whose outlines touch (closer than kPassageGapM, so not across a wall) over
// at least kMinPassageM are joined.
constexpr double kPassageGapM = 0.05;
constexpr double kMinPassageM = 0.6;
// Probe distances beyond the wall faces, nearest first (metres).
constexpr double kProbeOffsetsM[] = {0.25, 0.5, 1.0};

std::string Lower(const std::string& s) {
  std::string out = s;
  for (char& c : out) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return out;
}

bool NameMatches(const IfcIdentity& id, const std::vector<const char*>& words) {
  const std::string text = Lower(id.name + " " + id.long_name + " " + id.object_type);
  for (const char* word : words) {
    if (text.find(word) != std::string::npos) return true;
  }
  return false;
}

// Words of staircase and hallway names in the languages real exports use (ASCII lower-cased; Cyrillic
// listed in both capitalisations).
const std::vector<const char*>& StairWords() {
  static const auto* words = new std::vector<const char*>{
      "stair", "treppe", "escalier", "escalera", "scala", "trappa", "trap", "schody", "лестни", "Лестни", "ЛЕСТНИ",
      "楼梯"};
  return *words;
}

const std::vector<const char*>& HallwayWords() {
  static const auto* words = new std::vector<const char*>{
      // Not "hall" alone: lecture, assembly and sports halls are rooms (a space named just "Hall" is
      // matched whole, in ClassifySpace).
      "corridor", "hallway", "entrance hall", "flur", "diele", "korridor", "gang", "lobby", "foyer", "entrance",
      "vestibule",
      "passage", "couloir", "pasillo", "circulation", "коридор", "Коридор", "КОРИДОР", "холл", "Холл", "прихож",
      "Прихож", "вестибюл", "Вестибюл", "тамбур", "Тамбур", "走廊", "大厅"};
  return *words;
}

// The space on `storey` whose footprint contains p (the smallest when several do); -1 if none.
int SpaceAt(const BuildingModel& model, const Eigen::Vector2d& p, int storey) {
  int best = -1;
  double best_area = 0;
  for (int i = 0; i < static_cast<int>(model.spaces.size()); ++i) {
    const Space& space = model.spaces[i];
    if (space.storey != storey || !space.solid.has_geometry) continue;
    if (!space.solid.footprint.Contains(p)) continue;
    double area = space.solid.footprint.Area();
    if (best < 0 || area < best_area) {
      best = i;
      best_area = area;
    }
  }
  return best;
}

// Up to `max_samples` points of a footprint on a regular grid (at least its centroid).
std::vector<Eigen::Vector2d> Samples(const Footprint& footprint, int max_samples = 400) {
  std::vector<Eigen::Vector2d> points;
  if (footprint.empty()) return points;
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const Polygon2& polygon : footprint.polygons) {
    for (const Eigen::Vector2d& v : polygon.outer) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
  const double area = std::max(1e-6, (hi - lo).prod());
  const double step = std::max(0.05, std::sqrt(area / max_samples));
  for (double y = lo.y() + step / 2; y < hi.y(); y += step) {
    for (double x = lo.x() + step / 2; x < hi.x(); x += step) {
      if (footprint.Contains({x, y})) points.emplace_back(x, y);
    }
  }
  if (points.empty()) points.push_back(footprint.Centroid());
  return points;
}

// The space on `storey` that holds most of `samples`; -1 if none holds any.
int MostOverlapping(const BuildingModel& model, const std::vector<Eigen::Vector2d>& samples, int storey) {
  std::map<int, int> votes;
  for (const Eigen::Vector2d& p : samples) {
    int space = SpaceAt(model, p, storey);
    if (space >= 0) ++votes[space];
  }
  int best = -1;
  int best_votes = 0;
  for (const auto& [space, count] : votes) {
    if (count > best_votes) {
      best = space;
      best_votes = count;
    }
  }
  return best;
}

// Spaces found on the two sides of an opening: probes through the wall, nearest first.
std::pair<int, int> ProbeBothSides(const BuildingModel& model, const Opening& opening) {
  double thickness = kDefaultWallThicknessM;
  if (opening.host_wall >= 0 && model.walls[opening.host_wall].thickness_m > 0.01) {
    thickness = std::min(1.5, model.walls[opening.host_wall].thickness_m);
  }
  const Eigen::Vector2d p = opening.position.head<2>();
  Eigen::Vector2d n = opening.normal;
  if (n.norm() < 1e-9) n = Eigen::Vector2d::UnitX();
  n.normalize();
  int front = -1;
  int back = -1;
  for (double offset : kProbeOffsetsM) {
    const double d = thickness / 2 + offset;
    if (front < 0) front = SpaceAt(model, p + n * d, opening.storey);
    if (back < 0) back = SpaceAt(model, p - n * d, opening.storey);
  }
  return {front, back};
}

// Whether p lies on a floor slab of `storey` (inside the building though maybe in no space).
bool OnFloorSlab(const BuildingModel& model, const Eigen::Vector2d& p, int storey) {
  for (const Element& slab : model.slabs) {
    if (slab.storey == storey && slab.solid.has_geometry && slab.solid.footprint.Contains(p)) return true;
  }
  return false;
}

// For a door with a space on one side only: whether the other side is outside the building.
bool FarSideOutside(const BuildingModel& model, const Opening& opening, int found) {
  const Eigen::Vector2d p = opening.position.head<2>();
  Eigen::Vector2d n = opening.normal.norm() > 1e-9 ? opening.normal.normalized() : Eigen::Vector2d::UnitX();
  const Footprint& footprint = model.spaces[found].solid.footprint;
  // The far side is the one whose probe is not in the space that was found.
  for (double d : {0.5, 1.0}) {
    for (const Eigen::Vector2d& probe : {Eigen::Vector2d(p + n * d), Eigen::Vector2d(p - n * d)}) {
      if (!footprint.Contains(probe) && OnFloorSlab(model, probe, opening.storey)) return false;
    }
  }
  return true;
}

// Floor number of a storey in codes: storeys are sorted by elevation, the lowest is floor 1.
int FloorNumber(int storey) { return storey < 0 ? 0 : storey + 1; }

// The room number a name gives on `floor` ("105" on floor 1 -> 5), or 0 when the name is no room number
// of that floor: the floor number followed by two digits, not 00.
int RoomNumber(const std::string& name, int floor) {
  const std::string prefix = std::to_string(floor);
  if (floor < 1 || name.size() != prefix.size() + 2 || name.compare(0, prefix.size(), prefix) != 0) return 0;
  const char a = name[prefix.size()], b = name[prefix.size() + 1];
  if (!absl::ascii_isdigit(a) || !absl::ascii_isdigit(b)) return 0;
  return (a - '0') * 10 + (b - '0');
}

// Type-Floor-ID codes: per floor, in a deterministic order (by position, then STEP id). Items whose name
// is a room number of their floor ("105", as Revit and ArchiCAD write room numbers) keep that number
// (H105) when no other item of the floor claims it; the others take the free numbers in order.
std::vector<std::string> Codes(const std::vector<char>& letters, const std::vector<int>& storeys,
                               const std::vector<Eigen::Vector2d>& positions, const std::vector<uint64_t>& step_ids,
                               const std::vector<std::string>& names = {}) {
  const size_t n = letters.size();
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  auto key = [&](size_t i) {
    return std::make_tuple(storeys[i], std::llround(positions[i].x() * 100), std::llround(positions[i].y() * 100),
                           step_ids[i]);
  };
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
  // Room numbers claimed exactly once on their floor.
  std::vector<int> room(n, 0);
  std::map<std::pair<int, int>, int> claims;
  for (size_t i = 0; i < names.size() && i < n; ++i) {
    room[i] = RoomNumber(names[i], FloorNumber(storeys[i]));
    if (room[i] > 0) ++claims[{FloorNumber(storeys[i]), room[i]}];
  }
  std::map<int, std::set<int>> taken;  // floor -> numbers
  for (size_t i = 0; i < n; ++i) {
    if (room[i] > 0 && claims[{FloorNumber(storeys[i]), room[i]}] != 1) room[i] = 0;
    if (room[i] > 0) taken[FloorNumber(storeys[i])].insert(room[i]);
  }
  std::vector<std::string> codes(n);
  std::map<int, int> next_on_floor;
  std::set<std::string> used;
  for (size_t i : order) {
    const int floor = FloorNumber(storeys[i]);
    int index = room[i];
    if (index == 0) {
      do {
        index = ++next_on_floor[floor];
      } while (taken[floor].count(index));
    }
    std::string code = absl::StrFormat("%c%d%02d", letters[i], floor, index);
    // Floors past 9 with 100+ items could collide ("1105" = floor 1 #105 = floor 11 #05): disambiguate.
    while (used.count(code)) code += "'";
    used.insert(code);
    codes[i] = code;
  }
  return codes;
}

// Ratio of the long to the short principal axis of a footprint's sample points.
double Elongation(const Footprint& footprint) {
  std::vector<Eigen::Vector2d> points = Samples(footprint, 200);
  if (points.size() < 3) return 1.0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(cov);
  double small = std::max(solver.eigenvalues()(0), 1e-12);
  return std::sqrt(solver.eigenvalues()(1) / small);
}

// Width of a long shape (a stair flight): area over length, from the principal-axis ratio.
double ShortSide(const Footprint& footprint) {
  const double area = footprint.Area();
  if (area <= 0) return 0.0;
  return std::sqrt(area / Elongation(footprint));
}

// Length (metres) along which the outline of `a` runs within kPassageGapM of the inside of `b`, and the
// middle of that stretch (its length-weighted mean point).
double SharedOutline(const Footprint& a, const Footprint& b, Eigen::Vector2d* middle = nullptr) {
  double shared = 0;
  Eigen::Vector2d weighted = Eigen::Vector2d::Zero();
  for (const Polygon2& polygon : a.polygons) {
    const auto& ring = polygon.outer;
    const size_t n = ring.size();
    if (n < 3) continue;
    double signed_area = 0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d& p = ring[i];
      const Eigen::Vector2d& q = ring[(i + 1) % n];
      signed_area += p.x() * q.y() - q.x() * p.y();
    }
    const double outward_sign = signed_area >= 0 ? 1.0 : -1.0;  // right-hand normal points out of a CCW ring
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d p = ring[i];
      const Eigen::Vector2d q = ring[(i + 1) % n];
      const double length = (q - p).norm();
      if (length < 1e-9) continue;
      const Eigen::Vector2d along = (q - p) / length;
      const Eigen::Vector2d out = outward_sign * Eigen::Vector2d(along.y(), -along.x());
      const int steps = std::max(1, static_cast<int>(std::ceil(length / 0.1)));
      for (int k = 0; k < steps; ++k) {
        const Eigen::Vector2d at = p + along * ((k + 0.5) * length / steps);
        if (b.Contains(at + out * kPassageGapM)) {
          shared += length / steps;
          weighted += at * (length / steps);
        }
      }
    }
  }
  if (middle != nullptr && shared > 0) *middle = weighted / shared;
  return shared;
}

// Distance from p to the nearest edge of any ring of the footprint.
double DistanceToOutline(const Footprint& footprint, const Eigen::Vector2d& p) {
  double best = 1e300;
  auto ring_distance = [&](const std::vector<Eigen::Vector2d>& ring) {
    for (size_t i = 0; i < ring.size(); ++i) {
      const Eigen::Vector2d a = ring[i];
      const Eigen::Vector2d b = ring[(i + 1) % ring.size()];
      const Eigen::Vector2d ab = b - a;
      const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
      best = std::min(best, (a + t * ab - p).norm());
    }
  };
  for (const Polygon2& polygon : footprint.polygons) {
    ring_distance(polygon.outer);
    for (const auto& hole : polygon.holes) ring_distance(hole);
  }
  return best;
}

}  // namespace

Eigen::Vector2d InteriorPoint(const Footprint& footprint) {
  const Eigen::Vector2d centroid = footprint.Centroid();
  if (footprint.empty()) return centroid;
  if (footprint.Contains(centroid) && DistanceToOutline(footprint, centroid) >= 0.5) return centroid;
  Eigen::Vector2d best = centroid;
  double best_distance = -1;
  for (const Eigen::Vector2d& p : Samples(footprint, 400)) {
    const double d = DistanceToOutline(footprint, p);
    if (d > best_distance) {
      best = p;
      best_distance = d;
    }
  }
  return best;
}

char SpaceKindLetter(SpaceKind kind) {
  switch (kind) {
    case SpaceKind::kRoom: return 'R';
    case SpaceKind::kHallway: return 'H';
    case SpaceKind::kStaircase: return 'S';
  }
  return 'R';
}

SpaceKind ClassifySpace(const BuildingModel& model, int space_index, int door_count, KindReason* reason) {
  KindReason unused;
  if (reason == nullptr) reason = &unused;
  const Space& space = model.spaces[space_index];
  *reason = KindReason::kName;
  if (NameMatches(space.id, StairWords())) return SpaceKind::kStaircase;
  // A stair standing in the space, or arriving in it from the storey below.
  if (space.solid.has_geometry) {
    for (const Stair& stair : model.stairs) {
      // The model gives a stair its own geometry, else the union of its flights.
      const Footprint& footprint = stair.solid.footprint;
      if (footprint.empty()) continue;
      if (stair.storey != space.storey) continue;
      int inside = 0;
      std::vector<Eigen::Vector2d> samples = Samples(footprint, 100);
      for (const Eigen::Vector2d& p : samples) inside += space.solid.footprint.Contains(p) ? 1 : 0;
      if (inside * 3 >= static_cast<int>(samples.size())) {
        *reason = KindReason::kStairOverlap;
        return SpaceKind::kStaircase;
      }
    }
  }
  if (NameMatches(space.id, HallwayWords()) || Lower(space.id.long_name) == "hall" || Lower(space.id.name) == "hall") {
    return SpaceKind::kHallway;
  }
  // Long and narrow with several doors, as corridors are.
  if (space.solid.has_geometry && door_count >= 3 && Elongation(space.solid.footprint) >= 3.0 &&
      ShortSide(space.solid.footprint) <= kMaxCorridorWidthM) {
    *reason = KindReason::kShape;
    return SpaceKind::kHallway;
  }
  *reason = KindReason::kDefault;
  return SpaceKind::kRoom;
}

SceneGraph BuildSceneGraph(const BuildingModel& model) {
  SceneGraph graph;
  const int space_count = static_cast<int>(model.spaces.size());

  // Doors and passages -> spaces, from the space boundaries first.
  std::map<uint64_t, int> door_by_step_id;
  for (int i = 0; i < static_cast<int>(model.doors.size()); ++i) door_by_step_id[model.doors[i].id.step_id] = i;
  std::map<int, std::set<int>> door_spaces;
  std::map<uint64_t, std::set<int>> virtual_spaces;
  std::set<int> unpaired_virtual;  // spaces with virtual boundaries that name no element
  for (const SpaceBoundary& boundary : model.space_boundaries) {
    if (boundary.space < 0 || boundary.space >= space_count) continue;
    auto door = door_by_step_id.find(boundary.element_step_id);
    if (door != door_by_step_id.end()) {
      door_spaces[door->second].insert(boundary.space);
    } else if (boundary.is_virtual && boundary.element_step_id != 0) {
      virtual_spaces[boundary.element_step_id].insert(boundary.space);
    } else if (boundary.is_virtual) {
      unpaired_virtual.insert(boundary.space);
    }
  }

  for (int d = 0; d < static_cast<int>(model.doors.size()); ++d) {
    const Opening& door = model.doors[d];
    auto bounded = door_spaces.find(d);
    std::vector<int> spaces;
    ConnectionSource source = ConnectionSource::kSpaceBoundary;
    if (bounded != door_spaces.end()) {
      spaces.assign(bounded->second.begin(), bounded->second.end());
      if (spaces.size() > 2) {
        // Three or more spaces at one door: keep the two the opening actually joins, when the probes
        // find them among the bounded spaces; otherwise join them all.
        auto [front, back] = ProbeBothSides(model, door);
        if (front >= 0 && back >= 0 && front != back && bounded->second.count(front) && bounded->second.count(back)) {
          spaces = {front, back};
        }
      }
    } else {
      source = ConnectionSource::kGeometry;
      auto [front, back] = ProbeBothSides(model, door);
      if (front >= 0) spaces.push_back(front);
      if (back >= 0 && back != front) spaces.push_back(back);
    }
    if (spaces.empty()) {
      graph.warnings.push_back(absl::StrCat("line ", door.id.line, ": door #", door.id.step_id,
                                            " joins no space (no boundaries, probes found none)"));
      continue;
    }
    if (spaces.size() == 1) {
      DoorConnection exit{d, spaces[0], -1, door.width_m, false, source};
      exit.position = door.position;
      exit.storey = door.storey;
      // A space boundary naming one space is the file's word for an exterior door; a probe that finds
      // no space may have landed on a landing inside the building.
      exit.to_outside = source == ConnectionSource::kSpaceBoundary || FarSideOutside(model, door, spaces[0]);
      graph.connections.push_back(exit);
      continue;
    }
    for (size_t a = 0; a < spaces.size(); ++a) {
      for (size_t b = a + 1; b < spaces.size(); ++b) {
        DoorConnection c{d, spaces[a], spaces[b], door.width_m, false, source};
        c.position = door.position;
        c.storey = door.storey;
        graph.connections.push_back(c);
      }
    }
  }
  // An open passage's width and middle: where the outlines of its two spaces run together.
  auto passage = [&model](int a, int b, ConnectionSource source) {
    DoorConnection c{-1, a, b, 0.0, true, source};
    const Space& first = model.spaces[a];
    const Space& second = model.spaces[b];
    c.storey = first.storey;
    if (!first.solid.has_geometry || !second.solid.has_geometry) return c;
    Eigen::Vector2d middle_ab = Eigen::Vector2d::Zero(), middle_ba = Eigen::Vector2d::Zero();
    const double ab = SharedOutline(first.solid.footprint, second.solid.footprint, &middle_ab);
    const double ba = SharedOutline(second.solid.footprint, first.solid.footprint, &middle_ba);
    c.width_m = std::max(ab, ba);
    const Eigen::Vector2d middle = ab >= ba ? middle_ab : middle_ba;
    c.position = {middle.x(), middle.y(), first.solid.z_min_m};
    return c;
  };
  for (const auto& [element, spaces] : virtual_spaces) {
    std::vector<int> list(spaces.begin(), spaces.end());
    for (size_t a = 0; a < list.size(); ++a) {
      for (size_t b = a + 1; b < list.size(); ++b) {
        graph.connections.push_back(passage(list[a], list[b], ConnectionSource::kSpaceBoundary));
      }
    }
  }

  for (auto a = unpaired_virtual.begin(); a != unpaired_virtual.end(); ++a) {
    for (auto b = std::next(a); b != unpaired_virtual.end(); ++b) {
      const Space& first = model.spaces[*a];
      const Space& second = model.spaces[*b];
      if (first.storey != second.storey || !first.solid.has_geometry || !second.solid.has_geometry) continue;
      DoorConnection c = passage(*a, *b, ConnectionSource::kGeometry);
      if (c.width_m >= kMinPassageM) graph.connections.push_back(c);
    }
  }

  // Stairs -> the staircase space they stand in and the one they arrive in on the next storey.
  for (int s = 0; s < static_cast<int>(model.stairs.size()); ++s) {
    const Stair& stair = model.stairs[s];
    const Footprint& footprint = stair.solid.footprint;  // own geometry, else the union of the flights
    if (footprint.empty() || stair.storey < 0) {
      graph.warnings.push_back(absl::StrCat("line ", stair.id.line, ": stair #", stair.id.step_id,
                                            " has no footprint or storey; not connected"));
      continue;
    }
    std::vector<Eigen::Vector2d> samples = Samples(footprint);
    int lower = MostOverlapping(model, samples, stair.storey);
    int upper = stair.storey + 1 < static_cast<int>(model.storeys.size())
                    ? MostOverlapping(model, samples, stair.storey + 1)
                    : -1;
    if (lower < 0 || upper < 0) {
      graph.warnings.push_back(absl::StrCat("line ", stair.id.line, ": stair #", stair.id.step_id,
                                            lower < 0 ? " stands in no space" : " reaches no space on the next storey"));
      continue;
    }
    graph.stair_connections.push_back({s, lower, upper});
  }

  // Space kinds and codes.
  std::vector<int> door_count(space_count, 0);
  for (const DoorConnection& c : graph.connections) {
    if (c.space_a >= 0) ++door_count[c.space_a];
    if (c.space_b >= 0) ++door_count[c.space_b];
  }
  std::set<int> stair_spaces;
  // The space a stair stands in is a staircase; where it arrives may be a landing, a hallway or a room.
  for (const StairConnection& c : graph.stair_connections) stair_spaces.insert(c.space_lower);
  std::vector<char> letters;
  std::vector<int> storeys;
  std::vector<Eigen::Vector2d> positions;
  std::vector<uint64_t> step_ids;
  std::vector<std::string> names;
  for (int i = 0; i < space_count; ++i) {
    KindReason reason = KindReason::kStairOverlap;
    SpaceKind kind = stair_spaces.count(i) ? SpaceKind::kStaircase : ClassifySpace(model, i, door_count[i], &reason);
    graph.space_kinds.push_back(kind);
    graph.space_kind_reasons.push_back(reason);
    letters.push_back(SpaceKindLetter(kind));
    storeys.push_back(model.spaces[i].storey);
    positions.push_back(model.spaces[i].solid.has_geometry ? InteriorPoint(model.spaces[i].solid.footprint)
                                                           : Eigen::Vector2d::Zero());
    step_ids.push_back(model.spaces[i].id.step_id);
    names.push_back(model.spaces[i].id.name);
  }
  graph.space_codes = Codes(letters, storeys, positions, step_ids, names);

  auto opening_codes = [](const std::vector<Opening>& openings, char letter) {
    std::vector<char> l(openings.size(), letter);
    std::vector<int> s;
    std::vector<Eigen::Vector2d> p;
    std::vector<uint64_t> ids;
    for (const Opening& o : openings) {
      s.push_back(o.storey);
      p.push_back(o.position.head<2>());
      ids.push_back(o.id.step_id);
    }
    return Codes(l, s, p, ids);
  };
  {
    // Doors and open passages share the D numbering of their storey.
    std::vector<char> l;
    std::vector<int> s;
    std::vector<Eigen::Vector2d> p;
    std::vector<uint64_t> ids;
    for (const Opening& o : model.doors) {
      l.push_back('D');
      s.push_back(o.storey);
      p.push_back(o.position.head<2>());
      ids.push_back(o.id.step_id);
    }
    std::vector<int> passages;
    for (int i = 0; i < static_cast<int>(graph.connections.size()); ++i) {
      const DoorConnection& c = graph.connections[i];
      if (c.door >= 0) continue;
      passages.push_back(i);
      l.push_back('D');
      s.push_back(c.storey);
      p.push_back(c.position.head<2>());
      ids.push_back(std::numeric_limits<uint32_t>::max() + static_cast<uint64_t>(i));  // after every STEP id
    }
    std::vector<std::string> codes = Codes(l, s, p, ids);
    graph.door_codes.assign(codes.begin(), codes.begin() + model.doors.size());
    for (size_t k = 0; k < passages.size(); ++k) graph.connections[passages[k]].code = codes[model.doors.size() + k];
    for (DoorConnection& c : graph.connections) {
      if (c.door >= 0) c.code = graph.door_codes[c.door];
    }
  }
  graph.window_codes = opening_codes(model.windows, 'W');
  {
    std::vector<char> l(model.columns.size(), 'C');
    std::vector<int> s;
    std::vector<Eigen::Vector2d> p;
    std::vector<uint64_t> ids;
    for (const Element& c : model.columns) {
      s.push_back(c.storey);
      p.push_back(c.solid.has_geometry ? c.solid.footprint.Centroid() : Eigen::Vector2d::Zero());
      ids.push_back(c.id.step_id);
    }
    graph.column_codes = Codes(l, s, p, ids);
  }

  // Inclusion: windows through their wall into the space inside; columns where they stand.
  for (const Opening& window : model.windows) {
    auto [front, back] = ProbeBothSides(model, window);
    graph.window_space.push_back(front >= 0 ? front : back);
  }
  for (const Element& column : model.columns) {
    int space = -1;
    if (column.solid.has_geometry) {
      const Eigen::Vector2d c = column.solid.footprint.Centroid();
      space = SpaceAt(model, c, column.storey);
      // A column in a wall or a corner touches its room only at the side: look around it.
      for (double r : {0.3, 0.6}) {
        for (int k = 0; k < 8 && space < 0; ++k) {
          const double a = k * M_PI / 4;
          space = SpaceAt(model, c + r * Eigen::Vector2d(std::cos(a), std::sin(a)), column.storey);
        }
      }
    }
    graph.column_space.push_back(space);
  }

  // Nodes: spaces, then windows, then columns.
  auto storey_z = [&model](int storey) { return storey >= 0 ? model.storeys[storey].elevation_m : 0.0; };
  for (int i = 0; i < space_count; ++i) {
    const Space& space = model.spaces[i];
    SceneNode node;
    node.code = graph.space_codes[i];
    node.kind = NodeKind::kSpace;
    node.letter = letters[i];
    node.model_index = i;
    node.storey = space.storey;
    const Eigen::Vector2d c = positions[i];
    node.centre = {c.x(), c.y(), space.solid.has_geometry ? space.solid.z_min_m : storey_z(space.storey)};
    graph.nodes.push_back(node);
  }
  for (int i = 0; i < static_cast<int>(model.windows.size()); ++i) {
    graph.nodes.push_back({graph.window_codes[i], NodeKind::kWindow, 'W', i, model.windows[i].storey,
                           model.windows[i].position});
  }
  for (int i = 0; i < static_cast<int>(model.columns.size()); ++i) {
    const Element& column = model.columns[i];
    Eigen::Vector2d c = column.solid.has_geometry ? column.solid.footprint.Centroid() : Eigen::Vector2d::Zero();
    graph.nodes.push_back({graph.column_codes[i], NodeKind::kColumn, 'C', i, column.storey,
                           Eigen::Vector3d(c.x(), c.y(), column.solid.z_min_m)});
  }
  const int window_base = space_count;
  const int column_base = window_base + static_cast<int>(model.windows.size());

  for (const DoorConnection& c : graph.connections) {
    if (c.space_b < 0) continue;  // exits are kept in `connections`, not as edges between spaces
    SceneEdge edge;
    edge.from = c.space_a;
    edge.to = c.space_b;
    edge.door_code = c.code;
    edge.width_m = c.width_m;
    edge.is_virtual = c.is_virtual;
    edge.via_point = c.position;
    graph.edges.push_back(edge);
  }
  for (const StairConnection& c : graph.stair_connections) {
    SceneEdge edge;
    edge.from = c.space_lower;
    edge.to = c.space_upper;
    edge.is_stair = true;
    const Stair& stair = model.stairs[c.stair];
    // Passage width of a stair: its narrowest flight (or the stair itself when it has no flights).
    for (const Element& flight : stair.flights) {
      if (!flight.solid.has_geometry) continue;
      const double width = ShortSide(flight.solid.footprint);
      edge.width_m = edge.width_m == 0.0 ? width : std::min(edge.width_m, width);
    }
    if (edge.width_m == 0.0 && stair.solid.has_geometry) edge.width_m = ShortSide(stair.solid.footprint);
    // The foot of the stair: its lowest flight's centre (or its own), at its bottom.
    const Element* foot = nullptr;
    for (const Element& flight : stair.flights) {
      if (flight.solid.has_geometry && (foot == nullptr || flight.solid.z_min_m < foot->solid.z_min_m)) foot = &flight;
    }
    const Solid& base = foot != nullptr ? foot->solid : stair.solid;
    const Eigen::Vector2d centre = base.footprint.Centroid();
    edge.via_point = {centre.x(), centre.y(), base.z_min_m};
    graph.edges.push_back(edge);
  }
  for (int i = 0; i < static_cast<int>(graph.window_space.size()); ++i) {
    if (graph.window_space[i] >= 0) {
      graph.edges.push_back({EdgeKind::kInclusion, graph.window_space[i], window_base + i, "", 0.0, false, false});
    }
  }
  for (int i = 0; i < static_cast<int>(graph.column_space.size()); ++i) {
    if (graph.column_space[i] >= 0) {
      graph.edges.push_back({EdgeKind::kInclusion, graph.column_space[i], column_base + i, "", 0.0, false, false});
    }
  }
  return graph;
}

std::vector<int> SpaceComponents(const SceneGraph& graph, int space_count) {
  std::vector<std::vector<int>> adjacent(space_count);
  for (const SceneEdge& e : graph.edges) {
    if (e.kind != EdgeKind::kAccessibility || e.from >= space_count || e.to >= space_count) continue;
    adjacent[e.from].push_back(e.to);
    adjacent[e.to].push_back(e.from);
  }
  std::vector<int> component(space_count, -1);
  int next = 0;
  for (int start = 0; start < space_count; ++start) {
    if (component[start] >= 0) continue;
    std::queue<int> queue;
    queue.push(start);
    component[start] = next;
    while (!queue.empty()) {
      int s = queue.front();
      queue.pop();
      for (int t : adjacent[s]) {
        if (component[t] < 0) {
          component[t] = next;
          queue.push(t);
        }
      }
    }
    ++next;
  }
  return component;
}

}  // namespace sitenav::bim
