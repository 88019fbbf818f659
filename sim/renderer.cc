#include "sim/renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <thread>
#include <utility>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace sitenav::sim {
namespace {

// Screen tiles: a tile's visibility buffer (1/z and triangle, 8 bytes a pixel) stays in L1/L2 while
// its triangles are drawn.
constexpr int kTileW = 64;
constexpr int kTileH = 32;
// Tiles are drawn in blocks of kBlock x kBlock pixels: blocks outside a triangle, inside it or hidden
// are decided at once; only those its edges cross are tested pixel by pixel.
constexpr int kBlock = 8;
// Sub-pixel precision of the integer edge functions (1/256 px, as GPUs use).
constexpr int kSubBits = 8;
constexpr int64_t kSubOne = int64_t{1} << kSubBits;
// Triangles reaching this far outside the image (pixels) are clipped to it; inside this guard band the
// edge functions need no clipping and stay far inside int64.
constexpr double kGuardBandPx = 2048.0;
// Triangles per culling cluster (spatially sorted, one bounding box each).
constexpr int kClusterSize = 64;
constexpr double kPi = 3.14159265358979323846;

// Lambert light (unit, world frame: from above, to one side, so that walls of different orientation
// differ) and the ambient share; faces are lit on the side the camera sees.
const Eigen::Vector3f kLightDir = Eigen::Vector3f(0.35f, 0.6f, 1.0f).normalized();
constexpr float kAmbient = 0.5f;
constexpr float kDiffuse = 0.5f;

// Surface texture: a tileable value-noise image of kNoiseSize^2 texels of kNoiseTexelM, modulating the
// brightness by up to +-kNoiseAmplitude. World coordinates are offset by kNoiseOffsetM so that the
// float-to-int conversion truncates positive numbers only.
constexpr int kNoiseSize = 256;  // a power of two; texel indices wrap by masking
constexpr float kNoiseTexelM = 0.02f;
constexpr float kNoiseAmplitude = 0.09f;
constexpr float kNoiseOffsetM = 4096.0f;
// The brightest channel of ClassColour: lit and textured, a channel stays below 256 without clamping.
constexpr int kMaxChannel = 220;
static_assert(kMaxChannel * (1.0 + kNoiseAmplitude) < 255.5, "shaded colours would overflow a byte");

// Class ids of common/world_mesh.h users (services/bim_ingest/world_mesh.h MeshClassId); the renderer
// keeps its own copy so that it depends on the WorldMesh alone.
enum : uint16_t { kFloor = 1, kWall = 2, kWindow = 3, kColumn = 4, kStair = 5, kSlab = 6 };

uint32_t Hash32(uint32_t x) {
  // lowbias32 (Chris Wellons' hash prospector).
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

// Tileable value noise, octaves of period 64, 32, 16, 8 and 4 texels, as brightness gains in 1/256
// less one (0 = unchanged).
std::vector<int8_t> MakeNoise() {
  std::vector<float> sum(kNoiseSize * kNoiseSize, 0.0f);
  float weight = 1.0f;
  float total = 0.0f;
  for (int period = 64; period >= 4; period /= 2, weight *= 0.6f) {
    const int cells = kNoiseSize / period;
    auto lattice = [&](int i, int j) {
      return static_cast<float>(Hash32(static_cast<uint32_t>((i % cells) + cells * (j % cells) + 7919 * period)) &
                                0xffff) / 65535.0f;
    };
    for (int y = 0; y < kNoiseSize; ++y) {
      for (int x = 0; x < kNoiseSize; ++x) {
        const float fx = static_cast<float>(x) / period, fy = static_cast<float>(y) / period;
        const int i = static_cast<int>(fx), j = static_cast<int>(fy);
        float tx = fx - i, ty = fy - j;
        tx = tx * tx * (3 - 2 * tx);  // smoothstep: no creases at lattice lines
        ty = ty * ty * (3 - 2 * ty);
        const float top = lattice(i, j) + (lattice(i + 1, j) - lattice(i, j)) * tx;
        const float bottom = lattice(i, j + 1) + (lattice(i + 1, j + 1) - lattice(i, j + 1)) * tx;
        sum[y * kNoiseSize + x] += weight * (top + (bottom - top) * ty);
      }
    }
    total += weight;
  }
  std::vector<int8_t> gain(sum.size());
  for (size_t i = 0; i < sum.size(); ++i) {
    // Value noise sums cluster around the middle: stretch x3 around 0 and clamp to [-1, 1].
    const float v = std::clamp(6.0f * (sum[i] / total - 0.5f), -1.0f, 1.0f);
    gain[i] = static_cast<int8_t>(std::lround(256.0f * kNoiseAmplitude * v));
  }
  gain.push_back(0);  // index kNoiseSize^2: no texture
  return gain;
}

// Runs tasks on a fixed set of threads (the caller is one of them). Which thread runs a task is not
// fixed; callers make the result independent of it.
class WorkerPool {
 public:
  explicit WorkerPool(int threads) {
    for (int w = 1; w < threads; ++w) workers_.emplace_back([this, w] { WorkerLoop(w); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    start_.notify_all();
    for (std::thread& t : workers_) t.join();
  }
  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  // fn(task, thread) for every task in [0, tasks); returns when all have run.
  void Run(int tasks, const std::function<void(int, int)>& fn) {
    if (workers_.empty() || tasks <= 1) {
      for (int t = 0; t < tasks; ++t) fn(t, 0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      fn_ = &fn;
      tasks_ = tasks;
      next_.store(0, std::memory_order_relaxed);
      busy_ = static_cast<int>(workers_.size());
      ++generation_;
    }
    start_.notify_all();
    Drain(0);
    std::unique_lock<std::mutex> lock(mu_);
    done_.wait(lock, [this] { return busy_ == 0; });
    fn_ = nullptr;
  }

 private:
  void Drain(int thread) {
    for (int t; (t = next_.fetch_add(1, std::memory_order_relaxed)) < tasks_;) (*fn_)(t, thread);
  }
  void WorkerLoop(int thread) {
    uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        start_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      Drain(thread);
      std::lock_guard<std::mutex> lock(mu_);
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::mutex mu_;
  std::condition_variable start_;
  std::condition_variable done_;
  bool stop_ = false;
  uint64_t generation_ = 0;
  int busy_ = 0;
  int tasks_ = 0;
  const std::function<void(int, int)>* fn_ = nullptr;
  std::atomic<int> next_{0};
  std::vector<std::thread> workers_;
};

// Four pixels at a time in rasterisation and shading (GCC/Clang vector extensions: SSE2 on x86-64,
// NEON on ARM; no -march needed).
using Float4 = float __attribute__((vector_size(16)));
using Int4 = int32_t __attribute__((vector_size(16)));

// Copies a row of output. The images are written once and not read again during the render: where
// the rows allow (16-byte aligned, as for image widths that are multiples of 16), with non-temporal
// stores, which need not read the lines first and do not evict the working set. Ordered by the SFence
// at the end of each tile.
void CopyOut(void* dst, const void* src, size_t bytes) {
#if defined(__SSE2__)
  const bool aligned = ((reinterpret_cast<uintptr_t>(dst) | reinterpret_cast<uintptr_t>(src)) & 15) == 0;
  if (aligned && bytes % 16 == 0) {
    auto* d = static_cast<__m128i*>(dst);
    const auto* s = static_cast<const __m128i*>(src);
    for (size_t i = 0; i < bytes / 16; ++i) _mm_stream_si128(d + i, _mm_load_si128(s + i));
    return;
  }
#endif
  std::memcpy(dst, src, bytes);
}

void SFence() {
#if defined(__SSE2__)
  _mm_sfence();
#endif
}

// A triangle ready for rasterisation: three edge functions E(x, y) = c + a (x - x0) + b (y - y0) over
// pixel indices (>= 0 inside, fill rule folded into c), 1/z as a plane over the same pixels, and its
// pixel bounding box (inclusive, clamped to the image).
struct RasterTriangle {
  int64_t a[3], b[3], c[3];
  float inv_z0, inv_z_dx, inv_z_dy;
  float inv_z_max;  // of the corners: bounds the plane inside the triangle
  int x0, y0, x1, y1;
  uint32_t triangle;  // index into the prepared (sorted) triangles
};

// Depth test of triangle `r` (plane 1/z = zr + inv_z_dx (x - x0) along the row) at pixels x .. x + 3 of
// a tile row, branch-free, for the pixels whose lane of `edges` (the OR of the three edge functions) is
// not negative: nearer pixels take its 1/z and id.
inline void Blend4Masked(float zr, int x, const RasterTriangle& r, uint32_t id, Int4 edges, float* zrow,
                         uint32_t* idrow) {
  const float dx = static_cast<float>(x - r.x0);
  const Float4 iz = zr + r.inv_z_dx * (Float4{dx, dx + 1, dx + 2, dx + 3});
  Float4 old_iz;
  Int4 old_id;
  std::memcpy(&old_iz, zrow + x, sizeof(old_iz));
  std::memcpy(&old_id, idrow + x, sizeof(old_id));
  const Int4 nearer = (iz > old_iz) & (edges >= 0);
  const Float4 new_iz = reinterpret_cast<Float4>((reinterpret_cast<Int4>(iz) & nearer) |
                                                 (reinterpret_cast<Int4>(old_iz) & ~nearer));
  const Int4 new_id = (static_cast<int32_t>(id) & nearer) | (old_id & ~nearer);
  std::memcpy(zrow + x, &new_iz, sizeof(new_iz));
  std::memcpy(idrow + x, &new_id, sizeof(new_id));
}

// Blend4Masked for pixels the triangle covers whole (the mask folds away).
inline void Blend4(float zr, int x, const RasterTriangle& r, uint32_t id, float* zrow, uint32_t* idrow) {
  Blend4Masked(zr, x, r, id, Int4{0, 0, 0, 0}, zrow, idrow);
}

// Lane offsets 0..3 of four pixels in a row.
constexpr Int4 kLane = {0, 1, 2, 3};

// A camera-space vertex.
using V3 = Eigen::Vector3f;

// Per-frame camera constants.
struct Frame {
  int width = 0, height = 0;
  float f = 0, cx = 0, cy = 0;
  float near = 0;
  Eigen::Matrix3f camera_from_world_r;
  Eigen::Vector3f camera_from_world_t;
  Eigen::Vector3f camera_position;  // world
  int tiles_x = 0, tiles_y = 0;
};

// What the shading pass needs of a triangle in this frame (16 bytes): the base colour x the Lambert term
// for the side the camera sees, in 1/256 (below 2^16 a channel). The shading pass reads it as four
// 32-bit words: red, blue, instance id, class id | green << 16 (little-endian).
struct Shade {
  uint64_t red_blue;  // red | blue << 32
  uint32_t instance_id;
  uint16_t class_id;
  uint16_t green;
};
static_assert(sizeof(Shade) == 16 && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "ShadeTile reads Shade as 4 words");

// Output of one chunk of triangles: its raster triangles and, per tile, which of them touch it, in
// triangle order.
struct Chunk {
  std::vector<RasterTriangle> triangles;
  std::vector<std::vector<uint32_t>> bins;
};

}  // namespace

std::array<uint8_t, 3> ClassColour(uint16_t class_id) {
  switch (class_id) {
    case 0: return {128, 128, 128};
    case kFloor: return {148, 146, 140};   // poured concrete
    case kWall: return {196, 194, 188};    // light concrete / plaster
    case kWindow: return {110, 150, 200};  // glass, bluish
    case kColumn: return {176, 162, 140};  // warmer, to stand out of the walls
    case kStair: return {150, 126, 104};
    case kSlab: return {172, 172, 168};    // slab sides and undersides (ceilings)
    default: break;
  }
  const uint32_t h = Hash32(class_id * 0x9e3779b9U);
  // Mid-range channels: never black (nothing) nor white (saturated).
  auto channel = [](uint32_t byte) { return static_cast<uint8_t>(60 + byte * (kMaxChannel - 60) / 255); };
  return {channel(h & 0xff), channel((h >> 8) & 0xff), channel((h >> 16) & 0xff)};
}

double PinholeCamera::focal_px() const { return 0.5 * width_px / std::tan(0.5 * hfov_rad); }

Eigen::Isometry3d CameraPose(const Eigen::Vector2d& body_xy, double body_z, double body_yaw,
                             const Eigen::Vector3d& mount_position, double mount_yaw, double pitch_down) {
  Eigen::Matrix3d optical;  // columns: the optical x, y, z axes in the forward-looking (x fwd, y left, z up) frame
  optical.col(0) = -Eigen::Vector3d::UnitY();
  optical.col(1) = -Eigen::Vector3d::UnitZ();
  optical.col(2) = Eigen::Vector3d::UnitX();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translate(Eigen::Vector3d(body_xy.x(), body_xy.y(), body_z));
  pose.rotate(Eigen::AngleAxisd(body_yaw, Eigen::Vector3d::UnitZ()));
  pose.translate(mount_position);
  pose.rotate(Eigen::AngleAxisd(mount_yaw, Eigen::Vector3d::UnitZ()));
  pose.rotate(Eigen::AngleAxisd(pitch_down, Eigen::Vector3d::UnitY()));  // +y is left: tips +x (forward) down
  pose.rotate(optical);
  return pose;
}

struct CpuRasterizer::Impl {
  RasterizerOptions options;
  // Triangles in culling order (sorted along a Morton curve), corners inline.
  std::vector<std::array<Eigen::Vector3f, 3>> corners;
  std::vector<Eigen::Vector3f> normals;  // unit; zero for degenerate triangles
  std::vector<Eigen::Vector3f> base_colour;  // 0..255 per channel
  // Per triangle, plus one for "nothing" (all zero, no texture) at index size(): the visibility buffer's
  // initial triangle, so that the shading pass needs no branch for empty pixels.
  std::vector<Shade> shades;                 // ids; the colour is set per frame
  std::vector<uint8_t> texture_axis;         // dominant axis of the normal (texture on the plane across it); 3 = none
  std::vector<std::pair<Eigen::Vector3f, Eigen::Vector3f>> cluster_bounds;
  std::vector<int8_t> noise;
  WorkerPool pool;

  // Per-frame scratch.
  std::vector<uint32_t> visible_clusters;
  std::vector<float> cluster_distance;
  std::vector<Chunk> chunks;
  std::vector<Shade> frame_shades;  // as shades; the colour valid for the triangles prepared in this frame
  std::vector<std::vector<float>> tile_inv_z;  // per thread
  std::vector<std::vector<uint32_t>> tile_triangle;

  Impl(const WorldMesh& mesh, RasterizerOptions opts)
      : options(opts), noise(MakeNoise()), pool(std::max(1, opts.threads)) {
    const size_t n = mesh.triangle_count();
    const auto [lo, hi] = mesh.Bounds();
    const Eigen::Vector3f extent = (hi - lo).cwiseMax(1e-6f);
    std::vector<std::pair<uint32_t, uint32_t>> order(n);  // (Morton code of the centroid, triangle)
    for (size_t t = 0; t < n; ++t) {
      const Eigen::Vector3i& tri = mesh.triangles[t];
      const Eigen::Vector3f centre =
          (mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]]) / 3.0f;
      uint32_t code = 0;
      for (int axis = 0; axis < 3; ++axis) {
        const uint32_t q = static_cast<uint32_t>(std::clamp((centre[axis] - lo[axis]) / extent[axis], 0.0f, 1.0f) * 1023.0f);
        for (int bit = 0; bit < 10; ++bit) code |= ((q >> bit) & 1u) << (3 * bit + axis);
      }
      order[t] = {code, static_cast<uint32_t>(t)};
    }
    std::sort(order.begin(), order.end());
    corners.resize(n);
    normals.resize(n);
    base_colour.resize(n);
    shades.assign(n + 1, Shade{});
    texture_axis.assign(n + 1, 3);
    for (size_t i = 0; i < n; ++i) {
      const uint32_t t = order[i].second;
      const Eigen::Vector3i& tri = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) corners[i][k] = mesh.vertices[tri[k]];
      const Eigen::Vector3f normal = (corners[i][1] - corners[i][0]).cross(corners[i][2] - corners[i][0]);
      normals[i] = normal.norm() > 0 ? normal.normalized() : Eigen::Vector3f::Zero();
      Shade& shade = shades[i];
      shade.class_id = t < mesh.triangle_class.size() ? mesh.triangle_class[t] : 0;
      shade.instance_id = t < mesh.triangle_instance.size() ? mesh.triangle_instance[t] : 0;
      const std::array<uint8_t, 3> rgb = ClassColour(shade.class_id);
      base_colour[i] = Eigen::Vector3f(rgb[0], rgb[1], rgb[2]);
      Eigen::Index axis = 0;
      normals[i].cwiseAbs().maxCoeff(&axis);
      texture_axis[i] = (!options.surface_texture || shade.class_id == kWindow) ? 3 : static_cast<uint8_t>(axis);
    }
    for (size_t begin = 0; begin < n; begin += kClusterSize) {
      Eigen::Vector3f cmin = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
      Eigen::Vector3f cmax = -cmin;
      for (size_t i = begin; i < std::min(n, begin + kClusterSize); ++i) {
        for (const Eigen::Vector3f& p : corners[i]) {
          cmin = cmin.cwiseMin(p);
          cmax = cmax.cwiseMax(p);
        }
      }
      cluster_bounds.push_back({cmin, cmax});
    }
    frame_shades = shades;
    tile_inv_z.assign(pool.threads(), std::vector<float>(kTileW * kTileH));
    tile_triangle.assign(pool.threads(), std::vector<uint32_t>(kTileW * kTileH));
  }

  void Render(const PinholeCamera& camera, RenderTargets* out);
  // Transforms, culls, clips, sets up and bins the triangles of visible clusters [begin, end).
  void Prepare(const Frame& frame, size_t begin, size_t end, Chunk* chunk);
  void SetUp(const Frame& frame, const V3& p0, const V3& p1, const V3& p2, uint32_t triangle, Chunk* chunk);
  // Rasterises the tile's triangles into the thread's visibility buffer, then shades it into `out`.
  void DrawTile(const Frame& frame, int tile, int thread, const PinholeCamera& camera, RenderTargets* out);
  void ShadeTile(const Frame& frame, const PinholeCamera& camera, int tx0, int ty0, int tw, int th,
                 const float* zbuf, const uint32_t* idbuf, RenderTargets* out) const;
};

namespace {

// Sutherland-Hodgman against the half-space plane.dot(v) + offset >= 0.
int ClipPolygon(const V3* in, int count, const Eigen::Vector3f& plane, float offset, V3* out) {
  int n = 0;
  for (int i = 0; i < count; ++i) {
    const V3& a = in[i];
    const V3& b = in[(i + 1) % count];
    const float da = plane.dot(a) + offset;
    const float db = plane.dot(b) + offset;
    if (da >= 0) out[n++] = a;
    if ((da >= 0) != (db >= 0)) out[n++] = a + (b - a) * (da / (da - db));
  }
  return n;
}

}  // namespace

void CpuRasterizer::Impl::SetUp(const Frame& frame, const V3& p0, const V3& p1, const V3& p2, uint32_t triangle,
                                Chunk* chunk) {
  const V3* p[3] = {&p0, &p1, &p2};
  int64_t sx[3], sy[3];
  float inv_z[3];
  // Snapped to 1/256 px, rounding half away from zero (inline, unlike llround). A vertex shared by two
  // triangles snaps to the same point in both: no cracks.
  auto snap = [](float v) { return static_cast<int64_t>(v * kSubOne + (v >= 0 ? 0.5f : -0.5f)); };
  for (int k = 0; k < 3; ++k) {
    inv_z[k] = 1.0f / (*p[k]).z();
    sx[k] = snap(frame.f * (*p[k]).x() * inv_z[k] + frame.cx);
    sy[k] = snap(frame.f * (*p[k]).y() * inv_z[k] + frame.cy);
  }
  int64_t area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sy[1] - sy[0]) * (sx[2] - sx[0]);
  if (area == 0) return;
  if (area < 0) {  // no back-face culling: draw both faces with one orientation
    std::swap(sx[1], sx[2]);
    std::swap(sy[1], sy[2]);
    std::swap(inv_z[1], inv_z[2]);
    area = -area;
  }
  // Pixel x covers [x, x + 1); its centre is at x + 1/2.
  const int64_t half = kSubOne / 2;
  auto first_pixel = [&](int64_t v) { return static_cast<int>((v - half + kSubOne - 1) >> kSubBits); };
  auto last_pixel = [&](int64_t v) { return static_cast<int>((v - half) >> kSubBits); };
  RasterTriangle r;
  r.x0 = std::max(0, first_pixel(std::min({sx[0], sx[1], sx[2]})));
  r.y0 = std::max(0, first_pixel(std::min({sy[0], sy[1], sy[2]})));
  r.x1 = std::min(frame.width - 1, last_pixel(std::max({sx[0], sx[1], sx[2]})));
  r.y1 = std::min(frame.height - 1, last_pixel(std::max({sy[0], sy[1], sy[2]})));
  if (r.x0 > r.x1 || r.y0 > r.y1) return;
  const int64_t px = (int64_t{r.x0} << kSubBits) + half;
  const int64_t py = (int64_t{r.y0} << kSubBits) + half;
  // Edge k runs from vertex k to vertex k + 1: E = dx (y - ay) - dy (x - ax), positive inside.
  double inv_z0 = 0, inv_z_dx = 0, inv_z_dy = 0;
  for (int k = 0; k < 3; ++k) {
    const int j = (k + 1) % 3;
    const int64_t dx = sx[j] - sx[k], dy = sy[j] - sy[k];
    r.a[k] = -dy * kSubOne;
    r.b[k] = dx * kSubOne;
    r.c[k] = dx * (py - sy[k]) - dy * (px - sx[k]);
    // The edge's weight is the barycentric of the vertex opposite it.
    const double w = inv_z[(k + 2) % 3] / static_cast<double>(area);
    inv_z0 += w * r.c[k];
    inv_z_dx += w * r.a[k];
    inv_z_dy += w * r.b[k];
    // Fill rule: a centre exactly on an edge belongs to one of the two triangles sharing it (they run
    // the edge in opposite directions).
    if (!(dy > 0 || (dy == 0 && dx > 0))) r.c[k] -= 1;
  }
  r.inv_z0 = static_cast<float>(inv_z0);
  r.inv_z_dx = static_cast<float>(inv_z_dx);
  r.inv_z_dy = static_cast<float>(inv_z_dy);
  r.inv_z_max = std::max({inv_z[0], inv_z[1], inv_z[2]});
  r.triangle = triangle;

  const uint32_t index = static_cast<uint32_t>(chunk->triangles.size());
  chunk->triangles.push_back(r);
  const int tx0 = r.x0 / kTileW, tx1 = r.x1 / kTileW, ty0 = r.y0 / kTileH, ty1 = r.y1 / kTileH;
  for (int ty = ty0; ty <= ty1; ++ty) {
    for (int tx = tx0; tx <= tx1; ++tx) {
      if (tx0 != tx1 || ty0 != ty1) {
        // Skip tiles of the box that the triangle misses: an edge negative at the tile's best corner.
        const int x0 = std::max(r.x0, tx * kTileW), x1 = std::min(r.x1, tx * kTileW + kTileW - 1);
        const int y0 = std::max(r.y0, ty * kTileH), y1 = std::min(r.y1, ty * kTileH + kTileH - 1);
        bool misses = false;
        for (int k = 0; k < 3 && !misses; ++k) {
          const int64_t best = r.c[k] + r.a[k] * ((r.a[k] > 0 ? x1 : x0) - r.x0) + r.b[k] * ((r.b[k] > 0 ? y1 : y0) - r.y0);
          misses = best < 0;
        }
        if (misses) continue;
      }
      chunk->bins[ty * frame.tiles_x + tx].push_back(index);
    }
  }
}

void CpuRasterizer::Impl::Prepare(const Frame& frame, size_t begin, size_t end, Chunk* chunk) {
  chunk->triangles.clear();
  chunk->bins.resize(frame.tiles_x * frame.tiles_y);
  for (std::vector<uint32_t>& bin : chunk->bins) bin.clear();
  const float f = frame.f, cx = frame.cx, cy = frame.cy, w = frame.width, h = frame.height;
  const float g = kGuardBandPx;
  // Half-spaces n.v >= 0 in camera space through the camera centre: the image's four sides (a vertex
  // outside one projects off the image), and the same pushed out by the guard band.
  const Eigen::Vector3f side_planes[4] = {{f, 0, cx}, {-f, 0, w - cx}, {0, f, cy}, {0, -f, h - cy}};
  const Eigen::Vector3f guard_planes[4] = {{f, 0, cx + g}, {-f, 0, w - cx + g}, {0, f, cy + g}, {0, -f, h - cy + g}};
  const size_t n = corners.size();
  for (size_t ci = begin; ci < end; ++ci) {
    const size_t cluster = visible_clusters[ci];
    for (size_t t = cluster * kClusterSize; t < std::min(n, (cluster + 1) * kClusterSize); ++t) {
      V3 v[3];
      for (int k = 0; k < 3; ++k) v[k] = frame.camera_from_world_r * corners[t][k] + frame.camera_from_world_t;
      unsigned all_out = 0x1f, any_guard = 0;
      for (int k = 0; k < 3; ++k) {
        unsigned out = v[k].z() < frame.near ? 1u : 0u;
        for (int s = 0; s < 4; ++s) {
          if (side_planes[s].dot(v[k]) < 0) out |= 2u << s;
          if (guard_planes[s].dot(v[k]) < 0) any_guard = 1;
        }
        all_out &= out;
        any_guard |= out & 1u;
      }
      if (all_out != 0) continue;  // wholly outside one plane of the view frustum
      // Lambert on the side facing the camera.
      Eigen::Vector3f normal = normals[t];
      if (normal.dot(frame.camera_position - corners[t][0]) < 0) normal = -normal;
      const float lambert = kAmbient + kDiffuse * std::max(0.0f, normal.dot(kLightDir));
      auto lit = [&](int k) { return static_cast<uint16_t>(base_colour[t][k] * lambert * 256.0f); };
      frame_shades[t].red_blue = lit(0) | uint64_t{lit(2)} << 32;
      frame_shades[t].green = lit(1);
      const uint32_t id = static_cast<uint32_t>(t);
      if (!any_guard) {
        SetUp(frame, v[0], v[1], v[2], id, chunk);
        continue;
      }
      V3 a[9] = {v[0], v[1], v[2]}, b[9];
      int count = ClipPolygon(a, 3, Eigen::Vector3f::UnitZ(), -frame.near, b);
      for (int k = 0; k < count; ++k) b[k].z() = std::max(b[k].z(), frame.near);  // exactly on the plane
      V3* in = b;
      V3* out = a;
      for (int s = 0; s < 4 && count >= 3; ++s) {
        count = ClipPolygon(in, count, guard_planes[s], 0.0f, out);
        std::swap(in, out);
      }
      for (int k = 1; k + 1 < count; ++k) SetUp(frame, in[0], in[k], in[k + 1], id, chunk);
    }
  }
}

void CpuRasterizer::Impl::DrawTile(const Frame& frame, int tile, int thread, const PinholeCamera& camera,
                                   RenderTargets* out) {
  const int tx0 = (tile % frame.tiles_x) * kTileW, ty0 = (tile / frame.tiles_x) * kTileH;
  const int tw = std::min(kTileW, frame.width - tx0), th = std::min(kTileH, frame.height - ty0);
  float* zbuf = tile_inv_z[thread].data();
  uint32_t* idbuf = tile_triangle[thread].data();
  std::fill(zbuf, zbuf + kTileW * kTileH, 0.0f);
  std::fill(idbuf, idbuf + kTileW * kTileH, static_cast<uint32_t>(corners.size()));  // "nothing"
  // Per block, a 1/z that every pixel of the block is at least as near as: raised by triangles that
  // cover the whole block. With triangles coming roughly front to back, it rejects most of what the
  // nearest walls hide before any pixel is touched.
  constexpr int kBlocksX = kTileW / kBlock, kBlocksY = kTileH / kBlock;
  float block_far[kBlocksX * kBlocksY];
  for (int b = 0; b < kBlocksX * kBlocksY; ++b) {
    // Blocks beyond the image edge (in the last tiles) hold no pixels: they must not hold tile_far down.
    const bool outside = (b % kBlocksX) * kBlock >= tw || (b / kBlocksX) * kBlock >= th;
    block_far[b] = outside ? std::numeric_limits<float>::max() : 0.0f;
  }
  float tile_far = 0.0f;  // the least of block_far

  for (const Chunk& chunk : chunks) {
    for (const uint32_t index : chunk.bins[tile]) {
      const RasterTriangle& r = chunk.triangles[index];
      const int x0 = std::max(r.x0, tx0), x1 = std::min(r.x1, tx0 + tw - 1);
      const int y0 = std::max(r.y0, ty0), y1 = std::min(r.y1, ty0 + th - 1);
      // The plane's largest 1/z over a w x h pixel rectangle at (x, y) is at one of its corners, and
      // never above the triangle's nearest corner. A margin of a few ulps in the comparisons: the
      // per-pixel sums round differently from these.
      auto nearest = [&r](int x, int y, int w, int h) {
        const float at = r.inv_z0 + r.inv_z_dx * (x - r.x0) + r.inv_z_dy * (y - r.y0);
        return std::min(r.inv_z_max, at + std::max(0.0f, r.inv_z_dx * (w - 1)) + std::max(0.0f, r.inv_z_dy * (h - 1)));
      };
      if (nearest(x0, y0, x1 - x0 + 1, y1 - y0 + 1) * (1.0f + 1e-6f) <= tile_far) continue;

      // Blocks of the tile that the rectangle touches; edge values at the first block's origin pixel.
      const int bx0 = (x0 - tx0) / kBlock, bx1 = (x1 - tx0) / kBlock;
      const int by0 = (y0 - ty0) / kBlock, by1 = (y1 - ty0) / kBlock;
      int64_t e_row[3], lo_off[3], hi_off[3];
      for (int k = 0; k < 3; ++k) {
        e_row[k] = r.c[k] + r.a[k] * (tx0 + bx0 * kBlock - r.x0) + r.b[k] * (ty0 + by0 * kBlock - r.y0);
        // Least and largest offsets of the edge over a block's pixels from its origin pixel.
        const int64_t ax = r.a[k] * (kBlock - 1), by = r.b[k] * (kBlock - 1);
        lo_off[k] = std::min<int64_t>(0, ax) + std::min<int64_t>(0, by);
        hi_off[k] = std::max<int64_t>(0, ax) + std::max<int64_t>(0, by);
      }
      const uint32_t id = r.triangle;
      bool raised = false;
      for (int by = by0; by <= by1; ++by) {
        int64_t e[3] = {e_row[0], e_row[1], e_row[2]};
        for (int bx = bx0; bx <= bx1; ++bx) {
          const int64_t e0 = e[0], e1 = e[1], e2 = e[2];
          for (int k = 0; k < 3; ++k) e[k] += r.a[k] * kBlock;
          if (e0 + hi_off[0] < 0 || e1 + hi_off[1] < 0 || e2 + hi_off[2] < 0) continue;  // misses the block
          const int px0 = tx0 + bx * kBlock, py0 = ty0 + by * kBlock;
          const int bw = std::min(kBlock, tw - bx * kBlock), bh = std::min(kBlock, th - by * kBlock);
          float& far = block_far[by * kBlocksX + bx];
          if (nearest(px0, py0, bw, bh) * (1.0f + 1e-6f) <= far) continue;  // hidden
          const bool covers = e0 + lo_off[0] >= 0 && e1 + lo_off[1] >= 0 && e2 + lo_off[2] >= 0;
          // A block the triangle partly covers: E >= 0 exactly when floor(E / kSubOne) >= 0, and a and b
          // are multiples of kSubOne, so floor(E / kSubOne) = (e >> kSubBits) + (a >> kSubBits) dx + ...
          // exactly. An edge the block lies wholly inside is left out (0, never negative); over a block
          // that an edge crosses, |floor(E / kSubOne)| <= 2 (kBlock - 1) (|dx| + |dy|) < 2^26 inside the
          // guard band: 32 bits.
          int32_t pe_row[3] = {}, pe_a[3] = {}, pe_b[3] = {};
          if (!covers) {
            const int64_t e_block[3] = {e0, e1, e2};
            for (int k = 0; k < 3; ++k) {
              const bool inside = e_block[k] + lo_off[k] >= 0;
              pe_row[k] = inside ? 0 : static_cast<int32_t>(e_block[k] >> kSubBits);
              pe_a[k] = inside ? 0 : static_cast<int32_t>(r.a[k] >> kSubBits);
              pe_b[k] = inside ? 0 : static_cast<int32_t>(r.b[k] >> kSubBits);
            }
          }
          for (int y = py0; y < py0 + bh; ++y) {
            float* zrow = zbuf + (y - ty0) * kTileW - tx0;
            uint32_t* idrow = idbuf + (y - ty0) * kTileW - tx0;
            // 1/z from the triangle's own origin, so a pixel's value does not depend on the tiling.
            const float zr = r.inv_z0 + r.inv_z_dy * (y - r.y0);
            if (covers) {
              // All kBlock pixels, also those of a block cut by the image edge: the tile buffers are
              // kTileW wide, and pixels past the edge are never copied out.
              static_assert(kBlock % 4 == 0 && kTileW % kBlock == 0, "blocks are whole vectors in the tile");
              for (int x = px0; x < px0 + kBlock; x += 4) Blend4(zr, x, r, id, zrow, idrow);
            } else {
              // Four pixels at a time, edges in 32 bits (above); lanes past the image edge
              // are written but never copied out, as above.
              const Int4 f0 = pe_row[0] + pe_a[0] * kLane, f1 = pe_row[1] + pe_a[1] * kLane,
                         f2 = pe_row[2] + pe_a[2] * kLane;
              Blend4Masked(zr, px0, r, id, f0 | f1 | f2, zrow, idrow);
              Blend4Masked(zr, px0 + 4, r, id, (f0 + pe_a[0] * 4) | (f1 + pe_a[1] * 4) | (f2 + pe_a[2] * 4),
                           zrow, idrow);
              for (int k = 0; k < 3; ++k) pe_row[k] += pe_b[k];
            }
          }
          if (covers) {
            const float at = r.inv_z0 + r.inv_z_dx * (px0 - r.x0) + r.inv_z_dy * (py0 - r.y0);
            const float farthest = at + std::min(0.0f, r.inv_z_dx * (bw - 1)) + std::min(0.0f, r.inv_z_dy * (bh - 1));
            if (farthest * (1.0f - 1e-6f) > far) {
              far = farthest * (1.0f - 1e-6f);
              raised = true;
            }
          }
        }
        for (int k = 0; k < 3; ++k) e_row[k] += r.b[k] * kBlock;
      }
      if (raised) tile_far = *std::min_element(block_far, block_far + kBlocksX * kBlocksY);
    }
  }

  ShadeTile(frame, camera, tx0, ty0, tw, th, zbuf, idbuf, out);
  SFence();  // the tile's streamed stores are visible before the pool reports it done
}

void CpuRasterizer::Impl::ShadeTile(const Frame& frame, const PinholeCamera& camera, int tx0, int ty0, int tw, int th,
                                    const float* zbuf, const uint32_t* idbuf, RenderTargets* out) const {
  const float min_depth = static_cast<float>(camera.min_depth_m);
  const float max_depth = camera.max_depth_m > 0 ? static_cast<float>(camera.max_depth_m) : std::numeric_limits<float>::max();
  // World ray of pixel (x, y): ray00 + x ray_dx + y ray_dy (unnormalised, z = 1 in the camera), in
  // texels, from the camera centre offset so that texel coordinates are positive.
  const float texels = 1.0f / kNoiseTexelM;
  const Eigen::Matrix3f world_r = frame.camera_from_world_r.transpose();
  const Eigen::Vector3f ray_dx = world_r.col(0) * (texels / frame.f), ray_dy = world_r.col(1) * (texels / frame.f);
  const Eigen::Vector3f ray00 =
      world_r * Eigen::Vector3f((0.5f - frame.cx) / frame.f, (0.5f - frame.cy) / frame.f, 1.0f) * texels;
  const Eigen::Vector3f origin = (frame.camera_position + Eigen::Vector3f::Constant(kNoiseOffsetM)) * texels;
  // Locals, so that the loop keeps them in registers.
  const Shade* shades = frame_shades.data();
  const uint8_t* axes = texture_axis.data();
  const int8_t* noise_gain = noise.data();
  const float ox = origin.x(), oy = origin.y(), oz = origin.z();
  const float dxx = ray_dx.x(), dxy = ray_dx.y(), dxz = ray_dx.z();
  constexpr uint32_t kMask = kNoiseSize - 1;
  // One tile row at a time into these (in L1, whole groups of four pixels), then streamed out.
  alignas(16) uint8_t rgb[3 * kTileW + 4];
  alignas(16) float depth[kTileW];
  alignas(16) uint16_t cls[kTileW];
  alignas(16) uint32_t inst[kTileW];
  for (int y = 0; y < th; ++y) {
    const float* zrow = zbuf + y * kTileW;
    const uint32_t* idrow = idbuf + y * kTileW;
    const Eigen::Vector3f ray_row = ray00 + ray_dy * static_cast<float>(ty0 + y) + ray_dx * static_cast<float>(tx0);
    const float rx = ray_row.x(), ry = ray_row.y(), rz = ray_row.z();
    // Four pixels at a time (lanes past the image edge read "nothing" and are not copied out): depth and
    // the texel of the hit point on each of the three axis planes in vector lanes, then per pixel its
    // triangle's colour and ids.
    for (int x0 = 0; x0 < tw; x0 += 4) {
      Float4 iz;
      std::memcpy(&iz, zrow + x0, sizeof(iz));
      const Int4 empty = iz == 0.0f;
      const Float4 one = {1.0f, 1.0f, 1.0f, 1.0f};
      // Empty pixels get z = 1: their texels are finite (and unused: "nothing" has no texture).
      const Float4 z = one / reinterpret_cast<Float4>((reinterpret_cast<Int4>(iz) & ~empty) |
                                                      (reinterpret_cast<Int4>(one) & empty));
      const Int4 in_range = (z >= min_depth) & (z <= max_depth) & ~empty;
      const Float4 z_out = reinterpret_cast<Float4>(reinterpret_cast<Int4>(z) & in_range);
      std::memcpy(depth + x0, &z_out, sizeof(z_out));
      const float xf = static_cast<float>(x0);
      const Float4 xs = Float4{xf, xf + 1, xf + 2, xf + 3};
      // Texel coordinates of the hit point (positive: see kNoiseOffsetM), truncated.
      const Int4 u = __builtin_convertvector(ox + z * (rx + dxx * xs), Int4) & kMask;
      const Int4 v = __builtin_convertvector(oy + z * (ry + dxy * xs), Int4) & kMask;
      const Int4 w = __builtin_convertvector(oz + z * (rz + dxz * xs), Int4) & kMask;
      // Noise texel index per texture axis (the plane across it); axis 3 reads the zero gain at the end.
      const Int4 texel_of[4] = {v | w * kNoiseSize, u | w * kNoiseSize, u | v * kNoiseSize,
                                Int4{} + kNoiseSize * kNoiseSize};
      // Each pixel's Shade as four 32-bit words (red, blue, instance id, class id | green << 16),
      // transposed into one vector per word.
      Int4 rows[4];
      for (int k = 0; k < 4; ++k) std::memcpy(&rows[k], &shades[idrow[x0 + k]], sizeof(Int4));
      const Int4 t0 = __builtin_shufflevector(rows[0], rows[1], 0, 4, 1, 5);  // red0 red1 blue0 blue1
      const Int4 t1 = __builtin_shufflevector(rows[2], rows[3], 0, 4, 1, 5);
      const Int4 t2 = __builtin_shufflevector(rows[0], rows[1], 2, 6, 3, 7);  // inst0 inst1 cg0 cg1
      const Int4 t3 = __builtin_shufflevector(rows[2], rows[3], 2, 6, 3, 7);
      const Int4 red = __builtin_shufflevector(t0, t1, 0, 1, 4, 5);
      const Int4 blue = __builtin_shufflevector(t0, t1, 2, 3, 6, 7);
      const Int4 instance = __builtin_shufflevector(t2, t3, 0, 1, 4, 5);
      const Int4 class_green = __builtin_shufflevector(t2, t3, 2, 3, 6, 7);
      const Int4 axis = {axes[idrow[x0]], axes[idrow[x0 + 1]], axes[idrow[x0 + 2]], axes[idrow[x0 + 3]]};
      const Int4 texel = (texel_of[0] & (axis == 0)) | (texel_of[1] & (axis == 1)) | (texel_of[2] & (axis == 2)) |
                         (texel_of[3] & (axis == 3));
      const Int4 gain = 256 + Int4{noise_gain[texel[0]], noise_gain[texel[1]], noise_gain[texel[2]],
                                   noise_gain[texel[3]]};
      // Channel x gain < 2^25 (see kMaxChannel): exact in 32 bits, rounded to a byte.
      const Int4 r8 = (red * gain + (1 << 15)) >> 16;
      const Int4 g8 = (((class_green >> 16) & 0xffff) * gain + (1 << 15)) >> 16;
      const Int4 b8 = (blue * gain + (1 << 15)) >> 16;
      const Int4 rgb4 = r8 | g8 << 8 | b8 << 16;
      std::memcpy(inst + x0, &instance, sizeof(instance));
      uint32_t packed[4];  // RGB in the low 3 bytes
      for (int k = 0; k < 4; ++k) {
        packed[k] = static_cast<uint32_t>(rgb4[k]);
        cls[x0 + k] = static_cast<uint16_t>(class_green[k]);
      }
      const uint64_t first = packed[0] | uint64_t{packed[1]} << 24 | uint64_t{packed[2]} << 48;
      const uint32_t last = packed[2] >> 16 | packed[3] << 8;
      std::memcpy(rgb + 3 * x0, &first, 8);
      std::memcpy(rgb + 3 * x0 + 8, &last, 4);
    }
    const size_t row = static_cast<size_t>(ty0 + y) * frame.width + tx0;
    CopyOut(out->rgb.data() + 3 * row, rgb, 3 * tw);
    CopyOut(out->depth_m.data() + row, depth, sizeof(float) * tw);
    CopyOut(out->class_id.data() + row, cls, sizeof(uint16_t) * tw);
    CopyOut(out->instance_id.data() + row, inst, sizeof(uint32_t) * tw);
  }
}

void CpuRasterizer::Impl::Render(const PinholeCamera& camera, RenderTargets* out) {
  const bool valid = camera.width_px > 0 && camera.height_px > 0 && camera.hfov_rad > 0 && camera.hfov_rad < kPi;
  out->width_px = valid ? camera.width_px : 0;
  out->height_px = valid ? camera.height_px : 0;
  const size_t pixels = static_cast<size_t>(out->width_px) * out->height_px;
  out->rgb.resize(3 * pixels);
  out->depth_m.resize(pixels);
  out->class_id.resize(pixels);
  out->instance_id.resize(pixels);
  if (!valid) return;

  Frame frame;
  frame.width = camera.width_px;
  frame.height = camera.height_px;
  frame.f = static_cast<float>(camera.focal_px());
  frame.cx = 0.5f * frame.width;
  frame.cy = 0.5f * frame.height;
  frame.near = static_cast<float>(std::max(camera.near_clip_m, 1e-4));
  const Eigen::Isometry3d camera_from_world = camera.world_from_camera.inverse();
  frame.camera_from_world_r = camera_from_world.linear().cast<float>();
  frame.camera_from_world_t = camera_from_world.translation().cast<float>();
  frame.camera_position = camera.world_from_camera.translation().cast<float>();
  frame.tiles_x = (frame.width + kTileW - 1) / kTileW;
  frame.tiles_y = (frame.height + kTileH - 1) / kTileH;

  // Clusters whose box meets the view frustum (world-space planes through the camera centre, plus near).
  const Eigen::Matrix3f world_r = frame.camera_from_world_r.transpose();
  const float w = frame.width, h = frame.height, f = frame.f;
  Eigen::Vector3f planes[5] = {{f, 0, frame.cx}, {-f, 0, w - frame.cx}, {0, f, frame.cy}, {0, -f, h - frame.cy},
                               {0, 0, 1}};
  float offsets[5];
  for (int s = 0; s < 5; ++s) {
    planes[s] = world_r * planes[s];  // camera-space normal to world
    offsets[s] = -planes[s].dot(frame.camera_position) - (s == 4 ? frame.near : 0.0f);
  }
  visible_clusters.clear();
  for (size_t c = 0; c < cluster_bounds.size(); ++c) {
    const auto& [lo, hi] = cluster_bounds[c];
    bool outside = false;
    for (int s = 0; s < 5 && !outside; ++s) {
      float best = offsets[s];  // the plane's value at the box corner farthest along its normal
      for (int k = 0; k < 3; ++k) best += planes[s][k] * (planes[s][k] > 0 ? hi[k] : lo[k]);
      outside = best < 0;
    }
    if (!outside) visible_clusters.push_back(static_cast<uint32_t>(c));
  }
  // Nearest clusters first (distance from the camera to the box, ties by index), for the tiles' early
  // rejection; the order is a function of the camera alone.
  cluster_distance.resize(cluster_bounds.size());
  for (const uint32_t c : visible_clusters) {
    const auto& [lo, hi] = cluster_bounds[c];
    cluster_distance[c] = (frame.camera_position.cwiseMax(lo).cwiseMin(hi) - frame.camera_position).squaredNorm();
  }
  std::sort(visible_clusters.begin(), visible_clusters.end(), [&](uint32_t a, uint32_t b) {
    return std::pair(cluster_distance[a], a) < std::pair(cluster_distance[b], b);
  });

  // Chunks are contiguous runs of clusters in order, so every tile sees its triangles in mesh order
  // whatever thread prepared them: ties in depth resolve the same way for any thread count.
  const int threads = pool.threads();
  const size_t chunk_count = threads == 1 ? 1 : std::min<size_t>(4 * threads, std::max<size_t>(1, visible_clusters.size()));
  chunks.resize(chunk_count);
  pool.Run(static_cast<int>(chunk_count), [&](int c, int) {
    const size_t n = visible_clusters.size();
    Prepare(frame, n * c / chunk_count, n * (c + 1) / chunk_count, &chunks[c]);
  });
  pool.Run(frame.tiles_x * frame.tiles_y, [&](int tile, int thread) { DrawTile(frame, tile, thread, camera, out); });
}

CpuRasterizer::CpuRasterizer(const WorldMesh& mesh, RasterizerOptions options)
    : impl_(std::make_unique<Impl>(mesh, options)) {}

CpuRasterizer::~CpuRasterizer() = default;

void CpuRasterizer::Render(const PinholeCamera& camera, RenderTargets* out) { impl_->Render(camera, out); }

}  // namespace sitenav::sim
