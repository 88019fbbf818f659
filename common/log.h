// Structured logs: one JSON object per line on stderr, {"time","level","service","message",...fields}.
//
//   log::Info("serving", {{"grpc_port", 50051}, {"tls", false}});
//   log::Error("ifc parse failed", {{"line", 1234}, {"path", path}});
//
// Thread-safe; each line is written with one write(2) so lines from threads never interleave.
// InitLogging() also routes gRPC's own log output through the same writer.
#ifndef SITENAV_COMMON_LOG_H_
#define SITENAV_COMMON_LOG_H_

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace sitenav::log {

enum class Level { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

// A field value: string, integer, floating point or boolean.
class Value {
 public:
  Value(std::string_view v) : v_(std::string(v)) {}
  Value(const char* v) : v_(std::string(v)) {}
  Value(const std::string& v) : v_(v) {}
  Value(bool v) : v_(v) {}
  Value(int v) : v_(static_cast<int64_t>(v)) {}
  Value(long v) : v_(static_cast<int64_t>(v)) {}
  Value(long long v) : v_(static_cast<int64_t>(v)) {}
  Value(unsigned v) : v_(static_cast<int64_t>(v)) {}
  Value(unsigned long v) : v_(static_cast<int64_t>(v)) {}
  Value(unsigned long long v) : v_(static_cast<int64_t>(v)) {}
  Value(double v) : v_(v) {}

  const std::variant<std::string, int64_t, double, bool>& get() const { return v_; }

 private:
  std::variant<std::string, int64_t, double, bool> v_;
};

using Fields = std::initializer_list<std::pair<std::string_view, Value>>;

// Sets the service name written into every line and the minimum level; routes gRPC logs here.
void InitLogging(std::string_view service, Level min_level = Level::kInfo);

// Parses "debug", "info", "warning" or "error"; false when `name` is none of them.
bool ParseLevel(std::string_view name, Level* level);

// Formats one log line (without writing it); exposed for tests.
std::string FormatLine(Level level, std::string_view message, Fields fields);

void Write(Level level, std::string_view message, Fields fields = {});
inline void Debug(std::string_view message, Fields fields = {}) { Write(Level::kDebug, message, fields); }
inline void Info(std::string_view message, Fields fields = {}) { Write(Level::kInfo, message, fields); }
inline void Warning(std::string_view message, Fields fields = {}) { Write(Level::kWarning, message, fields); }
inline void Error(std::string_view message, Fields fields = {}) { Write(Level::kError, message, fields); }

}  // namespace sitenav::log

#endif  // SITENAV_COMMON_LOG_H_
