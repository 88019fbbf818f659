#include "services/orchestrator/orchestrator_service.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/client.h"
#include "common/config.h"
#include "common/file.h"
#include "common/log.h"
#include "common/sha256.h"
#include "common/status.h"
#include "google/protobuf/util/message_differencer.h"
#include "grpcpp/client_context.h"
#include "grpcpp/server_context.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "services/orchestrator/episode_runner.h"
#include "services/orchestrator/top_down_map.h"

ABSL_FLAG(int, max_parallel_episodes, 2, "Episodes the orchestrator runs at once (worker threads)");
ABSL_FLAG(int, max_queued_episodes, 1000, "Episodes waiting for a worker at most; more are RESOURCE_EXHAUSTED");
ABSL_FLAG(double, orchestrator_call_timeout_s, 30, "Deadline of each episode call to a peer service, in seconds");
ABSL_FLAG(double, orchestrator_session_timeout_s, 180,
          "Deadline of creating a simulator session (world download and navmesh build), in seconds");
ABSL_FLAG(double, orchestrator_vlm_timeout_s, 120, "Deadline of each episode call to the VLM proxy, in seconds");
ABSL_FLAG(double, orchestrator_peer_wait_s, 10,
          "How long an episode about to start waits for bim and sim to be reachable, in seconds");

namespace sitenav::orchestrator {
namespace {

constexpr char kPeerNames[][8] = {"bim", "planner", "sim", "mapping", "vlm", "trigger"};
constexpr size_t kMaxIdLength = 128;
constexpr char kMapsFile[] = "maps.binpb";

double UnixNow() { return absl::ToDoubleSeconds(absl::Now() - absl::UnixEpoch()); }

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string EnumLabel(const std::string& name, size_t prefix) { return Lower(name.substr(std::min(prefix, name.size()))); }
std::string StateLabel(v1::EpisodeState s) { return EnumLabel(v1::EpisodeState_Name(s), sizeof("EPISODE_STATE_") - 1); }
std::string TaskLabel(v1::TaskKind t) { return EnumLabel(v1::TaskKind_Name(t), sizeof("TASK_KIND_") - 1); }
std::string AgentKindLabel(v1::AgentKind k) { return EnumLabel(v1::AgentKind_Name(k), sizeof("AGENT_KIND_") - 1); }

bool Finished(v1::EpisodeState s) {
  return s == v1::EPISODE_STATE_COMPLETED || s == v1::EPISODE_STATE_FAILED || s == v1::EPISODE_STATE_CANCELLED;
}

absl::Status CheckId(const std::string& id, const std::string& field) {
  if (id.empty() || id.size() > kMaxIdLength) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": must be 1-", kMaxIdLength, " characters"));
  }
  for (unsigned char c : id) {
    if (!std::isalnum(c) && c != '.' && c != '_' && c != '-') {
      return absl::InvalidArgumentError(absl::StrCat(field, ": '", id.substr(0, 80), "' has characters outside [A-Za-z0-9._-]"));
    }
  }
  if (id == "." || id == "..") return absl::InvalidArgumentError(absl::StrCat(field, ": '", id, "' is not an id"));
  return absl::OkStatus();
}

absl::Status CheckPoint(const v1::Point3& p, const std::string& field) {
  if (!std::isfinite(p.x_m()) || !std::isfinite(p.y_m()) || !std::isfinite(p.z_m())) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": coordinates must be finite"));
  }
  return absl::OkStatus();
}

absl::Status CheckText(const std::string& text, size_t max, const std::string& field) {
  if (text.size() > max) return absl::InvalidArgumentError(absl::StrCat(field, ": longer than ", max, " characters"));
  return absl::OkStatus();
}

absl::Status ValidateSpec(const v1::EpisodeSpec& spec) {
  if (!v1::TaskKind_IsValid(spec.task()) || spec.task() == v1::TASK_KIND_UNSPECIFIED) {
    return absl::InvalidArgumentError("spec.task: required (INSPECTION_ROUTE, OBJECT_NAV, INTERACTIVE_OBJECT_NAV, LAND_AIR_POINT_GOAL)");
  }
  if (spec.building_id().empty() == spec.scene_id().empty()) {
    return absl::InvalidArgumentError("spec.building_id: exactly one of building_id and scene_id is required");
  }
  if (!spec.building_id().empty() && !IsSha256Hex(spec.building_id())) {
    return absl::InvalidArgumentError(absl::StrCat("spec.building_id: '", spec.building_id().substr(0, 80),
                                                   "' is not a building id (64 lower-case hex digits)"));
  }
  if (!spec.scene_id().empty()) SITENAV_RETURN_IF_ERROR(CheckId(spec.scene_id(), "spec.scene_id"));
  if (!spec.episode_id().empty()) SITENAV_RETURN_IF_ERROR(CheckText(spec.episode_id(), kMaxIdLength, "spec.episode_id"));
  SITENAV_RETURN_IF_ERROR(CheckText(spec.robot_profile(), 64, "spec.robot_profile"));
  SITENAV_RETURN_IF_ERROR(CheckText(spec.object_category(), 128, "spec.object_category"));
  SITENAV_RETURN_IF_ERROR(CheckText(spec.instruction(), 4096, "spec.instruction"));
  SITENAV_RETURN_IF_ERROR(CheckText(spec.start_code(), 32, "spec.start_code"));
  SITENAV_RETURN_IF_ERROR(CheckText(spec.target_code(), 32, "spec.target_code"));
  if (spec.has_start_position()) SITENAV_RETURN_IF_ERROR(CheckPoint(spec.start_position(), "spec.start_position"));
  if (spec.has_start_rotation()) {
    const v1::Quaternion& q = spec.start_rotation();
    const double norm = std::sqrt(q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z());
    if (!std::isfinite(norm) || std::abs(norm - 1.0) > 1e-3) {
      return absl::InvalidArgumentError("spec.start_rotation: must be a unit quaternion");
    }
  }
  for (int i = 0; i < spec.goals_size(); ++i) {
    const v1::EpisodeGoal& goal = spec.goals(i);
    const std::string field = absl::StrCat("spec.goals[", i, "]");
    if (goal.has_position()) SITENAV_RETURN_IF_ERROR(CheckPoint(goal.position(), field + ".position"));
    if (!std::isfinite(goal.radius_m()) || goal.radius_m() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".radius_m: must be finite and not negative"));
    }
    if (!goal.has_position() && goal.space_code().empty() && goal.object_category().empty()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": needs a position, space_code or object_category"));
    }
  }
  for (int i = 0; i < spec.reference_path().points_size(); ++i) {
    SITENAV_RETURN_IF_ERROR(CheckPoint(spec.reference_path().points(i), absl::StrCat("spec.reference_path.points[", i, "]")));
  }
  if (spec.has_max_steps() && (spec.max_steps() == 0 || spec.max_steps() > 100000)) {
    return absl::InvalidArgumentError("spec.max_steps: must be 1 to 100000");
  }
  if (spec.has_success_distance_m() &&
      (!std::isfinite(spec.success_distance_m()) || spec.success_distance_m() <= 0 || spec.success_distance_m() > 100)) {
    return absl::InvalidArgumentError("spec.success_distance_m: must be in (0, 100] metres");
  }
  const bool has_goal_position = std::any_of(spec.goals().begin(), spec.goals().end(),
                                             [](const v1::EpisodeGoal& g) { return g.has_position(); });
  switch (spec.task()) {
    case v1::TASK_KIND_INSPECTION_ROUTE:
      if (spec.target_code().empty() && spec.instruction().empty() && !has_goal_position) {
        return absl::InvalidArgumentError("spec.target_code: an inspection needs target_code, an instruction or goals");
      }
      if (spec.start_code().empty() && spec.instruction().empty() && !spec.has_start_position()) {
        return absl::InvalidArgumentError("spec.start_code: an inspection needs start_code, an instruction or start_position");
      }
      break;
    case v1::TASK_KIND_OBJECT_NAV:
    case v1::TASK_KIND_INTERACTIVE_OBJECT_NAV:
      if (spec.object_category().empty() && !has_goal_position) {
        return absl::InvalidArgumentError("spec.object_category: object search needs a category or goals");
      }
      if (!spec.has_start_position()) return absl::InvalidArgumentError("spec.start_position: required");
      break;
    default:
      if (!has_goal_position) return absl::InvalidArgumentError("spec.goals: a point-goal episode needs a goal position");
      if (!spec.has_start_position()) return absl::InvalidArgumentError("spec.start_position: required");
      break;
  }
  return absl::OkStatus();
}

absl::Status ValidateRequest(const v1::CreateEpisodeRequest& request) {
  if (!request.episode_id().empty()) SITENAV_RETURN_IF_ERROR(CheckId(request.episode_id(), "episode_id"));
  SITENAV_RETURN_IF_ERROR(ValidateSpec(request.spec()));
  const v1::AgentSpec& agent = request.agent();
  if (!v1::AgentKind_IsValid(agent.kind()) || agent.kind() == v1::AGENT_KIND_UNSPECIFIED) {
    return absl::InvalidArgumentError("agent.kind: required (VLM, EXPERT, FRONTIER, VALUE_MAP)");
  }
  SITENAV_RETURN_IF_ERROR(CheckText(agent.name(), 64, "agent.name"));
  if (agent.vlm().has_temperature() && (!std::isfinite(agent.vlm().temperature()) || agent.vlm().temperature() < 0 ||
                                        agent.vlm().temperature() > 2)) {
    return absl::InvalidArgumentError("agent.vlm.temperature: must be in [0, 2]");
  }
  if (agent.vlm().has_actions_per_call() && (agent.vlm().actions_per_call() == 0 || agent.vlm().actions_per_call() > 20)) {
    return absl::InvalidArgumentError("agent.vlm.actions_per_call: must be 1 to 20");
  }
  if (agent.route_planning().has_candidate_count() &&
      (agent.route_planning().candidate_count() == 0 || agent.route_planning().candidate_count() > 20)) {
    return absl::InvalidArgumentError("agent.route_planning.candidate_count: must be 1 to 20");
  }
  const v1::RunOptions& options = request.options();
  if (options.has_timeout_s() && (!std::isfinite(options.timeout_s()) || options.timeout_s() <= 0 ||
                                  options.timeout_s() > 7 * 86400)) {
    return absl::InvalidArgumentError("options.timeout_s: must be in (0, 604800] seconds");
  }
  return absl::OkStatus();
}

std::string NewEpisodeId() {
  static std::mutex mutex;
  static std::mt19937_64 random(std::random_device{}());
  std::lock_guard<std::mutex> lock(mutex);
  return absl::StrFormat("ep-%s-%06x", absl::FormatTime("%Y%m%dT%H%M%S", absl::Now(), absl::UTCTimeZone()),
                         random() & 0xffffff);
}

absl::StatusOr<int> PageOffset(const std::string& token) {
  if (token.empty()) return 0;
  int offset = 0;
  if (!absl::SimpleAtoi(token, &offset) || offset < 0) return absl::InvalidArgumentError("page_token: not a token of this service");
  return offset;
}

}  // namespace

struct OrchestratorServiceImpl::Metrics {
  explicit Metrics(prometheus::Registry& registry)
      : episodes(prometheus::BuildCounter()
                     .Name("sitenav_orchestrator_episodes_total")
                     .Help("Episodes by state reached (queued, running, completed, failed, cancelled), task and agent kind")
                     .Register(registry)),
        successes(prometheus::BuildCounter()
                      .Name("sitenav_orchestrator_episode_successes_total")
                      .Help("Completed episodes whose task succeeded, by task and agent kind")
                      .Register(registry)),
        running(prometheus::BuildGauge()
                    .Name("sitenav_orchestrator_episodes_running")
                    .Help("Episodes running now")
                    .Register(registry)
                    .Add({})),
        queued(prometheus::BuildGauge()
                   .Name("sitenav_orchestrator_episodes_queued")
                   .Help("Episodes waiting for a worker")
                   .Register(registry)
                   .Add({})),
        step_seconds(prometheus::BuildHistogram()
                         .Name("sitenav_orchestrator_step_seconds")
                         .Help("Wall time of one control step of an episode (agent decision and simulation)")
                         .Register(registry)
                         .Add({}, prometheus::Histogram::BucketBoundaries{0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1, 3, 10,
                                                                          30})) {}

  void Count(v1::EpisodeState state, const v1::Episode& e) {
    episodes
        .Add({{"state", StateLabel(state)}, {"task", TaskLabel(e.spec().task())}, {"agent", AgentKindLabel(e.agent().kind())}})
        .Increment();
  }

  prometheus::Family<prometheus::Counter>& episodes;
  prometheus::Family<prometheus::Counter>& successes;
  prometheus::Gauge& running;
  prometheus::Gauge& queued;
  prometheus::Histogram& step_seconds;
};

// One episode known to this process: its record, its events (for watchers) and its cancel flag.
struct OrchestratorServiceImpl::Entry {
  std::mutex mutex;
  std::condition_variable changed;
  v1::Episode episode;                   // guarded by mutex
  std::vector<v1::EpisodeEvent> events;  // guarded by mutex; loaded lazily for episodes from disk
  bool events_loaded = true;             // guarded by mutex
  std::atomic<bool> cancel{false};
  std::atomic<bool> shutting_down{false};
};

OrchestratorServiceOptions OrchestratorServiceOptions::FromFlags() {
  OrchestratorServiceOptions options;
  options.data_dir = DataDir("orchestrator");
  options.max_parallel_episodes = std::max(1, absl::GetFlag(FLAGS_max_parallel_episodes));
  options.max_queued_episodes = std::max(0, absl::GetFlag(FLAGS_max_queued_episodes));
  for (const char* name : kPeerNames) options.peers[name] = PeerAddress(name);
  options.call_timeout = absl::Seconds(absl::GetFlag(FLAGS_orchestrator_call_timeout_s));
  options.session_timeout = absl::Seconds(absl::GetFlag(FLAGS_orchestrator_session_timeout_s));
  options.vlm_timeout = absl::Seconds(absl::GetFlag(FLAGS_orchestrator_vlm_timeout_s));
  options.peer_wait = absl::Seconds(absl::GetFlag(FLAGS_orchestrator_peer_wait_s));
  return options;
}

OrchestratorServiceImpl::OrchestratorServiceImpl(OrchestratorServiceOptions options, prometheus::Registry* metrics)
    : options_(std::move(options)) {
  if (metrics != nullptr) metrics_ = std::make_unique<Metrics>(*metrics);
}

OrchestratorServiceImpl::~OrchestratorServiceImpl() { Shutdown(); }

absl::Status OrchestratorServiceImpl::Open() {
  if (options_.data_dir.empty()) return absl::InvalidArgumentError("--data_dir: required");
  std::vector<std::string> restarted;
  SITENAV_ASSIGN_OR_RETURN(store_, EpisodeStore::Open(options_.data_dir, &restarted));
  for (const std::string& warning : store_->warnings()) log::Warning("episode store", {{"skipped", warning}});
  for (const std::string& id : restarted) {
    log::Warning("episode was in flight when the orchestrator stopped; marked FAILED", {{"episode_id", id}});
  }
  // Downstream calls fail fast once a peer is gone (an outage ends the episode instead of holding it until
  // the deadline); CheckPeers waits for bim and sim before an episode starts.
  ChannelOptions channel_options;
  channel_options.wait_for_ready = false;
  for (const auto& [name, address] : options_.peers) {
    if (address.empty()) continue;
    SITENAV_ASSIGN_OR_RETURN(channels_[name], NewChannel(address, channel_options));
  }
  auto channel = [&](const char* name) { return channels_.count(name) ? channels_[name] : nullptr; };
  if (auto c = channel("bim")) downstream_.bim = v1::BimService::NewStub(c);
  if (auto c = channel("planner")) downstream_.planner = v1::PlannerService::NewStub(c);
  if (auto c = channel("sim")) downstream_.sim = v1::SimService::NewStub(c);
  if (auto c = channel("mapping")) downstream_.mapping = v1::MappingService::NewStub(c);
  if (auto c = channel("vlm")) downstream_.vlm = v1::VlmService::NewStub(c);
  if (auto c = channel("trigger")) downstream_.trigger = v1::TriggerService::NewStub(c);
  downstream_.call_timeout = options_.call_timeout;
  downstream_.session_timeout = options_.session_timeout;
  downstream_.vlm_timeout = options_.vlm_timeout;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (v1::EpisodeState state : {v1::EPISODE_STATE_COMPLETED, v1::EPISODE_STATE_FAILED, v1::EPISODE_STATE_CANCELLED}) {
      for (v1::Episode& episode : store_->InState(state)) {
        auto entry = std::make_shared<Entry>();
        entry->events_loaded = false;
        const std::string id = episode.episode_id();
        entry->episode = std::move(episode);
        entries_[id] = std::move(entry);
      }
    }
    for (int i = 0; i < options_.max_parallel_episodes; ++i) workers_.emplace_back([this] { Work(); });
  }
  log::Info("episode store open", {{"episodes", store_->size()}, {"restarted", restarted.size()},
                                   {"data_dir", options_.data_dir.string()}});
  open_ = true;
  return absl::OkStatus();
}

void OrchestratorServiceImpl::Shutdown() {
  std::vector<std::shared_ptr<Entry>> queued, all;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    queued.assign(queue_.begin(), queue_.end());
    queue_.clear();
    for (auto& [id, entry] : entries_) all.push_back(entry);
  }
  queue_changed_.notify_all();
  for (auto& entry : all) {
    entry->shutting_down = true;
    entry->cancel = true;
  }
  for (auto& entry : queued) {
    std::lock_guard<std::mutex> lock(entry->mutex);
    if (entry->episode.state() != v1::EPISODE_STATE_QUEUED) continue;
    v1::EpisodeResult result;
    result.mutable_error()->set_reason(v1::EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED);
    result.mutable_error()->set_message("the orchestrator shut down before the episode ran");
    Finish(*entry, v1::EPISODE_STATE_FAILED, std::move(result), "the orchestrator shut down");
  }
  for (std::thread& worker : workers_) worker.join();
  workers_.clear();
}

absl::StatusOr<std::shared_ptr<OrchestratorServiceImpl::Entry>> OrchestratorServiceImpl::Find(const std::string& id) {
  if (!open_) return absl::UnavailableError("the episode store is not open yet");
  if (id.empty()) return absl::InvalidArgumentError("episode_id: required");
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(id);
  if (it == entries_.end()) return absl::NotFoundError(absl::StrCat("episode_id: no episode '", id.substr(0, 128), "'"));
  return it->second;
}

void OrchestratorServiceImpl::Publish(Entry& entry, v1::EpisodeEvent event) {
  LoadEvents(entry);
  event.set_episode_id(entry.episode.episode_id());
  event.set_sequence(entry.events.size() + 1);
  if (event.time_unix_s() == 0) event.set_time_unix_s(UnixNow());
  if (absl::Status s = store_->AppendEvent(event); !s.ok()) {
    log::Error("cannot record an episode event", {{"episode_id", event.episode_id()}, {"error", s.ToString()}});
  }
  entry.events.push_back(std::move(event));
  entry.changed.notify_all();
}

void OrchestratorServiceImpl::LoadEvents(Entry& entry) {
  if (entry.events_loaded) return;
  absl::StatusOr<std::vector<v1::EpisodeEvent>> events = store_->Events(entry.episode.episode_id());
  if (events.ok()) entry.events = *std::move(events);
  entry.events_loaded = true;
}

void OrchestratorServiceImpl::Finish(Entry& entry, v1::EpisodeState state, v1::EpisodeResult result,
                                     const std::string& why) {
  v1::Episode& e = entry.episode;
  e.set_state(state);
  e.set_end_time_unix_s(UnixNow());
  result.mutable_artifacts()->set_record_path(EpisodeStore::RelativeFolder(e.episode_id()) + "/episode.json");
  *e.mutable_result() = std::move(result);
  e.set_steps_done(e.result().metrics().steps());
  if (absl::Status s = store_->Save(e); !s.ok()) {
    log::Error("cannot record an episode", {{"episode_id", e.episode_id()}, {"error", s.ToString()}});
  }
  v1::EpisodeEvent changed;
  changed.mutable_state_changed()->set_state(state);
  changed.mutable_state_changed()->set_message(why);
  Publish(entry, std::move(changed));
  v1::EpisodeEvent finished;
  *finished.mutable_finished() = e.result();
  Publish(entry, std::move(finished));
  if (metrics_) {
    metrics_->Count(state, e);
    if (state == v1::EPISODE_STATE_COMPLETED && e.result().metrics().success()) {
      metrics_->successes.Add({{"task", TaskLabel(e.spec().task())}, {"agent", AgentKindLabel(e.agent().kind())}}).Increment();
    }
  }
  log::Info("episode finished", {{"episode_id", e.episode_id()}, {"state", StateLabel(state)},
                                 {"success", e.result().metrics().success()}, {"steps", e.steps_done()},
                                 {"error", e.result().error().message()}});
}

absl::Status OrchestratorServiceImpl::Create(const v1::CreateEpisodeRequest& request, v1::Episode* out) {
  if (!open_) return absl::UnavailableError("the episode store is not open yet");
  SITENAV_RETURN_IF_ERROR(ValidateRequest(request));
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopping_) return absl::UnavailableError("the orchestrator is shutting down");
  std::string id = request.episode_id();
  if (!id.empty()) {
    auto it = entries_.find(id);
    if (it != entries_.end()) {
      std::lock_guard<std::mutex> entry_lock(it->second->mutex);
      const v1::Episode& e = it->second->episode;
      using google::protobuf::util::MessageDifferencer;
      if (!MessageDifferencer::Equals(e.spec(), request.spec()) || !MessageDifferencer::Equals(e.agent(), request.agent()) ||
          !MessageDifferencer::Equals(e.options(), request.options())) {
        return absl::AlreadyExistsError(absl::StrCat("episode_id: '", id, "' exists with a different request"));
      }
      *out = e;
      return absl::OkStatus();
    }
  } else {
    do id = NewEpisodeId();
    while (entries_.count(id));
  }
  if (queue_.size() >= static_cast<size_t>(options_.max_queued_episodes)) {
    return absl::ResourceExhaustedError(absl::StrCat(queue_.size(), " episodes are queued (--max_queued_episodes); retry later"));
  }
  auto entry = std::make_shared<Entry>();
  v1::Episode& e = entry->episode;
  e.set_episode_id(id);
  *e.mutable_spec() = request.spec();
  *e.mutable_agent() = request.agent();
  *e.mutable_options() = request.options();
  e.set_state(v1::EPISODE_STATE_QUEUED);
  e.set_create_time_unix_s(UnixNow());
  if (request.spec().has_max_steps()) e.set_step_budget(request.spec().max_steps());
  SITENAV_RETURN_IF_ERROR(store_->Save(e));
  {
    std::lock_guard<std::mutex> entry_lock(entry->mutex);
    v1::EpisodeEvent queued;
    queued.mutable_state_changed()->set_state(v1::EPISODE_STATE_QUEUED);
    queued.mutable_state_changed()->set_message("waiting for a worker");
    Publish(*entry, std::move(queued));
    *out = e;
  }
  entries_[id] = entry;
  queue_.push_back(entry);
  if (metrics_) {
    metrics_->Count(v1::EPISODE_STATE_QUEUED, e);
    metrics_->queued.Set(static_cast<double>(queue_.size()));
  }
  queue_changed_.notify_one();
  return absl::OkStatus();
}

void OrchestratorServiceImpl::Work() {
  for (;;) {
    std::shared_ptr<Entry> entry;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      queue_changed_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      entry = queue_.front();
      queue_.pop_front();
      if (metrics_) metrics_->queued.Set(static_cast<double>(queue_.size()));
    }
    RunEpisode(entry);
  }
}

absl::Status OrchestratorServiceImpl::CheckPeers(Entry& entry) {
  const auto deadline = std::chrono::system_clock::now() + absl::ToChronoMilliseconds(options_.peer_wait);
  for (const char* name : {"bim", "sim"}) {
    auto it = channels_.find(name);
    if (it == channels_.end()) continue;
    bool connected = false;
    while (!connected && std::chrono::system_clock::now() < deadline && !entry.cancel) {
      connected = it->second->WaitForConnected(
          std::min(deadline, std::chrono::system_clock::now() + std::chrono::milliseconds(200)));
    }
    if (!connected && !entry.cancel) {
      return absl::UnavailableError(absl::StrCat(name, " at ", options_.peers.at(name), " is unreachable (waited ",
                                                 absl::FormatDuration(options_.peer_wait), ")"));
    }
  }
  return absl::OkStatus();
}

void OrchestratorServiceImpl::RunEpisode(const std::shared_ptr<Entry>& entry) {
  v1::Episode episode;
  {
    std::lock_guard<std::mutex> lock(entry->mutex);
    if (entry->episode.state() != v1::EPISODE_STATE_QUEUED) return;  // cancelled while queued
    entry->episode.set_state(v1::EPISODE_STATE_RUNNING);
    entry->episode.set_start_time_unix_s(UnixNow());
    if (absl::Status s = store_->Save(entry->episode); !s.ok()) {
      log::Error("cannot record an episode", {{"episode_id", entry->episode.episode_id()}, {"error", s.ToString()}});
    }
    v1::EpisodeEvent running;
    running.mutable_state_changed()->set_state(v1::EPISODE_STATE_RUNNING);
    running.mutable_state_changed()->set_message("started");
    Publish(*entry, std::move(running));
    episode = entry->episode;
  }
  if (metrics_) {
    metrics_->Count(v1::EPISODE_STATE_RUNNING, episode);
    metrics_->running.Increment();
  }
  v1::EpisodeResult result;
  v1::EpisodeState state = v1::EPISODE_STATE_FAILED;
  std::string why;
  if (absl::Status peers = CheckPeers(*entry); !peers.ok()) {
    const std::string service(peers.message().substr(0, peers.message().find(' ')));
    result.mutable_error()->set_reason(v1::EPISODE_ERROR_REASON_DOWNSTREAM_UNAVAILABLE);
    result.mutable_error()->set_service(service);
    result.mutable_error()->set_grpc_code(static_cast<int>(absl::StatusCode::kUnavailable));
    result.mutable_error()->set_message(std::string(peers.message()));
    why = result.error().message();
  } else {
    absl::Time last_step = absl::Now();
    EpisodeRunner runner(
        downstream_, episode.episode_id(), episode.spec(), episode.agent(), episode.options(),
        [&](v1::EpisodeEvent event) {
          const absl::Time now = absl::Now();
          std::lock_guard<std::mutex> lock(entry->mutex);
          if (event.has_step()) {
            if (metrics_ && event.step().step_index() > 0) metrics_->step_seconds.Observe(absl::ToDoubleSeconds(now - last_step));
            last_step = now;
            entry->episode.set_steps_done(event.step().step_index() + 1);
            entry->episode.set_subtask_index(event.step().subtask_index());
          } else if (event.has_subtask_advanced()) {
            entry->episode.set_subtask_index(event.subtask_advanced().next_index());
          }
          Publish(*entry, std::move(event));
        },
        &entry->cancel);
    result = runner.Run();
    state = runner.outcome();
    why = state == v1::EPISODE_STATE_FAILED ? result.error().message() : "ran to its end";
    if (state == v1::EPISODE_STATE_CANCELLED) {
      why = "cancelled by a caller";
      if (entry->shutting_down) {
        state = v1::EPISODE_STATE_FAILED;
        result.mutable_error()->set_reason(v1::EPISODE_ERROR_REASON_ORCHESTRATOR_RESTARTED);
        result.mutable_error()->set_message("the orchestrator shut down while the episode ran");
        why = result.error().message();
      }
    }
  }
  if (!episode.options().skip_top_down_map() && state != v1::EPISODE_STATE_CANCELLED && !entry->shutting_down) {
    std::vector<v1::EpisodeEvent> events;
    {
      std::lock_guard<std::mutex> lock(entry->mutex);
      events = entry->events;
    }
    v1::Episode with_result = episode;
    *with_result.mutable_result() = result;
    absl::StatusOr<v1::GetEpisodeMapResponse> maps = RenderMaps(with_result, events);
    if (maps.ok() && maps->maps_size() > 0) {
      const std::filesystem::path folder = store_->Folder(episode.episode_id());
      absl::Status written = WriteFileAtomically(folder / kMapsFile, maps->SerializeAsString());
      for (const v1::TopDownImage& map : maps->maps()) {
        const std::string name = absl::StrCat("map_", map.storey_index(), ".png");
        if (written.ok()) written = WriteFileAtomically(folder / name, map.image().data());
      }
      if (written.ok()) {
        result.mutable_artifacts()->set_top_down_map_path(absl::StrCat(EpisodeStore::RelativeFolder(episode.episode_id()),
                                                                       "/map_", maps->maps(0).storey_index(), ".png"));
      } else {
        log::Warning("cannot write the top-down maps", {{"episode_id", episode.episode_id()}, {"error", written.ToString()}});
      }
    } else if (!maps.ok()) {
      log::Warning("cannot draw the top-down maps", {{"episode_id", episode.episode_id()}, {"error", maps.status().ToString()}});
    }
  }
  {
    std::lock_guard<std::mutex> lock(entry->mutex);
    Finish(*entry, state, std::move(result), why);
  }
  if (metrics_) metrics_->running.Decrement();
}

absl::StatusOr<v1::GetEpisodeMapResponse> OrchestratorServiceImpl::RenderMaps(const v1::Episode& episode,
                                                                             const std::vector<v1::EpisodeEvent>& events) {
  TopDownMapScene scene;
  const v1::EpisodeSpec& spec = episode.spec();
  if (spec.has_start_position()) scene.trajectory.push_back(spec.start_position());
  v1::RoutePlan plan = episode.result().route_plan();
  for (const v1::EpisodeEvent& event : events) {
    if (event.has_step()) scene.trajectory.push_back(event.step().pose().position());
    if (event.has_route_planned() && plan.candidates_size() == 0) plan = event.route_planned();
  }
  for (const v1::EpisodeGoal& goal : spec.goals()) {
    if (goal.has_position()) scene.goals.push_back(goal.position());
  }
  if (spec.has_success_distance_m()) scene.success_distance_m = spec.success_distance_m();
  for (const v1::Route& route : plan.candidates()) {
    scene.candidate_routes.emplace_back(route.waypoints().points().begin(), route.waypoints().points().end());
  }
  if (plan.candidates_size() > 0) scene.chosen_route = static_cast<int>(plan.chosen_index());
  const std::string target = plan.target_code().empty() ? spec.target_code() : plan.target_code();
  if (!spec.building_id().empty() && downstream_.bim) {
    grpc::ClientContext context;
    SetDeadline(context, options_.call_timeout);
    v1::GetBuildingRequest request;
    request.set_building_id(spec.building_id());
    request.set_view(v1::RESOURCE_VIEW_FULL);
    v1::GetBuildingResponse response;
    if (downstream_.bim->GetBuilding(&context, request, &response).ok()) {
      for (const v1::Storey& storey : response.building().storeys()) scene.storey_elevations_m.push_back(storey.elevation_m());
      if (scene.goals.empty() && !target.empty()) {
        for (const v1::Space& space : response.building().spaces()) {
          if (space.place().code() == target) scene.goals.push_back(space.centre());
        }
      }
    }
  }
  if (scene.trajectory.empty() && scene.goals.empty()) return v1::GetEpisodeMapResponse();
  v1::GetEpisodeMapResponse out;
  for (int storey : StoreysVisited(scene)) {
    std::optional<v1::TopDownImage> floor_plan;
    if (!scene.storey_elevations_m.empty()) {
      grpc::ClientContext context;
      SetDeadline(context, options_.call_timeout);
      v1::GetFloorPlanRequest request;
      request.set_building_id(spec.building_id());
      request.set_storey_index(storey);
      v1::GetFloorPlanResponse response;
      // Without a floor plan the map is drawn on a blank metric canvas.
      if (downstream_.bim->GetFloorPlan(&context, request, &response).ok()) floor_plan = response.floor_plan();
    }
    SITENAV_ASSIGN_OR_RETURN(*out.add_maps(), DrawTopDownMap(scene, storey, floor_plan ? &*floor_plan : nullptr));
  }
  return out;
}

grpc::Status OrchestratorServiceImpl::CreateEpisode(grpc::ServerContext*, const v1::CreateEpisodeRequest* request,
                                                    v1::CreateEpisodeResponse* response) {
  return ToGrpcStatus(Create(*request, response->mutable_episode()));
}

grpc::Status OrchestratorServiceImpl::WatchEpisode(grpc::ServerContext* context, const v1::WatchEpisodeRequest* request,
                                                   grpc::ServerWriter<v1::WatchEpisodeResponse>* writer) {
  absl::StatusOr<std::shared_ptr<Entry>> entry = Find(request->episode_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  uint64_t next = request->after_sequence();  // sequence numbers sent or skipped so far
  for (;;) {
    std::vector<v1::EpisodeEvent> batch;
    bool done = false;
    {
      std::unique_lock<std::mutex> lock((*entry)->mutex);
      LoadEvents(**entry);
      auto ready = [&] { return (*entry)->events.size() > next || Finished((*entry)->episode.state()); };
      while (!ready() && !context->IsCancelled()) (*entry)->changed.wait_for(lock, std::chrono::milliseconds(250));
      if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away");
      const auto& events = (*entry)->events;
      for (size_t i = next; i < events.size(); ++i) batch.push_back(events[i]);
      next = std::max<uint64_t>(next, events.size());
      // Finish records the final state and its two events under this lock: nothing follows.
      done = Finished((*entry)->episode.state());
    }
    for (v1::EpisodeEvent& event : batch) {
      if (request->skip_steps() && event.has_step()) continue;
      v1::WatchEpisodeResponse message;
      *message.mutable_event() = std::move(event);
      if (!writer->Write(message)) return grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away");
    }
    if (done) return grpc::Status::OK;
  }
}

grpc::Status OrchestratorServiceImpl::GetEpisode(grpc::ServerContext*, const v1::GetEpisodeRequest* request,
                                                 v1::GetEpisodeResponse* response) {
  absl::StatusOr<std::shared_ptr<Entry>> entry = Find(request->episode_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  *response->mutable_episode() = (*entry)->episode;
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::ListEpisodes(grpc::ServerContext*, const v1::ListEpisodesRequest* request,
                                                   v1::ListEpisodesResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (!v1::EpisodeState_IsValid(request->state())) return ToGrpcStatus(absl::InvalidArgumentError("state: not an EpisodeState"));
  if (!v1::TaskKind_IsValid(request->task())) return ToGrpcStatus(absl::InvalidArgumentError("task: not a TaskKind"));
  if (request->page_size() < 0) return ToGrpcStatus(absl::InvalidArgumentError("page_size: must not be negative"));
  const int page_size = request->page_size() == 0 ? 50 : std::min(request->page_size(), 1000);
  EpisodeFilter filter{request->state(), request->task(), request->agent_name(), request->episode_set_id(),
                       request->benchmark_id()};
  absl::StatusOr<EpisodePage> page = store_->List(filter, page_size, request->page_token());
  if (!page.ok()) return ToGrpcStatus(page.status());
  for (v1::Episode& episode : page->episodes) {
    // The live view (steps done) of episodes in flight; the store has the record of the last state change.
    if (absl::StatusOr<std::shared_ptr<Entry>> entry = Find(episode.episode_id()); entry.ok()) {
      std::lock_guard<std::mutex> lock((*entry)->mutex);
      episode = (*entry)->episode;
    }
    episode.mutable_spec()->clear_reference_path();
    *response->add_episodes() = std::move(episode);
  }
  response->set_next_page_token(page->next_page_token);
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::ListEpisodeSteps(grpc::ServerContext*, const v1::ListEpisodeStepsRequest* request,
                                                       v1::ListEpisodeStepsResponse* response) {
  absl::StatusOr<std::shared_ptr<Entry>> entry = Find(request->episode_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  if (request->page_size() < 0) return ToGrpcStatus(absl::InvalidArgumentError("page_size: must not be negative"));
  const int page_size = request->page_size() == 0 ? 500 : std::min(request->page_size(), 5000);
  absl::StatusOr<int> offset = PageOffset(request->page_token());
  if (!offset.ok()) return ToGrpcStatus(offset.status());
  std::lock_guard<std::mutex> lock((*entry)->mutex);
  LoadEvents(**entry);
  int index = 0;
  for (const v1::EpisodeEvent& event : (*entry)->events) {
    if (!event.has_step()) continue;
    if (index++ < *offset) continue;
    if (response->steps_size() == page_size) {
      response->set_next_page_token(std::to_string(*offset + page_size));
      break;
    }
    *response->add_steps() = event.step();
  }
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::GetEpisodeMap(grpc::ServerContext*, const v1::GetEpisodeMapRequest* request,
                                                    v1::GetEpisodeMapResponse* response) {
  absl::StatusOr<std::shared_ptr<Entry>> entry = Find(request->episode_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  v1::Episode episode;
  std::vector<v1::EpisodeEvent> events;
  {
    std::lock_guard<std::mutex> lock((*entry)->mutex);
    LoadEvents(**entry);
    episode = (*entry)->episode;
    events = (*entry)->events;
  }
  if (absl::StatusOr<std::string> stored = ReadFile(store_->Folder(episode.episode_id()) / kMapsFile, 512 << 20);
      stored.ok() && response->ParseFromString(*stored)) {
    return grpc::Status::OK;
  }
  // Not drawn yet (running, skipped or failed early): drawn now from the events so far.
  absl::StatusOr<v1::GetEpisodeMapResponse> maps = RenderMaps(episode, events);
  if (!maps.ok()) return ToGrpcStatus(maps.status());
  *response = *std::move(maps);
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::CancelEpisode(grpc::ServerContext* context, const v1::CancelEpisodeRequest* request,
                                                    v1::CancelEpisodeResponse* response) {
  absl::StatusOr<std::shared_ptr<Entry>> entry = Find(request->episode_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  Entry& e = **entry;
  e.cancel = true;
  std::unique_lock<std::mutex> lock(e.mutex);
  if (e.episode.state() == v1::EPISODE_STATE_QUEUED) {
    // The worker that pops it sees it is no longer queued.
    Finish(e, v1::EPISODE_STATE_CANCELLED, v1::EpisodeResult(), "cancelled by a caller while queued");
  }
  // A running episode stops at its next step; wait (bounded) so the answer shows it ended.
  const auto limit = std::min(context->deadline(), std::chrono::system_clock::now() + std::chrono::seconds(20));
  while (!Finished(e.episode.state()) && std::chrono::system_clock::now() < limit && !context->IsCancelled()) {
    e.changed.wait_for(lock, std::chrono::milliseconds(100));
  }
  *response->mutable_episode() = e.episode;
  return grpc::Status::OK;
}

}  // namespace sitenav::orchestrator
