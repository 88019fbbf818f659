#include "services/bim_ingest/ifc_model.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "services/bim_ingest/ifc_geometry.h"
#include "services/bim_ingest/step_reader.h"

namespace sitenav::bim {
namespace {

using Eigen::Affine3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using internal::Face3;
using internal::Ring2;
using internal::Ring3;
using Args = std::vector<StepValue>;
using Kind = StepValue::Kind;

constexpr double kPi = 3.14159265358979323846;
// Bounds against hostile input: placement chains, nested representation items and curves deeper than
// these are cut (with a warning) instead of followed.
constexpr int kMaxPlacementDepth = 64;
constexpr int kMaxItemDepth = 16;
// Work (items, curves and profiles visited, vertices produced) one product may cost: shared and nested
// records could otherwise multiply it without bound.
constexpr int64_t kWorkPerProduct = 1'000'000;
constexpr int64_t kWorkPerModel = 20'000'000;
constexpr size_t kMaxWarnings = 1000;
// Welding distance of footprint vertices, in metres.
constexpr double kToleranceM = 1e-4;
// A product outside every storey goes to the highest storey at most this far above its bottom.
constexpr double kStoreySlackM = 0.5;

// Typed values (IFCLENGTHMEASURE(2.5), IFCLABEL('x')) stand for the value inside.
const StepValue& Unwrap(const StepValue& value) {
  const StepValue* v = &value;
  for (int i = 0; i < 4 && v->kind == Kind::kTyped && v->items.size() == 1; ++i) v = &v->items[0];
  return *v;
}

const StepValue* At(const Args& args, size_t i) { return i < args.size() ? &Unwrap(args[i]) : nullptr; }

bool Number(const StepValue* v, double* out) {
  if (v == nullptr) return false;
  double x = 0;
  if (!Unwrap(*v).AsNumber(&x) || !std::isfinite(x)) return false;
  *out = x;
  return true;
}
bool Number(const Args& args, size_t i, double* out) { return Number(At(args, i), out); }

std::string Text(const Args& args, size_t i) {
  const StepValue* v = At(args, i);
  return v != nullptr && v->kind == Kind::kString ? v->text : std::string();
}

std::string Enum(const Args& args, size_t i) {
  const StepValue* v = At(args, i);
  return v != nullptr && v->kind == Kind::kEnum ? v->text : std::string();
}

uint64_t Ref(const StepValue* v) { return v != nullptr && v->kind == Kind::kReference ? v->reference : 0; }
uint64_t Ref(const Args& args, size_t i) { return Ref(At(args, i)); }

std::vector<uint64_t> Refs(const StepValue* v) {
  std::vector<uint64_t> out;
  if (v == nullptr) return out;
  if (v->kind == Kind::kReference) {
    out.push_back(v->reference);  // a single reference where a set is expected: take it
  } else if (v->kind == Kind::kList) {
    for (const StepValue& item : v->items) {
      if (uint64_t r = Ref(&Unwrap(item))) out.push_back(r);
    }
  }
  return out;
}
std::vector<uint64_t> Refs(const Args& args, size_t i) { return Refs(At(args, i)); }

// Numbers of a list value ((1.,2.,3.)); false when any element is not a finite number.
bool Numbers(const StepValue* v, std::vector<double>* out) {
  out->clear();
  if (v == nullptr || v->kind != Kind::kList) return false;
  for (const StepValue& item : v->items) {
    double x = 0;
    if (!Number(&item, &x)) return false;
    out->push_back(x);
  }
  return true;
}

std::string Upper(std::string s) {
  for (char& c : s) {
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  }
  return s;
}

double SiPrefix(const std::string& prefix) {
  static const std::pair<const char*, double> kPrefixes[] = {
      {"EXA", 1e18},  {"PETA", 1e15}, {"TERA", 1e12}, {"GIGA", 1e9},   {"MEGA", 1e6},   {"KILO", 1e3},
      {"HECTO", 1e2}, {"DECA", 1e1},  {"DECI", 1e-1}, {"CENTI", 1e-2}, {"MILLI", 1e-3}, {"MICRO", 1e-6},
      {"NANO", 1e-9}, {"PICO", 1e-12}, {"FEMTO", 1e-15}, {"ATTO", 1e-18}};
  for (const auto& [name, factor] : kPrefixes) {
    if (prefix == name) return factor;
  }
  return 1.0;
}

// Geometry gathered from representation items: plan polygons and a vertical extent, in world
// coordinates of the file's length unit.
struct Shape {
  std::vector<Polygon2> polygons;
  double z_min = std::numeric_limits<double>::infinity();
  double z_max = -std::numeric_limits<double>::infinity();
  std::string source;

  bool has_z() const { return z_min <= z_max; }
  void ExtendZ(double z) {
    if (!std::isfinite(z)) return;
    z_min = std::min(z_min, z);
    z_max = std::max(z_max, z);
  }
  void AddPolygons(std::vector<Polygon2> more, const std::string& from) {
    if (more.empty()) return;
    if (source.empty()) source = from;
    for (Polygon2& p : more) polygons.push_back(std::move(p));
  }
};

// The records of any of `types`, in file order.
std::vector<const StepRecord*> OfTypes(const StepFile& file, std::initializer_list<const char*> types) {
  std::vector<const StepRecord*> out;
  for (const char* type : types) {
    const auto& records = file.OfType(type);
    out.insert(out.end(), records.begin(), records.end());
  }
  std::sort(out.begin(), out.end(), [](const StepRecord* a, const StepRecord* b) { return a->offset < b->offset; });
  return out;
}

class ModelReader {
 public:
  explicit ModelReader(const StepFile& file) : file_(file), args_(file.records().size()) {}

  absl::StatusOr<BuildingModel> Read() {
    model_.schema = file_.schemas().empty() ? std::string() : file_.schemas()[0];
    if (absl::Status status = ReadProject(); !status.ok()) return status;
    tolerance_ = kToleranceM / unit_;
    if (absl::Status status = ReadStoreys(); !status.ok()) return status;
    IndexRelationships();
    ReadSpaces();
    ReadElements({"IFCCOLUMN", "IFCCOLUMNSTANDARDCASE"}, &model_.columns, false);
    ReadElements({"IFCWALL", "IFCWALLSTANDARDCASE", "IFCWALLELEMENTEDCASE", "IFCCURTAINWALL"}, &model_.walls, true);
    ReadElements({"IFCSLAB", "IFCSLABSTANDARDCASE", "IFCSLABELEMENTEDCASE"}, &model_.slabs, false);
    ReadStairs();
    ReadOpenings({"IFCDOOR", "IFCDOORSTANDARDCASE"}, &model_.doors);
    ReadOpenings({"IFCWINDOW", "IFCWINDOWSTANDARDCASE"}, &model_.windows);
    ReadSpaceBoundaries();
    if (dropped_warnings_ > 0) {
      model_.warnings.push_back(absl::StrCat("... and ", dropped_warnings_, " more warnings"));
    }
    return std::move(model_);
  }

 private:
  // ---- records and their arguments ----

  const StepRecord* Find(uint64_t id) const { return id == 0 ? nullptr : file_.Find(id); }

  // The parsed arguments of `record`, parsed once; nullptr (warned once) for a complex instance or a
  // record whose arguments do not parse.
  const Args* ArgsOf(const StepRecord& record) {
    const size_t index = static_cast<size_t>(&record - file_.records().data());
    if (index >= args_.size()) return nullptr;
    Slot& slot = args_[index];
    if (slot.state == Slot::kUnread) {
      auto parsed = file_.Arguments(record);
      if (parsed.ok()) {
        slot.args = std::make_unique<Args>(std::move(*parsed));
        slot.state = Slot::kParsed;
      } else {
        slot.state = Slot::kFailed;
        Warn(absl::StrCat("#", record.id, " is skipped: ", std::string(parsed.status().message())));
      }
    }
    return slot.args.get();
  }

  struct Entity {
    const StepRecord* record = nullptr;
    const Args* args = nullptr;
    std::string_view type;
    explicit operator bool() const { return args != nullptr; }
  };

  Entity Get(uint64_t id) {
    Entity e;
    e.record = Find(id);
    if (e.record == nullptr) return e;
    e.type = file_.TypeName(*e.record);
    e.args = ArgsOf(*e.record);
    return e;
  }

  int LineOf(const StepRecord& record) const { return file_.LineOf(record.offset); }

  std::string Where(const StepRecord& record) const {
    return absl::StrCat("line ", LineOf(record), ": ", std::string(file_.TypeName(record)), " #", record.id);
  }

  void Warn(std::string message) {
    if (model_.warnings.size() < kMaxWarnings) {
      model_.warnings.push_back(std::move(message));
    } else {
      ++dropped_warnings_;
    }
  }

  // Warns once per unsupported entity type, naming the first place it was met.
  void WarnUnsupported(const StepRecord& record, const char* what) {
    std::string type(file_.TypeName(record));
    if (!unsupported_.insert(absl::StrCat(what, type)).second) return;
    Warn(absl::StrCat(Where(record), ": ", what, " not supported (further ones not reported)"));
  }

  // Recursion through items, curves and profiles: a record may not contain itself, nor nest deeper
  // than kMaxItemDepth, nor cost more than the product's work budget. Warns and says no when it would.
  bool MayEnter(const StepRecord& record, int depth, const char* what) {
    if (depth > kMaxItemDepth) {
      Warn(absl::StrCat(Where(record), ": ", what, " nested deeper than ", kMaxItemDepth));
      return false;
    }
    if (std::find(active_.begin(), active_.end(), record.id) != active_.end()) {
      Warn(absl::StrCat(Where(record), ": ", what, " contains itself"));
      return false;
    }
    return Spend(record, 1);
  }

  bool Spend(const StepRecord& record, int64_t work) {
    work_left_ -= work;
    model_work_left_ -= work;
    if (work_left_ >= 0 && model_work_left_ >= 0) return true;
    if (!over_budget_) {
      over_budget_ = true;
      Warn(absl::StrCat(Where(record), ": geometry too large (over ", work_left_ < 0 ? kWorkPerProduct : kWorkPerModel,
                        " steps for ", work_left_ < 0 ? "a product" : "the model", "); the rest is skipped"));
    }
    return false;
  }

  // Marks a record as being expanded for as long as it lives.
  class Expanding {
   public:
    Expanding(std::vector<uint64_t>* active, uint64_t id) : active_(active) { active_->push_back(id); }
    ~Expanding() { active_->pop_back(); }
    Expanding(const Expanding&) = delete;
    Expanding& operator=(const Expanding&) = delete;

   private:
    std::vector<uint64_t>* active_;
  };

  // ---- points, directions, placements ----

  bool Point(uint64_t id, Vector3d* out) {
    Entity e = Get(id);
    if (!e || e.type != "IFCCARTESIANPOINT") return false;
    std::vector<double> c;
    if (!Numbers(At(*e.args, 0), &c) || c.size() < 2 || c.size() > 3) return false;
    *out = Vector3d(c[0], c[1], c.size() == 3 ? c[2] : 0.0);
    return true;
  }

  std::optional<Vector3d> Direction(uint64_t id) {
    Entity e = Get(id);
    if (!e || e.type != "IFCDIRECTION") return std::nullopt;
    std::vector<double> c;
    if (!Numbers(At(*e.args, 0), &c) || c.size() < 2 || c.size() > 3) return std::nullopt;
    return Vector3d(c[0], c[1], c.size() == 3 ? c[2] : 0.0);
  }

  // IfcAxis2Placement3D / 2D as a frame; nullopt (the caller warns) for anything else.
  std::optional<Affine3d> AxisPlacementOf(uint64_t id) {
    Entity e = Get(id);
    if (!e) return std::nullopt;
    if (e.type == "IFCAXIS2PLACEMENT3D") {
      Vector3d origin = Vector3d::Zero();
      if (!Point(Ref(*e.args, 0), &origin)) return std::nullopt;
      return internal::AxisPlacement(origin, Direction(Ref(*e.args, 1)), Direction(Ref(*e.args, 2)));
    }
    if (e.type == "IFCAXIS2PLACEMENT2D") {
      Vector3d origin = Vector3d::Zero();
      if (!Point(Ref(*e.args, 0), &origin)) return std::nullopt;
      std::optional<Vector3d> ref = Direction(Ref(*e.args, 1));
      if (ref) ref->z() = 0.0;
      return internal::AxisPlacement(origin, Vector3d::UnitZ(), ref);
    }
    return std::nullopt;
  }

  // An optional placement argument: identity when $, a warning when it is not a placement.
  Affine3d OptionalPlacement(const StepRecord& owner, uint64_t id) {
    if (id == 0) return Affine3d::Identity();
    if (std::optional<Affine3d> p = AxisPlacementOf(id)) return *p;
    Warn(absl::StrCat(Where(owner), ": #", id, " is not a usable IfcAxis2Placement; identity used"));
    return Affine3d::Identity();
  }

  // The world frame of an IfcObjectPlacement chain (file units), cached by id. Chains deeper than
  // kMaxPlacementDepth or with a cycle are cut there (with a warning).
  // `referrer` is the record naming `id`, for messages.
  Affine3d WorldPlacement(uint64_t id, const StepRecord& referrer) {
    std::vector<uint64_t> chain;
    const StepRecord* from = &referrer;
    Affine3d base = Affine3d::Identity();
    uint64_t current = id;
    while (current != 0) {
      if (auto cached = placements_.find(current); cached != placements_.end()) {
        base = cached->second;
        break;
      }
      Entity e = Get(current);
      if (std::find(chain.begin(), chain.end(), current) != chain.end() || chain.size() >= kMaxPlacementDepth) {
        Warn(absl::StrCat(e.record != nullptr ? Where(*e.record) : absl::StrCat("#", current),
                          ": placement chain has a cycle or is deeper than ", kMaxPlacementDepth, "; cut here"));
        break;
      }
      if (!e || e.type != "IFCLOCALPLACEMENT") {
        if (e.record == nullptr) {
          Warn(absl::StrCat(Where(*from), ": placement #", current, " does not exist; identity used"));
        } else {
          Warn(absl::StrCat(Where(*e.record), " is not an IfcLocalPlacement; identity used"));
        }
        break;
      }
      chain.push_back(current);
      from = e.record;
      current = Ref(*e.args, 0);  // PlacementRelTo
    }
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      Entity e = Get(*it);
      base = base * OptionalPlacement(*e.record, Ref(*e.args, 1));
      placements_.emplace(*it, base);
    }
    return base;
  }

  // IfcCartesianTransformationOperator2D/3D (and their non-uniform subtypes).
  std::optional<Affine3d> TransformOperator(uint64_t id) {
    Entity e = Get(id);
    if (!e) return std::nullopt;
    const Args& a = *e.args;
    const bool three_d = e.type == "IFCCARTESIANTRANSFORMATIONOPERATOR3D" ||
                         e.type == "IFCCARTESIANTRANSFORMATIONOPERATOR3DNONUNIFORM";
    const bool two_d = e.type == "IFCCARTESIANTRANSFORMATIONOPERATOR2D" ||
                       e.type == "IFCCARTESIANTRANSFORMATIONOPERATOR2DNONUNIFORM";
    if (!three_d && !two_d) return std::nullopt;
    Vector3d origin = Vector3d::Zero();
    if (!Point(Ref(a, 2), &origin)) return std::nullopt;
    double scale = 1.0;
    Number(a, 3, &scale);
    double scale_y = scale;
    double scale_z = scale;
    std::optional<Vector3d> axis3 = Vector3d::UnitZ().eval();
    if (three_d) {
      axis3 = Direction(Ref(a, 4));
      if (e.type == "IFCCARTESIANTRANSFORMATIONOPERATOR3DNONUNIFORM") {
        if (!Number(a, 5, &scale_y)) scale_y = scale;
        if (!Number(a, 6, &scale_z)) scale_z = scale;
      }
    } else if (e.type == "IFCCARTESIANTRANSFORMATIONOPERATOR2DNONUNIFORM") {
      if (!Number(a, 4, &scale_y)) scale_y = scale;
      scale_z = 1.0;
    }
    std::optional<Vector3d> axis1 = Direction(Ref(a, 0));
    std::optional<Vector3d> axis2 = Direction(Ref(a, 1));
    if (two_d) {
      if (axis1) axis1->z() = 0;
      if (axis2) axis2->z() = 0;
    }
    return internal::CartesianTransform(origin, axis1, axis2, axis3, scale, scale_y, scale_z);
  }

  // ---- units, project, storeys ----

  // Metres (or radians) per unit of an IfcSIUnit / IfcConversionBasedUnit of `unit_type`; nullopt when
  // `id` is not such a unit.
  std::optional<double> UnitFactor(uint64_t id, const char* unit_type, int depth = 0) {
    Entity e = Get(id);
    if (!e || depth > 4) return std::nullopt;
    const Args& a = *e.args;
    if (Enum(a, 1) != unit_type) return std::nullopt;
    if (e.type == "IFCSIUNIT") {
      const std::string name = Enum(a, 3);
      if (std::string_view(unit_type) == "LENGTHUNIT" && name != "METRE") return std::nullopt;
      if (std::string_view(unit_type) == "PLANEANGLEUNIT" && name != "RADIAN") return std::nullopt;
      return SiPrefix(Enum(a, 2));
    }
    if (e.type == "IFCCONVERSIONBASEDUNIT" || e.type == "IFCCONVERSIONBASEDUNITWITHOFFSET") {
      // ConversionFactor: IfcMeasureWithUnit(ValueComponent, UnitComponent).
      Entity measure = Get(Ref(a, 3));
      double value = 0;
      if (measure && measure.type == "IFCMEASUREWITHUNIT" && Number(*measure.args, 0, &value) && value > 0) {
        std::optional<double> base = UnitFactor(Ref(*measure.args, 1), unit_type, depth + 1);
        if (base) return value * *base;
      }
      const std::string name = Upper(Text(a, 2));
      static const std::pair<const char*, double> kNamed[] = {
          {"FOOT", 0.3048}, {"INCH", 0.0254}, {"YARD", 0.9144}, {"MILE", 1609.344}, {"DEGREE", kPi / 180}};
      for (const auto& [n, factor] : kNamed) {
        if (name == n) return factor;
      }
    }
    return std::nullopt;
  }

  absl::Status ReadProject() {
    const auto& projects = file_.OfType("IFCPROJECT");
    if (projects.empty()) {
      return absl::InvalidArgumentError("not an IFC building model: the file has no IfcProject");
    }
    const StepRecord& project = *projects[0];
    if (projects.size() > 1) Warn(absl::StrCat(Where(*projects[1]), ": a second IfcProject is ignored"));
    const Args* args = ArgsOf(project);
    if (args == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(
          Where(project), ": the IfcProject's arguments do not parse (", std::string(file_.Arguments(project).status().message()), ")"));
    }
    model_.project_name = Text(*args, 2);
    if (model_.project_name.empty()) model_.project_name = Text(*args, 5);
    Entity assignment = Get(Ref(*args, 8));
    if (!assignment || assignment.type != "IFCUNITASSIGNMENT") {
      return absl::InvalidArgumentError(
          absl::StrCat(Where(project), ": UnitsInContext is not an IfcUnitAssignment, so the length unit is unknown"));
    }
    std::optional<double> length;
    std::optional<double> angle;
    for (uint64_t unit : Refs(*assignment.args, 0)) {
      if (!length) length = UnitFactor(unit, "LENGTHUNIT");
      if (!angle) angle = UnitFactor(unit, "PLANEANGLEUNIT");
    }
    if (!length || !(*length > 0) || !std::isfinite(*length)) {
      return absl::InvalidArgumentError(
          absl::StrCat(Where(*assignment.record), ": no usable LENGTHUNIT in the project's unit assignment"));
    }
    unit_ = *length;
    angle_unit_known_ = angle.has_value() && *angle > 0;
    angle_unit_ = angle_unit_known_ ? *angle : 1.0;
    model_.length_unit_m = unit_;
    return absl::OkStatus();
  }

  IfcIdentity Identity(const StepRecord& record, const Args& args, bool spatial) {
    IfcIdentity id;
    id.step_id = record.id;
    id.line = LineOf(record);
    id.ifc_type = std::string(file_.TypeName(record));
    id.global_id = Text(args, 0);
    id.name = Text(args, 2);
    id.object_type = Text(args, 4);
    if (spatial) id.long_name = Text(args, 7);
    return id;
  }

  absl::Status ReadStoreys() {
    struct Read {
      Storey storey;
      size_t order;
    };
    std::vector<Read> read;
    for (const StepRecord* record : file_.OfType("IFCBUILDINGSTOREY")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      Storey storey;
      storey.id = Identity(*record, *args, true);
      double elevation = 0;
      if (Number(*args, 9, &elevation)) {
        storey.elevation_m = elevation * unit_;
      } else {
        storey.elevation_m = WorldPlacement(Ref(*args, 5), *record).translation().z() * unit_;
      }
      read.push_back({std::move(storey), read.size()});
    }
    if (read.empty()) return absl::InvalidArgumentError("not an IFC building model: the file has no IfcBuildingStorey");
    std::stable_sort(read.begin(), read.end(),
                     [](const Read& a, const Read& b) { return a.storey.elevation_m < b.storey.elevation_m; });
    for (Read& r : read) {
      storey_index_[r.storey.id.step_id] = static_cast<int>(model_.storeys.size());
      model_.storeys.push_back(std::move(r.storey));
    }
    return absl::OkStatus();
  }

  // ---- relationships ----

  void IndexRelationships() {
    for (const StepRecord* record : file_.OfType("IFCRELCONTAINEDINSPATIALSTRUCTURE")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      const uint64_t structure = Ref(*args, 5);
      for (uint64_t element : Refs(*args, 4)) container_.emplace(element, structure);
    }
    for (const StepRecord* record : file_.OfType("IFCRELAGGREGATES")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      const uint64_t whole = Ref(*args, 4);
      for (uint64_t part : Refs(*args, 5)) {
        container_.emplace(part, whole);  // containment, read first, wins
        parts_[whole].push_back(part);
      }
    }
    for (const StepRecord* record : file_.OfType("IFCRELFILLSELEMENT")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      filled_opening_.emplace(Ref(*args, 5), Ref(*args, 4));
      ++fills_of_opening_[Ref(*args, 4)];
    }
    for (const StepRecord* record : file_.OfType("IFCRELVOIDSELEMENT")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      voided_element_.emplace(Ref(*args, 5), Ref(*args, 4));
    }
    for (const StepRecord* record : file_.OfType("IFCRELASSOCIATESMATERIAL")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      for (uint64_t object : Refs(*args, 4)) material_.emplace(object, Ref(*args, 5));
    }
  }

  // The storey holding `id`, up its containment and aggregation (a space's storey, a stair's for a flight).
  int StoreyOf(uint64_t id) {
    uint64_t current = id;
    for (int depth = 0; depth < kMaxPlacementDepth && current != 0; ++depth) {
      if (auto s = storey_index_.find(current); s != storey_index_.end()) return s->second;
      auto up = container_.find(current);
      if (up == container_.end()) return -1;
      current = up->second;
    }
    return -1;
  }

  // The storey for a product: its spatial structure, else (warned) the highest storey at or below its bottom.
  int ResolveStorey(const StepRecord& record, const Solid& solid) {
    int storey = StoreyOf(record.id);
    if (storey >= 0) return storey;
    if (!solid.has_geometry) {
      Warn(absl::StrCat(Where(record), " is in no storey"));
      return -1;
    }
    storey = 0;
    for (size_t i = 0; i < model_.storeys.size(); ++i) {
      if (model_.storeys[i].elevation_m <= solid.z_min_m + kStoreySlackM) storey = static_cast<int>(i);
    }
    Warn(absl::StrCat(Where(record), " is in no storey; given storey '", model_.storeys[storey].id.name,
                      "' by its elevation"));
    return storey;
  }

  // ---- curves and profiles ----

  double Angle(double parameter) const {
    // Without a plane angle unit, values beyond a turn can only be degrees.
    if (!angle_unit_known_ && std::abs(parameter) > 2 * kPi + 1e-6) return parameter * kPi / 180;
    return parameter * angle_unit_;
  }

  // Appends `more` to `out`, dropping a first point that repeats the last one.
  void Join(const Ring3& more, Ring3* out) const {
    for (const Vector3d& p : more) {
      if (!out->empty() && (out->back() - p).norm() <= tolerance_) continue;
      out->push_back(p);
    }
  }

  // Points along a bounded curve (in its own coordinates; 2D curves have z = 0). Empty when unusable.
  Ring3 CurvePoints(uint64_t id, int depth) {
    Ring3 out;
    Entity e = Get(id);
    if (!e) return out;
    if (!MayEnter(*e.record, depth, "curve")) return out;
    Expanding expanding(&active_, id);
    return CurveBody(e, depth);
  }

  // CurvePoints of a curve already entered.
  Ring3 CurveBody(const Entity& e, int depth) {
    Ring3 out;
    const Args& a = *e.args;
    if (e.type == "IFCPOLYLINE") {
      const std::vector<uint64_t> points = Refs(a, 0);
      if (!Spend(*e.record, static_cast<int64_t>(points.size()))) return out;
      for (uint64_t p : points) {
        Vector3d v;
        if (Point(p, &v)) out.push_back(v);
      }
    } else if (e.type == "IFCCOMPOSITECURVE" || e.type == "IFCCOMPOSITECURVEONSURFACE") {
      for (uint64_t segment_id : Refs(a, 0)) {
        Entity segment = Get(segment_id);
        if (!segment || (segment.type != "IFCCOMPOSITECURVESEGMENT" &&
                         segment.type != "IFCREPARAMETRISEDCOMPOSITECURVESEGMENT")) {
          continue;
        }
        Ring3 part = CurvePoints(Ref(*segment.args, 2), depth + 1);
        if (Enum(*segment.args, 1) == "F") std::reverse(part.begin(), part.end());
        Join(part, &out);
      }
    } else if (e.type == "IFCTRIMMEDCURVE") {
      out = TrimmedCurvePoints(*e.record, a, depth);
    } else if (e.type == "IFCCIRCLE" || e.type == "IFCELLIPSE") {
      out = ConicPoints(e, 0, 2 * kPi);
    } else if (e.type == "IFCINDEXEDPOLYCURVE") {
      out = IndexedPolyCurvePoints(*e.record, a);
    } else {
      WarnUnsupported(*e.record, "curve");
    }
    return out;
  }

  // A conic (IfcCircle or IfcEllipse) from angle `start` to `end` (radians, end < start runs clockwise).
  Ring3 ConicPoints(const Entity& conic, double start, double end) {
    Ring3 out;
    const Args& a = *conic.args;
    double rx = 0;
    if (!Number(a, 1, &rx) || !(rx > 0)) return out;
    double ry = rx;
    if (conic.type == "IFCELLIPSE" && (!Number(a, 2, &ry) || !(ry > 0))) return out;
    std::optional<Affine3d> frame = AxisPlacementOf(Ref(a, 0));
    if (!frame) return out;
    Ring2 arc;
    internal::AppendArc(Vector2d::Zero(), 1.0, start, end, &arc);
    for (const Vector2d& p : arc) out.push_back(*frame * Vector3d(p.x() * rx, p.y() * ry, 0.0));
    return out;
  }

  Ring3 TrimmedCurvePoints(const StepRecord& record, const Args& a, int depth) {
    Ring3 out;
    Entity basis = Get(Ref(a, 0));
    if (!basis) return out;
    const bool sense = Enum(a, 3) != "F";
    const bool prefer_parameter = Enum(a, 4) != "CARTESIAN";
    // A trimming select: a cartesian point and/or a parameter value.
    auto trim = [&](size_t i, std::optional<Vector3d>* point, std::optional<double>* parameter) {
      const StepValue* v = i < a.size() ? &a[i] : nullptr;
      if (v == nullptr || v->kind != Kind::kList) return;
      for (const StepValue& item : v->items) {
        Vector3d p;
        double x = 0;
        if (item.kind == Kind::kReference && Point(item.reference, &p)) {
          *point = p;
        } else if (Number(&item, &x)) {  // IFCPARAMETERVALUE(x)
          *parameter = x;
        }
      }
    };
    std::optional<Vector3d> p1, p2;
    std::optional<double> t1, t2;
    trim(1, &p1, &t1);
    trim(2, &p2, &t2);
    if (basis.type == "IFCCIRCLE" || basis.type == "IFCELLIPSE") {
      std::optional<Affine3d> frame = AxisPlacementOf(Ref(*basis.args, 0));
      double rx = 0;
      Number(*basis.args, 1, &rx);
      double ry = rx;
      if (basis.type == "IFCELLIPSE") Number(*basis.args, 2, &ry);
      if (!frame || !(rx > 0) || !(ry > 0)) return out;
      const Affine3d inverse = frame->inverse();
      auto angle_of = [&](const std::optional<Vector3d>& p, const std::optional<double>& t) -> std::optional<double> {
        std::optional<double> from_point;
        if (p) {
          const Vector3d local = inverse * *p;
          from_point = std::atan2(local.y() / ry, local.x() / rx);
        }
        std::optional<double> from_parameter;
        if (t) from_parameter = Angle(*t);
        if (prefer_parameter) return from_parameter ? from_parameter : from_point;
        return from_point ? from_point : from_parameter;
      };
      std::optional<double> a1 = angle_of(p1, t1);
      std::optional<double> a2 = angle_of(p2, t2);
      if (!a1 || !a2) {
        Warn(absl::StrCat(Where(record), ": trimmed curve without usable trims"));
        return out;
      }
      double start = *a1;
      double end = *a2;
      if (sense) {
        while (end <= start + 1e-12) end += 2 * kPi;
        while (end > start + 2 * kPi + 1e-12) end -= 2 * kPi;
      } else {
        while (end >= start - 1e-12) end -= 2 * kPi;
        while (end < start - 2 * kPi - 1e-12) end += 2 * kPi;
      }
      return ConicPoints(basis, start, end);
    }
    if (basis.type == "IFCLINE") {
      Vector3d origin;
      Entity vector = Get(Ref(*basis.args, 1));
      std::optional<Vector3d> dir;
      double magnitude = 1;
      if (vector && vector.type == "IFCVECTOR") {
        dir = Direction(Ref(*vector.args, 0));
        Number(*vector.args, 1, &magnitude);
      }
      auto at = [&](const std::optional<Vector3d>& p, const std::optional<double>& t) -> std::optional<Vector3d> {
        std::optional<Vector3d> from_parameter;
        if (t && dir && Point(Ref(*basis.args, 0), &origin)) {
          from_parameter = origin + *t * magnitude * dir->normalized();
        }
        if (prefer_parameter) return from_parameter ? from_parameter : p;
        return p ? p : from_parameter;
      };
      // A trimmed curve runs from Trim1 to Trim2 whatever its sense.
      std::optional<Vector3d> a1 = at(p1, t1);
      std::optional<Vector3d> a2 = at(p2, t2);
      if (a1 && a2) out = {*a1, *a2};
      return out;
    }
    // Another basis curve: its points between the trims are not computed; the chord stands in.
    if (p1 && p2) return {*p1, *p2};
    return CurvePoints(Ref(a, 0), depth + 1);
  }

  Ring3 IndexedPolyCurvePoints(const StepRecord& record, const Args& a) {
    Ring3 out;
    Entity list = Get(Ref(a, 0));
    if (!list || (list.type != "IFCCARTESIANPOINTLIST2D" && list.type != "IFCCARTESIANPOINTLIST3D")) return out;
    std::vector<Vector3d> points;
    if (!PointList(*list.args, &points)) {
      Warn(absl::StrCat(Where(*list.record), ": coordinate list holds a value that is not a finite number"));
      return out;
    }
    auto point = [&](const StepValue& index, Vector3d* p) {
      const StepValue& v = Unwrap(index);
      if (v.kind != Kind::kInteger || v.integer < 1 || static_cast<size_t>(v.integer) > points.size()) return false;
      *p = points[static_cast<size_t>(v.integer - 1)];
      return true;
    };
    const StepValue* segments = At(a, 1);
    if (segments == nullptr || segments->kind != Kind::kList) {
      return points;  // no segments: a polyline through every point
    }
    for (const StepValue& segment : segments->items) {
      if (segment.kind != Kind::kTyped || segment.items.empty() || segment.items[0].kind != Kind::kList) continue;
      const std::vector<StepValue>& indices = segment.items[0].items;
      std::vector<Vector3d> ps;
      for (const StepValue& index : indices) {
        Vector3d p;
        if (!point(index, &p)) {
          Warn(absl::StrCat(Where(record), ": segment index out of the point list"));
          return {};
        }
        ps.push_back(p);
      }
      if (segment.text == "IFCARCINDEX" && ps.size() == 3) {
        auto circle = internal::CircleThrough(ps[0].head<2>(), ps[1].head<2>(), ps[2].head<2>());
        if (!circle) {
          Join(ps, &out);
          continue;
        }
        const Vector2d c = circle->first;
        auto angle = [&](const Vector3d& p) { return std::atan2(p.y() - c.y(), p.x() - c.x()); };
        auto ccw = [](double from, double to) {
          double d = std::fmod(to - from, 2 * kPi);
          return d < 0 ? d + 2 * kPi : d;
        };
        const double start = angle(ps[0]);
        const double sweep = ccw(start, angle(ps[2]));
        const double mid = ccw(start, angle(ps[1]));
        const double end = mid <= sweep ? start + sweep : start + sweep - 2 * kPi;
        Ring2 arc;
        internal::AppendArc(c, circle->second, start, end, &arc);
        Ring3 arc3;
        for (size_t i = 0; i < arc.size(); ++i) {
          const double z = ps[0].z() + (ps[2].z() - ps[0].z()) * i / std::max<size_t>(1, arc.size() - 1);
          arc3.emplace_back(arc[i].x(), arc[i].y(), z);
        }
        Join(arc3, &out);
      } else {
        Join(ps, &out);
      }
    }
    return out;
  }

  // The rows of an IfcCartesianPointList2D/3D (also an IfcPolygonalFaceSet's coordinates).
  bool PointList(const Args& a, std::vector<Vector3d>* points) {
    const StepValue* rows = At(a, 0);
    if (rows == nullptr || rows->kind != Kind::kList) return false;
    std::vector<double> c;
    for (const StepValue& row : rows->items) {
      if (!Numbers(&row, &c) || c.size() < 2 || c.size() > 3) return false;
      points->emplace_back(c[0], c[1], c.size() == 3 ? c[2] : 0.0);
    }
    return true;
  }

  // A closed curve as a ring in its XY plane.
  std::optional<Ring2> ClosedCurve(uint64_t id, int depth) {
    Ring3 points = CurvePoints(id, depth);
    Ring2 ring;
    for (const Vector3d& p : points) ring.emplace_back(p.x(), p.y());
    if (!internal::CleanRing(&ring, tolerance_)) return std::nullopt;
    return ring;
  }

  static Polygon2 Rectangle(double x_dim, double y_dim) {
    const double x = x_dim / 2;
    const double y = y_dim / 2;
    return {{{-x, -y}, {x, -y}, {x, y}, {-x, y}}, {}};
  }

  static Polygon2 Ellipse(double rx, double ry) {
    Ring2 unit;
    internal::AppendArc(Vector2d::Zero(), 1.0, 0, 2 * kPi, &unit);
    Polygon2 p;
    for (const Vector2d& v : unit) p.outer.emplace_back(v.x() * rx, v.y() * ry);
    return p;
  }

  // The area of a profile definition, in its own coordinates (its Position applied).
  std::vector<Polygon2> Profile(uint64_t id, int depth) {
    std::vector<Polygon2> out;
    Entity e = Get(id);
    if (!e) return out;
    if (!MayEnter(*e.record, depth, "profile")) return out;
    Expanding expanding(&active_, id);
    const Args& a = *e.args;
    const std::string_view t = e.type;
    auto placed = [&](Polygon2 polygon) {
      // Parameterised profiles sit at their Position (IfcAxis2Placement2D, optional in IFC4).
      const Affine3d frame = OptionalPlacement(*e.record, Ref(a, 2));
      auto map = [&](Ring2* ring) {
        for (Vector2d& v : *ring) v = (frame * Vector3d(v.x(), v.y(), 0)).head<2>();
      };
      map(&polygon.outer);
      for (Ring2& hole : polygon.holes) map(&hole);
      out.push_back(std::move(polygon));
    };
    double p3 = 0, p4 = 0, p5 = 0;
    const bool has3 = Number(a, 3, &p3), has4 = Number(a, 4, &p4), has5 = Number(a, 5, &p5);
    if (t == "IFCARBITRARYCLOSEDPROFILEDEF" || t == "IFCARBITRARYPROFILEDEFWITHVOIDS") {
      std::optional<Ring2> outer = ClosedCurve(Ref(a, 2), depth + 1);
      if (!outer) {
        Warn(absl::StrCat(Where(*e.record), ": outer curve is not a usable closed curve"));
        return out;
      }
      Polygon2 polygon{std::move(*outer), {}};
      if (t == "IFCARBITRARYPROFILEDEFWITHVOIDS") {
        for (uint64_t inner : Refs(a, 3)) {
          if (std::optional<Ring2> hole = ClosedCurve(inner, depth + 1)) polygon.holes.push_back(std::move(*hole));
        }
      }
      out.push_back(std::move(polygon));
    } else if ((t == "IFCRECTANGLEPROFILEDEF" || t == "IFCROUNDEDRECTANGLEPROFILEDEF") && has3 && has4) {
      placed(Rectangle(p3, p4));
    } else if (t == "IFCRECTANGLEHOLLOWPROFILEDEF" && has3 && has4) {
      Polygon2 polygon = Rectangle(p3, p4);
      if (has5 && p5 > 0 && 2 * p5 < std::min(p3, p4)) polygon.holes.push_back(Rectangle(p3 - 2 * p5, p4 - 2 * p5).outer);
      placed(std::move(polygon));
    } else if (t == "IFCCIRCLEPROFILEDEF" && has3) {
      placed(Ellipse(p3, p3));
    } else if (t == "IFCCIRCLEHOLLOWPROFILEDEF" && has3) {
      Polygon2 polygon = Ellipse(p3, p3);
      if (has4 && p4 > 0 && p4 < p3) polygon.holes.push_back(Ellipse(p3 - p4, p3 - p4).outer);
      placed(std::move(polygon));
    } else if (t == "IFCELLIPSEPROFILEDEF" && has3 && has4) {
      placed(Ellipse(p3, p4));
    } else if (t == "IFCISHAPEPROFILEDEF" || t == "IFCASYMMETRICISHAPEPROFILEDEF") {
      if (has3 && has4) placed(Rectangle(p3, p4));  // OverallWidth x OverallDepth: the bounding box
    } else if ((t == "IFCTSHAPEPROFILEDEF" || t == "IFCUSHAPEPROFILEDEF") && has3 && has4) {
      placed(Rectangle(p4, p3));  // FlangeWidth x Depth: the bounding box
    } else if (t == "IFCCSHAPEPROFILEDEF" && has3 && has4) {
      placed(Rectangle(p4, p3));  // Width x Depth
    } else if (t == "IFCLSHAPEPROFILEDEF" && has3) {
      const double depth_y = p3;
      const double width_x = has4 ? p4 : p3;
      const double thick = has5 ? p5 : std::min(depth_y, width_x) / 10;
      const double x = width_x / 2, y = depth_y / 2;
      placed({{{-x, -y}, {x, -y}, {x, -y + thick}, {-x + thick, -y + thick}, {-x + thick, y}, {-x, y}}, {}});
    } else if (t == "IFCDERIVEDPROFILEDEF" || t == "IFCMIRROREDPROFILEDEF") {
      std::vector<Polygon2> parent = Profile(Ref(a, 2), depth + 1);
      Affine3d op = Affine3d::Identity();
      if (t == "IFCMIRROREDPROFILEDEF") {
        op.linear()(0, 0) = -1;
      } else if (std::optional<Affine3d> o = TransformOperator(Ref(a, 3))) {
        op = *o;
      }
      for (Polygon2& polygon : parent) {
        auto map = [&](Ring2* ring) {
          for (Vector2d& v : *ring) v = (op * Vector3d(v.x(), v.y(), 0)).head<2>();
        };
        map(&polygon.outer);
        for (Ring2& hole : polygon.holes) map(&hole);
        out.push_back(std::move(polygon));
      }
    } else if (t == "IFCCOMPOSITEPROFILEDEF") {
      for (uint64_t part : Refs(a, 2)) {
        for (Polygon2& polygon : Profile(part, depth + 1)) out.push_back(std::move(polygon));
      }
    } else {
      WarnUnsupported(*e.record, "profile");
    }
    std::vector<Polygon2> usable;
    for (Polygon2& polygon : out) {
      if (internal::NormalizePolygon(&polygon, tolerance_)) usable.push_back(std::move(polygon));
    }
    return usable;
  }

  // ---- representation items ----

  // A prism: `profile` in the XY plane of `frame`, swept by the world vector `extrusion`.
  void AddPrism(const StepRecord& item, const std::vector<Polygon2>& profile, const Affine3d& frame,
                const Vector3d& extrusion, Shape* shape, const std::string& source) {
    if (profile.empty() || !extrusion.allFinite() || !frame.matrix().allFinite()) return;
    int64_t corners = 0;
    for (const Polygon2& p : profile) {
      corners += static_cast<int64_t>(p.outer.size());
      for (const Ring2& hole : p.holes) corners += static_cast<int64_t>(hole.size());
    }
    if (!Spend(item, corners)) return;
    const Vector3d normal = frame.linear().col(2).normalized();
    const double length = extrusion.norm();
    const bool flat_profile = std::abs(normal.z()) > 1 - 1e-9;
    const bool vertical = extrusion.head<2>().norm() <= 1e-9 * std::max(length, 1.0);
    if (flat_profile && vertical) {
      // The common case (spaces, slabs, columns): the plan is the profile itself.
      std::vector<Polygon2> plan;
      for (const Polygon2& polygon : profile) {
        Polygon2 p;
        for (const Vector2d& v : polygon.outer) p.outer.push_back((frame * Vector3d(v.x(), v.y(), 0)).head<2>());
        for (const Ring2& hole : polygon.holes) {
          Ring2 h;
          for (const Vector2d& v : hole) h.push_back((frame * Vector3d(v.x(), v.y(), 0)).head<2>());
          p.holes.push_back(std::move(h));
        }
        if (internal::NormalizePolygon(&p, tolerance_)) plan.push_back(std::move(p));
      }
      const double z = frame.translation().z();
      shape->ExtendZ(z);
      shape->ExtendZ(z + extrusion.z());
      shape->AddPolygons(std::move(plan), source);
      return;
    }
    std::vector<Polygon2> plan;
    for (const Polygon2& polygon : profile) {
      std::vector<Face3> faces = internal::PrismFaces(polygon, frame, extrusion);
      for (const Face3& face : faces) {
        for (const Vector3d& p : face.outer) shape->ExtendZ(p.z());
      }
      for (Polygon2& p : internal::ProjectShell(faces, tolerance_)) plan.push_back(std::move(p));
    }
    shape->AddPolygons(std::move(plan), source);
  }

  // One face of a Brep or surface model (IfcFace with IfcPolyLoop bounds), mapped by `frame`.
  bool ReadFace(uint64_t id, const Affine3d& frame, Face3* face) {
    Entity e = Get(id);
    if (!e || (e.type != "IFCFACE" && e.type != "IFCFACESURFACE")) return false;
    bool have_outer = false;
    std::vector<Ring3> loops;
    int outer_index = -1;
    for (uint64_t bound_id : Refs(*e.args, 0)) {
      Entity bound = Get(bound_id);
      if (!bound || (bound.type != "IFCFACEOUTERBOUND" && bound.type != "IFCFACEBOUND")) continue;
      Entity loop = Get(Ref(*bound.args, 0));
      if (!loop || loop.type != "IFCPOLYLOOP") {
        if (loop) WarnUnsupported(*loop.record, "face bound");
        continue;
      }
      Ring3 ring;
      for (uint64_t p : Refs(*loop.args, 0)) {
        Vector3d v;
        if (Point(p, &v)) ring.push_back(frame * v);
      }
      if (ring.size() < 3) continue;
      if (Enum(*bound.args, 1) == "F") std::reverse(ring.begin(), ring.end());
      if (bound.type == "IFCFACEOUTERBOUND" && !have_outer) {
        have_outer = true;
        outer_index = static_cast<int>(loops.size());
      }
      loops.push_back(std::move(ring));
    }
    if (loops.empty()) return false;
    if (outer_index < 0) outer_index = 0;
    face->outer = std::move(loops[outer_index]);
    for (size_t i = 0; i < loops.size(); ++i) {
      if (static_cast<int>(i) != outer_index) face->inner.push_back(std::move(loops[i]));
    }
    return true;
  }

  void AddShell(const StepRecord& item, const std::vector<Face3>& faces, Shape* shape, const std::string& source) {
    int64_t corners = 0;
    for (const Face3& face : faces) corners += static_cast<int64_t>(face.outer.size());
    if (!Spend(item, corners)) return;
    for (const Face3& face : faces) {
      for (const Vector3d& p : face.outer) shape->ExtendZ(p.z());
    }
    shape->AddPolygons(internal::ProjectShell(faces, tolerance_), source);
  }

  // The faces of an IfcClosedShell / IfcOpenShell / IfcConnectedFaceSet.
  std::vector<Face3> ShellFaces(uint64_t id, const Affine3d& frame) {
    std::vector<Face3> faces;
    Entity e = Get(id);
    if (!e) return faces;
    for (uint64_t face_id : Refs(*e.args, 0)) {
      Face3 face;
      if (ReadFace(face_id, frame, &face)) faces.push_back(std::move(face));
    }
    return faces;
  }

  // IfcPolygonalFaceSet / IfcTriangulatedFaceSet (IFC4).
  void AddFaceSet(const Entity& e, const Affine3d& frame, Shape* shape, const std::string& source) {
    const Args& a = *e.args;
    Entity coordinates = Get(Ref(a, 0));
    std::vector<Vector3d> points;
    if (!coordinates || coordinates.type != "IFCCARTESIANPOINTLIST3D" || !PointList(*coordinates.args, &points)) {
      Warn(absl::StrCat(Where(*e.record), ": coordinates are not a usable IfcCartesianPointList3D"));
      return;
    }
    for (Vector3d& p : points) p = frame * p;
    const bool triangles = e.type == "IFCTRIANGULATEDFACESET";
    // PnIndex (optional) maps the indices of the faces into the point list.
    std::vector<int64_t> pn;
    if (const StepValue* v = At(a, triangles ? 4 : 3); v != nullptr && v->kind == Kind::kList) {
      for (const StepValue& i : v->items) pn.push_back(Unwrap(i).kind == Kind::kInteger ? Unwrap(i).integer : 0);
    }
    bool bad_index = false;
    auto ring_of = [&](const StepValue& list) {
      Ring3 ring;
      if (list.kind != Kind::kList) return ring;
      for (const StepValue& item : list.items) {
        const StepValue& v = Unwrap(item);
        int64_t index = v.kind == Kind::kInteger ? v.integer : 0;
        if (!pn.empty()) index = index >= 1 && static_cast<size_t>(index) <= pn.size() ? pn[index - 1] : 0;
        if (index < 1 || static_cast<size_t>(index) > points.size()) {
          bad_index = true;
          continue;
        }
        ring.push_back(points[static_cast<size_t>(index - 1)]);
      }
      return ring;
    };
    std::vector<Face3> faces;
    if (triangles) {
      if (const StepValue* list = At(a, 3); list != nullptr && list->kind == Kind::kList) {
        for (const StepValue& triangle : list->items) {
          Ring3 ring = ring_of(triangle);
          if (ring.size() >= 3) faces.push_back({std::move(ring), {}});
        }
      }
    } else {
      for (uint64_t face_id : Refs(a, 2)) {
        Entity face = Get(face_id);
        if (!face || (face.type != "IFCINDEXEDPOLYGONALFACE" && face.type != "IFCINDEXEDPOLYGONALFACEWITHVOIDS")) {
          continue;
        }
        const StepValue* indices = At(*face.args, 0);
        if (indices == nullptr) continue;
        Face3 f{ring_of(*indices), {}};
        if (const StepValue* voids = At(*face.args, 1); voids != nullptr && voids->kind == Kind::kList) {
          for (const StepValue& inner : voids->items) f.inner.push_back(ring_of(inner));
        }
        if (f.outer.size() >= 3) faces.push_back(std::move(f));
      }
    }
    if (bad_index) Warn(absl::StrCat(Where(*e.record), ": face indices outside the coordinate list are skipped"));
    AddShell(*e.record, faces, shape, source);
  }

  // Adds the plan and heights of one representation item, mapped by `frame` (world, file units).
  // `referrer` is the record naming `id`, for messages.
  void AddItem(uint64_t id, const StepRecord& referrer, const Affine3d& frame, int depth, Shape* shape,
               const std::string& path) {
    Entity e = Get(id);
    if (!e) {
      if (Find(id) == nullptr) Warn(absl::StrCat(Where(referrer), ": representation item #", id, " does not exist"));
      return;
    }
    if (!MayEnter(*e.record, depth, "representation item")) return;
    Expanding expanding(&active_, id);
    const Args& a = *e.args;
    const std::string_view t = e.type;
    // The path of item types to the geometry, nested booleans (Renga writes a dozen) said once.
    std::string source = path;
    const std::string_view last = std::string_view(path).substr(path.rfind('/') == std::string::npos ? 0 : path.rfind('/') + 1);
    if (last != t) source = path.empty() ? std::string(t) : absl::StrCat(path, "/", std::string(t));
    if (t == "IFCEXTRUDEDAREASOLID" || t == "IFCEXTRUDEDAREASOLIDTAPERED") {
      std::vector<Polygon2> profile = Profile(Ref(a, 0), depth + 1);
      const Affine3d position = frame * OptionalPlacement(*e.record, Ref(a, 1));
      const Vector3d direction = Direction(Ref(a, 2)).value_or(Vector3d::UnitZ());
      double length = 0;
      if (profile.empty() || !Number(a, 3, &length) || !(direction.norm() > 1e-12)) {
        Warn(absl::StrCat(Where(*e.record), ": extrusion without a usable profile, direction or depth"));
        return;
      }
      AddPrism(*e.record, profile, position, position.linear() * (direction.normalized() * length), shape, source);
    } else if (t == "IFCBOOLEANCLIPPINGRESULT" || t == "IFCBOOLEANRESULT") {
      // The clipped solid lies within its first operand; a union holds both.
      AddItem(Ref(a, 1), *e.record, frame, depth + 1, shape, source);
      if (Enum(a, 0) == "UNION") AddItem(Ref(a, 2), *e.record, frame, depth + 1, shape, source);
    } else if (t == "IFCFACETEDBREP" || t == "IFCFACETEDBREPWITHVOIDS") {
      AddShell(*e.record, ShellFaces(Ref(a, 0), frame), shape, source);
    } else if (t == "IFCFACEBASEDSURFACEMODEL" || t == "IFCSHELLBASEDSURFACEMODEL") {
      for (uint64_t shell : Refs(a, 0)) AddShell(*e.record, ShellFaces(shell, frame), shape, source);
    } else if (t == "IFCPOLYGONALFACESET" || t == "IFCTRIANGULATEDFACESET") {
      AddFaceSet(e, frame, shape, source);
    } else if (t == "IFCMAPPEDITEM") {
      Entity map = Get(Ref(a, 0));
      if (!map || map.type != "IFCREPRESENTATIONMAP") {
        Warn(absl::StrCat(Where(*e.record), ": MappingSource is not an IfcRepresentationMap"));
        return;
      }
      std::optional<Affine3d> target = TransformOperator(Ref(a, 1));
      if (!target) {
        Warn(absl::StrCat(Where(*e.record), ": MappingTarget is not a usable transformation operator; identity used"));
        target = Affine3d::Identity();
      }
      // The mapped representation is defined in MappingOrigin, placed by MappingTarget.
      const Affine3d mapped = frame * *target * OptionalPlacement(*map.record, Ref(*map.args, 0));
      Entity representation = Get(Ref(*map.args, 1));
      if (!representation) return;
      for (uint64_t item : Refs(*representation.args, 3)) AddItem(item, *representation.record, mapped, depth + 1, shape, source);
    } else if (t == "IFCBOUNDINGBOX") {
      Vector3d corner;
      double x = 0, y = 0, z = 0;
      if (!Point(Ref(a, 0), &corner) || !Number(a, 1, &x) || !Number(a, 2, &y) || !Number(a, 3, &z)) return;
      Affine3d at = frame * Eigen::Translation3d(corner + Vector3d(x / 2, y / 2, 0));
      AddPrism(*e.record, {Rectangle(x, y)}, at, frame.linear() * Vector3d(0, 0, z), shape, source);
    } else if (t == "IFCBLOCK") {
      double x = 0, y = 0, z = 0;
      if (!Number(a, 1, &x) || !Number(a, 2, &y) || !Number(a, 3, &z)) return;
      Affine3d at = frame * OptionalPlacement(*e.record, Ref(a, 0)) * Eigen::Translation3d(x / 2, y / 2, 0);
      AddPrism(*e.record, {Rectangle(x, y)}, at, at.linear() * Vector3d(0, 0, z), shape, source);
    } else if (t == "IFCCSGSOLID") {
      AddItem(Ref(a, 0), *e.record, frame, depth + 1, shape, source);
    } else if (t == "IFCGEOMETRICCURVESET" || t == "IFCGEOMETRICSET") {
      for (uint64_t element : Refs(a, 0)) AddItem(element, *e.record, frame, depth + 1, shape, source);
    } else if (t == "IFCPOLYLINE" || t == "IFCCOMPOSITECURVE" || t == "IFCINDEXEDPOLYCURVE" ||
               t == "IFCTRIMMEDCURVE" || t == "IFCCIRCLE" || t == "IFCELLIPSE") {
      // A curve (FootPrint representations): a closed one outlines an area.
      Ring3 points = CurveBody(e, depth + 1);
      Ring2 ring;
      for (const Vector3d& p : points) {
        const Vector3d w = frame * p;
        ring.emplace_back(w.x(), w.y());
        shape->ExtendZ(w.z());
      }
      Polygon2 polygon{std::move(ring), {}};
      if (points.size() >= 3 && (points.front() - points.back()).norm() <= 10 * tolerance_ &&
          internal::NormalizePolygon(&polygon, tolerance_)) {
        shape->AddPolygons({std::move(polygon)}, source);
      }
    } else if (t == "IFCCARTESIANPOINT" || t == "IFCHALFSPACESOLID" || t == "IFCPOLYGONALBOUNDEDHALFSPACE" ||
               t == "IFCBOXEDHALFSPACE") {
      // Nothing to draw in plan.
    } else {
      WarnUnsupported(*e.record, "representation item");
    }
  }

  // The solid of a product from its representations, the first that gives a plan of: 'Body', a
  // fallback body ('Body-FallBack' or unnamed 3D geometry), 'FootPrint', 'Box'. Heights come from the
  // first of those that has any.
  Solid ReadSolid(const StepRecord& record, const Args& args, Affine3d* placement_out) {
    Solid solid;
    work_left_ = kWorkPerProduct;
    over_budget_ = false;
    const Affine3d placement = Ref(args, 5) != 0 ? WorldPlacement(Ref(args, 5), record) : Affine3d::Identity();
    if (placement_out != nullptr) *placement_out = placement;
    Entity shape = Get(Ref(args, 6));
    enum RepresentationKind { kBody, kFallback, kFootprint, kBox, kKinds };
    static constexpr const char* kPrefix[kKinds] = {"", "", "FootPrint:", "Box:"};
    Shape shapes[kKinds];
    bool has_body = false;  // a Body (or fallback) representation, usable or not
    if (shape && shape.type == "IFCPRODUCTDEFINITIONSHAPE") {
      for (uint64_t rep_id : Refs(*shape.args, 2)) {
        Entity rep = Get(rep_id);
        if (!rep || (rep.type != "IFCSHAPEREPRESENTATION" && rep.type != "IFCTOPOLOGYREPRESENTATION")) continue;
        const std::string identifier = Upper(Text(*rep.args, 1));
        const std::string type = Upper(Text(*rep.args, 2));
        int kind = kKinds;
        if (identifier == "BODY") {
          kind = kBody;
        } else if (identifier == "FOOTPRINT") {
          kind = kFootprint;
        } else if (identifier == "BOX" || type == "BOUNDINGBOX") {
          kind = kBox;
        } else if (identifier == "BODY-FALLBACK" || (identifier.empty() && type != "CURVE2D" &&
                                                     type != "GEOMETRICCURVESET" && type != "ANNOTATION2D")) {
          kind = kFallback;
        }
        if (kind == kKinds) continue;
        has_body = has_body || kind == kBody || kind == kFallback;
        for (uint64_t item : Refs(*rep.args, 3)) {
          Shape part;
          AddItem(item, *rep.record, placement, 0, &part, "");
          shapes[kind].ExtendZ(part.z_min);
          shapes[kind].ExtendZ(part.z_max);
          shapes[kind].AddPolygons(std::move(part.polygons), kPrefix[kind] + part.source);
        }
      }
    } else if (Ref(args, 6) != 0) {
      Warn(absl::StrCat(Where(record), ": Representation is not an IfcProductDefinitionShape"));
    }
    const Shape* plan = nullptr;
    const Shape* heights = nullptr;
    for (const Shape& s : shapes) {
      if (plan == nullptr && !s.polygons.empty()) plan = &s;
      if (heights == nullptr && s.has_z()) heights = &s;
    }
    if (plan == nullptr || heights == nullptr) {
      Warn(absl::StrCat(Where(record), " has no usable representation"));
      return solid;
    }
    // A product drawn only as a FootPrint (a stair whose flights carry the body) is no problem.
    if (plan == &shapes[kFootprint] && has_body) {
      Warn(absl::StrCat(Where(record), ": body unusable; plan read from its FootPrint"));
    }
    // To metres; tiles of several items merge into one outline where they share edges.
    std::vector<Polygon2> polygons;
    for (const Polygon2& p : plan->polygons) {
      Polygon2 m;
      for (const Vector2d& v : p.outer) m.outer.push_back(v * unit_);
      for (const Ring2& hole : p.holes) {
        m.holes.emplace_back();
        for (const Vector2d& v : hole) m.holes.back().push_back(v * unit_);
      }
      polygons.push_back(std::move(m));
    }
    solid.footprint.polygons = internal::MergeTiles(std::move(polygons), kToleranceM);
    if (solid.footprint.empty()) {
      Warn(absl::StrCat(Where(record), " has no usable representation"));
      return solid;
    }
    solid.has_geometry = true;
    solid.z_min_m = heights->z_min * unit_;
    solid.z_max_m = heights->z_max * unit_;
    solid.footprint_source = plan->source;
    return solid;
  }

  // ---- products ----

  void ReadSpaces() {
    for (const StepRecord* record : file_.OfType("IFCSPACE")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      Space space;
      space.id = Identity(*record, *args, true);
      space.solid = ReadSolid(*record, *args, nullptr);
      space.storey = ResolveStorey(*record, space.solid);
      space_index_[record->id] = static_cast<int>(model_.spaces.size());
      model_.spaces.push_back(std::move(space));
    }
  }

  // Thickness of a wall's material layers (IfcMaterialLayerSetUsage or IfcMaterialLayerSet), metres.
  double LayerThickness(uint64_t element) {
    auto it = material_.find(element);
    if (it == material_.end()) return 0;
    Entity material = Get(it->second);
    if (material && material.type == "IFCMATERIALLAYERSETUSAGE") material = Get(Ref(*material.args, 0));
    if (!material || material.type != "IFCMATERIALLAYERSET") return 0;
    double total = 0;
    for (uint64_t layer_id : Refs(*material.args, 0)) {
      Entity layer = Get(layer_id);
      double t = 0;
      if (layer && layer.type == "IFCMATERIALLAYER" && Number(*layer.args, 1, &t) && t > 0) total += t;
    }
    return total * unit_;
  }

  void ReadElements(std::initializer_list<const char*> types, std::vector<Element>* out, bool walls) {
    for (const StepRecord* record : OfTypes(file_, types)) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      Element element;
      element.id = Identity(*record, *args, false);
      Affine3d placement;
      element.solid = ReadSolid(*record, *args, &placement);
      element.storey = ResolveStorey(*record, element.solid);
      if (walls) {
        element.thickness_m = LayerThickness(record->id);
        if (!(element.thickness_m > 0) && element.solid.has_geometry) {
          std::vector<Vector2d> points;
          for (const Polygon2& p : element.solid.footprint.polygons) points.insert(points.end(), p.outer.begin(), p.outer.end());
          element.thickness_m = internal::MinimumWidth(points);
        }
        wall_index_[record->id] = static_cast<int>(out->size());
        Vector3d x = placement.linear().col(0);
        wall_direction_[record->id] = Vector2d(x.x(), x.y());
      }
      out->push_back(std::move(element));
    }
  }

  Element ReadFlight(const StepRecord& record, const Args& args, int stair_storey) {
    Element flight;
    flight.id = Identity(record, args, false);
    Affine3d placement;
    flight.solid = ReadSolid(record, args, &placement);
    // NumberOfRisers is attribute 8 in IFC4 and IFC2X3 (NumberOfRiser) alike.
    double risers = 0;
    if (Number(args, 8, &risers) && risers >= 1 && risers <= 1000) {
      flight.riser_count = static_cast<int>(std::lround(risers));
    }
    flight.placement_origin = placement.translation().head<2>() * unit_;
    const Vector2d x = placement.linear().col(0).head<2>();
    if (x.norm() > 1e-6) flight.axis_x = x.normalized();
    flight.storey = StoreyOf(record.id);
    if (flight.storey < 0) flight.storey = stair_storey;
    return flight;
  }

  void ReadStairs() {
    std::unordered_set<uint64_t> flights_in_stairs;
    for (const StepRecord* record : file_.OfType("IFCSTAIR")) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      Stair stair;
      stair.id = Identity(*record, *args, false);
      const bool has_representation = Ref(*args, 6) != 0;
      if (has_representation) stair.solid = ReadSolid(*record, *args, nullptr);
      int storey = StoreyOf(record->id);
      if (auto parts = parts_.find(record->id); parts != parts_.end()) {
        for (uint64_t part : parts->second) {
          Entity e = Get(part);
          if (!e || e.type != "IFCSTAIRFLIGHT") continue;
          flights_in_stairs.insert(part);
          stair.flights.push_back(ReadFlight(*e.record, *e.args, storey));
        }
      }
      if (!stair.solid.has_geometry) {
        // The stair is the union of its flights.
        for (const Element& flight : stair.flights) {
          if (!flight.solid.has_geometry) continue;
          Solid& s = stair.solid;
          s.z_min_m = s.has_geometry ? std::min(s.z_min_m, flight.solid.z_min_m) : flight.solid.z_min_m;
          s.z_max_m = s.has_geometry ? std::max(s.z_max_m, flight.solid.z_max_m) : flight.solid.z_max_m;
          for (const Polygon2& p : flight.solid.footprint.polygons) s.footprint.polygons.push_back(p);
          if (s.footprint_source.empty()) s.footprint_source = "IFCSTAIRFLIGHT:" + flight.solid.footprint_source;
          s.has_geometry = true;
        }
        if (!stair.solid.has_geometry && !has_representation) {
          Warn(absl::StrCat(Where(*record), " has no geometry of its own nor of its flights"));
        }
      }
      stair.storey = storey >= 0 ? storey : ResolveStorey(*record, stair.solid);
      for (Element& flight : stair.flights) {
        if (flight.storey < 0) flight.storey = stair.storey;
      }
      model_.stairs.push_back(std::move(stair));
    }
    // A flight outside any stair is a stair of its own: it is still a way between storeys.
    for (const StepRecord* record : file_.OfType("IFCSTAIRFLIGHT")) {
      if (flights_in_stairs.count(record->id) != 0) continue;
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      Warn(absl::StrCat(Where(*record), " is part of no IfcStair; read as a stair of its own"));
      Stair stair;
      stair.id = Identity(*record, *args, false);
      Element flight = ReadFlight(*record, *args, -1);
      flight.storey = ResolveStorey(*record, flight.solid);
      stair.solid = flight.solid;
      stair.storey = flight.storey;
      stair.flights.push_back(std::move(flight));
      model_.stairs.push_back(std::move(stair));
    }
  }

  void ReadOpenings(std::initializer_list<const char*> types, std::vector<Opening>* out) {
    for (const StepRecord* record : OfTypes(file_, types)) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      Opening opening;
      opening.id = Identity(*record, *args, false);
      Affine3d placement;
      const Solid body = ReadSolid(*record, *args, &placement);

      // Host wall and the hole it has for this filling.
      uint64_t host = 0;
      int hole_fillings = 0;
      if (auto fills = filled_opening_.find(record->id); fills != filled_opening_.end()) {
        hole_fillings = fills_of_opening_[fills->second];
        Entity hole = Get(fills->second);
        if (hole) {
          opening.opening_solid = ReadSolid(*hole.record, *hole.args, nullptr);
          if (auto voids = voided_element_.find(fills->second); voids != voided_element_.end()) host = voids->second;
        }
      }
      if (auto wall = wall_index_.find(host); wall != wall_index_.end()) opening.host_wall = wall->second;

      // The plane of the opening: local X runs along the wall, local Y through it (IfcDoor, IfcWindow).
      Vector2d normal(placement.linear()(0, 1), placement.linear()(1, 1));
      if (!(normal.norm() > 1e-6)) normal = Vector2d(-placement.linear()(1, 0), placement.linear()(0, 0));
      normal = normal.norm() > 1e-6 ? Vector2d(normal.normalized()) : Vector2d::UnitX();
      if (auto wall = wall_direction_.find(host); wall != wall_direction_.end() && wall->second.norm() > 1e-6) {
        // A door turned against its wall's axis: go by the wall (straight walls run along local X).
        const Vector2d along = wall->second.normalized();
        if (std::abs(normal.dot(along)) > 0.7) {
          const Vector2d across(-along.y(), along.x());
          normal = across.dot(normal) >= 0 ? across : Vector2d(-across);
        }
      }
      opening.normal = normal;
      const Vector2d along(-normal.y(), normal.x());

      // The centre in plan: the hole's when this is its only filling (it spans the wall's thickness,
      // where a door's body may sit to one side), else the body's; the sill: the body's bottom.
      const bool own_hole = opening.opening_solid.has_geometry && hole_fillings == 1;
      const Solid* centre_of = own_hole ? &opening.opening_solid : body.has_geometry ? &body : nullptr;
      const Solid* sill_of = body.has_geometry ? &body : opening.opening_solid.has_geometry ? &opening.opening_solid : nullptr;
      if (centre_of == nullptr) centre_of = sill_of;
      if (centre_of != nullptr) {
        auto [u0, u1] = centre_of->footprint.Extent(along);
        auto [n0, n1] = centre_of->footprint.Extent(normal);
        double u = (u0 + u1) / 2;
        double n = (n0 + n1) / 2;
        // Across the wall, the middle of the host wall where the opening goes through it: holes
        // (ArchiCAD) and bodies may stand out on one side.
        if (opening.host_wall >= 0) {
          const Solid& wall = model_.walls[opening.host_wall].solid;
          const double half = std::max(0.05, (u1 - u0) / 4);
          auto strip = internal::ExtentInStrip(wall.footprint, along, u - half, u + half, normal);
          if (strip && strip->second - strip->first < 2.0 && strip->first <= n1 + 0.5 && strip->second >= n0 - 0.5) {
            n = (strip->first + strip->second) / 2;
          }
        }
        const Vector2d centre = along * u + normal * n;
        opening.position = Vector3d(centre.x(), centre.y(), sill_of->z_min_m);
        opening.has_geometry = true;
      } else {
        opening.position = placement.translation() * unit_;
        Warn(absl::StrCat(Where(*record), ": no geometry; position is its placement's origin"));
      }

      double height = 0, width = 0;
      if (Number(*args, 8, &height) && height > 0) opening.height_m = height * unit_;
      if (Number(*args, 9, &width) && width > 0) opening.width_m = width * unit_;
      const Solid* fallback = opening.opening_solid.has_geometry ? &opening.opening_solid : sill_of;
      if (fallback != nullptr && (opening.width_m <= 0 || opening.height_m <= 0)) {
        if (opening.width_m <= 0) {
          auto [u0, u1] = fallback->footprint.Extent(along);
          opening.width_m = u1 - u0;
        }
        if (opening.height_m <= 0) opening.height_m = fallback->z_max_m - fallback->z_min_m;
        Warn(absl::StrCat(Where(*record), ": no OverallWidth/OverallHeight; sizes taken from its geometry"));
      }
      opening.storey = ResolveStorey(*record, body.has_geometry ? body : opening.opening_solid);
      out->push_back(std::move(opening));
    }
  }

  void ReadSpaceBoundaries() {
    for (const StepRecord* record :
         OfTypes(file_, {"IFCRELSPACEBOUNDARY", "IFCRELSPACEBOUNDARY1STLEVEL", "IFCRELSPACEBOUNDARY2NDLEVEL"})) {
      const Args* args = ArgsOf(*record);
      if (args == nullptr) continue;
      SpaceBoundary boundary;
      boundary.line = LineOf(*record);
      const uint64_t space = Ref(*args, 4);
      if (auto it = space_index_.find(space); it != space_index_.end()) {
        boundary.space = it->second;
      } else {
        Warn(absl::StrCat(Where(*record), ": RelatingSpace #", space, " is not an IfcSpace of the model"));
      }
      boundary.element_step_id = Ref(*args, 5);
      if (const StepRecord* element = Find(boundary.element_step_id)) {
        boundary.element_type = std::string(file_.TypeName(*element));
      } else if (boundary.element_step_id != 0) {
        Warn(absl::StrCat(Where(*record), ": RelatedBuildingElement #", boundary.element_step_id, " does not exist"));
        boundary.element_step_id = 0;
      }
      boundary.is_virtual = Enum(*args, 7) == "VIRTUAL";
      boundary.is_external = Enum(*args, 8).rfind("EXTERNAL", 0) == 0;
      model_.space_boundaries.push_back(std::move(boundary));
    }
  }

  struct Slot {
    enum State : uint8_t { kUnread, kParsed, kFailed };
    State state = kUnread;
    std::unique_ptr<Args> args;
  };

  const StepFile& file_;
  std::vector<Slot> args_;
  BuildingModel model_;
  size_t dropped_warnings_ = 0;
  std::unordered_set<std::string> unsupported_;
  std::vector<uint64_t> active_;  // items, curves and profiles being expanded
  int64_t work_left_ = kWorkPerProduct;
  int64_t model_work_left_ = kWorkPerModel;
  bool over_budget_ = false;
  double unit_ = 1.0;
  double angle_unit_ = 1.0;
  bool angle_unit_known_ = false;
  double tolerance_ = kToleranceM;  // in file units
  std::unordered_map<uint64_t, Affine3d> placements_;
  std::unordered_map<uint64_t, int> storey_index_;
  std::unordered_map<uint64_t, int> space_index_;
  std::unordered_map<uint64_t, int> wall_index_;
  std::unordered_map<uint64_t, Vector2d> wall_direction_;
  std::unordered_map<uint64_t, uint64_t> container_;
  std::unordered_map<uint64_t, std::vector<uint64_t>> parts_;
  std::unordered_map<uint64_t, uint64_t> filled_opening_;   // door/window -> opening element
  std::unordered_map<uint64_t, int> fills_of_opening_;      // opening element -> how many fill it
  std::unordered_map<uint64_t, uint64_t> voided_element_;   // opening element -> wall (or slab ...)
  std::unordered_map<uint64_t, uint64_t> material_;         // element -> material select
};

}  // namespace

absl::StatusOr<BuildingModel> ReadBuildingModel(const StepFile& file) { return ModelReader(file).Read(); }

}  // namespace sitenav::bim
