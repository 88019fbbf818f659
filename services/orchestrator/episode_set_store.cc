#include "services/orchestrator/episode_set_store.h"

#include <algorithm>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/file.h"
#include "common/status.h"
#include "google/protobuf/util/message_differencer.h"

namespace sitenav::orchestrator {
namespace {

constexpr char kFolder[] = "episode_sets";
constexpr char kSuffix[] = ".binpb";

bool SameContent(const v1::EpisodeSet& a, const v1::EpisodeSet& b) {
  if (a.name() != b.name() || a.description() != b.description() || a.episodes_size() != b.episodes_size()) return false;
  for (int i = 0; i < a.episodes_size(); ++i) {
    if (!google::protobuf::util::MessageDifferencer::Equals(a.episodes(i), b.episodes(i))) return false;
  }
  return true;
}

void CountTasks(v1::EpisodeSet& set) {
  set.set_episode_count(static_cast<uint32_t>(set.episodes_size()));
  std::map<std::pair<int, std::string>, uint32_t> counts;
  for (const v1::EpisodeSpec& spec : set.episodes()) ++counts[{spec.task(), spec.robot_profile()}];
  set.clear_task_counts();
  for (const auto& [key, count] : counts) {
    v1::TaskQuota* quota = set.add_task_counts();
    quota->set_task(static_cast<v1::TaskKind>(key.first));
    quota->set_robot_profile(key.second);
    quota->set_count(count);
  }
}

}  // namespace

absl::StatusOr<std::unique_ptr<EpisodeSetStore>> EpisodeSetStore::Open(const std::filesystem::path& data_dir) {
  const std::filesystem::path folder = data_dir / kFolder;
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", folder.string(), ": ", ec.message()));
  std::unique_ptr<EpisodeSetStore> store(new EpisodeSetStore(folder));
  for (const auto& file : std::filesystem::directory_iterator(folder, ec)) {
    const std::filesystem::path path = file.path();
    if (path.extension() != kSuffix) continue;  // e.g. a temporary file of an interrupted write
    absl::StatusOr<std::string> bytes = ReadFile(path);
    v1::EpisodeSet set;
    if (!bytes.ok() || !set.ParseFromString(*bytes) || set.episode_set_id() != path.stem().string()) {
      store->warnings_.push_back(absl::StrCat(path.string(), ": not an episode set record"));
      continue;
    }
    store->sets_[set.episode_set_id()] = std::move(set);
  }
  if (ec) return absl::InternalError(absl::StrCat("cannot list ", folder.string(), ": ", ec.message()));
  return store;
}

absl::StatusOr<bool> EpisodeSetStore::Put(v1::EpisodeSet set) {
  CountTasks(set);
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sets_.find(set.episode_set_id());
  if (it != sets_.end()) {
    if (SameContent(it->second, set)) return false;
    return absl::AlreadyExistsError(absl::StrCat("episode_set_id: a set '", set.episode_set_id(),
                                                 "' with other content exists; delete it or choose another id"));
  }
  if (set.create_time_unix_s() == 0) set.set_create_time_unix_s(absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch()));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(PathOf(set.episode_set_id()), set.SerializeAsString()));
  sets_[set.episode_set_id()] = std::move(set);
  return true;
}

absl::StatusOr<v1::EpisodeSet> EpisodeSetStore::Get(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sets_.find(id);
  if (it == sets_.end()) return absl::NotFoundError(absl::StrCat("episode_set_id: no episode set '", id, "'"));
  return it->second;
}

std::vector<v1::EpisodeSet> EpisodeSetStore::List() const {
  std::vector<v1::EpisodeSet> out;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, set] : sets_) {
      v1::EpisodeSet basic = set;
      basic.clear_episodes();
      out.push_back(std::move(basic));
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const v1::EpisodeSet& a, const v1::EpisodeSet& b) {
    return a.create_time_unix_s() > b.create_time_unix_s();
  });
  return out;
}

absl::StatusOr<bool> EpisodeSetStore::Delete(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sets_.find(id);
  if (it == sets_.end()) return false;
  std::error_code ec;
  std::filesystem::remove(PathOf(id), ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot delete episode set '", id, "': ", ec.message()));
  sets_.erase(it);
  return true;
}

}  // namespace sitenav::orchestrator
