// The episode sets of the orchestrator, kept under its data folder as episode_sets/<id>.binpb (the
// EpisodeSet message with its episodes), each written atomically; Open() indexes the folder, so sets
// survive a restart.
//
//   SITENAV_ASSIGN_OR_RETURN(auto sets, EpisodeSetStore::Open(data_dir));
//   SITENAV_ASSIGN_OR_RETURN(bool created, sets->Put(set));  // same id + same episodes: no-op
//
// Thread-safe.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_EPISODE_SET_STORE_H_
#define SITENAV_SERVICES_ORCHESTRATOR_EPISODE_SET_STORE_H_

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sitenav/v1/orchestrator.pb.h"

namespace sitenav::orchestrator {

class EpisodeSetStore {
 public:
  // Indexes <data_dir>/episode_sets (created when missing). Unreadable files are skipped and listed in
  // warnings().
  static absl::StatusOr<std::unique_ptr<EpisodeSetStore>> Open(const std::filesystem::path& data_dir);

  // Stores `set` (its episode_count and task_counts are filled in). True when stored; false when a set
  // of that id with the same name, description and episodes exists already (a no-op); ALREADY_EXISTS when
  // one with other content does.
  absl::StatusOr<bool> Put(v1::EpisodeSet set);
  // The set with its episodes; NOT_FOUND naming the id.
  absl::StatusOr<v1::EpisodeSet> Get(const std::string& episode_set_id) const;
  // Every set without its episodes, newest first.
  std::vector<v1::EpisodeSet> List() const;
  // True when a set was deleted.
  absl::StatusOr<bool> Delete(const std::string& episode_set_id);

  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  explicit EpisodeSetStore(std::filesystem::path folder) : folder_(std::move(folder)) {}
  std::filesystem::path PathOf(const std::string& id) const { return folder_ / (id + ".binpb"); }

  const std::filesystem::path folder_;
  std::vector<std::string> warnings_;
  mutable std::mutex mutex_;
  std::map<std::string, v1::EpisodeSet> sets_;  // guarded by mutex_
};

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_EPISODE_SET_STORE_H_
