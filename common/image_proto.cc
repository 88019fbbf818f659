#include "common/image_proto.h"

#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav {
namespace {

// Matrix type of a raw encoding, or -1.
int RawType(v1::ImageEncoding encoding) {
  switch (encoding) {
    case v1::IMAGE_ENCODING_RGB8: return CV_8UC3;
    case v1::IMAGE_ENCODING_MONO8: return CV_8UC1;
    case v1::IMAGE_ENCODING_DEPTH_U16_MM: return CV_16UC1;
    case v1::IMAGE_ENCODING_DEPTH_F32_M: return CV_32FC1;
    case v1::IMAGE_ENCODING_LABEL_U16: return CV_16UC1;
    case v1::IMAGE_ENCODING_LABEL_U32: return CV_32SC1;
    default: return -1;
  }
}

absl::Status Invalid(std::string_view field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": ", what));
}

}  // namespace

absl::StatusOr<cv::Mat> ImageToMat(const v1::Image& image, std::string_view field) {
  const v1::ImageEncoding encoding = image.encoding();
  const uint32_t width = image.width_px();
  const uint32_t height = image.height_px();
  if (width > kMaxImageSidePx || height > kMaxImageSidePx) {
    return Invalid(field, absl::StrCat(width, "x", height, " px is larger than ", kMaxImageSidePx, " px a side"));
  }
  if (encoding == v1::IMAGE_ENCODING_PNG || encoding == v1::IMAGE_ENCODING_JPEG) {
    if (image.data().empty()) return Invalid(field, "data is empty");
    cv::Mat bytes(1, static_cast<int>(image.data().size()), CV_8UC1, const_cast<char*>(image.data().data()));
    cv::Mat decoded;
    try {
      decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      return Invalid(field, absl::StrCat("cannot decode ", v1::ImageEncoding_Name(encoding), ": ", e.what()));
    }
    if (decoded.empty()) return Invalid(field, absl::StrCat("data is not a valid ", v1::ImageEncoding_Name(encoding)));
    if (static_cast<uint32_t>(decoded.cols) > kMaxImageSidePx || static_cast<uint32_t>(decoded.rows) > kMaxImageSidePx) {
      return Invalid(field, absl::StrCat("decoded ", decoded.cols, "x", decoded.rows, " px is larger than ",
                                         kMaxImageSidePx, " px a side"));
    }
    if (decoded.type() == CV_8UC4) cv::cvtColor(decoded, decoded, cv::COLOR_BGRA2BGR);
    if ((width != 0 && static_cast<uint32_t>(decoded.cols) != width) ||
        (height != 0 && static_cast<uint32_t>(decoded.rows) != height)) {
      return Invalid(field, absl::StrCat("decoded ", decoded.cols, "x", decoded.rows, " px but width_px x height_px say ",
                                         width, "x", height));
    }
    return decoded;
  }
  const int type = RawType(encoding);
  if (type < 0) return Invalid(field, absl::StrCat("encoding ", v1::ImageEncoding_Name(encoding), " is not supported"));
  if (width == 0 || height == 0) return Invalid(field, "width_px and height_px must be positive for raw images");
  const size_t expected = static_cast<size_t>(width) * height * CV_ELEM_SIZE(type);
  if (image.data().size() != expected) {
    return Invalid(field, absl::StrCat("data holds ", image.data().size(), " bytes; ", width, "x", height, " ",
                                       v1::ImageEncoding_Name(encoding), " needs ", expected));
  }
  cv::Mat mat(static_cast<int>(height), static_cast<int>(width), type);
  std::memcpy(mat.data, image.data().data(), expected);
  if (encoding == v1::IMAGE_ENCODING_RGB8) cv::cvtColor(mat, mat, cv::COLOR_RGB2BGR);
  return mat;
}

absl::StatusOr<v1::Image> MatToImage(const cv::Mat& mat, v1::ImageEncoding encoding, int jpeg_quality) {
  if (mat.empty()) return absl::InvalidArgumentError("image: matrix is empty");
  v1::Image image;
  image.set_encoding(encoding);
  image.set_width_px(static_cast<uint32_t>(mat.cols));
  image.set_height_px(static_cast<uint32_t>(mat.rows));
  if (encoding == v1::IMAGE_ENCODING_PNG || encoding == v1::IMAGE_ENCODING_JPEG) {
    const bool png = encoding == v1::IMAGE_ENCODING_PNG;
    const int type = mat.type();
    const bool ok_type = type == CV_8UC1 || type == CV_8UC3 || (png && type == CV_16UC1);
    if (!ok_type) {
      return absl::InvalidArgumentError(absl::StrCat("image: matrix type ", cv::typeToString(type), " cannot be stored as ",
                                                     v1::ImageEncoding_Name(encoding)));
    }
    if (jpeg_quality < 0 || jpeg_quality > 100) {
      return absl::InvalidArgumentError(absl::StrCat("jpeg_quality: ", jpeg_quality, " is outside [0, 100]"));
    }
    std::vector<uchar> bytes;
    std::vector<int> params;
    if (!png) params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
    if (!cv::imencode(png ? ".png" : ".jpg", mat, bytes, params)) {
      return absl::InternalError(absl::StrCat("image: ", v1::ImageEncoding_Name(encoding), " encoding failed"));
    }
    image.set_data(bytes.data(), bytes.size());
    return image;
  }
  const int type = RawType(encoding);
  if (type < 0) {
    return absl::InvalidArgumentError(absl::StrCat("encoding ", v1::ImageEncoding_Name(encoding), " is not supported"));
  }
  if (mat.type() != type) {
    return absl::InvalidArgumentError(absl::StrCat("image: matrix type ", cv::typeToString(mat.type()), " does not match ",
                                                   v1::ImageEncoding_Name(encoding), " (", cv::typeToString(type), ")"));
  }
  cv::Mat raw = mat;
  if (encoding == v1::IMAGE_ENCODING_RGB8) cv::cvtColor(mat, raw, cv::COLOR_BGR2RGB);
  if (!raw.isContinuous()) raw = raw.clone();
  image.set_data(raw.data, raw.total() * raw.elemSize());
  return image;
}

absl::StatusOr<cv::Mat> DepthToMetres(const v1::Image& image, std::string_view field) {
  const v1::ImageEncoding encoding = image.encoding();
  if (encoding != v1::IMAGE_ENCODING_DEPTH_U16_MM && encoding != v1::IMAGE_ENCODING_DEPTH_F32_M &&
      encoding != v1::IMAGE_ENCODING_PNG) {
    return Invalid(field, absl::StrCat("encoding ", v1::ImageEncoding_Name(encoding),
                                       " is not a depth encoding (DEPTH_U16_MM, DEPTH_F32_M or 16-bit PNG)"));
  }
  auto mat = ImageToMat(image, field);
  if (!mat.ok()) return mat.status();
  cv::Mat metres;
  if (mat->type() == CV_16UC1) {
    mat->convertTo(metres, CV_32FC1, 0.001);
  } else if (mat->type() == CV_32FC1) {
    metres = *mat;
    // NaN and infinite values mean "no return", as 0 does.
    metres.forEach<float>([](float& v, const int*) {
      if (!std::isfinite(v) || v < 0) v = 0.0f;
    });
  } else {
    return Invalid(field, absl::StrCat("PNG depth must be 16-bit grey in millimetres, got ", cv::typeToString(mat->type())));
  }
  return metres;
}

}  // namespace sitenav
