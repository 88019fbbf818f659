#include "services/orchestrator/dataset_export.h"

#include <cctype>
#include <cstring>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "common/file.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "opencv2/core.hpp"

namespace sitenav::orchestrator {
namespace {

absl::StatusOr<std::string> RgbPng(const v1::Image& rgb, size_t step) {
  if (rgb.encoding() == v1::IMAGE_ENCODING_PNG) return rgb.data();
  const std::string field = absl::StrCat("steps[", step, "].rgb");
  SITENAV_ASSIGN_OR_RETURN(const cv::Mat mat, ImageToMat(rgb, field));
  SITENAV_ASSIGN_OR_RETURN(const v1::Image png, MatToImage(mat, v1::IMAGE_ENCODING_PNG));
  return png.data();
}

absl::StatusOr<std::string> DepthNpy(const v1::Image& depth, size_t step) {
  SITENAV_ASSIGN_OR_RETURN(cv::Mat metres, DepthToMetres(depth, absl::StrCat("steps[", step, "].depth")));
  if (!metres.isContinuous()) metres = metres.clone();
  return EncodeNpyFloat32(metres.ptr<float>(), static_cast<uint32_t>(metres.rows), static_cast<uint32_t>(metres.cols));
}

absl::Status CreateFolder(const std::filesystem::path& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", error.message()));
  return absl::OkStatus();
}

}  // namespace

std::string DatasetActionName(v1::Action action) {
  std::string name = v1::Action_Name(action);
  if (name.rfind("ACTION_", 0) == 0) name = name.substr(7);
  for (size_t i = 0; i < name.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(name[i]);
    name[i] = name[i] == '_' ? ' ' : static_cast<char>(i == 0 ? std::toupper(c) : std::tolower(c));
  }
  return name;
}

std::string EncodeNpyFloat32(const float* data, uint32_t rows, uint32_t cols) {
  // numpy/lib/format.py, format version 1.0: magic, version, little-endian uint16 header length, then a
  // Python dict literal padded with spaces and ended by '\n' so the data starts at a multiple of 64.
  std::string header = absl::StrCat("{'descr': '<f4', 'fortran_order': False, 'shape': (", rows, ", ", cols, "), }");
  constexpr size_t kPrefix = 10;  // magic (6) + version (2) + header length (2)
  const size_t padded = ((kPrefix + header.size() + 1 + 63) / 64) * 64 - kPrefix;
  header.append(padded - header.size() - 1, ' ');
  header.push_back('\n');
  std::string out("\x93NUMPY\x01\x00", 8);
  out.push_back(static_cast<char>(header.size() & 0xff));
  out.push_back(static_cast<char>(header.size() >> 8));
  out += header;
  const size_t count = static_cast<size_t>(rows) * cols;
  out.reserve(out.size() + 4 * count);
  for (size_t i = 0; i < count; ++i) {
    uint32_t bits;
    std::memcpy(&bits, &data[i], 4);
    for (int b = 0; b < 4; ++b) out.push_back(static_cast<char>((bits >> (8 * b)) & 0xff));
  }
  return out;
}

absl::Status DatasetEpisodeWriter::Add(const RecordedStep& step) {
  const size_t i = actions_.size();
  if (step.action == v1::ACTION_UNSPECIFIED) {
    return absl::InvalidArgumentError(absl::StrCat("steps[", i, "].action: unset"));
  }
  if (i == 0) {
    SITENAV_RETURN_IF_ERROR(CreateFolder(dir_ / "rgbs"));
    SITENAV_RETURN_IF_ERROR(CreateFolder(dir_ / "depths"));
  }
  SITENAV_ASSIGN_OR_RETURN(const std::string png, RgbPng(step.rgb, i));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir_ / "rgbs" / absl::StrCat("rgb_", i, ".png"), png));
  SITENAV_ASSIGN_OR_RETURN(const std::string npy, DepthNpy(step.depth, i));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir_ / "depths" / absl::StrCat("depth_", i, ".npy"), npy));
  actions_.push_back(step.action);
  return absl::OkStatus();
}

absl::Status DatasetEpisodeWriter::Finish(const std::string& instruction) {
  SITENAV_RETURN_IF_ERROR(CreateFolder(dir_ / "rgbs"));
  SITENAV_RETURN_IF_ERROR(CreateFolder(dir_ / "depths"));
  const std::string line = absl::StrReplaceAll(instruction, {{"\r\n", " "}, {"\n", " "}, {"\r", " "}}) + "\n";
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir_ / "instruction.txt", line));
  std::string actions;
  for (v1::Action action : actions_) absl::StrAppend(&actions, DatasetActionName(action), "\n");
  // Last: a folder with actions.txt has all its frames.
  return WriteFileAtomically(dir_ / "actions.txt", actions);
}

absl::Status WriteDatasetEpisode(const std::filesystem::path& episode_dir, const RecordedEpisode& episode) {
  for (size_t i = 0; i < episode.steps.size(); ++i) {
    if (episode.steps[i].action == v1::ACTION_UNSPECIFIED) {
      return absl::InvalidArgumentError(absl::StrCat("steps[", i, "].action: unset"));
    }
  }
  DatasetEpisodeWriter writer(episode_dir);
  for (const RecordedStep& step : episode.steps) SITENAV_RETURN_IF_ERROR(writer.Add(step));
  return writer.Finish(episode.instruction);
}

}  // namespace sitenav::orchestrator
