// Construction-site content for simulation sessions (issue 4 section 5): the object catalogue (seed 001's
// 26 categories, seed 002's soft curtains and tarps, seed 003's door panels and openable containers), a
// seeded layout generator that places clutter on the free floor of functional areas, and explicit
// placements.
//
//   SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<World> world, World::Create(mesh));
//   ClutterConfig config;                       // layout_seed, density, counts ...
//   config.enabled = true;
//   LayoutInput input{.areas = AreasFromMesh(mesh), .keep_clear = DoorwaysFromMesh(*world)};
//   SITENAV_ASSIGN_OR_RETURN(std::vector<PlacedObject> objects,
//                            GenerateLayout(*world, input, config, /*first_instance_id=*/mesh.instances.size() + 1));
//   for (const PlacedObject& o : objects) for (const BoxSpec& b : o.boxes) world->AddBox(b);
//   AppendObjectTriangles(objects, &render_mesh);   // the renderer sees them too
//
// Objects are unions of boxes (world.h BoxSpec: centre, half extents, yaw) in their base frame: origin on
// the floor under the centre of the footprint, x along the object's length, z up. Class ids start at
// kFirstObjectClassId so they never clash with the building's (1-6, services/bim_ingest/world_mesh.h);
// the renderer colours them by its hashed class colour.
//
// Soft and rigid look-alikes: "curtain" and "tarp" are soft by default (passable boxes that robots with
// passes_soft_obstacles push through). Placed with soft = false they become their rigid look-alikes: the
// same class, shape and colour (seed 002's visually deceptive obstacles), told apart only by physics and
// by PlacedObject::soft. Openable objects have one moving box (a door leaf, a lid) whose open pose
// OpenedBoxes gives; containers hold contents, objects placed inside them.
//
// Areas: where the building's spaces are known (a BIM building: the service may later turn its spaces
// into FunctionalAreas with kinds from their names, e.g. "Toilets" -> kRestroom), pass them; else
// AreasFromMesh takes the floor triangles of the mesh, kind kOther. Everything is deterministic for
// (world, input, config); plain functions, thread-safe for distinct outputs.
#ifndef SITENAV_SIM_CLUTTER_H_
#define SITENAV_SIM_CLUTTER_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/world_mesh.h"
#include "sim/motion.h"
#include "sim/spaces.h"
#include "sim/world.h"

namespace sitenav::sim {

// Class id of the first catalogue category; the others follow in catalogue order.
constexpr uint16_t kFirstObjectClassId = 20;

// Functional areas of a construction site (seed 001 section 4): a kind decides which categories appear.
enum class AreaKind { kOther, kCorridor, kMepRoom, kLaydownArea, kRestroom, kTemporaryOffice };

// What an object does beyond standing in the way.
enum class ObjectRole {
  kClutter,    // rigid
  kSheet,      // hanging sheet: soft unless placed as its rigid look-alike
  kDoorPanel,  // openable: its leaf swings 90 degrees about its hinge, away from the opener
  kContainer,  // openable with contents
};

struct ObjectCategory {
  std::string name;   // "fire extinguisher"; the class name in the render mesh
  uint16_t class_id = 0;
  Eigen::Vector3d size_m = Eigen::Vector3d::Ones();  // default length (x), depth (y), height (z)
  ObjectRole role = ObjectRole::kClutter;
  std::vector<BoxSpec> boxes;  // shape at the default size, base frame; class and instance ids unset
  int moving_box = -1;         // openable: index of the door leaf / lid in `boxes`
  BoxSpec moving_box_open;     // openable: that box opened (for a door panel: towards -y)
  // Containers: the free inside, base frame (contents are scaled to fit it).
  Eigen::Vector3d inside_center = Eigen::Vector3d::Zero();
  Eigen::Vector3d inside_half_extents = Eigen::Vector3d::Zero();
  std::vector<AreaKind> areas;  // where the generator places it as clutter; kOther areas take all of the 26
  bool in_seed_001 = false;     // one of the 26 clutter categories
};

// The catalogue: seed 001's 26 clutter categories first, then "curtain", "tarp", "door panel".
const std::vector<ObjectCategory>& ObjectCatalogue();
// The category of `name`, nullptr when unknown.
const ObjectCategory* FindObjectCategory(std::string_view name);
// Axis-aligned bounds of boxes (each turned by its yaw).
Eigen::AlignedBox3d BoxBounds(const std::vector<BoxSpec>& boxes);
// The catalogue as mesh classes (id, name), to append to a world's classes.
std::vector<MeshClass> ObjectClasses();

// A region of floor where clutter goes: a simple polygon in XY (either orientation) at a floor height.
struct FunctionalArea {
  std::string name;  // a space code or name, for reports; may be empty
  AreaKind kind = AreaKind::kOther;
  std::vector<Eigen::Vector2d> polygon;
  double floor_z_m = 0.0;
};

// A disc of floor kept free of objects (a doorway and the swing of its door).
struct KeepClearDisc {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // on the floor
  double radius_m = 0.8;
};

// sitenav.v1.ClutterConfig.
struct ClutterConfig {
  // Generate clutter (explicit placements are placed either way).
  bool enabled = false;
  // The same areas with another seed give seed 001's scene-B variation.
  uint64_t layout_seed = 0;
  // Clutter categories to place (of the 26); empty = the area kinds' categories.
  std::vector<std::string> categories;
  // Clutter objects per square metre of free floor, in (0, 1].
  double density_per_m2 = 0.05;
  // Curtains and tarps, their rigid look-alikes and openable containers with contents to add, at most
  // kMaxSpecialObjects each.
  uint32_t soft_obstacle_count = 0;
  uint32_t rigid_lookalike_count = 0;
  uint32_t openable_container_count = 0;
};
constexpr uint32_t kMaxSpecialObjects = 100;

// sitenav.v1.ObjectPlacement: one object placed by the caller.
struct ObjectPlacement {
  std::string category;
  Pose pose;           // of the base: on the floor under the footprint's centre
  double scale = 1.0;  // of the default size, in (0, 10]
  bool soft = false;   // sheets only; false = the rigid look-alike
  bool openable = false;              // door panels and containers only; false = fixed shut
  std::vector<std::string> contents;  // containers only: categories placed inside
};

struct PlacedObject {
  std::string category;
  uint16_t class_id = 0;
  uint32_t instance_id = 0;  // 1-based, continuing the world mesh's instances
  Pose pose;                 // base
  double scale = 1.0;
  std::vector<BoxSpec> boxes;  // world frame, closed; class, instance and passable set
  int moving_box = -1;         // openable: the box that moves when opened
  bool soft = false;
  bool openable = false;
  std::vector<uint32_t> contents;  // instance ids of the objects inside
  uint32_t container_id = 0;       // instance id of the container it is in, 0 = none
  int storey = -1;                 // of the floor under it (mesh instance storey), -1 unknown
  std::string area;                // FunctionalArea::name it was generated in
};

// What the generator draws from.
struct LayoutInput {
  std::vector<FunctionalArea> areas;
  std::vector<KeepClearDisc> keep_clear;
  // Objects already there (explicit placements): generated ones keep off them.
  std::vector<PlacedObject> existing;
};


// INVALID_ARGUMENT naming the field ("clutter.categories[1]: unknown category 'unicorn'") for an unknown
// category, a density outside (0, 1] or a count above kMaxSpecialObjects.
absl::Status ValidateClutterConfig(const ClutterConfig& config);

// The objects of explicit placements (and their contents), instance ids from first_instance_id on.
// INVALID_ARGUMENT naming "placements[i]..." for an unknown category, a non-finite pose, a scale outside
// (0, 10], soft on a non-sheet, openable on what cannot open, contents of a non-container. Placements are
// not checked against walls: a scripted scene may mean what it says.
absl::StatusOr<std::vector<PlacedObject>> PlaceObjects(const World& world, const std::vector<ObjectPlacement>& placements,
                                                       uint32_t first_instance_id);

// Generated clutter, soft obstacles, look-alikes and containers with contents (in that order), instance
// ids from first_instance_id on. Each object stands on the floor of an area (its base at the height of the
// floor under its footprint), touches no blocking geometry of `world`, keeps 5 cm from the other objects
// and off the keep-clear discs. Objects that find no place after bounded tries are left out, so crowded
// areas get fewer. The config must be valid (ValidateClutterConfig).
std::vector<PlacedObject> GenerateLayout(const World& world, const LayoutInput& input, const ClutterConfig& config,
                                         uint32_t first_instance_id);

// Functional areas of a mesh without names: one area (kind kOther) per upward-facing floor-class
// triangle (every class when the mesh has no "floor"), named by its instance's code.
std::vector<FunctionalArea> AreasFromMesh(const WorldMesh& mesh);

// Functional areas of a building's spaces (seed 001's areas): hallways are corridors; names and long
// names in several languages tell MEP rooms, restrooms, offices and storage (laydown) areas; the rest
// is kOther.
std::vector<FunctionalArea> AreasFromSpaces(const std::vector<SpaceArea>& spaces);

// Doorways of a mesh: under each wall lintel (a downward-facing wall face 1.8-2.6 m above the floor
// right below it, which window heads are not: their sill is in between) a disc of `radius_m`.
std::vector<KeepClearDisc> DoorwaysFromMesh(const World& world, double radius_m = 0.8);

// The object's boxes opened by someone at `opener_xy` (a door leaf swings away from the opener); its
// closed boxes when it is not openable.
std::vector<BoxSpec> OpenedBoxes(const PlacedObject& object, const Eigen::Vector2d& opener_xy);

// The openable object (index into `objects`) a robot at `pose` reaches with OPEN: the nearest one not
// yet open (open[i]) whose moving box comes within reach_m of pose.position in XY, seen within
// max_bearing_rad of the heading, on the robot's floor; -1 when none.
int OpenableInReach(const std::vector<PlacedObject>& objects, const std::vector<bool>& open, const Pose& pose,
                    double reach_m, double max_bearing_rad = 1.0471975511965976);

// Appends the triangles of `boxes` (12 each, outward faces counter-clockwise) with their class and
// instance ids; the vertices of box k are the 8 from mesh->vertices.size() + 8 k on.
void AppendBoxTriangles(const std::vector<BoxSpec>& boxes, WorldMesh* mesh);
// Appends every object's boxes, the catalogue's classes (once) and one MeshInstance per object (code
// empty, name its category), so mesh.instances[o.instance_id - 1] describes object o. The objects' ids
// must continue the mesh's instances in order.
void AppendObjects(const std::vector<PlacedObject>& objects, WorldMesh* mesh);

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_CLUTTER_H_
