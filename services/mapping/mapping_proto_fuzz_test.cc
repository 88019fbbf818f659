// Random depth buffers, intrinsics and poses through the frame decoding of IntegrateDepth: every input
// gives a scan or INVALID_ARGUMENT, never a crash or another code.
#include <cmath>
#include <limits>
#include <random>

#include "common/image_proto.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "services/mapping/mapping_proto.h"

namespace sitenav::mapping {
namespace {

double RandomNumber(std::mt19937& rng) {
  switch (rng() % 8) {
    case 0: return std::numeric_limits<double>::quiet_NaN();
    case 1: return std::numeric_limits<double>::infinity();
    case 2: return 0.0;
    case 3: return -static_cast<double>(rng() % 1000);
    default: return std::uniform_real_distribution<double>(0.1, 700.0)(rng);
  }
}

v1::CameraFrame RandomFrame(std::mt19937& rng) {
  v1::CameraFrame frame;
  const uint32_t w = rng() % 5 == 0 ? rng() % 20000 : 1 + rng() % 48;
  const uint32_t h = rng() % 5 == 0 ? rng() % 20000 : 1 + rng() % 48;
  v1::CameraIntrinsics* k = frame.mutable_intrinsics();
  k->set_width_px(rng() % 4 == 0 ? rng() % 64 : w);
  k->set_height_px(rng() % 4 == 0 ? rng() % 64 : h);
  // Mostly sane intrinsics, so that the decoding behind the checks gets exercised too.
  k->set_fx_px(rng() % 4 == 0 ? RandomNumber(rng) : 40.0);
  k->set_fy_px(rng() % 4 == 0 ? RandomNumber(rng) : 40.0);
  k->set_cx_px(rng() % 4 == 0 ? RandomNumber(rng) : w / 2.0);
  k->set_cy_px(rng() % 4 == 0 ? RandomNumber(rng) : h / 2.0);
  v1::Image* depth = frame.mutable_depth();
  // Half the time a depth encoding, else any value (including ones no encoding has).
  const v1::ImageEncoding depth_encodings[] = {v1::IMAGE_ENCODING_DEPTH_U16_MM, v1::IMAGE_ENCODING_DEPTH_F32_M};
  depth->set_encoding(rng() % 2 ? depth_encodings[rng() % 2] : static_cast<v1::ImageEncoding>(rng() % 11));
  depth->set_width_px(w);
  depth->set_height_px(h);
  size_t bytes = 0;
  switch (rng() % 4) {
    case 0: bytes = size_t{w} * h * (depth->encoding() == v1::IMAGE_ENCODING_DEPTH_F32_M ? 4 : 2); break;
    case 1: bytes = size_t{w} * h * 4; break;
    case 2: bytes = rng() % 4096; break;
    default: bytes = 0;
  }
  bytes = std::min<size_t>(bytes, 1 << 20);
  std::string data(bytes, '\0');
  for (char& c : data) c = static_cast<char>(rng());
  if (rng() % 6 == 0 && w <= 48 && h <= 48) {
    // A real 16-bit PNG, sometimes truncated or with flipped bytes.
    cv::Mat mm(static_cast<int>(h), static_cast<int>(w), CV_16UC1);
    cv::randu(mm, 0, 65535);
    auto png = MatToImage(mm, v1::IMAGE_ENCODING_PNG);
    if (png.ok()) {
      data = png->data();
      if (rng() % 2) data.resize(rng() % (data.size() + 1));
      if (!data.empty() && rng() % 2) data[rng() % data.size()] ^= static_cast<char>(1 + rng() % 255);
      depth->set_encoding(v1::IMAGE_ENCODING_PNG);
    }
  }
  depth->set_data(data);
  v1::Pose3* pose = frame.mutable_camera_pose();
  pose->mutable_position()->set_x_m(rng() % 7 == 0 ? RandomNumber(rng) : 1.0);
  pose->mutable_orientation()->set_w(rng() % 7 == 0 ? RandomNumber(rng) : 1.0);
  pose->mutable_orientation()->set_z(rng() % 7 == 0 ? RandomNumber(rng) : 0.0);
  return frame;
}

TEST(MappingProtoFuzzTest, RandomDepthBuffersNeverCrash) {
  std::mt19937 rng(20240607);
  int ok = 0, invalid = 0;
  for (int iteration = 0; iteration < 3000; ++iteration) {
    const v1::CameraFrame frame = RandomFrame(rng);
    DepthFilter filter;
    filter.max_range_m = 1.0 + rng() % 10;
    absl::StatusOr<Scan> scan = ScanFromFrame(frame, filter);
    if (scan.ok()) {
      ++ok;
      const uint64_t pixels = uint64_t{frame.intrinsics().width_px()} * frame.intrinsics().height_px();
      EXPECT_EQ(scan->points.size() + scan->invalid_pixels + scan->dropped_by_range + scan->dropped_by_height, pixels);
      for (size_t i = 0; i < scan->points.size(); ++i) ASSERT_TRUE(std::isfinite(scan->points[i].x()));
    } else {
      ++invalid;
      ASSERT_EQ(scan.status().code(), absl::StatusCode::kInvalidArgument) << scan.status();
      EXPECT_NE(scan.status().message().find("frame."), std::string::npos) << scan.status();
    }
  }
  // Both outcomes occur, so the generator reaches past the first checks.
  EXPECT_GT(ok, 20);
  EXPECT_GT(invalid, 1000);
}

}  // namespace
}  // namespace sitenav::mapping
