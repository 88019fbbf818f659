// sitenav bench: an episode set run as a benchmark through sitenav-orchestrator, followed live.
//
//   sitenav bench --episodes=FILE.json[.gz] --agents=expert,P2:value_map --parallel=4 --out=DIR [--y_up]
//
// The file is imported as an episode set (id: its name plus the first 12 hex digits of its SHA-256, so
// re-running the same file reuses the set), then a benchmark runs every episode once per agent, N at a
// time (pairs whose agent does not run the episode's task are skipped and counted). An agent is KIND or
// NAME:KIND (kind: expert, vlm, frontier, value_map), the object-search kinds optionally with their
// simulated detector's rates, NAME:KIND:miss=R:fp=R (bench_agents.h). A progress line (done,
// running, queued, succeeded, ETA) goes to stderr, the report tables (per category, per agent, land-air,
// inspection, overall) to stdout; with --out, DIR/report.json, DIR/report.csv and DIR/sr_spl_<table>.png
// are written. Exit code 0 when the benchmark COMPLETED, 1 otherwise.
#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/file.h"
#include "common/sha256.h"
#include "common/status.h"
#include "grpcpp/client_context.h"
#include "services/orchestrator/benchmark_report.h"
#include "sitenav/v1/orchestrator.grpc.pb.h"
#include "tools/sitenav/bench_agents.h"
#include "tools/sitenav/commands.h"

ABSL_FLAG(std::string, episodes, "", "bench: the episode set file (JSON, optionally gzip-compressed)");
ABSL_FLAG(std::string, agents, "expert", "bench: comma-separated agents, each KIND or NAME:KIND (expert, vlm, frontier, value_map), frontier and "
          "value_map optionally with simulated detector rates :miss=R:fp=R (e.g. P2:value_map:miss=0.6:fp=0.004)");
ABSL_FLAG(uint32_t, parallel, 4, "bench: episodes run in parallel");
ABSL_FLAG(bool, y_up, false, "bench: positions and rotations in the episode file are Y-up (habitat)");
ABSL_FLAG(double, bench_timeout_s, 24 * 3600, "bench: how long to follow the benchmark, in seconds");
// Shared with `sitenav bim` and `sitenav run`.
ABSL_DECLARE_FLAG(std::string, out);
ABSL_DECLARE_FLAG(std::string, server);

namespace sitenav::cli {
namespace {

namespace fs = std::filesystem;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sitenav bench: %s\n", status.ToString().c_str());
  return 1;
}

// The set id of a file: its name's [A-Za-z0-9._-] characters and the start of its SHA-256.
std::string SetIdOf(const fs::path& path, const std::string& bytes) {
  std::string stem;
  for (char c : path.filename().string().substr(0, 64)) {
    stem += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  }
  return absl::StrCat(stem, "-", Sha256Hex(bytes).substr(0, 12));
}

// Follows the benchmark to its end, drawing the progress line; its last event.
absl::StatusOr<v1::BenchmarkEvent> Follow(v1::OrchestratorService::Stub& stub, const std::string& id) {
  grpc::ClientContext context;
  SetDeadline(context, absl::Seconds(absl::GetFlag(FLAGS_bench_timeout_s)));
  v1::WatchBenchmarkRequest request;
  request.set_benchmark_id(id);
  auto reader = stub.WatchBenchmark(&context, request);
  const bool tty = isatty(STDERR_FILENO);
  v1::WatchBenchmarkResponse message;
  v1::BenchmarkEvent last;
  while (reader->Read(&message)) {
    last = message.event();
    const v1::BenchmarkProgress& p = last.progress();
    const std::string eta = p.eta_s() < 0 ? std::string("?") : absl::StrCat(static_cast<int64_t>(p.eta_s()), " s");
    std::fprintf(stderr, "%sdone %u/%u  running %u  queued %u  succeeded %u  failed %u  elapsed %.0f s  ETA %s%s",
                 tty ? "\r\033[K" : "", p.done(), p.total(), p.running(), p.queued(), p.succeeded(), p.failed(),
                 p.elapsed_s(), eta.c_str(), tty ? "" : "\n");
    if (last.has_finished_episode() && !tty) {
      const v1::Episode& e = last.finished_episode();
      std::fprintf(stderr, "  %s %s %s success=%d\n", e.agent().name().c_str(), e.spec().episode_id().c_str(),
                   v1::EpisodeState_Name(e.state()).c_str(), e.result().metrics().success());
    }
  }
  if (tty) std::fprintf(stderr, "\n");
  SITENAV_RETURN_IF_ERROR(FromGrpcStatus(reader->Finish()));
  return last;
}

}  // namespace

int RunBench(const std::vector<std::string>& args) {
  if (!args.empty()) return Fail(absl::InvalidArgumentError("usage: sitenav bench --episodes=FILE --agents=a,b --parallel=N --out=DIR"));
  const std::string file = absl::GetFlag(FLAGS_episodes);
  if (file.empty()) return Fail(absl::InvalidArgumentError("--episodes: required (an episode set file)"));
  absl::StatusOr<std::string> bytes = ReadFile(file);
  if (!bytes.ok()) return Fail(bytes.status());
  absl::StatusOr<std::vector<v1::AgentSpec>> agents = ParseBenchAgents(absl::GetFlag(FLAGS_agents));
  if (!agents.ok()) return Fail(agents.status());
  std::string address;
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ServerChannel("orchestrator", &address);
  if (!channel.ok()) return Fail(channel.status());
  auto stub = v1::OrchestratorService::NewStub(*channel);

  v1::ImportEpisodeSetRequest import;
  import.set_episode_set_id(SetIdOf(file, *bytes));
  import.set_json(*bytes);
  import.set_y_up(absl::GetFlag(FLAGS_y_up));
  v1::ImportEpisodeSetResponse imported;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(60));
    const absl::Status status = FromGrpcStatus(stub->ImportEpisodeSet(&context, import, &imported));
    if (!status.ok()) return Fail(Annotate(status, "ImportEpisodeSet"));
  }
  std::fprintf(stderr, "episode set  %s (%u episodes)\n", imported.episode_set().episode_set_id().c_str(),
               imported.episode_set().episode_count());

  v1::CreateBenchmarkRequest create;
  v1::BenchmarkSpec* spec = create.mutable_spec();
  spec->set_episode_set_id(imported.episode_set().episode_set_id());
  for (const v1::AgentSpec& agent : *agents) *spec->add_agents() = agent;
  spec->set_parallelism(absl::GetFlag(FLAGS_parallel));
  v1::CreateBenchmarkResponse created;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(60));
    const absl::Status status = FromGrpcStatus(stub->CreateBenchmark(&context, create, &created));
    if (!status.ok()) return Fail(Annotate(status, "CreateBenchmark"));
  }
  const std::string id = created.benchmark().benchmark_id();
  std::fprintf(stderr, "benchmark    %s on %s: %u runs, %u skipped\n", id.c_str(), address.c_str(),
               created.benchmark().progress().total(), created.benchmark().skipped_run_count());
  for (const v1::SkippedRuns& skipped : created.benchmark().skipped_runs()) {
    std::fprintf(stderr, "  skipped %u %s episodes for %s: %s\n", skipped.count(),
                 v1::TaskKind_Name(skipped.task()).c_str(), skipped.agent_name().c_str(), skipped.reason().c_str());
  }
  absl::StatusOr<v1::BenchmarkEvent> last = Follow(*stub, id);
  if (!last.ok()) return Fail(Annotate(last.status(), "WatchBenchmark"));

  v1::GetBenchmarkReportRequest report_request;
  report_request.add_benchmark_ids(id);
  report_request.set_include_csv(true);
  report_request.set_include_json(true);
  report_request.set_include_plots(!absl::GetFlag(FLAGS_out).empty());
  v1::GetBenchmarkReportResponse report;
  {
    grpc::ClientContext context;
    SetDeadline(context, absl::Seconds(60));
    const absl::Status status = FromGrpcStatus(stub->GetBenchmarkReport(&context, report_request, &report));
    if (!status.ok()) return Fail(Annotate(status, "GetBenchmarkReport"));
  }
  for (const v1::ReportTable& table : report.tables()) std::printf("\n%s", orchestrator::FormatReportTable(table).c_str());
  if (!absl::GetFlag(FLAGS_out).empty()) {
    const fs::path dir = absl::GetFlag(FLAGS_out);
    std::error_code error;
    fs::create_directories(dir, error);
    if (error) return Fail(absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", error.message())));
    for (const auto& [name, text] : {std::pair<const char*, const std::string*>{"report.json", &report.json()},
                                     std::pair<const char*, const std::string*>{"report.csv", &report.csv()}}) {
      const absl::Status status = WriteFileAtomically(dir / name, *text);
      if (!status.ok()) return Fail(status);
      std::printf("%-16s %s\n", name, (dir / name).string().c_str());
    }
    for (const v1::ReportPlot& plot : report.plots()) {
      const fs::path path = dir / (plot.name() + ".png");
      const absl::Status status = WriteFileAtomically(path, plot.png().data());
      if (!status.ok()) return Fail(status);
      std::printf("%-16s %s\n", "plot", path.string().c_str());
    }
  }
  return last->state() == v1::BENCHMARK_STATE_COMPLETED ? 0 : 1;
}

}  // namespace sitenav::cli
