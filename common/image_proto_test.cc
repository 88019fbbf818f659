#include "common/image_proto.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"

namespace sitenav {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

v1::Image RawImage(v1::ImageEncoding encoding, uint32_t width, uint32_t height, std::string data) {
  v1::Image image;
  image.set_encoding(encoding);
  image.set_width_px(width);
  image.set_height_px(height);
  image.set_data(std::move(data));
  return image;
}

template <typename T>
std::string BytesOf(const std::vector<T>& values) {
  return std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
}

cv::Mat RandomMat(int rows, int cols, int type, unsigned seed) {
  cv::Mat mat(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(mat, cv::RNG::UNIFORM, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
  return mat;
}

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

void ExpectInvalid(const absl::Status& status, const std::string& field, const std::string& problem) {
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_THAT(std::string(status.message()), StartsWith(field + ":")) << status;
  EXPECT_THAT(std::string(status.message()), HasSubstr(problem)) << status;
}

// Raw RGB8 is R,G,B in memory; the Mat is OpenCV's BGR; encoding it again gives back the same bytes.
TEST(ImageProtoTest, Rgb8BecomesBgrMatAndBackByteExact) {
  // 3x2 pixels, each with distinct R, G and B.
  std::string data;
  for (int i = 0; i < 6; ++i) {
    for (int channel = 1; channel <= 3; ++channel) data += static_cast<char>(10 * i + channel);
  }
  auto mat = ImageToMat(RawImage(v1::IMAGE_ENCODING_RGB8, 3, 2, data));
  ASSERT_TRUE(mat.ok()) << mat.status();
  ASSERT_EQ(mat->type(), CV_8UC3);
  ASSERT_EQ(mat->cols, 3);
  ASSERT_EQ(mat->rows, 2);
  const cv::Vec3b pixel = mat->at<cv::Vec3b>(1, 2);  // pixel index 5: R=51, G=52, B=53
  EXPECT_EQ(pixel[0], 53);
  EXPECT_EQ(pixel[1], 52);
  EXPECT_EQ(pixel[2], 51);

  auto image = MatToImage(*mat, v1::IMAGE_ENCODING_RGB8);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width_px(), 3u);
  EXPECT_EQ(image->height_px(), 2u);
  EXPECT_EQ(image->data(), data);
}

// MONO8 bytes are the Mat's bytes, in both directions; a non-continuous ROI is encoded compactly.
TEST(ImageProtoTest, Mono8RoundTrip) {
  const cv::Mat grey = RandomMat(5, 7, CV_8UC1, 1);
  auto image = MatToImage(grey, v1::IMAGE_ENCODING_MONO8);
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->data().size(), 35u);
  EXPECT_EQ(static_cast<uint8_t>(image->data()[7 + 3]), grey.at<uint8_t>(1, 3));
  auto back = ImageToMat(*image);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(SameBytes(*back, grey));

  const cv::Mat roi = grey(cv::Rect(1, 1, 4, 3));  // rows are not contiguous
  auto roi_image = MatToImage(roi, v1::IMAGE_ENCODING_MONO8);
  ASSERT_TRUE(roi_image.ok());
  auto roi_back = ImageToMat(*roi_image);
  ASSERT_TRUE(roi_back.ok());
  EXPECT_TRUE(SameBytes(*roi_back, roi.clone()));
}

// DEPTH_U16_MM little-endian millimetres become metres; 0 stays "no return".
TEST(ImageProtoTest, DepthU16MillimetresToMetres) {
  const std::string data = {'\xD2', '\x04', '\x00', '\x00', '\xFF', '\xFF'};  // 1234, 0, 65535 mm
  const v1::Image image = RawImage(v1::IMAGE_ENCODING_DEPTH_U16_MM, 3, 1, data);
  auto raw = ImageToMat(image);
  ASSERT_TRUE(raw.ok());
  EXPECT_EQ(raw->type(), CV_16UC1);
  EXPECT_EQ(raw->at<uint16_t>(0, 0), 1234);
  auto metres = DepthToMetres(image);
  ASSERT_TRUE(metres.ok()) << metres.status();
  ASSERT_EQ(metres->type(), CV_32FC1);
  EXPECT_NEAR(metres->at<float>(0, 0), 1.234f, 1e-6);
  EXPECT_EQ(metres->at<float>(0, 1), 0.0f);
  EXPECT_NEAR(metres->at<float>(0, 2), 65.535f, 1e-4);
}

// DEPTH_F32_M keeps valid metres and maps NaN, infinities and negatives to 0.
TEST(ImageProtoTest, DepthF32InvalidValuesBecomeZero) {
  const std::vector<float> values = {1.5f, std::numeric_limits<float>::quiet_NaN(),
                                     std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                                     -2.0f, 0.0f, 12.25f, 0.001f};
  auto metres = DepthToMetres(RawImage(v1::IMAGE_ENCODING_DEPTH_F32_M, 4, 2, BytesOf(values)));
  ASSERT_TRUE(metres.ok()) << metres.status();
  const std::vector<float> expected = {1.5f, 0, 0, 0, 0, 0, 12.25f, 0.001f};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(metres->at<float>(i / 4, i % 4), expected[i]) << "pixel " << i;
}

// Label ids survive byte-exact, including the largest values of each width.
TEST(ImageProtoTest, LabelU16AndU32RoundTrip) {
  const std::vector<uint16_t> labels16 = {0, 1, 300, 65535, 42, 7};
  auto mat16 = ImageToMat(RawImage(v1::IMAGE_ENCODING_LABEL_U16, 2, 3, BytesOf(labels16)));
  ASSERT_TRUE(mat16.ok());
  EXPECT_EQ(mat16->type(), CV_16UC1);
  EXPECT_EQ(mat16->at<uint16_t>(1, 1), 65535);
  auto image16 = MatToImage(*mat16, v1::IMAGE_ENCODING_LABEL_U16);
  ASSERT_TRUE(image16.ok());
  EXPECT_EQ(image16->data(), BytesOf(labels16));

  const std::vector<uint32_t> labels32 = {0, 70000, 0xFFFFFFFFu, 123456789};
  auto mat32 = ImageToMat(RawImage(v1::IMAGE_ENCODING_LABEL_U32, 4, 1, BytesOf(labels32)));
  ASSERT_TRUE(mat32.ok());
  EXPECT_EQ(mat32->type(), CV_32SC1);
  EXPECT_EQ(static_cast<uint32_t>(mat32->at<int32_t>(0, 3)), 123456789u);
  auto image32 = MatToImage(*mat32, v1::IMAGE_ENCODING_LABEL_U32);
  ASSERT_TRUE(image32.ok());
  EXPECT_EQ(image32->data(), BytesOf(labels32));
}

// PNG is lossless for 8-bit colour, 8-bit grey and 16-bit depth; a 16-bit PNG is depth in millimetres.
TEST(ImageProtoTest, PngRoundTripIsLossless) {
  for (int type : {CV_8UC3, CV_8UC1, CV_16UC1}) {
    const cv::Mat mat = RandomMat(17, 23, type, 7 + type);
    auto png = MatToImage(mat, v1::IMAGE_ENCODING_PNG);
    ASSERT_TRUE(png.ok()) << png.status();
    EXPECT_EQ(png->encoding(), v1::IMAGE_ENCODING_PNG);
    EXPECT_EQ(png->width_px(), 23u);
    EXPECT_EQ(png->height_px(), 17u);
    EXPECT_EQ(png->data().substr(1, 3), "PNG");
    auto back = ImageToMat(*png);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_TRUE(SameBytes(*back, mat)) << cv::typeToString(type);
  }

  cv::Mat depth_mm(2, 2, CV_16UC1);
  depth_mm.at<uint16_t>(0, 0) = 1234;
  depth_mm.at<uint16_t>(0, 1) = 0;
  depth_mm.at<uint16_t>(1, 0) = 500;
  depth_mm.at<uint16_t>(1, 1) = 40000;
  auto png = MatToImage(depth_mm, v1::IMAGE_ENCODING_PNG);
  ASSERT_TRUE(png.ok());
  auto metres = DepthToMetres(*png);
  ASSERT_TRUE(metres.ok()) << metres.status();
  EXPECT_NEAR(metres->at<float>(0, 0), 1.234f, 1e-6);
  EXPECT_EQ(metres->at<float>(0, 1), 0.0f);
  EXPECT_NEAR(metres->at<float>(1, 0), 0.5f, 1e-6);
  EXPECT_NEAR(metres->at<float>(1, 1), 40.0f, 1e-5);

  // An 8-bit PNG is not depth.
  auto grey_png = MatToImage(RandomMat(2, 2, CV_8UC1, 3), v1::IMAGE_ENCODING_PNG);
  ASSERT_TRUE(grey_png.ok());
  ExpectInvalid(DepthToMetres(*grey_png).status(), "depth", "16-bit");
}

// JPEG is lossy but close on a smooth image; it keeps size and type.
TEST(ImageProtoTest, JpegRoundTripIsClose) {
  cv::Mat bgr(48, 64, CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(4 * x, 5 * y, 128);
  }
  auto jpeg = MatToImage(bgr, v1::IMAGE_ENCODING_JPEG, 95);
  ASSERT_TRUE(jpeg.ok()) << jpeg.status();
  EXPECT_EQ(static_cast<uint8_t>(jpeg->data()[0]), 0xFF);  // SOI marker
  EXPECT_EQ(static_cast<uint8_t>(jpeg->data()[1]), 0xD8);
  auto back = ImageToMat(*jpeg);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->type(), CV_8UC3);
  ASSERT_EQ(back->size(), bgr.size());
  const double mean_abs_error = cv::norm(*back, bgr, cv::NORM_L1) / static_cast<double>(bgr.total() * 3);
  EXPECT_LT(mean_abs_error, 3.0);
  EXPECT_NE(cv::norm(bgr, cv::Mat::zeros(bgr.size(), bgr.type()), cv::NORM_L1), 0.0);  // not trivially equal
}

// Each inconsistency is INVALID_ARGUMENT with the field name first and the problem in words.
TEST(ImageProtoTest, ErrorsNameTheFieldAndTheProblem) {
  ExpectInvalid(ImageToMat(RawImage(v1::IMAGE_ENCODING_RGB8, 2, 2, std::string(11, 'x')), "request.rgb").status(),
                "request.rgb", "data holds 11 bytes");
  ExpectInvalid(ImageToMat(RawImage(v1::IMAGE_ENCODING_MONO8, 0, 4, "")).status(), "image", "width_px");
  ExpectInvalid(ImageToMat(RawImage(v1::IMAGE_ENCODING_MONO8, kMaxImageSidePx + 1, 1, "")).status(), "image",
                "larger than");
  ExpectInvalid(ImageToMat(RawImage(v1::IMAGE_ENCODING_PNG, 0, 0, "definitely not a png")).status(), "image",
                "not a valid IMAGE_ENCODING_PNG");
  ExpectInvalid(ImageToMat(RawImage(v1::IMAGE_ENCODING_PNG, 0, 0, "")).status(), "image", "empty");
  ExpectInvalid(ImageToMat(RawImage(v1::IMAGE_ENCODING_UNSPECIFIED, 1, 1, "x")).status(), "image", "not supported");
  ExpectInvalid(DepthToMetres(RawImage(v1::IMAGE_ENCODING_RGB8, 1, 1, "abc"), "req.depth").status(), "req.depth",
                "not a depth encoding");

  // A PNG whose pixels disagree with width_px / height_px.
  auto png = MatToImage(RandomMat(4, 6, CV_8UC1, 5), v1::IMAGE_ENCODING_PNG);
  ASSERT_TRUE(png.ok());
  png->set_width_px(5);
  ExpectInvalid(ImageToMat(*png, "frame").status(), "frame", "decoded 6x4 px");
  png->set_width_px(6);
  png->set_height_px(5);
  ExpectInvalid(ImageToMat(*png, "frame").status(), "frame", "decoded 6x4 px");

  // Encoding side.
  const cv::Mat grey = RandomMat(2, 2, CV_8UC1, 9);
  ExpectInvalid(MatToImage(grey, v1::IMAGE_ENCODING_RGB8).status(), "image", "does not match");
  ExpectInvalid(MatToImage(grey, v1::IMAGE_ENCODING_DEPTH_U16_MM).status(), "image", "does not match");
  EXPECT_EQ(MatToImage(grey, v1::IMAGE_ENCODING_UNSPECIFIED).status().code(), absl::StatusCode::kInvalidArgument);
  ExpectInvalid(MatToImage(grey, v1::IMAGE_ENCODING_JPEG, 101).status(), "jpeg_quality", "101");
  ExpectInvalid(MatToImage(grey, v1::IMAGE_ENCODING_JPEG, -1).status(), "jpeg_quality", "-1");
  ExpectInvalid(MatToImage(RandomMat(2, 2, CV_16UC1, 1), v1::IMAGE_ENCODING_JPEG).status(), "image",
                "cannot be stored");
  ExpectInvalid(MatToImage(cv::Mat(), v1::IMAGE_ENCODING_PNG).status(), "image", "empty");
}

// Random messages (any encoding value, sizes, bytes, sometimes a real PNG header or a truncated PNG) never
// crash: each call returns a status, and an OK matrix has the size the message declares.
TEST(ImageProtoTest, FuzzedImagesReturnStatusesNeverCrash) {
  std::mt19937 rng(12345);
  auto uniform = [&rng](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  auto valid_png = MatToImage(RandomMat(9, 11, CV_16UC1, 2), v1::IMAGE_ENCODING_PNG);
  ASSERT_TRUE(valid_png.ok());
  const std::string png_signature = "\x89PNG\r\n\x1a\n";
  int ok_count = 0;
  for (int i = 0; i < 2000; ++i) {
    v1::Image image;
    image.set_encoding(static_cast<v1::ImageEncoding>(uniform(-2, 10)));
    const int side_kind = uniform(0, 9);
    image.set_width_px(side_kind == 0 ? kMaxImageSidePx + uniform(0, 5) : uniform(0, 12));
    image.set_height_px(side_kind == 1 ? 0xFFFFFFFFu : uniform(0, 12));
    std::string data;
    switch (uniform(0, 3)) {
      case 0: data = valid_png->data().substr(0, uniform(0, valid_png->data().size())); break;
      case 1: data = png_signature; break;
      case 2: {  // exactly the raw size the header implies, for a chance of OK
        const size_t bytes_per_pixel = static_cast<size_t>(uniform(1, 4));
        const size_t pixels = static_cast<size_t>(image.width_px()) * image.height_px();
        data.resize(std::min<size_t>(pixels * bytes_per_pixel, 4096));
        break;
      }
      default: break;
    }
    const int extra = uniform(0, 64);
    for (int b = 0; b < extra; ++b) data += static_cast<char>(uniform(0, 255));
    image.set_data(data);

    const absl::StatusOr<cv::Mat> mat = ImageToMat(image);
    if (mat.ok()) {
      ++ok_count;
      ASSERT_FALSE(mat->empty()) << "iteration " << i;
      if (image.width_px() != 0) {
        EXPECT_EQ(static_cast<uint32_t>(mat->cols), image.width_px()) << "iteration " << i;
      }
      if (image.height_px() != 0) {
        EXPECT_EQ(static_cast<uint32_t>(mat->rows), image.height_px()) << "iteration " << i;
      }
    } else {
      EXPECT_EQ(mat.status().code(), absl::StatusCode::kInvalidArgument) << mat.status();
    }
    const absl::StatusOr<cv::Mat> depth = DepthToMetres(image);
    if (depth.ok()) {
      EXPECT_EQ(depth->type(), CV_32FC1);
      ASSERT_TRUE(mat.ok()) << "DepthToMetres accepted what ImageToMat rejected, iteration " << i;
      EXPECT_EQ(depth->size(), mat->size());
    } else {
      EXPECT_EQ(depth.status().code(), absl::StatusCode::kInvalidArgument) << depth.status();
    }
  }
  EXPECT_GT(ok_count, 0);  // the loop reaches the decoding paths, not just the early checks
}

}  // namespace
}  // namespace sitenav
