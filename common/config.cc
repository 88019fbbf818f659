#include "common/config.h"

#include <cstdlib>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/reflection.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "common/services.h"

ABSL_FLAG(std::string, orchestrator_addr, "127.0.0.1:50050", "Address of the orchestrator service (host:port)");
ABSL_FLAG(std::string, bim_addr, "127.0.0.1:50051", "Address of the BIM ingestion service (host:port)");
ABSL_FLAG(std::string, planner_addr, "127.0.0.1:50052", "Address of the route planner service (host:port)");
ABSL_FLAG(std::string, mapping_addr, "127.0.0.1:50053", "Address of the mapping service (host:port)");
ABSL_FLAG(std::string, vlm_addr, "127.0.0.1:50054", "Address of the VLM proxy service (host:port)");
ABSL_FLAG(std::string, trigger_addr, "127.0.0.1:50055", "Address of the trigger / mode decision service (host:port)");
ABSL_FLAG(std::string, data_dir, "",
          "Folder of the service's state (BIM buildings, simulator worlds); empty = /var/lib/sitenav/<service>");
ABSL_FLAG(std::string, sim_addr, "127.0.0.1:50056", "Address of the simulator service (host:port)");

namespace sitenav {
namespace {

// Whether `file` (as absl records where a flag is defined) is a SiteNav source file.
bool IsSitenavFile(absl::string_view file) {
  // SITENAV_SOURCE_ROOT is the repository folder, defined by common/CMakeLists.txt. absl drops the
  // leading '/' of the file names it records, so compare without it.
  absl::string_view root = absl::StripPrefix(SITENAV_SOURCE_ROOT, "/");
  file = absl::StripPrefix(file, "/");
  if (absl::StartsWith(file, root)) return true;
  // Relocatable builds (ccache's base_dir) record paths relative to the build folder: "../common/x.cc".
  if (!absl::StartsWith(file, "../")) return false;
  while (absl::ConsumePrefix(&file, "../")) {
  }
  for (absl::string_view top : {"common/", "services/", "sim/", "tools/", "tests/"}) {
    if (absl::StartsWith(file, top)) return true;
  }
  return false;
}

// Flags of SiteNav itself, as opposed to those absl and gRPC libraries register.
bool IsSitenavFlag(const absl::CommandLineFlag& flag) { return IsSitenavFile(flag.Filename()); }

bool IsSecret(const std::string& name) {
  for (const char* word : {"key", "token", "secret", "password"}) {
    if (absl::StrContains(name, word) && !absl::EndsWith(name, "_file")) return true;
  }
  return false;
}

}  // namespace

std::string EnvVarForFlag(std::string_view flag) {
  return "SITENAV_" + absl::AsciiStrToUpper(std::string(flag));
}

absl::Status ApplyEnvironment() {
  for (const auto& [name, flag] : absl::GetAllFlags()) {
    if (!IsSitenavFlag(*flag)) continue;
    std::string var = EnvVarForFlag(std::string(name));
    const char* value = std::getenv(var.c_str());
    if (value == nullptr) continue;
    std::string error;
    if (!flag->ParseFrom(value, &error)) {
      return absl::InvalidArgumentError(
          absl::StrCat("environment variable ", var, "='", value, "': ", error));
    }
  }
  return absl::OkStatus();
}

std::vector<char*> ParseConfig(int argc, char** argv, std::string_view usage) {
  // absl allows one usage message per process; a second ParseConfig (tests) keeps the first.
  static const bool usage_set = [usage] {
    absl::SetProgramUsageMessage(std::string(usage));
    // --help lists every SiteNav flag (absl's default shows only flags of a file named like the binary).
    absl::FlagsUsageConfig help;
    help.contains_help_flags = IsSitenavFile;
    help.contains_helpshort_flags = IsSitenavFile;
    absl::SetFlagsUsageConfig(help);
    return true;
  }();
  (void)usage_set;
  absl::Status env = ApplyEnvironment();
  if (!env.ok()) {
    std::fprintf(stderr, "%s: %s\n", argc > 0 ? argv[0] : "sitenav", std::string(env.message()).c_str());
    std::exit(2);
  }
  return absl::ParseCommandLine(argc, argv);
}

std::string DataDir(std::string_view service) {
  const std::string flag = absl::GetFlag(FLAGS_data_dir);
  return flag.empty() ? absl::StrCat("/var/lib/sitenav/", std::string(service)) : flag;
}

std::string PeerAddress(std::string_view service) {
  const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(std::string(service) + "_addr");
  if (flag == nullptr) return "";
  return flag->CurrentValue();
}

std::map<std::string, std::string> EffectiveConfig() {
  std::map<std::string, std::string> config;
  for (const auto& [name, flag] : absl::GetAllFlags()) {
    if (!IsSitenavFlag(*flag)) continue;
    std::string key(name);
    std::string value = flag->CurrentValue();
    if (IsSecret(key) && !value.empty()) value = "***";
    config.emplace(std::move(key), std::move(value));
  }
  return config;
}

}  // namespace sitenav
