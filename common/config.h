// Configuration: absl flags with documented defaults, each overridable by an environment variable.
//
// Precedence, highest first: the command line (--grpc_port=50061), the environment
// (SITENAV_GRPC_PORT=50061), the flag's default. Flags are declared with ABSL_FLAG next to the code that
// uses them; every flag is covered, nothing is registered twice. Peer addresses are the flags
// --<service>_addr (SITENAV_<SERVICE>_ADDR), declared here for all seven services.
//
//   int main(int argc, char** argv) {
//     std::vector<char*> args = sitenav::ParseConfig(argc, argv, "usage: ...");
//     std::string bim = sitenav::PeerAddress("bim");  // "127.0.0.1:50051" unless configured
//   }
#ifndef SITENAV_COMMON_CONFIG_H_
#define SITENAV_COMMON_CONFIG_H_

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"

namespace sitenav {

// The environment variable that overrides flag `flag`: "grpc_port" -> "SITENAV_GRPC_PORT".
std::string EnvVarForFlag(std::string_view flag);

// Applies SITENAV_<FLAG> variables from the environment to every registered flag. A value that does not
// parse is an INVALID_ARGUMENT naming the variable and the value.
absl::Status ApplyEnvironment();

// Applies the environment, then parses the command line (which wins). Exits with a message on bad input,
// as absl::ParseCommandLine does. Returns the positional arguments (argv[0] first).
std::vector<char*> ParseConfig(int argc, char** argv, std::string_view usage);

// Address of a peer service ("bim", "sim", ...): the value of --<name>_addr.
std::string PeerAddress(std::string_view service);

// The folder of a service's state: --data_dir when set, else /var/lib/sitenav/<service> (the
// container's volume; tools/stack sets run/data/<service>).
std::string DataDir(std::string_view service);

// Effective value of every flag declared in SiteNav sources, flag name -> value, with values of
// secret-looking flags (names with key, token, secret or password) masked.
std::map<std::string, std::string> EffectiveConfig();

}  // namespace sitenav

#endif  // SITENAV_COMMON_CONFIG_H_
