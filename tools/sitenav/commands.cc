#include "tools/sitenav/commands.h"

#include <cstdio>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/config.h"
#include "common/services.h"

ABSL_DECLARE_FLAG(std::string, server);

namespace sitenav::cli {

const std::vector<Command>& Commands() {
  static const auto* commands = new std::vector<Command>{
      {"health", "check grpc.health.v1 of services; exit 1 unless all are SERVING", "[SERVICE|HOST:PORT ...]",
       RunHealth},
      {"services", "list the seven services with their binaries and default ports", "", RunServices},
      {"info", "show a server's name, version, uptime and configuration (Diagnostics)", "SERVICE|HOST:PORT",
       RunInfo},
      {"ping", "measure round trips to a server (Diagnostics.Ping)", "SERVICE|HOST:PORT", RunPing},
      {"reflect", "list the gRPC services a server offers (server reflection)", "SERVICE|HOST:PORT", RunReflect},
      {"bim", "ingest an IFC file (locally, or through the service with --server); list or delete buildings",
       "ingest FILE.ifc [--out=DIR] [--server=bim|HOST:PORT] | list | delete BUILDING_ID", RunBim},
      {"sim", "render a robot's camera in a building, or find a navmesh path (simulator library, no service)",
       "render --world=FILE --profile=NAME --pose=x,y,z,yaw_deg --out=DIR | path --world=FILE --from=x,y,z --to=x,y,z",
       RunSim},
      {"vlm", "ask the VLM proxy one task (decide actions, traversability) with frames from a folder",
       "ask --task=decide-actions|assess-traversability --frames=DIR [--subtask=TEXT] [--goal=x,y] [--server=vlm]",
       RunVlm},
      {"map", "integrate one depth image into a map (mapping library, no service): grid.png, frontiers.json, map.bt",
       "integrate --depth=DEPTH.png --pose=x,y,z,yaw_deg[,pitch_deg] --intrinsics=hfov_deg|fx,fy,cx,cy --out=DIR",
       RunMap},
      {"plan", "plan candidate routes, choose one and write its sub-tasks; score texts (BLEU, ROUGE-L, Token F1); plan on a grid",
       "route --building=FILE.ifc|BUILDING_ID --from=CODE --to=CODE [--k=5] [--server=planner] | eval --hyp=FILE "
       "--ref=FILE[,FILE...] [--lowercase] | grid --grid=PNG --resolution=M --from=x,y --to=x,y "
       "[--planner=astar|hybrid] [--out=FILE]",
       RunPlan},
      {"run", "run one navigation episode through the orchestrator, with live progress and a summary",
       "inspect --building=FILE.ifc|ID --from=CODE --to=CODE | objectnav --building=... --from=x,y,z --target=CATEGORY | "
       "landair --building=... --from=x,y,z --to=x,y,z  [--agent=expert|vlm|frontier|value_map] [--out=DIR]",
       RunRun},
      {"bench", "run an episode set with agents as a benchmark through the orchestrator; report tables, JSON, CSV",
       "--episodes=FILE --agents=KIND|NAME:KIND,... [--parallel=4] [--y_up] [--out=DIR]", RunBench},
      {"sets", "generate an episode set on a building through the orchestrator and write its JSON file; export a stored set",
       "generate --building=ID --inspection=N --objectnav=N --landair=N --seed=S --out=FILE.json [--clutter_seed=N] | "
       "export SET_ID --out=FILE.json", RunSets},
  };
  return *commands;
}

bool ResolveTargets(const std::vector<std::string>& args, std::vector<Target>* targets) {
  targets->clear();
  if (args.empty()) {
    for (const ServiceSpec& spec : kServices) targets->push_back({std::string(spec.name), PeerAddress(spec.name)});
    return true;
  }
  for (const std::string& arg : args) {
    if (FindService(arg) != nullptr) {
      targets->push_back({arg, PeerAddress(arg)});
    } else if (arg.find(':') != std::string::npos) {
      targets->push_back({arg, arg});
    } else {
      std::fprintf(stderr, "sitenav: '%s' is neither a service (sitenav services) nor host:port\n", arg.c_str());
      return false;
    }
  }
  return true;
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> ServerChannel(std::string_view default_service, std::string* address) {
  const std::string server = absl::GetFlag(FLAGS_server);
  const std::string target = server.empty() ? std::string(default_service) : server;
  std::vector<Target> targets;
  if (!ResolveTargets({target}, &targets)) {
    return absl::InvalidArgumentError(absl::StrCat("--server: '", target, "' is neither a service nor host:port"));
  }
  if (address) *address = targets[0].address;
  return NewChannel(targets[0].address);
}

}  // namespace sitenav::cli
