#include "services/bim_ingest/ingest.h"

#include <chrono>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/sha256.h"
#include "common/status.h"
#include "common/world_mesh.h"
#include "services/bim_ingest/building_proto.h"
#include "services/bim_ingest/floor_plan.h"
#include "services/bim_ingest/step_reader.h"
#include "services/bim_ingest/world_mesh.h"

namespace sitenav::bim {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

absl::StatusOr<ReadIfcResult> ReadIfc(std::string bytes) {
  const auto start = std::chrono::steady_clock::now();
  if (bytes.empty()) return absl::InvalidArgumentError("the IFC file is empty");
  SITENAV_ASSIGN_OR_RETURN(StepFile step, StepFile::Parse(std::move(bytes)));
  ReadIfcResult out;
  out.parse_time_s = SecondsSince(start);
  out.authoring_application = step.authoring_application();
  SITENAV_ASSIGN_OR_RETURN(out.model, ReadBuildingModel(step));
  out.graph = BuildSceneGraph(out.model);
  return out;
}

absl::StatusOr<v1::TopDownImage> FloorPlanImage(const ReadIfcResult& ifc, int storey, double metres_per_pixel,
                                                bool draw_codes) {
  FloorPlanOptions options;
  options.metres_per_pixel = metres_per_pixel;
  options.draw_codes = draw_codes;
  SITENAV_ASSIGN_OR_RETURN(FloorPlan plan, RenderFloorPlan(ifc.model, ifc.graph, storey, options));
  v1::TopDownImage out;
  out.set_storey_index(storey);
  v1::Image* image = out.mutable_image();
  image->set_encoding(v1::IMAGE_ENCODING_PNG);
  image->set_width_px(plan.width_px);
  image->set_height_px(plan.height_px);
  image->set_data(std::move(plan.png));
  v1::GridGeometry* geometry = out.mutable_geometry();
  geometry->mutable_top_left()->set_x_m(plan.origin_m.x());
  geometry->mutable_top_left()->set_y_m(plan.origin_m.y());
  geometry->set_resolution_m(plan.metres_per_pixel);
  geometry->set_width_cells(plan.width_px);
  geometry->set_height_cells(plan.height_px);
  return out;
}

absl::StatusOr<std::pair<std::string, v1::WorldMeshInfo>> WorldMeshGlb(const ReadIfcResult& ifc,
                                                                        const std::string& building_id) {
  WorldMesh mesh = BuildWorldMesh(ifc.model, ifc.graph);
  SITENAV_ASSIGN_OR_RETURN(std::string glb, EncodeGlb(mesh));
  v1::WorldMeshInfo info = WorldMeshInfoProto(mesh, glb, building_id);
  info.set_sha256_hex(Sha256Hex(glb));
  return std::make_pair(std::move(glb), std::move(info));
}

absl::StatusOr<IngestedBuilding> IngestIfc(std::string bytes, const std::string& file_name,
                                           const v1::IngestOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  double resolution = kDefaultFloorPlanResolutionM;
  if (options.has_floor_plan_resolution_m()) {
    resolution = options.floor_plan_resolution_m();
    if (!std::isfinite(resolution) || resolution < 0.001 || resolution > 1.0) {
      return absl::InvalidArgumentError(
          absl::StrCat("options.floor_plan_resolution_m: ", resolution, " is outside [0.001, 1] m per pixel"));
    }
  }
  BuildingSource source;
  source.building_id = Sha256Hex(bytes);
  source.file_name = file_name;
  source.size_bytes = bytes.size();
  source.display_name = options.display_name();
  source.ingest_time_unix_s = absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch());
  SITENAV_ASSIGN_OR_RETURN(ReadIfcResult ifc, ReadIfc(std::move(bytes)));
  source.authoring_application = ifc.authoring_application;

  IngestedBuilding out;
  out.parse_time_s = ifc.parse_time_s;
  out.building = BuildingProto(ifc.model, ifc.graph, source);
  out.scene_graph = SceneGraphProto(ifc.model, ifc.graph, source.building_id);
  if (!options.skip_floor_plans()) {
    for (int storey = 0; storey < static_cast<int>(ifc.model.storeys.size()); ++storey) {
      absl::StatusOr<v1::TopDownImage> plan = FloorPlanImage(ifc, storey, resolution, /*draw_codes=*/true);
      if (plan.ok()) {
        out.floor_plans.push_back(*std::move(plan));
      } else {
        out.building.add_warnings()->set_message(
            absl::StrCat("floor plan of storey ", storey, " not drawn: ", std::string(plan.status().message())));
      }
    }
  }
  if (!options.skip_world_mesh()) {
    SITENAV_ASSIGN_OR_RETURN(auto mesh, WorldMeshGlb(ifc, source.building_id));
    out.world_glb = std::move(mesh.first);
    out.world_mesh = std::move(mesh.second);
  }
  out.ingest_time_s = SecondsSince(start);
  return out;
}

}  // namespace sitenav::bim
