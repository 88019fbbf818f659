// Whole-file reads and crash-safe writes: the one way SiteNav code reads and writes files.
//
//   SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(path, /*max_bytes=*/512 << 20));
//   SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / "building.json", json));
//
// Errors name the path and the reason (errno text): NOT_FOUND for a missing file, INVALID_ARGUMENT for
// one larger than max_bytes or not a regular file, INTERNAL/PERMISSION_DENIED for I/O failures.
#ifndef SITENAV_COMMON_FILE_H_
#define SITENAV_COMMON_FILE_H_

#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace sitenav {

// The bytes of the regular file at `path`, refused when it holds more than `max_bytes`.
absl::StatusOr<std::string> ReadFile(const std::filesystem::path& path,
                                     uint64_t max_bytes = std::numeric_limits<uint64_t>::max());

// Writes `bytes` to a temporary file beside `path`, flushes it to disk and renames it over `path`:
// readers see the old file or the new one, never a part.
absl::Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes);

// The path of `relative` inside `root`, for file names that come from requests: INVALID_ARGUMENT naming
// `field` when it is empty, absolute, contains "..", or leads out of `root` through a symbolic link.
absl::StatusOr<std::filesystem::path> PathInsideFolder(const std::filesystem::path& root, const std::string& relative,
                                                       std::string_view field);

}  // namespace sitenav

#endif  // SITENAV_COMMON_FILE_H_
