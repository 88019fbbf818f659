#include "common/upload.h"

namespace sitenav {

absl::Status CheckUploadHeader(uint64_t declared_size, const std::string& sha256_hex, const UploadLimits& limits) {
  if (declared_size > limits.max_file_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("header.file.size_bytes: ", declared_size,
                                                   " bytes is more than the limit of ", limits.max_file_bytes));
  }
  if (!sha256_hex.empty() && !IsSha256Hex(sha256_hex)) {
    return absl::InvalidArgumentError("header.file.sha256_hex: not 64 lower-case hex digits");
  }
  return absl::OkStatus();
}

absl::Status CheckUploadChunk(uint64_t message, bool has_header, uint64_t chunk_bytes, uint64_t received_bytes,
                              uint64_t declared_size, const UploadLimits& limits) {
  if (has_header) return absl::InvalidArgumentError(absl::StrCat("message ", message, ": header only in the first message"));
  if (chunk_bytes > limits.max_chunk_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("message ", message, ": data of ", chunk_bytes,
                                                   " bytes is more than the chunk limit of ", limits.max_chunk_bytes));
  }
  const uint64_t total = received_bytes + chunk_bytes;
  if (total > limits.max_file_bytes || (declared_size > 0 && total > declared_size)) {
    return absl::InvalidArgumentError(
        absl::StrCat("message ", message, ": the upload exceeds ",
                     declared_size > 0 ? "header.file.size_bytes = " : "the limit of ",
                     declared_size > 0 ? declared_size : limits.max_file_bytes, " bytes"));
  }
  return absl::OkStatus();
}

absl::Status CheckUploadEnd(const std::string& bytes, uint64_t declared_size, const std::string& sha256_hex) {
  if (declared_size > 0 && bytes.size() != declared_size) {
    return absl::InvalidArgumentError(absl::StrCat("the upload ended after ", bytes.size(),
                                                   " bytes; header.file.size_bytes says ", declared_size));
  }
  if (!sha256_hex.empty() && Sha256Hex(bytes) != sha256_hex) {
    return absl::InvalidArgumentError("header.file.sha256_hex: does not match the uploaded bytes");
  }
  return absl::OkStatus();
}

}  // namespace sitenav
