// Test support: a blocking HTTP GET over libcurl (for /metrics endpoints).
#ifndef SITENAV_TESTS_SUPPORT_HTTP_GET_H_
#define SITENAV_TESTS_SUPPORT_HTTP_GET_H_

#include <string>

#include "absl/status/statusor.h"

namespace sitenav::testing {

// The body of GET `url` when the status is 200; an error naming the URL otherwise. Times out after
// `timeout_s` seconds.
absl::StatusOr<std::string> HttpGet(const std::string& url, double timeout_s = 5.0);

}  // namespace sitenav::testing

#endif  // SITENAV_TESTS_SUPPORT_HTTP_GET_H_
