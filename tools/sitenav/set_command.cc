// sitenav sets: episode sets of sitenav-orchestrator.
//
//   sitenav sets generate --building=ID --inspection=12 --objectnav=12 --landair=12 --seed=7 --out=set.json
//                         [--clutter_seed=N [--clutter_all]] [--set_id=NAME] [--y_up] [--server=orchestrator]
//   sitenav sets export SET_ID --out=set.json [--y_up]
//
// generate: GenerateEpisodeSet on the building (an id of sitenav-bim, `sitenav bim list`) with one quota
// per task kind (a zero count leaves the kind out), then ExportEpisodeSet into --out, ready for
// `sitenav bench --episodes`. --clutter_seed puts seed 001's construction-site clutter into the ObjectNav
// episodes (all of them with --clutter_all); inspection (seed 000) and land-air (seed 002) otherwise run
// in the building as it is, so the orchestrator stores two sets, ID-scene and ID-clutter, and the file
// holds both. ID defaults to "gen-<building id prefix>-s<seed>-<counts>[-c<clutter seed>]", so the same
// command again reuses the stored sets. Summary lines go to stdout. Exit code 0 on success, 1 on an
// error naming the flag or the call, 2 on bad usage.
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/file.h"
#include "common/sha256.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/episode_set.h"
#include "sitenav/v1/orchestrator.grpc.pb.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(uint32_t, inspection, 0, "sets generate: inspection-route episodes");
ABSL_FLAG(uint32_t, objectnav, 0, "sets generate: ObjectNav episodes");
ABSL_FLAG(uint32_t, landair, 0, "sets generate: land-air point-goal episodes");
ABSL_FLAG(std::string, set_id, "", "sets generate: the episode set id; empty = derived from the building, seed and counts");
ABSL_FLAG(bool, clutter_all, false,
          "sets generate: with --clutter_seed, clutter every task's episodes, not only ObjectNav's (seed 001's scene)");
ABSL_FLAG(double, sets_timeout_s, 1800, "sets: deadline of GenerateEpisodeSet, in seconds");
// Shared with `sitenav run` (building, seed, clutter_seed), `sitenav bench` (y_up) and `sitenav bim`
// (out, server).
ABSL_DECLARE_FLAG(std::string, building);
ABSL_DECLARE_FLAG(uint32_t, seed);
ABSL_DECLARE_FLAG(int64_t, clutter_seed);
ABSL_DECLARE_FLAG(bool, y_up);
ABSL_DECLARE_FLAG(std::string, out);
ABSL_DECLARE_FLAG(std::string, server);

namespace sitenav::cli {
namespace {

constexpr char kUsage[] =
    "usage: sitenav sets generate --building=ID --inspection=N --objectnav=N --landair=N --seed=S --out=FILE.json | "
    "sets export SET_ID --out=FILE.json";

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sitenav sets: %s\n", status.ToString().c_str());
  return 1;
}

int Usage(const std::string& why) {
  std::fprintf(stderr, "sitenav sets: %s\n%s\n", why.c_str(), kUsage);
  return 2;
}

// The JSON file of the stored set `id` (ExportEpisodeSet).
absl::StatusOr<std::string> ExportJson(v1::OrchestratorService::Stub& stub, const std::string& id) {
  v1::ExportEpisodeSetRequest request;
  request.set_episode_set_id(id);
  request.set_y_up(absl::GetFlag(FLAGS_y_up));
  v1::ExportEpisodeSetResponse response;
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(60));
  SITENAV_RETURN_IF_ERROR(Annotate(FromGrpcStatus(stub.ExportEpisodeSet(&context, request, &response)), "ExportEpisodeSet"));
  return std::move(*response.mutable_json());
}

absl::Status WriteOut(const std::string& json) {
  const std::string out = absl::GetFlag(FLAGS_out);
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(out, json));
  std::printf("file         %s (%zu bytes)\n", out.c_str(), json.size());
  return absl::OkStatus();
}

// GenerateEpisodeSet of `id` with `config`; prints the set's summary line per task.
absl::StatusOr<v1::EpisodeSet> GenerateOne(v1::OrchestratorService::Stub& stub, const std::string& id,
                                           const v1::EpisodeSetGeneratorConfig& config) {
  v1::GenerateEpisodeSetRequest request;
  request.set_episode_set_id(id);
  *request.mutable_config() = config;
  v1::GenerateEpisodeSetResponse response;
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_sets_timeout_s)));
  SITENAV_RETURN_IF_ERROR(
      Annotate(FromGrpcStatus(stub.GenerateEpisodeSet(&context, request, &response)), "GenerateEpisodeSet"));
  for (const v1::TaskQuota& quota : response.episode_set().task_counts()) {
    std::printf("  %-32s %u (%s%s)\n", v1::TaskKind_Name(quota.task()).c_str(), quota.count(), quota.robot_profile().c_str(),
                config.clutter().enabled() ? absl::StrCat(", clutter layout ", config.clutter().layout_seed()).c_str() : "");
  }
  std::printf("  %u samples rejected in %s\n", response.rejected_samples(), id.c_str());
  return std::move(*response.mutable_episode_set());
}

absl::Status Generate(v1::OrchestratorService::Stub& stub) {
  const std::string building = absl::GetFlag(FLAGS_building);
  if (building.empty()) return absl::InvalidArgumentError("--building: required (a building id; sitenav bim list)");
  if (!IsSha256Hex(building)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--building: '", building, "' is no building id (64 hex digits); ingest the IFC file first: sitenav bim ingest FILE --server=bim"));
  }
  if (absl::GetFlag(FLAGS_out).empty()) return absl::InvalidArgumentError("--out: required (the episode set file to write)");
  const bool clutter = absl::GetFlag(FLAGS_clutter_seed) >= 0;
  // Construction-site clutter is seed 001's ObjectNav scene; inspection (seed 000) and land-air (seed 002)
  // run in the building as it is unless --clutter_all.
  v1::EpisodeSetGeneratorConfig plain, cluttered;
  for (v1::EpisodeSetGeneratorConfig* config : {&plain, &cluttered}) {
    config->set_building_id(building);
    config->set_seed(absl::GetFlag(FLAGS_seed));
  }
  if (clutter) {
    cluttered.mutable_clutter()->set_enabled(true);
    cluttered.mutable_clutter()->set_layout_seed(static_cast<uint64_t>(absl::GetFlag(FLAGS_clutter_seed)));
  }
  const std::pair<v1::TaskKind, uint32_t> quotas[] = {
      {v1::TASK_KIND_INSPECTION_ROUTE, absl::GetFlag(FLAGS_inspection)},
      {v1::TASK_KIND_OBJECT_NAV, absl::GetFlag(FLAGS_objectnav)},
      {v1::TASK_KIND_LAND_AIR_POINT_GOAL, absl::GetFlag(FLAGS_landair)}};
  std::string counts;
  for (const auto& [task, count] : quotas) {
    absl::StrAppend(&counts, "-", count);
    if (count == 0) continue;
    const bool in_clutter = clutter && (task == v1::TASK_KIND_OBJECT_NAV || absl::GetFlag(FLAGS_clutter_all));
    v1::TaskQuota* quota = (in_clutter ? cluttered : plain).add_quotas();
    quota->set_task(task);
    quota->set_count(count);
  }
  if (plain.quotas_size() + cluttered.quotas_size() == 0) {
    return absl::InvalidArgumentError("--inspection, --objectnav, --landair: at least one count must be positive");
  }
  std::string id = absl::GetFlag(FLAGS_set_id);
  if (id.empty()) {
    id = absl::StrCat("gen-", building.substr(0, 12), "-s", absl::GetFlag(FLAGS_seed), counts);
    if (clutter) absl::StrAppend(&id, "-c", cluttered.clutter().layout_seed(), absl::GetFlag(FLAGS_clutter_all) ? "a" : "");
  }
  // One stored set per clutter setting; a single one keeps the id, two get "-scene" and "-clutter".
  const bool both = plain.quotas_size() > 0 && cluttered.quotas_size() > 0;
  v1::EpisodeSet merged;
  merged.set_episode_set_id(id);
  for (const auto& [config, suffix] : {std::pair<const v1::EpisodeSetGeneratorConfig*, const char*>{&plain, "-scene"},
                                       {&cluttered, "-clutter"}}) {
    if (config->quotas_size() == 0) continue;
    const std::string part = both ? absl::StrCat(id, suffix) : id;
    SITENAV_ASSIGN_OR_RETURN(const v1::EpisodeSet set, GenerateOne(stub, part, *config));
    if (!both) {
      std::printf("episode set  %s (%u episodes)\n", set.episode_set_id().c_str(), set.episode_count());
      SITENAV_ASSIGN_OR_RETURN(const std::string json, ExportJson(stub, part));
      return WriteOut(json);
    }
    SITENAV_ASSIGN_OR_RETURN(const std::string json, ExportJson(stub, part));
    orchestrator::EpisodeSetReadOptions read;
    read.y_up = absl::GetFlag(FLAGS_y_up);
    SITENAV_ASSIGN_OR_RETURN(const v1::EpisodeSet exported, orchestrator::ParseEpisodeSet(json, read));
    for (const v1::EpisodeSpec& e : exported.episodes()) *merged.add_episodes() = e;
  }
  std::printf("episode set  %s (%d episodes, from %s-scene and %s-clutter)\n", id.c_str(), merged.episodes_size(),
              id.c_str(), id.c_str());
  orchestrator::EpisodeSetWriteOptions write;
  write.y_up = absl::GetFlag(FLAGS_y_up);
  SITENAV_ASSIGN_OR_RETURN(const std::string json, orchestrator::SerializeEpisodeSet(merged, write));
  return WriteOut(json);
}

// ExportEpisodeSet of `id` written to --out.
absl::Status Export(v1::OrchestratorService::Stub& stub, const std::string& id) {
  if (absl::GetFlag(FLAGS_out).empty()) return absl::InvalidArgumentError("--out: required (the episode set file to write)");
  SITENAV_ASSIGN_OR_RETURN(const std::string json, ExportJson(stub, id));
  return WriteOut(json);
}

}  // namespace

int RunSets(const std::vector<std::string>& args) {
  if (args.empty()) return Usage("a subcommand is required");
  const std::string& sub = args[0];
  if (sub != "generate" && sub != "export") return Usage(absl::StrCat("unknown subcommand '", sub, "'"));
  if (sub == "generate" && args.size() != 1) return Usage("generate takes no positional arguments");
  if (sub == "export" && args.size() != 2) return Usage("export takes one SET_ID");
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ServerChannel("orchestrator");
  if (!channel.ok()) return Fail(channel.status());
  auto stub = v1::OrchestratorService::NewStub(*channel);
  const absl::Status status = sub == "generate" ? Generate(*stub) : Export(*stub, args[1]);
  return status.ok() ? 0 : Fail(status);
}

}  // namespace sitenav::cli
