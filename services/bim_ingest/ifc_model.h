// The building model read from an IFC file (IFC2X3 or IFC4, as Revit, ArchiCAD and Renga export it):
// storeys, spaces with footprints, doors, windows, columns, walls, slabs, stairs and their flights, and
// the space boundaries, all in one world frame (metres, Z up, the IFC project's coordinates).
//
//   SITENAV_ASSIGN_OR_RETURN(StepFile step, StepFile::Parse(std::move(bytes)));
//   SITENAV_ASSIGN_OR_RETURN(BuildingModel model, ReadBuildingModel(step));
//   for (const Space& space : model.spaces) ... space.footprint ... model.storeys[space.storey] ...
//
// What a real export lacks is not an error: a product without usable geometry is kept with
// has_geometry = false and a warning naming its line. Only a file that is not an IFC building at all
// (no IfcProject, no length unit, no storey) is an error. Thread-compatible plain data.
#ifndef SITENAV_SERVICES_BIM_INGEST_IFC_MODEL_H_
#define SITENAV_SERVICES_BIM_INGEST_IFC_MODEL_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"

namespace sitenav::bim {

class StepFile;

// A polygon in the world XY plane: an outer ring counter-clockwise, holes clockwise; rings not closed
// (the last vertex joins the first).
struct Polygon2 {
  std::vector<Eigen::Vector2d> outer;
  std::vector<std::vector<Eigen::Vector2d>> holes;
};

// A footprint: the union of its polygons (a Brep projected to XY may give several). The reader merges
// pieces that share edges into one outline; pieces that overlap (the steps of a spiral stair) stay apart.
struct Footprint {
  std::vector<Polygon2> polygons;
  bool empty() const { return polygons.empty(); }
  // Whether `p` lies inside (on an outer ring, outside every hole) of any polygon.
  bool Contains(const Eigen::Vector2d& p) const;
  // The sum of the polygons' areas less their holes' (overlapping polygons count twice).
  double Area() const;
  // {min, max} of the outer vertices along the unit vector `u` ({inf, -inf} when empty).
  std::pair<double, double> Extent(const Eigen::Vector2d& u) const;
  // The area-weighted centroid; the mean of the outer vertices when the area is zero.
  Eigen::Vector2d Centroid() const;
};

// Where a product comes from in the file, and what the author called it.
struct IfcIdentity {
  uint64_t step_id = 0;       // #id in the STEP file
  int line = 0;               // line of that record
  std::string ifc_type;       // upper-case entity type, e.g. IFCWALLSTANDARDCASE
  std::string global_id;      // IfcRoot.GlobalId (22 characters)
  std::string name;           // IfcRoot.Name, UTF-8, may be empty
  std::string long_name;      // LongName of spatial elements (IfcSpace, IfcBuildingStorey), may be empty
  std::string object_type;    // IfcObject.ObjectType, may be empty
};

struct Storey {
  IfcIdentity id;
  double elevation_m = 0.0;  // IfcBuildingStorey.Elevation, else the placement's Z
};

// A product with a footprint and a vertical extent (spaces, columns, walls, slabs, stairs, flights).
struct Solid {
  bool has_geometry = false;
  Footprint footprint;
  double z_min_m = 0.0;
  double z_max_m = 0.0;
  // Where the footprint was read from: the representation items on the way to the geometry, e.g.
  // "IFCEXTRUDEDAREASOLID", "IFCMAPPEDITEM/IFCFACETEDBREP", "FootPrint:IFCGEOMETRICCURVESET/IFCPOLYLINE";
  // empty without geometry.
  std::string footprint_source;
};

struct Space {
  IfcIdentity id;
  int storey = -1;  // index into BuildingModel::storeys (-1: not in a storey)
  Solid solid;
};

// A door or a window: an opening through a wall.
struct Opening {
  IfcIdentity id;
  int storey = -1;
  // World position of the opening's centre at its sill (bottom), and its plane: `normal` is horizontal
  // and points through the wall (from one side of the host wall to the other).
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();
  double width_m = 0.0;   // OverallWidth, else the opening solid's extent along the wall
  double height_m = 0.0;  // OverallHeight, else the opening solid's height
  int host_wall = -1;     // index into BuildingModel::walls through IfcRelFillsElement/IfcRelVoidsElement
  // The opening element's solid (the hole cut in the wall), when the file has one.
  Solid opening_solid;
  bool has_geometry = false;
};

struct Element {
  IfcIdentity id;
  int storey = -1;
  Solid solid;
  // Wall thickness (IfcMaterialLayerSetUsage, else the footprint's short side); 0 for non-walls.
  double thickness_m = 0.0;
  // Stair flights: NumberOfRisers (IFC2X3 NumberOfRiser) when the file has it, else 0.
  int riser_count = 0;
  // Stair flights: the object placement's origin (world XY, metres) and X axis in plan (unit, zero
  // when the axis is vertical or there is no placement). By IFC convention a flight's X axis runs up
  // the flight from its origin at the bottom.
  Eigen::Vector2d placement_origin = Eigen::Vector2d::Zero();
  Eigen::Vector2d axis_x = Eigen::Vector2d::Zero();
};

struct Stair {
  IfcIdentity id;
  int storey = -1;
  Solid solid;                   // the stair's own geometry, else the union of its flights
  std::vector<Element> flights;  // IfcStairFlight parts through IfcRelAggregates
};

// IfcRelSpaceBoundary: a space bounded by a building element (or virtually, an open passage).
struct SpaceBoundary {
  int space = -1;                // index into BuildingModel::spaces
  uint64_t element_step_id = 0;  // RelatedBuildingElement, 0 when $
  std::string element_type;      // its upper-case type ("IFCDOOR", "IFCWALL", ... or "" when $)
  bool is_virtual = false;       // PhysicalOrVirtual = .VIRTUAL.
  bool is_external = false;      // InternalOrExternal = .EXTERNAL.
  int line = 0;
};

struct BuildingModel {
  std::string schema;          // "IFC4", "IFC2X3"
  std::string project_name;
  double length_unit_m = 1.0;  // metres per file length unit (0.001 for a millimetre file)
  std::vector<Storey> storeys; // sorted by elevation
  std::vector<Space> spaces;
  std::vector<Opening> doors;
  std::vector<Opening> windows;
  std::vector<Element> columns;
  std::vector<Element> walls;
  std::vector<Element> slabs;
  std::vector<Stair> stairs;
  std::vector<SpaceBoundary> space_boundaries;
  // Things read with a fallback or skipped, each naming its line ("line 812: IfcSpace #700 has no
  // usable representation").
  std::vector<std::string> warnings;
};

// Reads the building model. INVALID_ARGUMENT (with the line where it applies) when the file is not an
// IFC building model.
absl::StatusOr<BuildingModel> ReadBuildingModel(const StepFile& file);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_IFC_MODEL_H_
