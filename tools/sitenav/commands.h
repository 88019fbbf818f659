// The subcommands of `sitenav`, the command-line client. Each is a function from its positional
// arguments to an exit code; flags are absl flags declared next to the command that reads them.
//
// Adding a command: write `int RunFoo(const std::vector<std::string>& args)` in its own file and add a
// row to Commands() in commands.cc.
#ifndef SITENAV_TOOLS_SITENAV_COMMANDS_H_
#define SITENAV_TOOLS_SITENAV_COMMANDS_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace grpc {
class Channel;
}  // namespace grpc

namespace sitenav::cli {

struct Command {
  const char* name;
  // One line for `sitenav help`.
  const char* summary;
  // Usage of the positional arguments, e.g. "[SERVICE|HOST:PORT ...]".
  const char* usage;
  int (*run)(const std::vector<std::string>& args);
};

// Every command, in the order `sitenav help` lists them.
const std::vector<Command>& Commands();

// A service name ("bim") or a host:port; names resolve through --<name>_addr / SITENAV_<NAME>_ADDR.
struct Target {
  std::string label;    // what to print: the service name, or the address itself
  std::string address;  // host:port
};
// Resolves `args` to targets; no args = all seven services. False (with a message on stderr) when an
// argument is neither a service name nor host:port.
bool ResolveTargets(const std::vector<std::string>& args, std::vector<Target>* targets);

// A channel (common/client.h NewChannel) to --server, or to `default_service` when --server is empty;
// `address` (may be null) gets its host:port. INVALID_ARGUMENT naming --server for a target that is
// neither a service nor host:port.
absl::StatusOr<std::shared_ptr<grpc::Channel>> ServerChannel(std::string_view default_service,
                                                             std::string* address = nullptr);

int RunHealth(const std::vector<std::string>& args);
int RunServices(const std::vector<std::string>& args);
int RunInfo(const std::vector<std::string>& args);
int RunPing(const std::vector<std::string>& args);
int RunReflect(const std::vector<std::string>& args);
int RunSim(const std::vector<std::string>& args);
int RunVlm(const std::vector<std::string>& args);
int RunBim(const std::vector<std::string>& args);
int RunMap(const std::vector<std::string>& args);
int RunPlan(const std::vector<std::string>& args);
int RunRun(const std::vector<std::string>& args);
int RunBench(const std::vector<std::string>& args);
int RunSets(const std::vector<std::string>& args);

}  // namespace sitenav::cli

#endif  // SITENAV_TOOLS_SITENAV_COMMANDS_H_
