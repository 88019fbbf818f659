// sitenav: the command-line client of SiteNav. `sitenav help` lists the commands.
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/config.h"
#include "common/log.h"
#include "tools/sitenav/commands.h"

namespace {

std::string Usage() {
  std::string usage =
      "sitenav COMMAND [ARGS] [--flags]: the SiteNav command-line client.\n"
      "Every flag can also be set as SITENAV_<FLAG>; services are found at --<service>_addr "
      "(SITENAV_<SERVICE>_ADDR).\n\nCommands:\n";
  for (const sitenav::cli::Command& command : sitenav::cli::Commands()) {
    absl::StrAppend(&usage, "  ", command.name, " ", command.usage, "\n      ", command.summary, "\n");
  }
  return usage;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string usage = Usage();
  std::vector<char*> positional = sitenav::ParseConfig(argc, argv, usage);
  sitenav::log::InitLogging("sitenav", sitenav::log::Level::kWarning);
  if (positional.size() < 2 || std::string(positional[1]) == "help") {
    std::fputs(usage.c_str(), positional.size() < 2 ? stderr : stdout);
    return positional.size() < 2 ? 2 : 0;
  }
  const std::string name = positional[1];
  std::vector<std::string> args(positional.begin() + 2, positional.end());
  for (const sitenav::cli::Command& command : sitenav::cli::Commands()) {
    if (name == command.name) return command.run(args);
  }
  std::fprintf(stderr, "sitenav: unknown command '%s'\n\n%s", name.c_str(), usage.c_str());
  return 2;
}
