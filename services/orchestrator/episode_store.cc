#include "services/orchestrator/episode_store.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <tuple>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/file.h"
#include "common/status.h"
#include "google/protobuf/util/json_util.h"

namespace sitenav::orchestrator {
namespace {

namespace fs = std::filesystem;

constexpr char kRecord[] = "episode.json";
constexpr char kEvents[] = "events.jsonl";

double UnixNow() { return absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch()); }

absl::StatusOr<std::string> ToJson(const google::protobuf::Message& message, bool pretty) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = pretty;
  options.preserve_proto_field_names = true;
  std::string json;
  const auto status = google::protobuf::util::MessageToJsonString(message, &json, options);
  if (!status.ok()) return absl::InternalError(absl::StrCat("episode JSON: ", status.ToString()));
  return json;
}

absl::Status FromJson(const std::string& json, google::protobuf::Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = true;
  const auto status = google::protobuf::util::JsonStringToMessage(json, message, options);
  if (!status.ok()) return absl::InvalidArgumentError(status.ToString());
  return absl::OkStatus();
}

// Newest first: by creation time, then id (descending), so pages are stable while episodes are added.
bool NewerThan(const v1::Episode& a, const v1::Episode& b) {
  return std::make_tuple(a.create_time_unix_s(), a.episode_id()) > std::make_tuple(b.create_time_unix_s(), b.episode_id());
}

bool Matches(const EpisodeFilter& f, const v1::Episode& e) {
  if (f.state != v1::EPISODE_STATE_UNSPECIFIED && e.state() != f.state) return false;
  if (f.task != v1::TASK_KIND_UNSPECIFIED && e.spec().task() != f.task) return false;
  if (!f.agent_name.empty() && AgentLabel(e.agent()) != f.agent_name) return false;
  if (!f.episode_set_id.empty() && e.episode_set_id() != f.episode_set_id) return false;
  if (!f.benchmark_id.empty() && e.benchmark_id() != f.benchmark_id) return false;
  return true;
}

}  // namespace

std::string AgentLabel(const v1::AgentSpec& agent) {
  if (!agent.name().empty()) return agent.name();
  std::string kind = v1::AgentKind_Name(agent.kind());
  kind = kind.substr(std::min(kind.size(), sizeof("AGENT_KIND_") - 1));
  std::transform(kind.begin(), kind.end(), kind.begin(), [](unsigned char c) { return std::tolower(c); });
  return kind;
}

absl::StatusOr<std::unique_ptr<EpisodeStore>> EpisodeStore::Open(const fs::path& root,
                                                                  std::vector<std::string>* restarted) {
  std::unique_ptr<EpisodeStore> store(new EpisodeStore(root));
  std::error_code error;
  fs::create_directories(root / "episodes", error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", (root / "episodes").string(), ": ", error.message()));
  std::vector<v1::Episode> in_flight;
  for (const fs::directory_entry& entry : fs::directory_iterator(root / "episodes", error)) {
    if (!entry.is_directory()) continue;
    const fs::path record = entry.path() / kRecord;
    absl::StatusOr<std::string> json = ReadFile(record, 64 << 20);
    if (!json.ok()) {
      store->warnings_.push_back(json.status().ToString());
      continue;
    }
    v1::Episode episode;
    if (absl::Status parsed = FromJson(*json, &episode); !parsed.ok() || episode.episode_id().empty()) {
      store->warnings_.push_back(absl::StrCat(record.string(), ": ", parsed.ok() ? "no episode_id" : parsed.ToString()));
      continue;
    }
    if (episode.state() == v1::EPISODE_STATE_QUEUED || episode.state() == v1::EPISODE_STATE_RUNNING) {
      in_flight.push_back(episode);
    }
    store->episodes_[episode.episode_id()] = std::move(episode);
  }
  if (error) return absl::InternalError(absl::StrCat("cannot list ", (root / "episodes").string(), ": ", error.message()));
  for (v1::Episode& episode : in_flight) {
    if (restarted) restarted->push_back(episode.episode_id());
    SITENAV_RETURN_IF_ERROR(store->MarkRestarted(std::move(episode)));
  }
  return store;
}

absl::Status EpisodeStore::MarkRestarted(v1::Episode episode) {
  const std::string was = v1::EpisodeState_Name(episode.state());
  episode.set_state(v1::EPISODE_STATE_FAILED);
  episode.set_end_time_unix_s(UnixNow());
  v1::EpisodeError* error = episode.mutable_result()->mutable_error();
  error->set_reason(v1::EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED);
  error->set_message(absl::StrCat("the orchestrator restarted while the episode was ", was));
  // The stream ends as every stream does: the state change, then the result.
  SITENAV_ASSIGN_OR_RETURN(std::vector<v1::EpisodeEvent> events, Events(episode.episode_id()));
  uint64_t sequence = events.empty() ? 0 : events.back().sequence();
  v1::EpisodeEvent changed;
  changed.set_episode_id(episode.episode_id());
  changed.set_sequence(++sequence);
  changed.set_time_unix_s(episode.end_time_unix_s());
  changed.mutable_state_changed()->set_state(v1::EPISODE_STATE_FAILED);
  changed.mutable_state_changed()->set_message(error->message());
  v1::EpisodeEvent finished = changed;
  finished.set_sequence(++sequence);
  *finished.mutable_finished() = episode.result();
  SITENAV_RETURN_IF_ERROR(AppendEvent(changed));
  SITENAV_RETURN_IF_ERROR(AppendEvent(finished));
  return Save(episode);
}

absl::Status EpisodeStore::Save(const v1::Episode& episode) {
  const fs::path folder = Folder(episode.episode_id());
  std::error_code error;
  fs::create_directories(folder, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", folder.string(), ": ", error.message()));
  SITENAV_ASSIGN_OR_RETURN(const std::string json, ToJson(episode, /*pretty=*/true));
  SITENAV_RETURN_IF_ERROR(WriteFileAtomically(folder / kRecord, json + "\n"));
  std::lock_guard<std::mutex> lock(mutex_);
  episodes_[episode.episode_id()] = episode;
  return absl::OkStatus();
}

absl::Status EpisodeStore::AppendEvent(const v1::EpisodeEvent& event) {
  SITENAV_ASSIGN_OR_RETURN(const std::string json, ToJson(event, /*pretty=*/false));
  const fs::path folder = Folder(event.episode_id());
  std::lock_guard<std::mutex> lock(append_mutex_);
  std::error_code error;
  fs::create_directories(folder, error);
  // After a crash mid-append the file ends in a torn line: the next event starts a line of its own.
  bool torn = false;
  {
    std::ifstream in(folder / kEvents, std::ios::binary | std::ios::ate);
    if (in && in.tellg() > 0) {
      in.seekg(-1, std::ios::end);
      torn = in.get() != '\n';
    }
  }
  std::ofstream out(folder / kEvents, std::ios::app | std::ios::binary);
  if (torn) out << '\n';
  out << json << '\n';
  out.flush();
  if (!out) return absl::InternalError(absl::StrCat("cannot append to ", (folder / kEvents).string()));
  return absl::OkStatus();
}

std::optional<v1::Episode> EpisodeStore::Get(const std::string& episode_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = episodes_.find(episode_id);
  if (it == episodes_.end()) return std::nullopt;
  return it->second;
}

absl::StatusOr<std::vector<v1::EpisodeEvent>> EpisodeStore::Events(const std::string& episode_id) const {
  std::vector<v1::EpisodeEvent> events;
  std::ifstream in(Folder(episode_id) / kEvents, std::ios::binary);
  if (!in) return events;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    v1::EpisodeEvent event;
    // A torn line after a crash: the events around it stand.
    if (!FromJson(line, &event).ok()) continue;
    events.push_back(std::move(event));
  }
  return events;
}

absl::StatusOr<EpisodePage> EpisodeStore::List(const EpisodeFilter& filter, int page_size,
                                               const std::string& page_token) const {
  // Token: "<create_time>/<episode_id>" of the last episode of the previous page.
  std::optional<v1::Episode> after;
  if (!page_token.empty()) {
    const size_t slash = page_token.find('/');
    double time = 0;
    if (slash == std::string::npos || !absl::SimpleAtod(page_token.substr(0, slash), &time)) {
      return absl::InvalidArgumentError("page_token: not a token of this service");
    }
    after.emplace();
    after->set_create_time_unix_s(time);
    after->set_episode_id(page_token.substr(slash + 1));
  }
  std::vector<v1::Episode> matching;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, episode] : episodes_) {
      if (Matches(filter, episode) && (!after || NewerThan(*after, episode))) matching.push_back(episode);
    }
  }
  std::sort(matching.begin(), matching.end(), NewerThan);
  EpisodePage page;
  if (matching.size() > static_cast<size_t>(page_size)) {
    matching.resize(page_size);
    const v1::Episode& last = matching.back();
    char time[64];
    std::snprintf(time, sizeof(time), "%.17g", last.create_time_unix_s());
    page.next_page_token = absl::StrCat(time, "/", last.episode_id());
  }
  page.episodes = std::move(matching);
  return page;
}

std::vector<v1::Episode> EpisodeStore::InState(v1::EpisodeState state) const {
  std::vector<v1::Episode> out;
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [id, episode] : episodes_) {
    if (episode.state() == state) out.push_back(episode);
  }
  return out;
}

size_t EpisodeStore::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return episodes_.size();
}

}  // namespace sitenav::orchestrator
