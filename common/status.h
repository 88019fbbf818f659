// Status helpers: early-return macros and the one conversion between absl::Status and grpc::Status.
//
// Inside services every function returns absl::Status / absl::StatusOr<T>; the gRPC boundary converts
// with ToGrpcStatus (codes keep their numeric values, messages pass through unchanged).
//
//   absl::StatusOr<Building> LoadBuilding(const std::string& path) {
//     SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
//     SITENAV_RETURN_IF_ERROR(CheckHeader(bytes));
//     return ParseBuilding(bytes);
//   }
#ifndef SITENAV_COMMON_STATUS_H_
#define SITENAV_COMMON_STATUS_H_

#include <string_view>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace grpc {
class Status;
}  // namespace grpc

namespace sitenav {

// absl and gRPC share the canonical code numbering, so codes map one to one.
grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

// Prefixes the message of a non-OK status with `context` ("loading H105: <message>"); OK stays OK.
absl::Status Annotate(const absl::Status& status, std::string_view context);

}  // namespace sitenav

#define SITENAV_STATUS_CONCAT_INNER_(a, b) a##b
#define SITENAV_STATUS_CONCAT_(a, b) SITENAV_STATUS_CONCAT_INNER_(a, b)

// Returns from the enclosing function when `expr` (an absl::Status) is not OK.
#define SITENAV_RETURN_IF_ERROR(expr)                              \
  do {                                                             \
    ::absl::Status sitenav_status_ = (expr);                       \
    if (!sitenav_status_.ok()) return sitenav_status_;             \
  } while (false)

// Evaluates `rexpr` (an absl::StatusOr<T>); on error returns its status, else assigns the value to `lhs`
// (which may declare a variable: SITENAV_ASSIGN_OR_RETURN(auto x, Make());).
#define SITENAV_ASSIGN_OR_RETURN(lhs, rexpr) \
  SITENAV_ASSIGN_OR_RETURN_IMPL_(SITENAV_STATUS_CONCAT_(sitenav_statusor_, __LINE__), lhs, rexpr)

#define SITENAV_ASSIGN_OR_RETURN_IMPL_(statusor, lhs, rexpr) \
  auto statusor = (rexpr);                                   \
  if (!statusor.ok()) return std::move(statusor).status();   \
  lhs = std::move(statusor).value()

#endif  // SITENAV_COMMON_STATUS_H_
