// sitenav.v1.OrchestratorService: the gRPC layer of the orchestrator. It validates requests, keeps the
// episodes (EpisodeStore), runs them on a bounded pool of worker threads (EpisodeRunner) and streams
// their events; no algorithm lives here.
//
//   OrchestratorServiceImpl service(OrchestratorServiceOptions::FromFlags(), &runtime.metrics());
//   runtime.AddService(&service);
//   int code = runtime.Run([&] { return service.Open(); });   // SERVING once the store is indexed
//   service.Shutdown();                                       // after the drain: running episodes end
//
// Episodes: CreateEpisode queues (at most max_queued_episodes wait; RESOURCE_EXHAUSTED beyond) and
// returns at once; max_parallel_episodes run at a time. Every state change is recorded before it is
// announced; each episode's events carry gap-free sequence numbers from 1, the last two being the final
// state change and `finished`. Downstream calls fail fast once a peer is gone (the episode ends FAILED
// naming it); before an episode starts the service waits up to peer_wait for bim and sim to be reachable.
// Shutdown() ends running and queued episodes FAILED with EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED.
// Episode sets (imported or generated) are kept by EpisodeSetStore under the data folder; an import or
// generation with an existing id and the same episodes is a no-op, with other episodes ALREADY_EXISTS.
// Benchmarks: CreateBenchmark expands a set (task filter, shard, max_episodes) times its agents into
// episode runs and a driver thread keeps `parallelism` of them in the episode queue at a time; the
// benchmark record (benchmarks/<id>.binpb) is rewritten atomically as runs finish. A benchmark a previous
// process left RUNNING is CANCELLED at start-up (its runs keep their records). Reports are computed by
// benchmark_report.h over the benchmark's finished episodes.
// Datasets: episodes run with RunOptions.record_dataset keep their frames and actions in
// episodes/<id>/recording/ (seed 004's layout); ExportDataset links the chosen ones into
// datasets/<dataset_id>/<episode_id>/, replacing the folder as a whole.
// Until Open() succeeds every RPC answers UNAVAILABLE.
// Thread-safe.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_ORCHESTRATOR_SERVICE_H_
#define SITENAV_SERVICES_ORCHESTRATOR_ORCHESTRATOR_SERVICE_H_

#include <atomic>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "services/orchestrator/episode_context.h"
#include "services/orchestrator/episode_set_store.h"
#include "services/orchestrator/episode_store.h"
#include "sitenav/v1/orchestrator.grpc.pb.h"

namespace prometheus {
class Registry;
}  // namespace prometheus

namespace sitenav::orchestrator {

struct OrchestratorServiceOptions {
  // Folder of the episode records (episodes/<id>/).
  std::filesystem::path data_dir;
  // Episodes running at once (worker threads).
  int max_parallel_episodes = 2;
  // Episodes waiting for a worker at most; more are RESOURCE_EXHAUSTED.
  int max_queued_episodes = 1000;
  // host:port of the peers, by service name ("bim", "planner", "sim", "mapping", "vlm", "trigger");
  // missing ones are not connected.
  std::map<std::string, std::string> peers;
  // Deadlines of the episodes' calls (Downstream).
  absl::Duration call_timeout = absl::Seconds(30);
  absl::Duration session_timeout = absl::Seconds(180);
  absl::Duration vlm_timeout = absl::Seconds(120);
  // How long an episode about to start waits for bim and sim to be reachable.
  absl::Duration peer_wait = absl::Seconds(10);

  // --data_dir (DataDir("orchestrator")), --max_parallel_episodes, --max_queued_episodes, the
  // --<service>_addr flags and the --orchestrator_*_s deadlines.
  static OrchestratorServiceOptions FromFlags();
};

class OrchestratorServiceImpl final : public v1::OrchestratorService::Service {
 public:
  explicit OrchestratorServiceImpl(OrchestratorServiceOptions options, prometheus::Registry* metrics = nullptr);
  ~OrchestratorServiceImpl() override;  // Shutdown()

  // Opens the store (marking episodes an earlier process left in flight FAILED), connects the peers and
  // starts the workers.
  absl::Status Open();
  // Ends running episodes (their runners stop at the next step) and queued ones FAILED as restarted,
  // records them, and joins the workers. Idempotent.
  void Shutdown();

  grpc::Status CreateEpisode(grpc::ServerContext* context, const v1::CreateEpisodeRequest* request,
                             v1::CreateEpisodeResponse* response) override;
  grpc::Status WatchEpisode(grpc::ServerContext* context, const v1::WatchEpisodeRequest* request,
                            grpc::ServerWriter<v1::WatchEpisodeResponse>* writer) override;
  grpc::Status GetEpisode(grpc::ServerContext* context, const v1::GetEpisodeRequest* request,
                          v1::GetEpisodeResponse* response) override;
  grpc::Status ListEpisodes(grpc::ServerContext* context, const v1::ListEpisodesRequest* request,
                            v1::ListEpisodesResponse* response) override;
  grpc::Status ListEpisodeSteps(grpc::ServerContext* context, const v1::ListEpisodeStepsRequest* request,
                                v1::ListEpisodeStepsResponse* response) override;
  grpc::Status GetEpisodeMap(grpc::ServerContext* context, const v1::GetEpisodeMapRequest* request,
                             v1::GetEpisodeMapResponse* response) override;
  grpc::Status CancelEpisode(grpc::ServerContext* context, const v1::CancelEpisodeRequest* request,
                             v1::CancelEpisodeResponse* response) override;

  grpc::Status ImportEpisodeSet(grpc::ServerContext* context, const v1::ImportEpisodeSetRequest* request,
                                v1::ImportEpisodeSetResponse* response) override;
  grpc::Status GenerateEpisodeSet(grpc::ServerContext* context, const v1::GenerateEpisodeSetRequest* request,
                                  v1::GenerateEpisodeSetResponse* response) override;
  grpc::Status GetEpisodeSet(grpc::ServerContext* context, const v1::GetEpisodeSetRequest* request,
                             v1::GetEpisodeSetResponse* response) override;
  grpc::Status ExportEpisodeSet(grpc::ServerContext* context, const v1::ExportEpisodeSetRequest* request,
                                v1::ExportEpisodeSetResponse* response) override;
  grpc::Status ListEpisodeSets(grpc::ServerContext* context, const v1::ListEpisodeSetsRequest* request,
                               v1::ListEpisodeSetsResponse* response) override;
  grpc::Status DeleteEpisodeSet(grpc::ServerContext* context, const v1::DeleteEpisodeSetRequest* request,
                                v1::DeleteEpisodeSetResponse* response) override;

  grpc::Status CreateBenchmark(grpc::ServerContext* context, const v1::CreateBenchmarkRequest* request,
                               v1::CreateBenchmarkResponse* response) override;
  grpc::Status WatchBenchmark(grpc::ServerContext* context, const v1::WatchBenchmarkRequest* request,
                              grpc::ServerWriter<v1::WatchBenchmarkResponse>* writer) override;
  grpc::Status GetBenchmark(grpc::ServerContext* context, const v1::GetBenchmarkRequest* request,
                            v1::GetBenchmarkResponse* response) override;
  grpc::Status ListBenchmarks(grpc::ServerContext* context, const v1::ListBenchmarksRequest* request,
                              v1::ListBenchmarksResponse* response) override;
  grpc::Status CancelBenchmark(grpc::ServerContext* context, const v1::CancelBenchmarkRequest* request,
                               v1::CancelBenchmarkResponse* response) override;
  grpc::Status GetBenchmarkReport(grpc::ServerContext* context, const v1::GetBenchmarkReportRequest* request,
                                  v1::GetBenchmarkReportResponse* response) override;
  grpc::Status ExportDataset(grpc::ServerContext* context, const v1::ExportDatasetRequest* request,
                             v1::ExportDatasetResponse* response) override;

 private:
  struct Entry;
  struct Metrics;
  struct BenchmarkRun;

  absl::StatusOr<std::shared_ptr<Entry>> Find(const std::string& episode_id);
  // `episode_set_id` and `benchmark_id` tag episodes a benchmark creates.
  absl::Status Create(const v1::CreateEpisodeRequest& request, v1::Episode* episode,
                      const std::string& episode_set_id = "", const std::string& benchmark_id = "");
  // Cancels a queued or running episode; does not wait for a running one to stop.
  void CancelEntry(Entry& entry);
  absl::StatusOr<std::shared_ptr<BenchmarkRun>> FindBenchmark(const std::string& benchmark_id);
  // Keeps the benchmark's runs in the queue, `parallelism` at a time, until all finished or cancelled.
  void DriveBenchmark(const std::shared_ptr<BenchmarkRun>& run);
  // Indexes the benchmark records (CANCELLING those a previous process left RUNNING).
  absl::Status LoadBenchmarks();
  // Writes the benchmark record; run->mutex held.
  void SaveBenchmark(const BenchmarkRun& run);
  void Work();
  void RunEpisode(const std::shared_ptr<Entry>& entry);
  // Numbers, records and announces an event; entry->mutex held.
  void Publish(Entry& entry, v1::EpisodeEvent event);
  // Records the final state and its two events; entry->mutex held.
  void Finish(Entry& entry, v1::EpisodeState state, v1::EpisodeResult result, const std::string& why);
  // Recorded events of a finished episode loaded from disk; entry->mutex held.
  void LoadEvents(Entry& entry);
  absl::StatusOr<v1::GetEpisodeMapResponse> RenderMaps(const v1::Episode& episode,
                                                       const std::vector<v1::EpisodeEvent>& events);
  absl::Status CheckPeers(Entry& entry);

  const OrchestratorServiceOptions options_;
  std::unique_ptr<Metrics> metrics_;
  std::unique_ptr<EpisodeStore> store_;
  std::unique_ptr<EpisodeSetStore> sets_;
  Downstream downstream_;
  std::map<std::string, std::shared_ptr<grpc::Channel>> channels_;
  std::atomic<bool> open_{false};

  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Entry>> entries_;  // guarded by mutex_
  std::deque<std::shared_ptr<Entry>> queue_;               // guarded by mutex_
  std::condition_variable queue_changed_;
  bool stopping_ = false;  // guarded by mutex_
  std::vector<std::thread> workers_;
  std::map<std::string, std::shared_ptr<BenchmarkRun>> benchmarks_;  // guarded by mutex_
  std::vector<std::thread> drivers_;                                  // guarded by mutex_
  std::mutex export_mutex_;  // one ExportDataset writes the datasets folder at a time
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_ORCHESTRATOR_SERVICE_H_
