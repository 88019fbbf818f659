// sitenav map: the mapping library from the shell, no service needed.
//
//   sitenav map integrate --depth=DEPTH.png --pose=x,y,z,yaw_deg[,pitch_down_deg] --intrinsics=hfov_deg|fx,fy,cx,cy
//                         --out=DIR [--floor_z=0] [--map_resolution=0.05] [--map_max_range=5]
//       integrates one depth image (16-bit PNG in millimetres, as `sitenav sim render` writes) seen by a
//       camera at the pose (its optical centre, heading counter-clockwise from +X and downward tilt) and
//       writes DIR/grid.png (the floor's occupancy grid in the session's obstacle band: free white,
//       occupied black, unknown grey), DIR/frontiers.json (GetFrontiersResponse as JSON) and DIR/map.bt
//       (the octree, for octovis).
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/file.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "google/protobuf/util/json_util.h"
#include "opencv2/core.hpp"
#include "services/mapping/map_session.h"
#include "services/mapping/mapping_proto.h"
#include "sim/renderer.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, depth, "", "map integrate: depth image, a 16-bit PNG in millimetres");
ABSL_FLAG(std::string, intrinsics, "",
          "map integrate: the camera's horizontal FOV in degrees (square pixels, centred), or fx,fy,cx,cy in pixels");
ABSL_FLAG(double, floor_z, 0.0, "map integrate: elevation of the floor under the camera, in metres");
ABSL_FLAG(double, map_resolution, 0.05, "map integrate: voxel and cell edge, in metres");
ABSL_FLAG(double, map_max_range, 5.0, "map integrate: depth beyond this range only clears space, in metres");
ABSL_DECLARE_FLAG(std::string, pose);
ABSL_DECLARE_FLAG(std::string, out);

namespace sitenav::cli {
namespace {

namespace fs = std::filesystem;

// The comma-separated numbers of --flag; INVALID_ARGUMENT naming it.
absl::StatusOr<std::vector<double>> FlagNumbers(const std::string& flag, const std::string& text) {
  std::vector<double> values;
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(absl::StrCat("--", flag, ": '", std::string(part), "' is not a number"));
    }
    values.push_back(v);
  }
  return values;
}

absl::StatusOr<mapping::PinholeIntrinsics> Intrinsics(int width, int height) {
  SITENAV_ASSIGN_OR_RETURN(std::vector<double> k, FlagNumbers("intrinsics", absl::GetFlag(FLAGS_intrinsics)));
  if (k.size() == 1 && k[0] > 0 && k[0] < 180) {
    const double f = (width / 2.0) / std::tan(k[0] * M_PI / 360.0);
    return mapping::PinholeIntrinsics{width, height, f, f, width / 2.0 - 0.5, height / 2.0 - 0.5};
  }
  if (k.size() == 4 && k[0] > 0 && k[1] > 0) return mapping::PinholeIntrinsics{width, height, k[0], k[1], k[2], k[3]};
  return absl::InvalidArgumentError("--intrinsics: expected hfov_deg (0-180) or fx,fy,cx,cy");
}

absl::StatusOr<Eigen::Isometry3d> CameraPose() {
  SITENAV_ASSIGN_OR_RETURN(std::vector<double> p, FlagNumbers("pose", absl::GetFlag(FLAGS_pose)));
  if (p.size() != 4 && p.size() != 5) {
    return absl::InvalidArgumentError("--pose: expected x,y,z,yaw_deg[,pitch_down_deg] of the camera");
  }
  const double pitch = p.size() == 5 ? p[4] * M_PI / 180.0 : 0.0;
  return sim::CameraPose({p[0], p[1]}, 0.0, p[3] * M_PI / 180.0, {0.0, 0.0, p[2]}, 0.0, pitch);
}

absl::Status Integrate() {
  const std::string out_dir = absl::GetFlag(FLAGS_out);
  if (out_dir.empty()) return absl::InvalidArgumentError("--out: required (the folder for grid.png, frontiers.json, map.bt)");
  if (absl::GetFlag(FLAGS_depth).empty()) return absl::InvalidArgumentError("--depth: required (a 16-bit PNG in mm)");
  v1::Image png;
  png.set_encoding(v1::IMAGE_ENCODING_PNG);
  SITENAV_ASSIGN_OR_RETURN(*png.mutable_data(), ReadFile(absl::GetFlag(FLAGS_depth)));
  SITENAV_ASSIGN_OR_RETURN(cv::Mat metres, DepthToMetres(png, "--depth"));
  SITENAV_ASSIGN_OR_RETURN(mapping::PinholeIntrinsics k, Intrinsics(metres.cols, metres.rows));
  SITENAV_ASSIGN_OR_RETURN(Eigen::Isometry3d world_from_camera, CameraPose());

  mapping::MapConfig config;
  config.resolution_m = std::clamp(absl::GetFlag(FLAGS_map_resolution), 0.01, 1.0);
  mapping::MapSession session(config);
  mapping::DepthFilter filter;
  filter.max_range_m = std::max(0.1, absl::GetFlag(FLAGS_map_max_range));
  const double floor_z = absl::GetFlag(FLAGS_floor_z);
  filter.floor_z_m = floor_z;
  const mapping::Scan scan = mapping::BackProjectDepth(mapping::DepthView{metres.ptr<float>(), metres.cols, metres.rows},
                                                       k, world_from_camera, filter);
  SITENAV_ASSIGN_OR_RETURN(mapping::IntegrationResult result, session.Integrate(scan, floor_z, 0.0, std::nullopt));

  std::error_code error;
  fs::create_directories(out_dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", out_dir, ": ", error.message()));
  SITENAV_ASSIGN_OR_RETURN(mapping::GridProduct grid,
                           session.OccupancyGrid(mapping::FloorRegion{floor_z, std::nullopt}, std::nullopt, 0.0, 3.0, false));
  SITENAV_ASSIGN_OR_RETURN(v1::Image grid_png, mapping::CostsPng(grid.costs));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(fs::path(out_dir) / "grid.png", grid_png.data()));

  mapping::FrontierQuery query;
  query.region.floor_z_m = floor_z;
  query.robot_position = world_from_camera.translation();
  SITENAV_ASSIGN_OR_RETURN(std::vector<mapping::Frontier> frontiers, session.Frontiers(query));
  v1::GetFrontiersResponse answer;
  for (const mapping::Frontier& f : frontiers) mapping::FrontierToProto(f, false, answer.add_frontiers());
  answer.set_explored_area_m2(result.explored_area_m2);
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  if (!google::protobuf::util::MessageToJsonString(answer, &json, options).ok()) {
    return absl::InternalError("cannot write the frontiers as JSON");
  }
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(fs::path(out_dir) / "frontiers.json", json));
  SITENAV_RETURN_IF_ERROR(
      WriteFileAtomically(fs::path(out_dir) / "map.bt", session.map().Serialize(mapping::OctreeFormat::kBinary)));

  const mapping::MapStats stats = session.Stats();
  std::printf("%dx%d depth: %llu points inserted, %llu without return, %llu beyond range; %llu voxels (%llu occupied)\n",
              metres.cols, metres.rows, static_cast<unsigned long long>(result.inserted_points),
              static_cast<unsigned long long>(result.invalid_pixels),
              static_cast<unsigned long long>(scan.points.size() - scan.hit_points),
              static_cast<unsigned long long>(stats.voxel_count),
              static_cast<unsigned long long>(stats.occupied_voxel_count));
  std::printf("explored %.2f m2, %zu frontiers, %.1f ms\n", result.explored_area_m2, frontiers.size(),
              result.integration_time_s * 1e3);
  std::printf("wrote %s/grid.png (%dx%d cells of %.2f m), frontiers.json, map.bt\n", out_dir.c_str(),
              grid.costs.box.width(), grid.costs.box.height(), config.resolution_m);
  return absl::OkStatus();
}

}  // namespace

int RunMap(const std::vector<std::string>& args) {
  if (args.empty() || args[0] != "integrate") {
    std::fprintf(stderr, "usage: sitenav map integrate --depth=DEPTH.png --pose=x,y,z,yaw_deg[,pitch_deg] "
                         "--intrinsics=hfov_deg|fx,fy,cx,cy --out=DIR\n");
    return 2;
  }
  const absl::Status status = Integrate();
  if (!status.ok()) {
    std::fprintf(stderr, "sitenav map: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}

}  // namespace sitenav::cli
