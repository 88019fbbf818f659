// sitenav sim: the simulator's library from the shell, no service needed.
//
//   sitenav sim render --world=building.ifc|world.glb --profile=quadruped --pose=x,y,z,yaw_deg --out=DIR
//       writes DIR/rgb.png, DIR/depth.png (16-bit millimetres) and DIR/semantic.png (16-bit class ids)
//       of the profile's first camera (or --camera=NAME), as a robot placed at the pose sees it
//   sitenav sim path --world=... --from=x,y,z --to=x,y,z [--profile=...]
//       prints the geodesic distance on the robot's navmesh and the path's corners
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
#include "common/sha256.h"
#include "common/status.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/bim_ingest/ingest.h"
#include "sim/session.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, world, "", "sim: the world, an IFC file (ingested on the fly) or a GLB (Y up)");
ABSL_FLAG(std::string, profile, "quadruped", "sim: the robot profile (quadruped, objectnav_agent, mobile_manipulator, land_air)");
ABSL_FLAG(std::string, pose, "", "sim render: the robot's pose x,y,z,yaw_deg (metres; yaw in degrees from +X)");
ABSL_FLAG(std::string, camera, "", "sim render: the camera to render; empty = the profile's first");
ABSL_FLAG(std::string, from, "", "sim path: start point x,y,z in metres");
ABSL_FLAG(std::string, to, "", "sim path: end point x,y,z in metres");
ABSL_DECLARE_FLAG(std::string, out);

namespace sitenav::cli {
namespace {

namespace fs = std::filesystem;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sitenav sim: %s\n", status.ToString().c_str());
  return 1;
}

// "1.5,2,0" -> {1.5, 2, 0}; INVALID_ARGUMENT naming the flag.
absl::StatusOr<std::vector<double>> Numbers(const std::string& text, size_t count, const char* flag) {
  std::vector<double> out;
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(absl::StrCat("--", flag, ": '", std::string(part), "' is not a number"));
    }
    out.push_back(v);
  }
  if (out.size() != count) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": expected ", count, " comma-separated numbers"));
  }
  return out;
}

// The session of --world and --profile (an IFC file is ingested first, as the BIM service would).
absl::StatusOr<std::unique_ptr<sim::SimSession>> OpenSession(sim::NavmeshCache* navmeshes) {
  const std::string path = absl::GetFlag(FLAGS_world);
  if (path.empty()) return absl::InvalidArgumentError("--world: required (an .ifc or .glb file)");
  SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  auto world = std::make_shared<sim::LoadedWorld>();
  std::string extension = fs::path(path).extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".ifc") {
    v1::IngestOptions options;
    options.set_skip_floor_plans(true);
    SITENAV_ASSIGN_OR_RETURN(bim::IngestedBuilding building,
                             bim::IngestIfc(std::move(bytes), fs::path(path).filename().string(), options));
    world->building_id = building.building.building_id();
    world->world_id = building.world_mesh.sha256_hex();
    SITENAV_ASSIGN_OR_RETURN(world->mesh, DecodeGlb(building.world_glb));
  } else {
    world->world_id = Sha256Hex(bytes);
    SITENAV_ASSIGN_OR_RETURN(world->mesh, DecodeGlb(bytes));
  }
  const sim::RobotProfile* profile = sim::FindRobotProfile(absl::GetFlag(FLAGS_profile));
  if (profile == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("--profile: no robot '", absl::GetFlag(FLAGS_profile), "'"));
  }
  sim::SessionConfig config;
  config.session_id = "cli";
  config.world = std::move(world);
  config.profile = *profile;
  return sim::SimSession::Create(std::move(config), navmeshes);
}

absl::Status WritePng(const fs::path& path, const cv::Mat& mat) {
  SITENAV_ASSIGN_OR_RETURN(v1::Image png, MatToImage(mat, v1::IMAGE_ENCODING_PNG));
  return WriteFileAtomically(path, png.data());
}

absl::Status Render() {
  SITENAV_ASSIGN_OR_RETURN(std::vector<double> pose, Numbers(absl::GetFlag(FLAGS_pose), 4, "pose"));
  const std::string out_dir = absl::GetFlag(FLAGS_out);
  if (out_dir.empty()) return absl::InvalidArgumentError("--out: required (the folder for rgb.png, depth.png, semantic.png)");
  sim::NavmeshCache navmeshes;
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<sim::SimSession> session, OpenSession(&navmeshes));
  sim::PlaceRequest place;
  place.pose = sim::Pose{{pose[0], pose[1], pose[2]}, pose[3] * M_PI / 180.0};
  SITENAV_ASSIGN_OR_RETURN(sim::SessionState state, session->Place(place));
  std::vector<std::string> cameras;
  if (!absl::GetFlag(FLAGS_camera).empty()) cameras.push_back(absl::GetFlag(FLAGS_camera));
  SITENAV_ASSIGN_OR_RETURN(std::vector<sim::CameraRender> renders, session->Render(cameras, std::nullopt));
  const sim::CameraRender& render = renders.front();
  const sim::RenderTargets& images = render.images;
  const int w = images.width_px;
  const int h = images.height_px;
  std::error_code error;
  fs::create_directories(out_dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", out_dir, ": ", error.message()));
  cv::Mat rgb(h, w, CV_8UC3, const_cast<uint8_t*>(images.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  SITENAV_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / "rgb.png", bgr));
  cv::Mat metres(h, w, CV_32FC1, const_cast<float*>(images.depth_m.data()));
  cv::Mat millimetres;
  metres.convertTo(millimetres, CV_16UC1, 1000.0);
  SITENAV_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / "depth.png", millimetres));
  SITENAV_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / "semantic.png",
                                   cv::Mat(h, w, CV_16UC1, const_cast<uint16_t*>(images.class_id.data()))));
  std::printf("camera %s %dx%d at (%.2f, %.2f, %.2f) m, yaw %.1f deg, storey %d\n", render.camera->name.c_str(), w, h,
              state.robot.pose.position.x(), state.robot.pose.position.y(), state.robot.pose.position.z(),
              state.robot.pose.yaw_rad * 180 / M_PI, state.storey);
  std::printf("wrote %s/rgb.png, depth.png (16-bit mm), semantic.png (16-bit class ids)\n", out_dir.c_str());
  return absl::OkStatus();
}

absl::Status Path() {
  SITENAV_ASSIGN_OR_RETURN(std::vector<double> from, Numbers(absl::GetFlag(FLAGS_from), 3, "from"));
  SITENAV_ASSIGN_OR_RETURN(std::vector<double> to, Numbers(absl::GetFlag(FLAGS_to), 3, "to"));
  sim::NavmeshCache navmeshes;
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<sim::SimSession> session, OpenSession(&navmeshes));
  const Eigen::Vector3d a(from[0], from[1], from[2]);
  const Eigen::Vector3d b(to[0], to[1], to[2]);
  SITENAV_ASSIGN_OR_RETURN(sim::NavmeshPath path, session->navmesh().ShortestPath(a, b));
  std::printf("euclidean  %.3f m\n", (b - a).norm());
  if (!path.reachable()) {
    std::printf("geodesic   inf (unreachable for %s)\n", session->config().profile.name.c_str());
    return absl::OkStatus();
  }
  std::printf("geodesic   %.3f m (%s)\n", path.length_m, session->config().profile.name.c_str());
  for (const Eigen::Vector3d& p : path.points) std::printf("  %.3f, %.3f, %.3f\n", p.x(), p.y(), p.z());
  return absl::OkStatus();
}

}  // namespace

int RunSim(const std::vector<std::string>& args) {
  absl::Status status;
  if (args.size() == 1 && args[0] == "render") {
    status = Render();
  } else if (args.size() == 1 && args[0] == "path") {
    status = Path();
  } else {
    std::fprintf(stderr,
                 "usage: sitenav sim render --world=FILE --profile=NAME --pose=x,y,z,yaw_deg --out=DIR [--camera=NAME]\n"
                 "       sitenav sim path --world=FILE --from=x,y,z --to=x,y,z [--profile=NAME]\n");
    return 2;
  }
  return status.ok() ? 0 : Fail(status);
}

}  // namespace sitenav::cli
