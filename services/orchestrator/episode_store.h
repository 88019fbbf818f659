// Episode records on disk: one folder per episode under the store's root,
//
//   <root>/episodes/<episode_id>/episode.json   proto JSON of v1::Episode, rewritten atomically at every
//                                               state change (readers see the old record or the new one)
//   <root>/episodes/<episode_id>/events.jsonl   the episode's event stream, one EpisodeEvent per line
//                                               (step events are the per-step trace); appended and flushed
//   <root>/episodes/<episode_id>/map_<storey>.png, maps.binpb   top-down maps, when rendered
//   <root>/episodes/<episode_id>/recording/     frames and actions (RunOptions.record_dataset), seed 004's layout
//
//   SITENAV_ASSIGN_OR_RETURN(auto store, EpisodeStore::Open(DataDir("orchestrator")));
//   SITENAV_RETURN_IF_ERROR(store->Save(episode));
//   SITENAV_RETURN_IF_ERROR(store->AppendEvent(event));
//
// Open() reports episodes an earlier process left QUEUED or RUNNING: they are marked FAILED with
// EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED (record and event stream), never forgotten. A torn last
// line of an event file (a crash mid-append) is ignored. Thread-safe.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_STORE_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_STORE_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sitenav/v1/orchestrator.pb.h"

namespace sitenav::orchestrator {

// Which episodes ListEpisodes returns (ListEpisodesRequest's filters).
struct EpisodeFilter {
  v1::EpisodeState state = v1::EPISODE_STATE_UNSPECIFIED;
  v1::TaskKind task = v1::TASK_KIND_UNSPECIFIED;
  std::string agent_name;
  std::string episode_set_id;
  std::string benchmark_id;
};

struct EpisodePage {
  std::vector<v1::Episode> episodes;
  std::string next_page_token;
};

// The label of an agent in filters and reports: its name, or its kind's ("expert").
std::string AgentLabel(const v1::AgentSpec& agent);

class EpisodeStore {
 public:
  // Opens (creating) the store under `root`. Records that do not parse are skipped and named in
  // warnings(). `restarted` (may be null) gets the ids of episodes marked FAILED as restarted.
  static absl::StatusOr<std::unique_ptr<EpisodeStore>> Open(const std::filesystem::path& root,
                                                            std::vector<std::string>* restarted = nullptr);

  // Writes the record of `episode` atomically (creating its folder) and indexes it.
  absl::Status Save(const v1::Episode& episode);
  // Appends one event to its episode's event file and flushes it.
  absl::Status AppendEvent(const v1::EpisodeEvent& event);

  std::optional<v1::Episode> Get(const std::string& episode_id) const;
  // The recorded events of an episode, in order.
  absl::StatusOr<std::vector<v1::EpisodeEvent>> Events(const std::string& episode_id) const;
  // Newest first; `page_size` already bounded by the caller. INVALID_ARGUMENT naming page_token when the
  // token is not one this store gave out.
  absl::StatusOr<EpisodePage> List(const EpisodeFilter& filter, int page_size, const std::string& page_token) const;
  // Every indexed episode in `state`.
  std::vector<v1::Episode> InState(v1::EpisodeState state) const;

  // The episode's folder (for maps and other files), relative to the root and absolute.
  static std::string RelativeFolder(const std::string& episode_id) { return "episodes/" + episode_id; }
  std::filesystem::path Folder(const std::string& episode_id) const { return root_ / RelativeFolder(episode_id); }
  const std::filesystem::path& root() const { return root_; }
  const std::vector<std::string>& warnings() const { return warnings_; }
  size_t size() const;

 private:
  explicit EpisodeStore(std::filesystem::path root) : root_(std::move(root)) {}
  absl::Status MarkRestarted(v1::Episode episode);

  const std::filesystem::path root_;
  std::vector<std::string> warnings_;
  mutable std::mutex mutex_;
  std::map<std::string, v1::Episode> episodes_;  // guarded by mutex_
  std::mutex append_mutex_;                      // one appender per store at a time
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_STORE_H_
