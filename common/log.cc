#include "common/log.h"

#include <unistd.h>

#include <atomic>
#include <mutex>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "grpc/support/log.h"
#include "nlohmann/json.hpp"

namespace sitenav::log {
namespace {

std::mutex g_mutex;
std::string g_service = "sitenav";  // guarded by g_mutex
std::atomic<int> g_min_level{static_cast<int>(Level::kInfo)};

const char* LevelName(Level level) {
  switch (level) {
    case Level::kDebug: return "debug";
    case Level::kInfo: return "info";
    case Level::kWarning: return "warning";
    case Level::kError: return "error";
  }
  return "info";
}

void GrpcLogToJson(gpr_log_func_args* args) {
  Level level = args->severity == GPR_LOG_SEVERITY_ERROR ? Level::kError
                : args->severity == GPR_LOG_SEVERITY_INFO ? Level::kInfo
                                                          : Level::kDebug;
  Write(level, args->message ? args->message : "", {{"source", "grpc"}, {"file", args->file ? args->file : ""},
                                                    {"line", args->line}});
}

}  // namespace

void InitLogging(std::string_view service, Level min_level) {
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_service = std::string(service);
  }
  g_min_level = static_cast<int>(min_level);
  gpr_set_log_function(GrpcLogToJson);
  gpr_set_log_verbosity(min_level == Level::kDebug ? GPR_LOG_SEVERITY_DEBUG : GPR_LOG_SEVERITY_ERROR);
}

bool ParseLevel(std::string_view name, Level* level) {
  for (Level l : {Level::kDebug, Level::kInfo, Level::kWarning, Level::kError}) {
    if (name == LevelName(l)) {
      *level = l;
      return true;
    }
  }
  return false;
}

std::string FormatLine(Level level, std::string_view message, Fields fields) {
  nlohmann::ordered_json line;
  line["time"] = absl::FormatTime("%Y-%m-%dT%H:%M:%E6SZ", absl::Now(), absl::UTCTimeZone());
  line["level"] = LevelName(level);
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    line["service"] = g_service;
  }
  line["message"] = std::string(message);
  for (const auto& [key, value] : fields) {
    std::visit([&line, key = std::string(key)](const auto& v) { line[key] = v; }, value.get());
  }
  // Invalid UTF-8 in a message must not make logging throw.
  return line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

void Write(Level level, std::string_view message, Fields fields) {
  if (static_cast<int>(level) < g_min_level.load()) return;
  std::string line = FormatLine(level, message, fields);
  // One write per line; stderr is unbuffered, so lines of different threads never interleave.
  size_t done = 0;
  while (done < line.size()) {
    ssize_t n = ::write(STDERR_FILENO, line.data() + done, line.size() - done);
    if (n <= 0) break;
    done += static_cast<size_t>(n);
  }
}

}  // namespace sitenav::log
