// sitenav run: one navigation episode through sitenav-orchestrator, followed live.
//
//   sitenav run inspect   --building=FILE.ifc|BUILDING_ID --from=H105 --to=H205 [--agent=expert|vlm] [--out=DIR]
//   sitenav run objectnav --building=... --from=x,y,z --target="fire extinguisher" [--clutter_seed=N] [--agent=...]
//   sitenav run landair   --building=... --from=x,y,z --to=x,y,z [--agent=...] [--out=DIR]
//
// A FILE is uploaded to sitenav-bim first (--bim_addr). The episode is created on --server (default the
// orchestrator, --orchestrator_addr) and watched: a progress line (step, distance to goal) on stderr,
// then a summary (state, success, SPL, steps, path length, time) on stdout. With --out, DIR/episode.json
// (the episode record) and DIR/map_<storey>.png (the top-down maps) are written. With --record_dataset the
// episode's frames and actions are recorded and exported (ExportDataset, dataset id = the episode id,
// unsuccessful episodes included) in seed 004's layout under the orchestrator's data folder; its path is
// printed. Exit code 0 when the episode COMPLETED with success, 1 otherwise.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/bim_client.h"
#include "common/client.h"
#include "common/config.h"
#include "common/file.h"
#include "common/sha256.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/bim_ingest/building_proto.h"
#include "sitenav/v1/orchestrator.grpc.pb.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, agent, "expert", "run: the agent driving the episode: expert, vlm, frontier or value_map");
ABSL_FLAG(double, run_timeout_s, 3600, "run: how long to follow the episode, in seconds");
ABSL_FLAG(uint32_t, seed, 0, "run: seed of the simulator session");
ABSL_FLAG(bool, record_dataset, false,
          "run: record frames and actions and export them as a seed 004 dataset under the orchestrator's data folder");
ABSL_FLAG(int64_t, clutter_seed, -1,
          "run: construction-site clutter with this layout seed (objectnav targets come from it); -1 = none");
// Shared with `sitenav plan` (building), `sitenav sim path` (from, to), `sitenav bim` (out, server) and
// `sitenav vlm` (target).
ABSL_DECLARE_FLAG(std::string, building);
ABSL_DECLARE_FLAG(std::string, from);
ABSL_DECLARE_FLAG(std::string, to);
ABSL_DECLARE_FLAG(std::string, out);
ABSL_DECLARE_FLAG(std::string, server);
ABSL_DECLARE_FLAG(std::string, target);

namespace sitenav::cli {
namespace {

namespace fs = std::filesystem;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sitenav run: %s\n", status.ToString().c_str());
  return 1;
}

absl::StatusOr<v1::Point3> ParsePoint(const std::string& text, const char* flag) {
  std::vector<std::string> parts = absl::StrSplit(text, ',');
  double v[3] = {0, 0, 0};
  if (parts.size() < 2 || parts.size() > 3) return absl::InvalidArgumentError(absl::StrCat(flag, ": expected x,y[,z] in metres"));
  for (size_t i = 0; i < parts.size(); ++i) {
    if (!absl::SimpleAtod(parts[i], &v[i])) return absl::InvalidArgumentError(absl::StrCat(flag, ": '", parts[i], "' is no number"));
  }
  v1::Point3 p;
  p.set_x_m(v[0]);
  p.set_y_m(v[1]);
  p.set_z_m(v[2]);
  return p;
}

absl::StatusOr<v1::AgentKind> ParseAgent(const std::string& name) {
  if (name == "expert") return v1::AGENT_KIND_EXPERT;
  if (name == "vlm") return v1::AGENT_KIND_VLM;
  if (name == "frontier") return v1::AGENT_KIND_FRONTIER;
  if (name == "value_map") return v1::AGENT_KIND_VALUE_MAP;
  return absl::InvalidArgumentError(absl::StrCat("--agent: '", name, "' is not expert, vlm, frontier or value_map"));
}

// The building id of --building: an id as it is, a file uploaded to sitenav-bim.
absl::StatusOr<std::string> ResolveBuilding() {
  const std::string building = absl::GetFlag(FLAGS_building);
  if (building.empty()) return absl::InvalidArgumentError("--building: required (an IFC file or a building id)");
  if (IsSha256Hex(building)) return building;
  if (!fs::is_regular_file(building)) {
    return absl::InvalidArgumentError(absl::StrCat("--building: '", building, "' is neither a file nor a building id"));
  }
  SITENAV_ASSIGN_OR_RETURN(std::string bytes, ReadFile(building));
  SITENAV_ASSIGN_OR_RETURN(auto channel, NewChannel(PeerAddress("bim")));
  auto stub = v1::BimService::NewStub(channel);
  SITENAV_ASSIGN_OR_RETURN(const v1::IngestResult result,
                           UploadIfc(*stub, bytes, fs::path(building).filename().string(), v1::IngestOptions(), 1 << 20,
                                     absl::Seconds(300)));
  std::fprintf(stderr, "building     %s (%s%s)\n", result.building().building_id().c_str(), building.c_str(),
               result.already_existed() ? ", already ingested" : ", ingested");
  return result.building().building_id();
}

absl::StatusOr<v1::CreateEpisodeRequest> MakeRequest(const std::string& kind) {
  v1::CreateEpisodeRequest request;
  v1::EpisodeSpec* spec = request.mutable_spec();
  const std::string from = absl::GetFlag(FLAGS_from);
  const std::string to = absl::GetFlag(FLAGS_to);
  if (kind == "inspect") {
    if (from.empty() || to.empty()) return absl::InvalidArgumentError("--from, --to: the start and target space codes, e.g. H105, H205");
    spec->set_task(v1::TASK_KIND_INSPECTION_ROUTE);
    spec->set_start_code(from);
    spec->set_target_code(to);
    spec->set_instruction(absl::StrCat("inspect ", to, " starting from ", from));
  } else if (kind == "objectnav") {
    if (absl::GetFlag(FLAGS_target).empty()) return absl::InvalidArgumentError("--target: the object category, e.g. \"fire extinguisher\"");
    SITENAV_ASSIGN_OR_RETURN(*spec->mutable_start_position(), ParsePoint(from, "--from"));
    spec->set_task(v1::TASK_KIND_OBJECT_NAV);
    spec->set_object_category(absl::GetFlag(FLAGS_target));
  } else if (kind == "landair") {
    spec->set_task(v1::TASK_KIND_LAND_AIR_POINT_GOAL);
    SITENAV_ASSIGN_OR_RETURN(*spec->mutable_start_position(), ParsePoint(from, "--from"));
    SITENAV_ASSIGN_OR_RETURN(*spec->add_goals()->mutable_position(), ParsePoint(to, "--to"));
  } else {
    return absl::InvalidArgumentError(absl::StrCat("'", kind, "': expected inspect, objectnav or landair"));
  }
  spec->set_seed(absl::GetFlag(FLAGS_seed));
  if (absl::GetFlag(FLAGS_clutter_seed) >= 0) {
    spec->mutable_clutter()->set_enabled(true);
    spec->mutable_clutter()->set_layout_seed(static_cast<uint64_t>(absl::GetFlag(FLAGS_clutter_seed)));
  }
  SITENAV_ASSIGN_OR_RETURN(const v1::AgentKind agent, ParseAgent(absl::GetFlag(FLAGS_agent)));
  request.mutable_agent()->set_kind(agent);
  request.mutable_options()->set_record_dataset(absl::GetFlag(FLAGS_record_dataset));
  SITENAV_ASSIGN_OR_RETURN(*spec->mutable_building_id(), ResolveBuilding());
  return request;
}

// Follows the episode to its end, drawing the progress line; the result event.
absl::StatusOr<v1::EpisodeResult> Follow(v1::OrchestratorService::Stub& stub, const std::string& id) {
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_run_timeout_s)));
  v1::WatchEpisodeRequest request;
  request.set_episode_id(id);
  auto reader = stub.WatchEpisode(&context, request);
  const bool tty = isatty(STDERR_FILENO);
  std::optional<v1::EpisodeResult> result;
  v1::WatchEpisodeResponse message;
  while (reader->Read(&message)) {
    const v1::EpisodeEvent& event = message.event();
    if (event.has_state_changed()) {
      std::fprintf(stderr, "%s%s: %s\n", tty ? "\r\033[K" : "", v1::EpisodeState_Name(event.state_changed().state()).c_str(),
                   event.state_changed().message().c_str());
    } else if (event.has_step()) {
      const v1::EpisodeStep& step = event.step();
      // On a terminal one line redrawn in place; in a log one line every 25 steps.
      if (tty || step.step_index() % 25 == 0) {
        std::fprintf(stderr, "%sstep %4u  distance to goal %6.2f m  sub-task %u%s", tty ? "\r\033[K" : "", step.step_index() + 1,
                     step.distance_to_goal_m(), step.subtask_index(), tty ? "" : "\n");
      }
    } else if (event.has_finished()) {
      result = event.finished();
    }
  }
  if (tty) std::fprintf(stderr, "\n");
  SITENAV_RETURN_IF_ERROR(FromGrpcStatus(reader->Finish()));
  if (!result) return absl::DataLossError("the episode's stream ended without its result");
  return *result;
}

absl::Status WriteOutputs(v1::OrchestratorService::Stub& stub, const v1::Episode& episode, const fs::path& dir,
                          std::vector<std::string>* written) {
  std::error_code error;
  fs::create_directories(dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", error.message()));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(dir / "episode.json", bim::ProtoJson(episode)));
  written->push_back((dir / "episode.json").string());
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(60));
  v1::GetEpisodeMapRequest request;
  request.set_episode_id(episode.episode_id());
  v1::GetEpisodeMapResponse response;
  SITENAV_RETURN_IF_ERROR(Annotate(FromGrpcStatus(stub.GetEpisodeMap(&context, request, &response)), "GetEpisodeMap"));
  for (const v1::TopDownImage& map : response.maps()) {
    const fs::path path = dir / absl::StrCat("map_", map.storey_index(), ".png");
    SITENAV_RETURN_IF_ERROR(WriteFileAtomically(path, map.image().data()));
    written->push_back(path.string());
  }
  return absl::OkStatus();
}

void PrintSummary(const v1::Episode& episode) {
  const v1::EpisodeResult& r = episode.result();
  const v1::EpisodeMetrics& m = r.metrics();
  std::printf("episode          %s\n", episode.episode_id().c_str());
  std::printf("state            %s\n", v1::EpisodeState_Name(episode.state()).c_str());
  if (r.has_error()) {
    std::printf("error            %s%s%s\n", v1::EpisodeErrorReason_Name(r.error().reason()).c_str(),
                r.error().service().empty() ? "" : (" (" + r.error().service() + ")").c_str(),
                r.error().message().empty() ? "" : (": " + r.error().message()).c_str());
  }
  std::printf("success          %s\n", m.success() ? "yes" : "no");
  if (r.failure_mode() != v1::FAILURE_MODE_UNSPECIFIED) {
    std::printf("failure mode     %s\n", v1::FailureMode_Name(r.failure_mode()).c_str());
  }
  std::printf("SPL              %.3f\n", m.spl());
  std::printf("steps            %u\n", m.steps());
  std::printf("path length      %.2f m\n", m.path_length_m());
  std::printf("geodesic         %.2f m\n", m.geodesic_distance_m());
  std::printf("distance to goal %.2f m\n", m.distance_to_goal_m());
  std::printf("time             %.1f s wall, %.1f s simulated\n", m.wall_time_s(), m.sim_time_s());
  if (m.vlm_calls() > 0) std::printf("VLM calls        %u (%.1f s)\n", m.vlm_calls(), m.vlm_latency_s());
  if (episode.spec().task() == v1::TASK_KIND_LAND_AIR_POINT_GOAL) {
    std::printf("energy           %.1f J (simulator), %u mode switches\n", m.energy().total_energy_j(),
                m.energy().mode_switches());
    if (m.has_trigger_energy()) {
      std::printf("trigger energy   %.1f J, %.1f s braked or waiting\n", m.trigger_energy().total_energy_j(),
                  m.braked_time_s());
    }
  }
}

}  // namespace

int RunRun(const std::vector<std::string>& args) {
  if (args.size() != 1) return Fail(absl::InvalidArgumentError("usage: sitenav run inspect|objectnav|landair --building=... [flags]"));
  absl::StatusOr<v1::CreateEpisodeRequest> request = MakeRequest(args[0]);
  if (!request.ok()) return Fail(request.status());
  std::string address;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ServerChannel("orchestrator", &address);
  if (!channel.ok()) return Fail(channel.status());
  auto stub = v1::OrchestratorService::NewStub(*channel);

  v1::CreateEpisodeResponse created;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    const absl::Status status = FromGrpcStatus(stub->CreateEpisode(&context, *request, &created));
    if (!status.ok()) return Fail(Annotate(status, "CreateEpisode"));
  }
  const std::string id = created.episode().episode_id();
  std::fprintf(stderr, "episode      %s on %s\n", id.c_str(), address.c_str());
  absl::StatusOr<v1::EpisodeResult> result = Follow(*stub, id);
  if (!result.ok()) return Fail(Annotate(result.status(), "WatchEpisode"));
  v1::GetEpisodeResponse got;
  v1::GetEpisodeRequest get;
  get.set_episode_id(id);
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(30));
    const absl::Status status = FromGrpcStatus(stub->GetEpisode(&context, get, &got));
    if (!status.ok()) return Fail(Annotate(status, "GetEpisode"));
  }
  PrintSummary(got.episode());
  if (!absl::GetFlag(FLAGS_out).empty()) {
    std::vector<std::string> written;
    const absl::Status status = WriteOutputs(*stub, got.episode(), absl::GetFlag(FLAGS_out), &written);
    for (const std::string& path : written) std::printf("%-16s %s\n", fs::path(path).extension() == ".png" ? "map" : "record", path.c_str());
    if (!status.ok()) return Fail(status);
  }
  if (!got.episode().result().artifacts().recording_path().empty()) {
    v1::ExportDatasetRequest export_request;
    export_request.set_dataset_id(id);
    export_request.add_episode_ids(id);
    export_request.set_include_unsuccessful(true);
    v1::ExportDatasetResponse exported;
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(120));
    const absl::Status status = FromGrpcStatus(stub->ExportDataset(&context, export_request, &exported));
    if (!status.ok()) return Fail(Annotate(status, "ExportDataset"));
    std::printf("%-16s %s (%llu frames, in the orchestrator's data folder)\n", "dataset", exported.path().c_str(),
                static_cast<unsigned long long>(exported.frame_count()));
  }
  return got.episode().state() == v1::EPISODE_STATE_COMPLETED && got.episode().result().metrics().success() ? 0 : 1;
}

}  // namespace sitenav::cli
