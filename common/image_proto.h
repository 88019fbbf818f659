// Conversions between OpenCV matrices and sitenav.v1.Image (proto/sitenav/v1/image.proto); the one
// image codec path in SiteNav.
//
// Matrices follow OpenCV's conventions: colour is CV_8UC3 in BGR order, grey CV_8UC1, depth in
// millimetres CV_16UC1, depth in metres CV_32FC1, labels CV_16UC1 or CV_32SC1.
//
//   SITENAV_ASSIGN_OR_RETURN(cv::Mat depth_m, DepthToMetres(request.depth()));
//   SITENAV_ASSIGN_OR_RETURN(v1::Image png, MatToImage(rgb, v1::IMAGE_ENCODING_PNG));
#ifndef SITENAV_COMMON_IMAGE_PROTO_H_
#define SITENAV_COMMON_IMAGE_PROTO_H_

#include <string_view>

#include "absl/status/statusor.h"
#include "sitenav/v1/image.pb.h"

namespace cv {
class Mat;
}  // namespace cv

namespace sitenav {

// Largest width or height accepted, in pixels.
inline constexpr uint32_t kMaxImageSidePx = 16384;

// Decodes `image` (raw or PNG/JPEG) into a matrix of the type its encoding implies. INVALID_ARGUMENT
// naming `field` when the size, encoding or data is inconsistent.
absl::StatusOr<cv::Mat> ImageToMat(const v1::Image& image, std::string_view field = "image");

// Encodes `mat`: raw encodings need the matching matrix type (RGB8 takes BGR CV_8UC3); PNG takes 8-bit
// grey/BGR or 16-bit grey; JPEG 8-bit grey/BGR (quality 0-100).
absl::StatusOr<v1::Image> MatToImage(const cv::Mat& mat, v1::ImageEncoding encoding, int jpeg_quality = 90);

// Depth in metres (CV_32FC1, 0 where there is no return) from DEPTH_U16_MM, DEPTH_F32_M or a 16-bit PNG
// in millimetres.
absl::StatusOr<cv::Mat> DepthToMetres(const v1::Image& image, std::string_view field = "depth");

}  // namespace sitenav

#endif  // SITENAV_COMMON_IMAGE_PROTO_H_
