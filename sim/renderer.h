// The simulator's camera sensor: RGB, metric depth, semantic class and instance ids of a WorldMesh, all
// from one render on the CPU (no GPU, no EGL), behind a small RenderEngine interface.
//
//   RasterizerOptions options;
//   options.threads = 2;
//   CpuRasterizer renderer(mesh, options);                   // prepares the mesh once
//   PinholeCamera camera;                                    // 640 x 480, 90 degrees HFOV
//   camera.world_from_camera = CameraPose({x, y}, z, yaw, {0.3, 0, 0.5}, 0, 0.2);
//   RenderTargets out;
//   renderer.Render(camera, &out);   // out.rgb, out.depth_m, out.class_id, out.instance_id
//
// Camera convention (OpenCV): x right, y down, z forward along the optical axis. Pixel (u, v) has its
// centre on the ray ((u + 0.5 - W/2) / f, (v + 0.5 - H/2) / f, 1) in the camera frame, with the focal
// length f = (W/2) / tan(hfov/2) in pixels for both axes (square pixels, principal point at the image
// centre). Depth is z-depth (the distance along the optical axis, as RGB-D cameras report), not the
// length of the ray.
//
// What a render shows: every triangle in front of the near clip plane, both faces (no back-face culling:
// BIM walls are closed solids, but a clutter quad or a GLB scene may be seen from behind), nearest
// first; triangles crossing the near plane are clipped there. Pixel centres are sampled once (no
// anti-aliasing) with a top-left fill rule, so triangles sharing an edge leave neither cracks nor
// double hits. The output is a pure function of mesh and camera: bit-identical for any thread count.
#ifndef SITENAV_SIM_RENDERER_H_
#define SITENAV_SIM_RENDERER_H_

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "Eigen/Geometry"
#include "common/world_mesh.h"

namespace sitenav::sim {

struct PinholeCamera {
  int width_px = 640;
  int height_px = 480;
  double hfov_rad = 1.5707963267948966;  // horizontal field of view; the vertical follows from the aspect
  // Depth range of the depth image: pixels nearer than min_depth_m or farther than max_depth_m read 0,
  // as on an RGB-D sensor; RGB and the ids still show what is there. 0 = no limit.
  double min_depth_m = 0.0;
  double max_depth_m = 0.0;
  // Geometry nearer than this along the optical axis is clipped away (the rasteriser's near plane).
  double near_clip_m = 0.01;
  // Camera frame (x right, y down, z forward) in the world frame (Z up, metres). See CameraPose.
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();

  // Focal length in pixels.
  double focal_px() const;
};

// world_from_camera for a camera mounted on a robot body. The body frame is REP-103 (x forward, y left,
// z up) at world (body_xy, body_z), turned by body_yaw about world Z (0 = facing world +X). The camera
// sits at mount_position in the body frame, turned by mount_yaw about the body's z (0 = looking forward,
// positive = to the left) and tilted down by pitch_down (0 = optical axis horizontal, positive = down):
//   world_from_camera = T(body_xy, body_z) Rz(body_yaw) T(mount_position) Rz(mount_yaw) Ry(pitch_down) R0
// where R0 maps the optical frame onto the forward-looking one (z -> x, x -> -y, y -> -z).
Eigen::Isometry3d CameraPose(const Eigen::Vector2d& body_xy, double body_z, double body_yaw,
                             const Eigen::Vector3d& mount_position, double mount_yaw, double pitch_down);

// The images of one render, row-major, row 0 at the top, width_px x height_px pixels each. Pixels that
// see nothing are black in rgb and 0 in the others.
struct RenderTargets {
  int width_px = 0;
  int height_px = 0;
  std::vector<uint8_t> rgb;           // H x W x 3, RGB order
  std::vector<float> depth_m;         // z-depth in metres; 0 = nothing, or outside the depth range
  std::vector<uint16_t> class_id;     // MeshClass::id of the visible triangle; 0 = nothing
  std::vector<uint32_t> instance_id;  // 1-based MeshInstance index of the visible triangle; 0 = nothing
};

// Renders a world into a camera's images. Implementations are built for one mesh; Render may be called
// from one thread at a time (an engine owns its scratch buffers).
class RenderEngine {
 public:
  virtual ~RenderEngine() = default;
  // Fills `out` (resized to the camera's image size). A camera with a non-positive size or field of view
  // gives empty images.
  virtual void Render(const PinholeCamera& camera, RenderTargets* out) = 0;
};

struct RasterizerOptions {
  // Worker threads per render (1 = the calling thread alone). The image is cut into tiles that the
  // threads share; the output does not depend on this number.
  int threads = 1;
  // A faint deterministic noise anchored to world positions on walls, floors and slabs, so that frames of
  // plain concrete are not flat (feature trackers and learned policies need some texture). Off: each
  // face is one Lambert-shaded colour.
  bool surface_texture = true;
};

// RGB colour of a class: concrete-like greys for floors, walls and slabs, bluish window panes, other
// fixed colours for columns and stairs, and a colour hashed from the id for any other class.
std::array<uint8_t, 3> ClassColour(uint16_t class_id);

// A tiled rasteriser: triangles are transformed, clipped and binned into screen tiles per frame, then
// each tile is rasterised (integer edge functions, perspective-correct 1/z, depth test) into a small
// visibility buffer and shaded once per pixel. Meant for meshes up to some 100k triangles at robot
// camera resolutions, within 4 km of the world origin. The mesh must be consistent (indices in range, as
// DecodeGlb and BuildWorldMesh give); it is copied, so it may be destroyed after construction.
class CpuRasterizer final : public RenderEngine {
 public:
  explicit CpuRasterizer(const WorldMesh& mesh, RasterizerOptions options = {});
  ~CpuRasterizer() override;
  CpuRasterizer(const CpuRasterizer&) = delete;
  CpuRasterizer& operator=(const CpuRasterizer&) = delete;

  void Render(const PinholeCamera& camera, RenderTargets* out) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_RENDERER_H_
