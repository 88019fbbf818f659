#include "services/bim_ingest/ifc_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <sstream>

#include "Eigen/Geometry"
#include "gtest/gtest.h"
#include "services/bim_ingest/step_reader.h"

namespace sitenav::bim {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string Wrap(const std::string& data, const std::string& schema = "IFC4") {
  return "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('ViewDefinition [CoordinationView]'),'2;1');\n"
         "FILE_NAME('test.ifc','2026-01-01T00:00:00',(''),(''),'','','');\nFILE_SCHEMA(('" +
         schema + "'));\nENDSEC;\nDATA;\n" + data + "ENDSEC;\nEND-ISO-10303-21;\n";
}

// Replaces every {x} by x * scale (lengths written in metres, for files in other units).
std::string Scaled(const std::string& text, double scale) {
  std::string out;
  size_t i = 0;
  while (i < text.size()) {
    if (text[i] != '{') {
      out.push_back(text[i++]);
      continue;
    }
    const size_t close = text.find('}', i);
    const double v = std::stod(text.substr(i + 1, close - i - 1)) * scale;
    char buffer[64];
    std::snprintf(buffer, sizeof(buffer), "%.9g", v);
    std::string number = buffer;
    if (number.find_first_of(".eE") == std::string::npos) number += ".";
    out += number;
    i = close + 1;
  }
  return out;
}

// Project, units, site, building and two storeys (given out of elevation order); `prefix` is the
// length unit's SI prefix ("$" for metres, ".MILLI.").
std::string Skeleton(const std::string& prefix) {
  return "#1=IFCPROJECT('0YvctVUKr0kugbFTf53O9L',$,'Test project',$,$,$,$,(#20),#10);\n"
         "#10=IFCUNITASSIGNMENT((#12,#11));\n"
         "#11=IFCSIUNIT(*,.LENGTHUNIT.," + prefix + ",.METRE.);\n"
         "#12=IFCSIUNIT(*,.PLANEANGLEUNIT.,$,.RADIAN.);\n"
         "#20=IFCGEOMETRICREPRESENTATIONCONTEXT($,'Model',3,1.E-05,#21,$);\n"
         "#21=IFCAXIS2PLACEMENT3D(#22,$,$);\n"
         "#22=IFCCARTESIANPOINT((0.,0.,0.));\n"
         "#23=IFCDIRECTION((0.,0.,1.));\n"
         "#30=IFCSITE('1site',$,'Site',$,$,#31,$,$,.ELEMENT.,$,$,$,$,$);\n"
         "#31=IFCLOCALPLACEMENT($,#21);\n"
         "#40=IFCBUILDING('1bldg',$,'Building',$,$,#41,$,$,.ELEMENT.,$,$,$);\n"
         "#41=IFCLOCALPLACEMENT(#31,#21);\n"
         "#50=IFCBUILDINGSTOREY('1st0',$,'Ground',$,$,#51,$,'Ground floor',.ELEMENT.,{0});\n"
         "#51=IFCLOCALPLACEMENT(#41,#21);\n"
         "#52=IFCBUILDINGSTOREY('1st1',$,'First',$,$,#53,$,$,.ELEMENT.,{3});\n"
         "#53=IFCLOCALPLACEMENT(#41,#54);\n"
         "#54=IFCAXIS2PLACEMENT3D(#55,$,$);\n"
         "#55=IFCCARTESIANPOINT(({0},{0},{3}));\n"
         "#60=IFCRELAGGREGATES('1ag1',$,$,$,#1,(#30));\n"
         "#61=IFCRELAGGREGATES('1ag2',$,$,$,#30,(#40));\n"
         "#62=IFCRELAGGREGATES('1ag3',$,$,$,#40,(#52,#50));\n";
}

// A small building: two rooms either side of a wall with a door, a window without geometry, a round
// column, a slab as a Brep, a stair whose flight is a sideways extrusion, a room on the first storey
// read from its FootPrint, and space boundaries (one IFC4 2nd-level subtype).
std::string SmallBuildingData(const std::string& prefix = "$", double scale = 1.0) {
  std::string data = Skeleton(prefix) +
      "#63=IFCRELAGGREGATES('1ag4',$,$,$,#50,(#100,#110));\n"
      "#64=IFCRELAGGREGATES('1ag5',$,$,$,#52,(#120));\n"
      // Room 101 (0..4 x 0..3) and room 102 (4.2..8.2 x 0..3), 2.5 m high.
      "#100=IFCSPACE('1spA',$,'101',$,$,#101,#102,'K\\X2\\00FC\\X0\\che',.ELEMENT.,.SPACE.,$);\n"
      "#101=IFCLOCALPLACEMENT(#51,#21);\n"
      "#102=IFCPRODUCTDEFINITIONSHAPE($,$,(#103));\n"
      "#103=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#104));\n"
      "#104=IFCEXTRUDEDAREASOLID(#105,#21,#23,{2.5});\n"
      "#105=IFCRECTANGLEPROFILEDEF(.AREA.,$,#106,{4},{3});\n"
      "#106=IFCAXIS2PLACEMENT2D(#107,$);\n"
      "#107=IFCCARTESIANPOINT(({2},{1.5}));\n"
      "#110=IFCSPACE('1spB',$,'102',$,$,#111,#102,'Flur',.ELEMENT.,.SPACE.,$);\n"
      "#111=IFCLOCALPLACEMENT(#51,#112);\n"
      "#112=IFCAXIS2PLACEMENT3D(#113,$,$);\n"
      "#113=IFCCARTESIANPOINT(({4.2},{0},{0}));\n"
      // Room 201 on the first storey: its body is a revolved solid (not read), its FootPrint a 5 x 4 outline.
      "#120=IFCSPACE('1spC',$,'201',$,$,#121,#122,'Attic',.ELEMENT.,.SPACE.,$);\n"
      "#121=IFCLOCALPLACEMENT(#53,#21);\n"
      "#122=IFCPRODUCTDEFINITIONSHAPE($,$,(#123,#124));\n"
      "#123=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#125));\n"
      "#124=IFCSHAPEREPRESENTATION(#20,'FootPrint','GeometricCurveSet',(#126));\n"
      "#125=IFCREVOLVEDAREASOLID(#105,#21,#127,1.5);\n"
      "#126=IFCGEOMETRICCURVESET((#128));\n"
      "#127=IFCAXIS1PLACEMENT(#22,#23);\n"
      "#128=IFCPOLYLINE((#22,#129,#130,#131,#22));\n"
      "#129=IFCCARTESIANPOINT(({5},{0}));\n"
      "#130=IFCCARTESIANPOINT(({5},{4}));\n"
      "#131=IFCCARTESIANPOINT(({0},{4}));\n"
      // The wall between the rooms: local X along world +Y, 3 m long, 0.2 m thick, centred on x = 4.1.
      "#200=IFCWALL('1wal',$,'Wall',$,$,#201,#202,$,.STANDARD.);\n"
      "#201=IFCLOCALPLACEMENT(#51,#203);\n"
      "#203=IFCAXIS2PLACEMENT3D(#204,#23,#205);\n"
      "#204=IFCCARTESIANPOINT(({4.1},{0},{0}));\n"
      "#205=IFCDIRECTION((0.,1.,0.));\n"
      "#202=IFCPRODUCTDEFINITIONSHAPE($,$,(#206));\n"
      "#206=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#207));\n"
      "#207=IFCEXTRUDEDAREASOLID(#208,$,#23,{2.7});\n"
      "#208=IFCRECTANGLEPROFILEDEF(.AREA.,$,#209,{3},{0.2});\n"
      "#209=IFCAXIS2PLACEMENT2D(#210,$);\n"
      "#210=IFCCARTESIANPOINT(({1.5},{0}));\n"
      "#211=IFCRELASSOCIATESMATERIAL('1mat',$,$,$,(#200),#212);\n"
      "#212=IFCMATERIALLAYERSETUSAGE(#213,.AXIS2.,.POSITIVE.,{-0.1},$);\n"
      "#213=IFCMATERIALLAYERSET((#214,#215),'Wall layers',$);\n"
      "#214=IFCMATERIALLAYER(#216,{0.15},$,$,$,$,$);\n"
      "#215=IFCMATERIALLAYER(#216,{0.05},$,$,$,$,$);\n"
      "#216=IFCMATERIAL('Brick',$,$);\n"
      // The opening 1.0..1.9 m along the wall, through it, 2.1 m high; the door fills it.
      "#300=IFCOPENINGELEMENT('1opn',$,'Opening',$,$,#301,#302,$,.OPENING.);\n"
      "#301=IFCLOCALPLACEMENT(#201,#303);\n"
      "#303=IFCAXIS2PLACEMENT3D(#304,$,$);\n"
      "#304=IFCCARTESIANPOINT(({1},{0},{0}));\n"
      "#302=IFCPRODUCTDEFINITIONSHAPE($,$,(#305));\n"
      "#305=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#306));\n"
      "#306=IFCEXTRUDEDAREASOLID(#307,$,#23,{2.1});\n"
      "#307=IFCRECTANGLEPROFILEDEF(.AREA.,$,#308,{0.9},{0.4});\n"
      "#308=IFCAXIS2PLACEMENT2D(#309,$);\n"
      "#309=IFCCARTESIANPOINT(({0.45},{0}));\n"
      "#400=IFCDOOR('1dor',$,'Door',$,$,#401,#402,$,{2.1},{0.9},$,$,$);\n"
      "#401=IFCLOCALPLACEMENT(#301,#21);\n"
      "#402=IFCPRODUCTDEFINITIONSHAPE($,$,(#403));\n"
      "#403=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#404));\n"
      "#404=IFCEXTRUDEDAREASOLID(#405,$,#23,{2.1});\n"
      "#405=IFCRECTANGLEPROFILEDEF(.AREA.,$,#308,{0.9},{0.05});\n"
      "#500=IFCRELVOIDSELEMENT('1voi',$,$,$,#200,#300);\n"
      "#501=IFCRELFILLSELEMENT('1fil',$,$,$,#300,#400);\n"
      "#502=IFCRELCONTAINEDINSPATIALSTRUCTURE('1con',$,$,$,(#200,#400,#600,#700,#800,#900),#50);\n"
      "#510=IFCRELSPACEBOUNDARY('1sb1',$,$,$,#100,#400,$,.PHYSICAL.,.INTERNAL.);\n"
      "#511=IFCRELSPACEBOUNDARY2NDLEVEL('1sb2',$,$,$,#110,#400,$,.PHYSICAL.,.INTERNAL.,$,$);\n"
      "#512=IFCRELSPACEBOUNDARY('1sb3',$,$,$,#100,$,$,.VIRTUAL.,.EXTERNAL.);\n"
      // A window without any representation.
      "#600=IFCWINDOW('1win',$,'Window',$,$,#601,$,$,{1.2},{1},$,$,$);\n"
      "#601=IFCLOCALPLACEMENT(#51,#602);\n"
      "#602=IFCAXIS2PLACEMENT3D(#603,$,$);\n"
      "#603=IFCCARTESIANPOINT(({2},{0},{0.9}));\n"
      // A round column, r = 0.2, at (1, 1).
      "#700=IFCCOLUMN('1col',$,'Column',$,$,#701,#702,$,.COLUMN.);\n"
      "#701=IFCLOCALPLACEMENT(#51,#703);\n"
      "#703=IFCAXIS2PLACEMENT3D(#704,$,$);\n"
      "#704=IFCCARTESIANPOINT(({1},{1},{0}));\n"
      "#702=IFCPRODUCTDEFINITIONSHAPE($,$,(#705));\n"
      "#705=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#706));\n"
      "#706=IFCEXTRUDEDAREASOLID(#707,$,#23,{2.5});\n"
      "#707=IFCCIRCLEPROFILEDEF(.AREA.,$,$,{0.2});\n"
      // The floor slab as a Brep: 0..8.2 x 0..3, 0.2 m thick under the storey.
      "#800=IFCSLAB('1slb',$,'Slab',$,$,#51,#801,$,.FLOOR.);\n"
      "#801=IFCPRODUCTDEFINITIONSHAPE($,$,(#802));\n"
      "#802=IFCSHAPEREPRESENTATION(#20,'Body','Brep',(#803));\n"
      "#803=IFCFACETEDBREP(#804);\n"
      "#804=IFCCLOSEDSHELL((#811,#812,#813,#814,#815,#816));\n"
      "#821=IFCCARTESIANPOINT(({0},{0},{-0.2}));\n#822=IFCCARTESIANPOINT(({8.2},{0},{-0.2}));\n"
      "#823=IFCCARTESIANPOINT(({8.2},{3},{-0.2}));\n#824=IFCCARTESIANPOINT(({0},{3},{-0.2}));\n"
      "#825=IFCCARTESIANPOINT(({0},{0},{0}));\n#826=IFCCARTESIANPOINT(({8.2},{0},{0}));\n"
      "#827=IFCCARTESIANPOINT(({8.2},{3},{0}));\n#828=IFCCARTESIANPOINT(({0},{3},{0}));\n"
      "#831=IFCPOLYLOOP((#821,#824,#823,#822));\n#832=IFCPOLYLOOP((#825,#826,#827,#828));\n"
      "#833=IFCPOLYLOOP((#821,#822,#826,#825));\n#834=IFCPOLYLOOP((#822,#823,#827,#826));\n"
      "#835=IFCPOLYLOOP((#823,#824,#828,#827));\n#836=IFCPOLYLOOP((#824,#821,#825,#828));\n"
      "#841=IFCFACEOUTERBOUND(#831,.T.);\n#842=IFCFACEOUTERBOUND(#832,.T.);\n#843=IFCFACEOUTERBOUND(#833,.T.);\n"
      "#844=IFCFACEOUTERBOUND(#834,.T.);\n#845=IFCFACEOUTERBOUND(#835,.T.);\n#846=IFCFACEOUTERBOUND(#836,.T.);\n"
      "#811=IFCFACE((#841));\n#812=IFCFACE((#842));\n#813=IFCFACE((#843));\n"
      "#814=IFCFACE((#844));\n#815=IFCFACE((#845));\n#816=IFCFACE((#846));\n"
      // A stair with no geometry of its own; its flight is a triangle standing in the XZ plane, swept
      // 1 m along -Y: 5..8 x -0.5..0.5 in plan, 0..2.8 high.
      "#900=IFCSTAIR('1str',$,'Stair',$,$,#51,$,$,.STRAIGHT_RUN_STAIR.);\n"
      "#910=IFCSTAIRFLIGHT('1flt',$,'Flight',$,$,#51,#911,$,16,15,{0.175},{0.2},.STRAIGHT.);\n"
      "#911=IFCPRODUCTDEFINITIONSHAPE($,$,(#912));\n"
      "#912=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#913));\n"
      "#913=IFCEXTRUDEDAREASOLID(#914,#915,#23,{1});\n"
      "#914=IFCARBITRARYCLOSEDPROFILEDEF(.AREA.,$,#916);\n"
      "#915=IFCAXIS2PLACEMENT3D(#917,#918,#919);\n"
      "#916=IFCPOLYLINE((#22,#920,#921,#22));\n"
      "#917=IFCCARTESIANPOINT(({5},{0.5},{0}));\n"
      "#918=IFCDIRECTION((0.,-1.,0.));\n"
      "#919=IFCDIRECTION((1.,0.,0.));\n"
      "#920=IFCCARTESIANPOINT(({3},{0}));\n"
      "#921=IFCCARTESIANPOINT(({3},{2.8}));\n"
      "#930=IFCRELAGGREGATES('1ag6',$,$,$,#900,(#910));\n";
  return Scaled(data, scale);
}

BuildingModel MustRead(const std::string& text) {
  auto step = StepFile::Parse(text);
  EXPECT_TRUE(step.ok()) << step.status();
  if (!step.ok()) return {};
  auto model = ReadBuildingModel(*step);
  EXPECT_TRUE(model.ok()) << model.status();
  return model.ok() ? std::move(*model) : BuildingModel{};
}

absl::Status ReadError(const std::string& text) {
  auto step = StepFile::Parse(text);
  EXPECT_TRUE(step.ok()) << step.status();
  if (!step.ok()) return step.status();
  return ReadBuildingModel(*step).status();
}

bool AnyWarning(const BuildingModel& model, const std::string& pattern) {
  std::regex re(pattern);
  for (const std::string& w : model.warnings) {
    if (std::regex_search(w, re)) return true;
  }
  return false;
}

std::string Warnings(const BuildingModel& model) {
  std::string all;
  for (const std::string& w : model.warnings) all += w + "\n";
  return all;
}

const Space* SpaceNamed(const BuildingModel& model, const std::string& name) {
  for (const Space& s : model.spaces) {
    if (s.id.name == name) return &s;
  }
  return nullptr;
}

void CheckSmallBuilding(const BuildingModel& m, double unit) {
  EXPECT_EQ(m.schema, "IFC4");
  EXPECT_EQ(m.project_name, "Test project");
  EXPECT_DOUBLE_EQ(m.length_unit_m, unit);
  // Storeys sorted by elevation whatever the file's order; in metres.
  ASSERT_EQ(m.storeys.size(), 2u);
  EXPECT_EQ(m.storeys[0].id.name, "Ground");
  EXPECT_EQ(m.storeys[0].id.long_name, "Ground floor");
  EXPECT_NEAR(m.storeys[1].elevation_m, 3.0, 1e-9);

  ASSERT_EQ(m.spaces.size(), 3u);
  const Space& a = m.spaces[0];
  EXPECT_EQ(a.id.name, "101");
  EXPECT_EQ(a.id.long_name, "K\xC3\xBC" "che");
  EXPECT_EQ(a.id.global_id, "1spA");
  EXPECT_EQ(a.id.ifc_type, "IFCSPACE");
  EXPECT_EQ(a.id.step_id, 100u);
  EXPECT_GT(a.id.line, 10);
  EXPECT_EQ(a.storey, 0);
  ASSERT_TRUE(a.solid.has_geometry);
  EXPECT_NEAR(a.solid.footprint.Area(), 12, 1e-6);
  EXPECT_LT((a.solid.footprint.Centroid() - Eigen::Vector2d(2, 1.5)).norm(), 1e-6);
  EXPECT_NEAR(a.solid.z_min_m, 0, 1e-9);
  EXPECT_NEAR(a.solid.z_max_m, 2.5, 1e-9);
  EXPECT_EQ(a.solid.footprint_source, "IFCEXTRUDEDAREASOLID");
  const Space& b = m.spaces[1];
  EXPECT_LT((b.solid.footprint.Centroid() - Eigen::Vector2d(6.2, 1.5)).norm(), 1e-6);
  // The first-storey room: its body is not readable, so the FootPrint gives the plan.
  const Space& c = m.spaces[2];
  EXPECT_EQ(c.storey, 1);
  EXPECT_NEAR(c.solid.footprint.Area(), 20, 1e-6);
  EXPECT_EQ(c.solid.footprint_source, "FootPrint:IFCGEOMETRICCURVESET/IFCPOLYLINE");
  EXPECT_NEAR(c.solid.z_min_m, 3, 1e-9);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCREVOLVEDAREASOLID #125: representation item not supported"))
      << Warnings(m);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCSPACE #120: body unusable; plan read from its FootPrint"));

  ASSERT_EQ(m.walls.size(), 1u);
  const Element& wall = m.walls[0];
  EXPECT_NEAR(wall.thickness_m, 0.2, 1e-9);  // 0.15 + 0.05 of its material layers
  EXPECT_NEAR(wall.solid.footprint.Area(), 0.6, 1e-6);
  EXPECT_LT((wall.solid.footprint.Centroid() - Eigen::Vector2d(4.1, 1.5)).norm(), 1e-6);
  EXPECT_NEAR(wall.solid.z_max_m, 2.7, 1e-9);

  ASSERT_EQ(m.doors.size(), 1u);
  const Opening& door = m.doors[0];
  EXPECT_EQ(door.storey, 0);
  EXPECT_EQ(door.host_wall, 0);
  EXPECT_TRUE(door.has_geometry);
  EXPECT_LT((door.position - Eigen::Vector3d(4.1, 1.45, 0)).norm(), 1e-6) << door.position.transpose();
  EXPECT_NEAR(std::abs(door.normal.x()), 1, 1e-9);  // through the wall, which runs along Y
  EXPECT_NEAR(door.width_m, 0.9, 1e-9);
  EXPECT_NEAR(door.height_m, 2.1, 1e-9);
  ASSERT_TRUE(door.opening_solid.has_geometry);
  EXPECT_NEAR(door.opening_solid.footprint.Area(), 0.36, 1e-6);
  EXPECT_NEAR(door.opening_solid.z_max_m, 2.1, 1e-9);

  ASSERT_EQ(m.windows.size(), 1u);
  const Opening& window = m.windows[0];
  EXPECT_FALSE(window.has_geometry);
  EXPECT_LT((window.position - Eigen::Vector3d(2, 0, 0.9)).norm(), 1e-6);
  EXPECT_NEAR(window.width_m, 1.0, 1e-9);
  EXPECT_NEAR(window.height_m, 1.2, 1e-9);
  EXPECT_EQ(window.host_wall, -1);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCWINDOW #600: no geometry"));

  ASSERT_EQ(m.columns.size(), 1u);
  EXPECT_NEAR(m.columns[0].solid.footprint.Area(), kPi * 0.04, 0.003);
  EXPECT_LT((m.columns[0].solid.footprint.Centroid() - Eigen::Vector2d(1, 1)).norm(), 1e-6);
  EXPECT_EQ(m.columns[0].thickness_m, 0);

  ASSERT_EQ(m.slabs.size(), 1u);
  EXPECT_NEAR(m.slabs[0].solid.footprint.Area(), 8.2 * 3, 1e-6);
  EXPECT_NEAR(m.slabs[0].solid.z_min_m, -0.2, 1e-9);
  EXPECT_EQ(m.slabs[0].solid.footprint_source, "IFCFACETEDBREP");

  ASSERT_EQ(m.stairs.size(), 1u);
  const Stair& stair = m.stairs[0];
  EXPECT_EQ(stair.storey, 0);
  ASSERT_EQ(stair.flights.size(), 1u);
  EXPECT_EQ(stair.flights[0].storey, 0);
  EXPECT_NEAR(stair.flights[0].solid.footprint.Area(), 3, 1e-6);
  EXPECT_LT((stair.flights[0].solid.footprint.Centroid() - Eigen::Vector2d(6.5, 0)).norm(), 1e-6);
  EXPECT_NEAR(stair.flights[0].solid.z_max_m, 2.8, 1e-9);
  EXPECT_TRUE(stair.solid.has_geometry);  // the union of its flights
  EXPECT_NEAR(stair.solid.footprint.Area(), 3, 1e-6);

  ASSERT_EQ(m.space_boundaries.size(), 3u);
  EXPECT_EQ(m.space_boundaries[0].space, 0);
  EXPECT_EQ(m.space_boundaries[0].element_step_id, 400u);
  EXPECT_EQ(m.space_boundaries[0].element_type, "IFCDOOR");
  EXPECT_FALSE(m.space_boundaries[0].is_virtual);
  EXPECT_EQ(m.space_boundaries[1].space, 1);
  EXPECT_TRUE(m.space_boundaries[2].is_virtual);
  EXPECT_TRUE(m.space_boundaries[2].is_external);
  EXPECT_EQ(m.space_boundaries[2].element_step_id, 0u);
  EXPECT_EQ(m.space_boundaries[2].element_type, "");
  EXPECT_GT(m.space_boundaries[2].line, m.space_boundaries[1].line);
}

TEST(IfcModelTest, ReadsASmallBuildingInMetres) {
  BuildingModel m = MustRead(Wrap(SmallBuildingData()));
  CheckSmallBuilding(m, 1.0);
}

TEST(IfcModelTest, MillimetreFileGivesMetres) {
  BuildingModel m = MustRead(Wrap(SmallBuildingData(".MILLI.", 1000.0)));
  CheckSmallBuilding(m, 0.001);
}

TEST(IfcModelTest, FeetFileThroughConversionBasedUnit) {
  std::string data = SmallBuildingData("$", 1 / 0.3048);
  data = std::regex_replace(data, std::regex("#11=IFCSIUNIT\\(\\*,\\.LENGTHUNIT\\.,\\$,\\.METRE\\.\\);"),
                            "#11=IFCCONVERSIONBASEDUNIT(#13,.LENGTHUNIT.,'FOOT',#14);\n"
                            "#13=IFCDIMENSIONALEXPONENTS(1,0,0,0,0,0,0);\n"
                            "#14=IFCMEASUREWITHUNIT(IFCRATIOMEASURE(0.3048),#15);\n"
                            "#15=IFCSIUNIT(*,.LENGTHUNIT.,$,.METRE.);");
  BuildingModel m = MustRead(Wrap(data));
  EXPECT_NEAR(m.length_unit_m, 0.3048, 1e-12);
  ASSERT_EQ(m.spaces.size(), 3u);
  EXPECT_NEAR(m.spaces[0].solid.footprint.Area(), 12, 1e-6);
}

// A model whose only space has `items` (defined in `extra`, ids from #1000) as its body.
BuildingModel SpaceWithBody(const std::string& items, const std::string& extra, const std::string& schema = "IFC4") {
  std::string data = Scaled(Skeleton("$"), 1.0) +
                     "#63=IFCRELAGGREGATES('1ag4',$,$,$,#50,(#100));\n"
                     "#100=IFCSPACE('1spA',$,'101',$,$,#101,#102,$,.ELEMENT.,.SPACE.,$);\n"
                     "#101=IFCLOCALPLACEMENT(#51,#21);\n"
                     "#102=IFCPRODUCTDEFINITIONSHAPE($,$,(#103));\n"
                     "#103=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(" + items + "));\n" + extra;
  return MustRead(Wrap(data, schema));
}

// `profile` (#1001, with helpers from #1010) extruded 2 m up.
BuildingModel SpaceWithProfile(const std::string& profile) {
  return SpaceWithBody("#1000", "#1000=IFCEXTRUDEDAREASOLID(#1001,$,#23,2.);\n" + profile);
}

double SpaceArea(const BuildingModel& m) {
  if (m.spaces.size() != 1 || !m.spaces[0].solid.has_geometry) return -1;
  return m.spaces[0].solid.footprint.Area();
}

TEST(IfcModelTest, ProfileKindsHaveTheirAreas) {
  // Rectangle 2 x 3.
  EXPECT_NEAR(SpaceArea(SpaceWithProfile("#1001=IFCRECTANGLEPROFILEDEF(.AREA.,$,$,2.,3.);\n")), 6, 1e-9);
  // An L: 2 x 2 less 1 x 1.
  const std::string points =
      "#1010=IFCCARTESIANPOINT((0.,0.));\n#1011=IFCCARTESIANPOINT((2.,0.));\n#1012=IFCCARTESIANPOINT((2.,1.));\n"
      "#1013=IFCCARTESIANPOINT((1.,1.));\n#1014=IFCCARTESIANPOINT((1.,2.));\n#1015=IFCCARTESIANPOINT((0.,2.));\n";
  EXPECT_NEAR(SpaceArea(SpaceWithProfile("#1001=IFCARBITRARYCLOSEDPROFILEDEF(.AREA.,$,#1002);\n"
                                         "#1002=IFCPOLYLINE((#1010,#1011,#1012,#1013,#1014,#1015,#1010));\n" + points)),
              3, 1e-9);
  // A half disc of radius 1: a line and an arc (IfcTrimmedCurve of IfcCircle, trimmed by parameter),
  // as IfcCompositeCurve segments.
  const std::string half_disc =
      "#1001=IFCARBITRARYCLOSEDPROFILEDEF(.AREA.,$,#1002);\n"
      "#1002=IFCCOMPOSITECURVE((#1003,#1004),.F.);\n"
      "#1003=IFCCOMPOSITECURVESEGMENT(.CONTINUOUS.,.T.,#1005);\n"
      "#1004=IFCCOMPOSITECURVESEGMENT(.CONTINUOUS.,.T.,#1006);\n"
      "#1005=IFCPOLYLINE((#1020,#1021));\n"
      "#1006=IFCTRIMMEDCURVE(#1007,(IFCPARAMETERVALUE(0.)),(IFCPARAMETERVALUE(3.14159265358979)),.T.,.PARAMETER.);\n"
      "#1007=IFCCIRCLE(#1008,1.);\n#1008=IFCAXIS2PLACEMENT2D(#1022,$);\n"
      "#1020=IFCCARTESIANPOINT((-1.,0.));\n#1021=IFCCARTESIANPOINT((1.,0.));\n#1022=IFCCARTESIANPOINT((0.,0.));\n";
  EXPECT_NEAR(SpaceArea(SpaceWithProfile(half_disc)), kPi / 2, 0.02);
  // The same arc trimmed by cartesian points, run clockwise from (-1,0) to (1,0): the upper half again
  // (reversed segment).
  const std::string cartesian =
      "#1001=IFCARBITRARYCLOSEDPROFILEDEF(.AREA.,$,#1002);\n"
      "#1002=IFCCOMPOSITECURVE((#1003,#1004),.F.);\n"
      "#1003=IFCCOMPOSITECURVESEGMENT(.CONTINUOUS.,.T.,#1005);\n"
      "#1004=IFCCOMPOSITECURVESEGMENT(.CONTINUOUS.,.F.,#1006);\n"
      "#1005=IFCPOLYLINE((#1020,#1021));\n"
      "#1006=IFCTRIMMEDCURVE(#1007,(#1020),(#1021),.F.,.CARTESIAN.);\n"
      "#1007=IFCCIRCLE(#1008,1.);\n#1008=IFCAXIS2PLACEMENT2D(#1022,$);\n"
      "#1020=IFCCARTESIANPOINT((-1.,0.));\n#1021=IFCCARTESIANPOINT((1.,0.));\n#1022=IFCCARTESIANPOINT((0.,0.));\n";
  EXPECT_NEAR(SpaceArea(SpaceWithProfile(cartesian)), kPi / 2, 0.02);
  // Degrees as the plane angle unit (Revit, ArchiCAD): a quarter disc from 0 to 90 degrees.
  const std::string quarter =
      "#1001=IFCARBITRARYCLOSEDPROFILEDEF(.AREA.,$,#1002);\n"
      "#1002=IFCCOMPOSITECURVE((#1003,#1004),.F.);\n"
      "#1003=IFCCOMPOSITECURVESEGMENT(.CONTINUOUS.,.T.,#1006);\n"
      "#1004=IFCCOMPOSITECURVESEGMENT(.CONTINUOUS.,.T.,#1005);\n"
      "#1005=IFCPOLYLINE((#1020,#1022,#1021));\n"
      "#1006=IFCTRIMMEDCURVE(#1007,(IFCPARAMETERVALUE(0.)),(IFCPARAMETERVALUE(90.)),.T.,.PARAMETER.);\n"
      "#1007=IFCCIRCLE(#1008,2.);\n#1008=IFCAXIS2PLACEMENT2D(#1022,$);\n"
      "#1020=IFCCARTESIANPOINT((0.,2.));\n#1021=IFCCARTESIANPOINT((2.,0.));\n#1022=IFCCARTESIANPOINT((0.,0.));\n";
  std::string skeleton = std::regex_replace(Scaled(Skeleton("$"), 1.0),
                                            std::regex("#12=IFCSIUNIT\\(\\*,\\.PLANEANGLEUNIT\\.,\\$,\\.RADIAN\\.\\);"),
                                            "#12=IFCCONVERSIONBASEDUNIT(#1030,.PLANEANGLEUNIT.,'DEGREE',#1031);\n"
                                            "#1030=IFCDIMENSIONALEXPONENTS(0,0,0,0,0,0,0);\n"
                                            "#1031=IFCMEASUREWITHUNIT(IFCPLANEANGLEMEASURE(0.0174532925199),#1032);\n"
                                            "#1032=IFCSIUNIT(*,.PLANEANGLEUNIT.,$,.RADIAN.);");
  std::string data = skeleton +
                     "#63=IFCRELAGGREGATES('1ag4',$,$,$,#50,(#100));\n"
                     "#100=IFCSPACE('1spA',$,'101',$,$,#101,#102,$,.ELEMENT.,.SPACE.,$);\n"
                     "#101=IFCLOCALPLACEMENT(#51,#21);\n"
                     "#102=IFCPRODUCTDEFINITIONSHAPE($,$,(#103));\n"
                     "#103=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#1000));\n"
                     "#1000=IFCEXTRUDEDAREASOLID(#1001,$,#23,2.);\n" + quarter;
  EXPECT_NEAR(SpaceArea(MustRead(Wrap(data))), kPi, 0.03);

  // A 4 x 4 profile with a 2 x 2 void (IfcArbitraryProfileDefWithVoids).
  const std::string with_void =
      "#1001=IFCARBITRARYPROFILEDEFWITHVOIDS(.AREA.,$,#1002,(#1003));\n"
      "#1002=IFCPOLYLINE((#1010,#1011,#1012,#1013,#1010));\n"
      "#1003=IFCPOLYLINE((#1014,#1015,#1016,#1017,#1014));\n"
      "#1010=IFCCARTESIANPOINT((0.,0.));\n#1011=IFCCARTESIANPOINT((4.,0.));\n"
      "#1012=IFCCARTESIANPOINT((4.,4.));\n#1013=IFCCARTESIANPOINT((0.,4.));\n"
      "#1014=IFCCARTESIANPOINT((1.,1.));\n#1015=IFCCARTESIANPOINT((1.,3.));\n"
      "#1016=IFCCARTESIANPOINT((3.,3.));\n#1017=IFCCARTESIANPOINT((3.,1.));\n";
  BuildingModel voided = SpaceWithProfile(with_void);
  EXPECT_NEAR(SpaceArea(voided), 12, 1e-9);
  ASSERT_EQ(voided.spaces.size(), 1u);
  EXPECT_FALSE(voided.spaces[0].solid.footprint.Contains({2, 2}));
  EXPECT_TRUE(voided.spaces[0].solid.footprint.Contains({0.5, 2}));

  // IFC4 IfcIndexedPolyCurve: a 2 x 1 rectangle whose top is a half circle bulging up (r = 1).
  const std::string indexed =
      "#1001=IFCARBITRARYCLOSEDPROFILEDEF(.AREA.,$,#1002);\n"
      "#1002=IFCINDEXEDPOLYCURVE(#1003,(IFCLINEINDEX((1,2,3)),IFCARCINDEX((3,4,5)),IFCLINEINDEX((5,1))),.F.);\n"
      "#1003=IFCCARTESIANPOINTLIST2D(((0.,0.),(2.,0.),(2.,1.),(1.,2.),(0.,1.)),$);\n";
  EXPECT_NEAR(SpaceArea(SpaceWithProfile(indexed)), 2 + kPi / 2, 0.02);

  // A profile Position moves the area; IfcDerivedProfileDef applies its operator; hollow rectangle.
  BuildingModel moved = SpaceWithProfile(
      "#1001=IFCRECTANGLEPROFILEDEF(.AREA.,$,#1002,2.,2.);\n#1002=IFCAXIS2PLACEMENT2D(#1003,#1004);\n"
      "#1003=IFCCARTESIANPOINT((10.,5.));\n#1004=IFCDIRECTION((0.,1.));\n");
  ASSERT_EQ(moved.spaces.size(), 1u);
  EXPECT_LT((moved.spaces[0].solid.footprint.Centroid() - Eigen::Vector2d(10, 5)).norm(), 1e-9);
  EXPECT_NEAR(SpaceArea(SpaceWithProfile("#1001=IFCDERIVEDPROFILEDEF(.AREA.,$,#1002,#1003,$);\n"
                                         "#1002=IFCRECTANGLEPROFILEDEF(.AREA.,$,$,2.,3.);\n"
                                         "#1003=IFCCARTESIANTRANSFORMATIONOPERATOR2D($,$,#22,2.);\n")),
              24, 1e-9);
  EXPECT_NEAR(SpaceArea(SpaceWithProfile("#1001=IFCRECTANGLEHOLLOWPROFILEDEF(.AREA.,$,$,4.,4.,0.5,$,$);\n")), 7, 1e-9);
}

TEST(IfcModelTest, RepresentationKinds) {
  // IfcBooleanClippingResult: the first operand's plan.
  BuildingModel clipped = SpaceWithBody(
      "#1000", "#1000=IFCBOOLEANCLIPPINGRESULT(.DIFFERENCE.,#1001,#1002);\n"
               "#1001=IFCEXTRUDEDAREASOLID(#1003,$,#23,3.);\n#1003=IFCRECTANGLEPROFILEDEF(.AREA.,$,$,2.,3.);\n"
               "#1002=IFCHALFSPACESOLID(#1004,.F.);\n#1004=IFCPLANE(#21);\n");
  EXPECT_NEAR(SpaceArea(clipped), 6, 1e-9);
  EXPECT_EQ(clipped.spaces[0].solid.footprint_source, "IFCBOOLEANCLIPPINGRESULT/IFCEXTRUDEDAREASOLID");

  // IFC4 IfcPolygonalFaceSet: a 1 x 2 x 1 box, faces indexed through PnIndex.
  BuildingModel face_set = SpaceWithBody(
      "#1000", "#1000=IFCPOLYGONALFACESET(#1001,.T.,(#1010,#1011,#1012,#1013,#1014,#1015),(1,2,3,4,5,6,7,8));\n"
               "#1001=IFCCARTESIANPOINTLIST3D(((0.,0.,0.),(1.,0.,0.),(1.,2.,0.),(0.,2.,0.),(0.,0.,1.),(1.,0.,1.),"
               "(1.,2.,1.),(0.,2.,1.)));\n"
               "#1010=IFCINDEXEDPOLYGONALFACE((1,4,3,2));\n#1011=IFCINDEXEDPOLYGONALFACE((5,6,7,8));\n"
               "#1012=IFCINDEXEDPOLYGONALFACE((1,2,6,5));\n#1013=IFCINDEXEDPOLYGONALFACE((2,3,7,6));\n"
               "#1014=IFCINDEXEDPOLYGONALFACE((3,4,8,7));\n#1015=IFCINDEXEDPOLYGONALFACE((4,1,5,8));\n");
  EXPECT_NEAR(SpaceArea(face_set), 2, 1e-9);
  EXPECT_NEAR(face_set.spaces[0].solid.z_max_m, 1, 1e-9);

  // IfcTriangulatedFaceSet: the same box's bottom and top as triangles (an open shell).
  BuildingModel triangles = SpaceWithBody(
      "#1000", "#1000=IFCTRIANGULATEDFACESET(#1001,$,.F.,((1,3,2),(1,4,3),(5,6,7),(5,7,8)),$);\n"
               "#1001=IFCCARTESIANPOINTLIST3D(((0.,0.,0.),(1.,0.,0.),(1.,2.,0.),(0.,2.,0.),(0.,0.,1.),(1.,0.,1.),"
               "(1.,2.,1.),(0.,2.,1.)));\n");
  EXPECT_NEAR(SpaceArea(triangles), 2, 1e-9);

  // IfcMappedItem: a 1 x 1 square, mapped with scale 2 and moved to (10, 0).
  BuildingModel mapped = SpaceWithBody(
      "#1000", "#1000=IFCMAPPEDITEM(#1001,#1002);\n"
               "#1001=IFCREPRESENTATIONMAP(#21,#1003);\n"
               "#1002=IFCCARTESIANTRANSFORMATIONOPERATOR3D($,$,#1004,2.,$);\n"
               "#1003=IFCSHAPEREPRESENTATION(#20,'Body','SweptSolid',(#1005));\n"
               "#1004=IFCCARTESIANPOINT((10.,0.,0.));\n"
               "#1005=IFCEXTRUDEDAREASOLID(#1006,$,#23,1.);\n#1006=IFCRECTANGLEPROFILEDEF(.AREA.,$,$,1.,1.);\n");
  EXPECT_NEAR(SpaceArea(mapped), 4, 1e-9);
  EXPECT_LT((mapped.spaces[0].solid.footprint.Centroid() - Eigen::Vector2d(10, 0)).norm(), 1e-9);
  EXPECT_NEAR(mapped.spaces[0].solid.z_max_m, 2, 1e-9);
  EXPECT_EQ(mapped.spaces[0].solid.footprint_source, "IFCMAPPEDITEM/IFCEXTRUDEDAREASOLID");

  // Two items tiling one room merge into one outline.
  BuildingModel two = SpaceWithBody(
      "#1000,#1001", "#1000=IFCEXTRUDEDAREASOLID(#1002,$,#23,2.);\n#1001=IFCEXTRUDEDAREASOLID(#1003,$,#23,2.);\n"
                     "#1002=IFCRECTANGLEPROFILEDEF(.AREA.,$,#1004,2.,2.);\n#1003=IFCRECTANGLEPROFILEDEF(.AREA.,$,#1005,2.,2.);\n"
                     "#1004=IFCAXIS2PLACEMENT2D(#1006,$);\n#1005=IFCAXIS2PLACEMENT2D(#1007,$);\n"
                     "#1006=IFCCARTESIANPOINT((1.,1.));\n#1007=IFCCARTESIANPOINT((3.,1.));\n");
  EXPECT_NEAR(SpaceArea(two), 8, 1e-9);
  EXPECT_EQ(two.spaces[0].solid.footprint.polygons.size(), 1u);
}

TEST(IfcModelTest, ItemsThatContainThemselvesOrMultiplyAreCut) {
  // A mapped representation holding its own mapped item, beside a 2 x 3 extrusion.
  const std::string box = "#1004=IFCEXTRUDEDAREASOLID(#1005,$,#23,1.);\n#1005=IFCRECTANGLEPROFILEDEF(.AREA.,$,$,2.,3.);\n";
  BuildingModel itself = SpaceWithBody(
      "#1000", "#1000=IFCMAPPEDITEM(#1001,#1002);\n#1001=IFCREPRESENTATIONMAP(#21,#1003);\n"
               "#1002=IFCCARTESIANTRANSFORMATIONOPERATOR3D($,$,#22,1.,$);\n"
               "#1003=IFCSHAPEREPRESENTATION(#20,'Body','MappedRepresentation',(#1000,#1004));\n" + box);
  EXPECT_NEAR(SpaceArea(itself), 6, 1e-9);
  EXPECT_TRUE(AnyWarning(itself, "line [0-9]+: IFCMAPPEDITEM #1000: representation item contains itself")) << Warnings(itself);

  // Twelve levels of maps, each holding the next ten times: 10^12 boxes unless the work is bounded.
  std::string levels;
  for (int level = 0; level < 12; ++level) {
    const int id = 2000 + 10 * level;
    std::string items;
    for (int k = 0; k < 10; ++k) items += (k ? ",#" : "#") + std::to_string(id + 10);
    levels += "#" + std::to_string(id) + "=IFCMAPPEDITEM(#" + std::to_string(id + 1) + ",#1002);\n#" +
              std::to_string(id + 1) + "=IFCREPRESENTATIONMAP(#21,#" + std::to_string(id + 2) + ");\n#" +
              std::to_string(id + 2) + "=IFCSHAPEREPRESENTATION(#20,'Body','MappedRepresentation',(" + items + "));\n";
  }
  levels += "#2120=IFCEXTRUDEDAREASOLID(#1005,$,#23,1.);\n";
  const auto start = std::chrono::steady_clock::now();
  BuildingModel multiplied = SpaceWithBody(
      "#2000", levels + "#1002=IFCCARTESIANTRANSFORMATIONOPERATOR3D($,$,#22,1.,$);\n"
                        "#1005=IFCRECTANGLEPROFILEDEF(.AREA.,$,$,2.,3.);\n");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_TRUE(AnyWarning(multiplied, "geometry too large")) << Warnings(multiplied);
  ASSERT_EQ(multiplied.spaces.size(), 1u);
}

TEST(IfcModelTest, RelationshipsAcrossSchemas) {
  // IFC2X3 writes the same relationships; stairs and flights are aggregated the same way.
  std::string data = SmallBuildingData();
  data = std::regex_replace(data, std::regex("IFCRELSPACEBOUNDARY2NDLEVEL\\((.*),\\$,\\$\\);"), "IFCRELSPACEBOUNDARY($1);");
  BuildingModel m = MustRead(Wrap(data, "IFC2X3"));
  EXPECT_EQ(m.schema, "IFC2X3");
  ASSERT_EQ(m.stairs.size(), 1u);
  EXPECT_EQ(m.stairs[0].flights.size(), 1u);
  EXPECT_EQ(m.space_boundaries.size(), 3u);
  ASSERT_EQ(m.doors.size(), 1u);
  EXPECT_EQ(m.doors[0].host_wall, 0);
}

TEST(IfcModelTest, NotABuildingIsAnError) {
  // No IfcProject.
  absl::Status no_project = ReadError(Wrap("#1=IFCWALL('x',$,$,$,$,$,$,$,$);\n"));
  EXPECT_EQ(no_project.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(no_project.message().find("no IfcProject"), absl::string_view::npos) << no_project;
  // No storey.
  std::string skeleton = Scaled(Skeleton("$"), 1.0);
  std::string no_storey = std::regex_replace(skeleton, std::regex("IFCBUILDINGSTOREY"), "IFCBUILDINGPART");
  absl::Status s = ReadError(Wrap(no_storey));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("no IfcBuildingStorey"), absl::string_view::npos) << s;
  // No length unit, and a unit assignment that is not one: the line is named.
  std::string no_length = std::regex_replace(skeleton, std::regex("#10=IFCUNITASSIGNMENT\\(\\(#12,#11\\)\\)"),
                                             "#10=IFCUNITASSIGNMENT((#12))");
  s = ReadError(Wrap(no_length));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(std::regex_search(std::string(s.message()), std::regex("line [0-9]+: IFCUNITASSIGNMENT #10: no usable LENGTHUNIT")))
      << s;
  std::string bad_units = std::regex_replace(skeleton, std::regex("\\(#20\\),#10\\)"), "(#20),#11)");
  s = ReadError(Wrap(bad_units));
  EXPECT_TRUE(std::regex_search(std::string(s.message()), std::regex("line [0-9]+: IFCPROJECT #1: UnitsInContext"))) << s;
}

TEST(IfcModelTest, BrokenReferencesAndCyclesWarnWithLines) {
  std::string data = SmallBuildingData();
  // The room's placement refers to a missing record, the wall's profile is a point, the door's
  // placement chain loops (#401 -> #301 -> #401), the column's shape is a wall.
  data = std::regex_replace(data, std::regex("#101=IFCLOCALPLACEMENT\\(#51,#21\\)"), "#101=IFCLOCALPLACEMENT(#9999,#21)");
  data = std::regex_replace(data, std::regex("#207=IFCEXTRUDEDAREASOLID\\(#208,"), "#207=IFCEXTRUDEDAREASOLID(#22,");
  data = std::regex_replace(data, std::regex("#301=IFCLOCALPLACEMENT\\(#201,"), "#301=IFCLOCALPLACEMENT(#401,");
  data = std::regex_replace(data, std::regex("#701=IFCLOCALPLACEMENT\\(#51,#703\\)"), "#701=IFCLOCALPLACEMENT(#51,#200)");
  data = std::regex_replace(data, std::regex("#702=IFCPRODUCTDEFINITIONSHAPE\\(\\$,\\$,\\(#705\\)\\)"),
                            "#702=IFCPRODUCTDEFINITIONSHAPE($,$,(#200,#705,42))");
  BuildingModel m = MustRead(Wrap(data));
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCLOCALPLACEMENT #101: placement #9999 does not exist")) << Warnings(m);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCEXTRUDEDAREASOLID #207: extrusion without a usable profile")) << Warnings(m);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCWALL #200 has no usable representation")) << Warnings(m);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCLOCALPLACEMENT #[0-9]+: placement chain has a cycle")) << Warnings(m);
  EXPECT_TRUE(AnyWarning(m, "line [0-9]+: IFCLOCALPLACEMENT #701: #200 is not a usable IfcAxis2Placement")) << Warnings(m);
  // What could be read still is.
  ASSERT_EQ(m.spaces.size(), 3u);
  EXPECT_NEAR(m.spaces[0].solid.footprint.Area(), 12, 1e-6);
  ASSERT_EQ(m.walls.size(), 1u);
  EXPECT_FALSE(m.walls[0].solid.has_geometry);
  EXPECT_EQ(m.doors.size(), 1u);
  EXPECT_EQ(m.columns.size(), 1u);
}

TEST(IfcModelTest, HugeCoordinatesDoNotBreakTheModel) {
  std::string data = SmallBuildingData();
  data = std::regex_replace(data, std::regex("#113=IFCCARTESIANPOINT\\(\\([^)]*\\)\\)"),
                            "#113=IFCCARTESIANPOINT((1.E308,1.E308,-1.E308))");
  data = std::regex_replace(data, std::regex("#105=IFCRECTANGLEPROFILEDEF\\(\\.AREA\\.,\\$,#106,4\\.,3\\.\\)"),
                            "#105=IFCRECTANGLEPROFILEDEF(.AREA.,$,#106,1.E308,3.)");
  BuildingModel m = MustRead(Wrap(data));
  for (const Space& s : m.spaces) {
    if (!s.solid.has_geometry) continue;
    EXPECT_TRUE(std::isfinite(s.solid.z_min_m) && std::isfinite(s.solid.z_max_m));
    for (const Polygon2& p : s.solid.footprint.polygons) {
      for (const Eigen::Vector2d& v : p.outer) EXPECT_TRUE(v.allFinite());
    }
  }
}

// Seeded mutations of the small building, as the STEP fuzz test does for the reader: every input that
// parses must be read (an error or a model), never crash or hang.
std::string Mutate(std::string input, std::mt19937_64& rng) {
  static const std::string kTokens[] = {"#1",   "#50",  "#51",  "#401", "#9999999", "$",     "*",       "(",
                                        ")",    ",",    "()",   "0.",   "-1.",      "1.E300", "-1.E300", "1E-300",
                                        ".T.",  ".F.",  "'x'",  "''",   "IFCLABEL('a')",     "((1.,2.,3.))"};
  const int edits = 1 + static_cast<int>(rng() % 6);
  for (int i = 0; i < edits && !input.empty(); ++i) {
    // Edit inside the DATA section, where it matters to the model.
    const size_t data_start = input.find("DATA;") + 5;
    const size_t at = data_start + rng() % (input.size() - data_start - 30);
    switch (rng() % 6) {
      case 0:
        input[at] = static_cast<char>("#0123456789(),$*.'"[rng() % 18]);
        break;
      case 1:
        input.erase(at, 1 + rng() % 8);
        break;
      case 2:
        input.insert(at, kTokens[rng() % (sizeof(kTokens) / sizeof(kTokens[0]))]);
        break;
      case 3: {  // point a reference elsewhere (cycles, wrong types)
        const size_t hash = input.find('#', at);
        if (hash != std::string::npos && hash + 1 < input.size() && std::isdigit(input[hash + 1])) {
          size_t end = hash + 1;
          while (end < input.size() && std::isdigit(input[end])) ++end;
          if (input[end] != '=') input.replace(hash + 1, end - hash - 1, std::to_string(1 + rng() % 1000));
        }
        break;
      }
      case 4: {  // drop a whole record
        const size_t start = input.rfind('\n', at);
        const size_t end = input.find('\n', at);
        if (start != std::string::npos && end != std::string::npos && input.compare(start + 1, 1, "#") == 0) {
          input.erase(start + 1, end - start);
        }
        break;
      }
      case 5: {  // a number becomes another
        const size_t digit = input.find_first_of("0123456789", at);
        if (digit != std::string::npos && input[digit - 1] != '#') input.insert(digit, "9");
        break;
      }
    }
  }
  return input;
}

TEST(IfcModelTest, MutatedInputsNeverCrash) {
  const std::string seed = Wrap(SmallBuildingData());
  ASSERT_TRUE(StepFile::Parse(seed).ok());
  std::mt19937_64 rng(20261214);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  int runs = 0, parsed = 0, read = 0;
  while (runs < 4000 && std::chrono::steady_clock::now() < deadline) {
    std::string input = Mutate(seed, rng);
    ++runs;
    auto step = StepFile::Parse(std::move(input));
    if (!step.ok()) continue;
    ++parsed;
    auto model = ReadBuildingModel(*step);
    if (!model.ok()) {
      EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
      continue;
    }
    ++read;
    for (const Space& s : model->spaces) {
      if (s.solid.has_geometry) {
        EXPECT_TRUE(std::isfinite(s.solid.footprint.Area()));
      }
    }
  }
  std::printf("mutated inputs: %d, parsed %d, read %d\n", runs, parsed, read);
  EXPECT_GT(parsed, 1000);
  EXPECT_GT(read, 500);
}

// ---- the shared real exports ----

std::string ReadShared(const std::string& name) {
  std::ifstream in(std::string(SITENAV_IFC_DATA_DIR) + "/" + name, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Expected {
  const char* file;
  const char* schema;
  double unit;
  size_t storeys, spaces, doors, windows, columns, stairs, flights, boundaries;
};

// SOURCES.md of ../shared/data/ifc.
const Expected kFiles[] = {
    {"AC20-FZK-Haus.ifc", "IFC4", 1.0, 2, 7, 5, 11, 0, 1, 0, 81},
    {"Duplex_A_20110907.ifc", "IFC2X3", 1.0, 4, 21, 14, 24, 0, 2, 2, 265},
    {"House.ifc", "IFC2X3", 0.001, 3, 13, 19, 23, 5, 5, 5, 0},
};

// Distance from `p` to a footprint (0 inside).
double Distance(const Footprint& f, const Eigen::Vector2d& p) {
  if (f.Contains(p)) return 0;
  double best = std::numeric_limits<double>::infinity();
  auto ring_distance = [&](const std::vector<Eigen::Vector2d>& ring) {
    for (size_t i = 0; i < ring.size(); ++i) {
      const Eigen::Vector2d a = ring[i], b = ring[(i + 1) % ring.size()];
      const double t = std::clamp((p - a).dot(b - a) / std::max((b - a).squaredNorm(), 1e-18), 0.0, 1.0);
      best = std::min(best, (a + t * (b - a) - p).norm());
    }
  };
  for (const Polygon2& polygon : f.polygons) {
    ring_distance(polygon.outer);
    for (const auto& hole : polygon.holes) ring_distance(hole);
  }
  return best;
}

class SharedFileTest : public ::testing::TestWithParam<Expected> {};

TEST_P(SharedFileTest, ReadsTheBuilding) {
  const Expected& e = GetParam();
  auto step = StepFile::Parse(ReadShared(e.file));
  ASSERT_TRUE(step.ok()) << step.status();
  double best_ms = 1e9;
  absl::StatusOr<BuildingModel> read;
  for (int i = 0; i < 3; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    read = ReadBuildingModel(*step);
    best_ms = std::min(best_ms, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  ASSERT_TRUE(read.ok()) << read.status();
  const BuildingModel& m = *read;
  std::printf("%s: ReadBuildingModel %.1f ms (%.1f MB), %zu warnings\n", e.file, best_ms, step->size_bytes() / 1e6,
              m.warnings.size());
  for (const std::string& w : m.warnings) std::printf("  warning: %s\n", w.c_str());
#ifdef NDEBUG
  EXPECT_LT(best_ms, 150) << "ReadBuildingModel is too slow on " << e.file;
#endif

  EXPECT_EQ(m.schema, e.schema);
  EXPECT_DOUBLE_EQ(m.length_unit_m, e.unit);
  EXPECT_EQ(m.storeys.size(), e.storeys);
  EXPECT_EQ(m.spaces.size(), e.spaces);
  EXPECT_EQ(m.doors.size(), e.doors);
  EXPECT_EQ(m.windows.size(), e.windows);
  EXPECT_EQ(m.columns.size(), e.columns);
  EXPECT_EQ(m.stairs.size(), e.stairs);
  size_t flights = 0;
  for (const Stair& s : m.stairs) flights += s.flights.size();
  EXPECT_EQ(flights, e.flights);
  EXPECT_EQ(m.space_boundaries.size(), e.boundaries);
  EXPECT_FALSE(m.walls.empty());
  EXPECT_FALSE(m.slabs.empty());

  for (size_t i = 1; i < m.storeys.size(); ++i) EXPECT_LE(m.storeys[i - 1].elevation_m, m.storeys[i].elevation_m);

  // The building's extent: its walls and slabs.
  Eigen::AlignedBox2d plan;
  double z_low = std::numeric_limits<double>::infinity(), z_high = -z_low;
  for (const auto* list : {&m.walls, &m.slabs}) {
    for (const Element& el : *list) {
      if (!el.solid.has_geometry) continue;
      for (const Polygon2& p : el.solid.footprint.polygons) {
        for (const Eigen::Vector2d& v : p.outer) plan.extend(v);
      }
      z_low = std::min(z_low, el.solid.z_min_m);
      z_high = std::max(z_high, el.solid.z_max_m);
    }
  }
  ASSERT_FALSE(plan.isEmpty());
  EXPECT_LT(plan.sizes().maxCoeff(), 100) << "a house, in metres";
  Eigen::AlignedBox2d margin(plan.min() - Eigen::Vector2d(0.5, 0.5), plan.max() + Eigen::Vector2d(0.5, 0.5));

  for (const Space& s : m.spaces) {
    SCOPED_TRACE(s.id.name + " " + s.id.long_name);
    ASSERT_TRUE(s.solid.has_geometry);
    EXPECT_GE(s.storey, 0);
    EXPECT_GT(s.solid.footprint.Area(), 1.0);
    const double height = s.solid.z_max_m - s.solid.z_min_m;
    EXPECT_GT(height, 2.0);
    EXPECT_LT(height, 8.0);
    if (s.storey >= 0) {
      EXPECT_NEAR(s.solid.z_min_m, m.storeys[s.storey].elevation_m, 1.0);
    }
    for (const Polygon2& p : s.solid.footprint.polygons) {
      for (const Eigen::Vector2d& v : p.outer) EXPECT_TRUE(margin.contains(v)) << v.transpose();
    }
  }

  int hosted = 0;
  for (const auto* list : {&m.doors, &m.windows}) {
    const bool doors = list == &m.doors;
    for (const Opening& o : *list) {
      SCOPED_TRACE(o.id.name + " line " + std::to_string(o.id.line));
      EXPECT_GE(o.storey, 0);
      EXPECT_TRUE(o.has_geometry);
      EXPECT_TRUE(margin.contains(Eigen::Vector2d(o.position.head<2>()))) << o.position.transpose();
      EXPECT_GE(o.position.z(), z_low - 0.5);
      EXPECT_LE(o.position.z(), z_high);
      EXPECT_NEAR(o.normal.norm(), 1, 1e-9);
      // The sizes the three files have: doors 0.76-3 m wide (a garage door), 2-2.6 m high; windows
      // 0.3 (a slit) to 4.8 m (a glazed wall) wide.
      if (doors) {
        EXPECT_GE(o.width_m, 0.5);
        EXPECT_LE(o.width_m, 3.05);
        EXPECT_GE(o.height_m, 1.8);
        EXPECT_LE(o.height_m, 3.5);
        if (o.host_wall >= 0) ++hosted;
      } else {
        EXPECT_GE(o.width_m, 0.25);
        EXPECT_LE(o.width_m, 5.0);
        EXPECT_GE(o.height_m, 0.5);
        EXPECT_LE(o.height_m, 3.5);
      }
      if (o.host_wall >= 0) {
        EXPECT_LT(o.host_wall, static_cast<int>(m.walls.size()));
      }
    }
  }
  EXPECT_GE(hosted * 10, static_cast<int>(m.doors.size()) * 9) << "doors with a host wall";

  // Independent check of placements: a door lies at (within 0.6 m of) every space its boundaries name.
  std::map<uint64_t, std::set<int>> door_spaces;
  for (const SpaceBoundary& b : m.space_boundaries) {
    EXPECT_GE(b.space, 0);
    EXPECT_GT(b.line, 0);
    if (b.element_type == "IFCDOOR" && b.space >= 0) door_spaces[b.element_step_id].insert(b.space);
  }
  int checked = 0;
  for (const Opening& door : m.doors) {
    auto it = door_spaces.find(door.id.step_id);
    if (it == door_spaces.end()) continue;
    for (int space : it->second) {
      const Space& s = m.spaces[space];
      EXPECT_LT(Distance(s.solid.footprint, door.position.head<2>()), 0.6)
          << door.id.name << " at " << door.position.transpose() << " vs " << s.id.name;
      EXPECT_NEAR(door.position.z(), s.solid.z_min_m, 0.6) << door.id.name << " vs " << s.id.name;
      ++checked;
    }
  }
  if (e.boundaries > 0) {
    EXPECT_GT(checked, static_cast<int>(e.doors));
  }
  // The normal runs through the wall: a door between two rooms has one on each side.
  int two_sided = 0, apart = 0;
  double worst = 0;
  for (const Opening& door : m.doors) {
    auto it = door_spaces.find(door.id.step_id);
    if (it == door_spaces.end()) continue;
    for (int space : it->second) worst = std::max(worst, Distance(m.spaces[space].solid.footprint, door.position.head<2>()));
    if (it->second.size() != 2) continue;
    ++two_sided;
    const Eigen::Vector2d front = door.position.head<2>() + 0.6 * door.normal;
    const Eigen::Vector2d back = door.position.head<2>() - 0.6 * door.normal;
    const Footprint& a = m.spaces[*it->second.begin()].solid.footprint;
    const Footprint& b = m.spaces[*it->second.rbegin()].solid.footprint;
    if ((a.Contains(front) && b.Contains(back)) || (a.Contains(back) && b.Contains(front))) ++apart;
  }
  std::printf("  doors between two spaces: %d, with one space on each side of the normal: %d; farthest door-space %.3f m\n",
              two_sided, apart, worst);
  EXPECT_EQ(apart, two_sided);

  // What the footprints were read from.
  std::map<std::string, int> sources;
  for (const Space& s : m.spaces) ++sources["space " + s.solid.footprint_source];
  for (const auto* list : {&m.walls, &m.slabs, &m.columns}) {
    for (const Element& el : *list) ++sources[std::string(list == &m.walls ? "wall " : list == &m.slabs ? "slab " : "column ") + el.solid.footprint_source];
  }
  for (const Stair& s : m.stairs) {
    ++sources["stair " + s.solid.footprint_source];
    for (const Element& f : s.flights) ++sources["flight " + f.solid.footprint_source];
  }
  for (const auto& [source, n] : sources) std::printf("  %3d %s\n", n, source.c_str());
}

INSTANTIATE_TEST_SUITE_P(Files, SharedFileTest, ::testing::ValuesIn(kFiles),
                         [](const ::testing::TestParamInfo<Expected>& info) {
                           std::string name = info.param.file;
                           name = name.substr(0, name.find('.'));
                           for (char& c : name) {
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           }
                           return name;
                         });

// The real files cut after a record, so that most references point nowhere: a model or an error,
// never a crash.
TEST(SharedFilePrefixTest, TruncatedRealFilesAreReadOrRefused) {
  for (const Expected& e : kFiles) {
    const std::string text = ReadShared(e.file);
    for (double fraction : {0.05, 0.2, 0.5, 0.8, 0.95}) {
      const size_t cut = text.find("\n#", static_cast<size_t>(text.size() * fraction));
      ASSERT_NE(cut, std::string::npos);
      auto step = StepFile::Parse(text.substr(0, cut + 1) + "ENDSEC;\nEND-ISO-10303-21;\n");
      ASSERT_TRUE(step.ok()) << e.file << " " << fraction << ": " << step.status();
      auto model = ReadBuildingModel(*step);
      if (!model.ok()) {
        EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
        continue;
      }
      EXPECT_LE(model->spaces.size(), e.spaces);
      EXPECT_LE(model->warnings.size(), 1001u);
    }
  }
}

TEST(SharedFileNamesTest, NamesAreDecoded) {
  auto fzk = StepFile::Parse(ReadShared("AC20-FZK-Haus.ifc"));
  ASSERT_TRUE(fzk.ok());
  BuildingModel haus = *ReadBuildingModel(*fzk);
  ASSERT_NE(SpaceNamed(haus, "6"), nullptr);
  EXPECT_EQ(SpaceNamed(haus, "6")->id.long_name, "K\xC3\xBC" "che");  // K\X2\00FC\X0\che
  EXPECT_EQ(SpaceNamed(haus, "1")->id.long_name, "Flur");
  EXPECT_EQ(haus.storeys[0].id.name, "Erdgeschoss");

  auto duplex_step = StepFile::Parse(ReadShared("Duplex_A_20110907.ifc"));
  ASSERT_TRUE(duplex_step.ok());
  BuildingModel duplex = *ReadBuildingModel(*duplex_step);
  ASSERT_NE(SpaceNamed(duplex, "A105"), nullptr);
  EXPECT_EQ(SpaceNamed(duplex, "A105")->id.long_name, "Stair");
  EXPECT_EQ(duplex.project_name, "0001");

  auto house_step = StepFile::Parse(ReadShared("House.ifc"));
  ASSERT_TRUE(house_step.ok());
  BuildingModel house = *ReadBuildingModel(*house_step);
  ASSERT_NE(SpaceNamed(house, "4"), nullptr);
  EXPECT_EQ(SpaceNamed(house, "4")->id.long_name, "\xD0\x9A\xD0\xBE\xD1\x80\xD0\xB8\xD0\xB4\xD0\xBE\xD1\x80");  // Коридор
  EXPECT_EQ(house.storeys[0].id.name, "\xD0\xA3\xD1\x80\xD0\xBE\xD0\xB2\xD0\xB5\xD0\xBD\xD1\x8C 1");  // Уровень 1
}

}  // namespace
}  // namespace sitenav::bim
