#include "services/orchestrator/orchestrator_service.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <random>
#include <set>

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
#include "services/orchestrator/benchmark_plots.h"
#include "services/orchestrator/benchmark_report.h"
#include "services/orchestrator/episode_generator.h"
#include "services/orchestrator/episode_runner.h"
#include "services/orchestrator/episode_set.h"
#include "services/orchestrator/policy.h"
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
constexpr char kRecordingFolder[] = "recording";
constexpr char kDatasetsFolder[] = "datasets";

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

// A generated id: `prefix`, the UTC time and 24 random bits, e.g. "ep-20260101T120000-a1b2c3".
std::string NewId(const char* prefix) {
  static std::mutex mutex;
  static std::mt19937_64 random(std::random_device{}());
  std::lock_guard<std::mutex> lock(mutex);
  return absl::StrFormat("%s-%s-%06x", prefix, absl::FormatTime("%Y%m%dT%H%M%S", absl::Now(), absl::UTCTimeZone()),
                         random() & 0xffffff);
}

absl::StatusOr<int> PageOffset(const std::string& token) {
  if (token.empty()) return 0;
  int offset = 0;
  if (!absl::SimpleAtoi(token, &offset) || offset < 0) return absl::InvalidArgumentError("page_token: not a token of this service");
  return offset;
}

constexpr size_t kMaxEpisodeSetFileBytes = 64u << 20;
constexpr char kBenchmarksFolder[] = "benchmarks";
constexpr uint32_t kMaxBenchmarkParallelism = 64;
constexpr uint32_t kMaxBenchmarkRuns = 100000;

bool BenchmarkFinished(v1::BenchmarkState s) { return s == v1::BENCHMARK_STATE_COMPLETED || s == v1::BENCHMARK_STATE_CANCELLED; }

// The runs of `spec` over `set`: the selected episodes (task filter, shard, max_episodes), each once per
// agent that runs its task (MakePolicy decides; the other pairs go to `skipped`), episode-major so that a
// partial benchmark covers every agent. An agent that runs no selected episode is INVALID_ARGUMENT.
absl::StatusOr<std::vector<v1::CreateEpisodeRequest>> BenchmarkRequests(const v1::BenchmarkSpec& spec,
                                                                        const v1::EpisodeSet& set,
                                                                        std::vector<v1::SkippedRuns>* skipped) {
  std::vector<const v1::EpisodeSpec*> selected;
  for (int i = 0; i < set.episodes_size(); ++i) {
    const v1::EpisodeSpec& episode = set.episodes(i);
    if (!spec.tasks().empty() && std::find(spec.tasks().begin(), spec.tasks().end(), episode.task()) == spec.tasks().end()) {
      continue;
    }
    selected.push_back(&episode);
  }
  std::vector<const v1::EpisodeSpec*> sharded;
  for (size_t i = 0; i < selected.size(); ++i) {
    if (spec.shard().count() <= 1 || i % spec.shard().count() == spec.shard().index()) sharded.push_back(selected[i]);
  }
  if (spec.max_episodes() > 0 && sharded.size() > spec.max_episodes()) sharded.resize(spec.max_episodes());
  if (sharded.empty()) return absl::InvalidArgumentError("spec: no episode of the set is selected (tasks, shard, max_episodes)");
  if (sharded.size() * spec.agents_size() > kMaxBenchmarkRuns) {
    return absl::InvalidArgumentError(absl::StrCat("spec: more than ", kMaxBenchmarkRuns, " runs"));
  }
  // Whether agent i runs a task (nullopt) or not (why): MakePolicy opens no connection, so asking is cheap.
  std::map<std::pair<int, v1::TaskKind>, std::optional<v1::SkippedRuns>> refused;
  std::vector<uint32_t> runs_of(spec.agents_size(), 0);
  auto refuses = [&](int i, v1::TaskKind task) -> v1::SkippedRuns* {
    auto [it, added] = refused.try_emplace(std::make_pair(i, task));
    if (added) {
      absl::StatusOr<std::unique_ptr<Policy>> policy = MakePolicy(spec.agents(i), task);
      if (!policy.ok()) {
        v1::SkippedRuns& entry = it->second.emplace();
        entry.set_agent_name(AgentLabel(spec.agents(i)));
        entry.set_task(task);
        entry.set_reason(std::string(policy.status().message()));
      }
    }
    return it->second ? &*it->second : nullptr;
  };
  std::vector<v1::CreateEpisodeRequest> requests;
  for (const v1::EpisodeSpec* episode : sharded) {
    for (int i = 0; i < spec.agents_size(); ++i) {
      const v1::AgentSpec& agent = spec.agents(i);
      if (v1::SkippedRuns* skip = refuses(i, episode->task())) {
        skip->set_count(skip->count() + 1);
        continue;
      }
      ++runs_of[i];
      v1::CreateEpisodeRequest request;
      *request.mutable_spec() = *episode;
      *request.mutable_agent() = agent;
      *request.mutable_options() = spec.run_options();
      if (absl::Status s = ValidateRequest(request); !s.ok()) {
        return absl::InvalidArgumentError(absl::StrCat("spec.agents (", AgentLabel(agent), "), episode '",
                                                       episode->episode_id(), "': ", s.message()));
      }
      requests.push_back(std::move(request));
    }
  }
  for (int i = 0; i < spec.agents_size(); ++i) {
    if (runs_of[i] > 0) continue;
    std::string why;
    for (const auto& [key, entry] : refused) {
      if (key.first == i && entry) absl::StrAppend(&why, why.empty() ? "" : "; ", entry->reason());
    }
    return absl::InvalidArgumentError(absl::StrCat("spec.agents[", i, "]: '", AgentLabel(spec.agents(i)),
                                                   "' runs no selected episode (", why, ")"));
  }
  skipped->clear();
  for (auto& [key, entry] : refused) {
    if (entry) skipped->push_back(std::move(*entry));
  }
  return requests;
}

absl::Status ValidateBenchmarkSpec(const v1::BenchmarkSpec& spec) {
  SITENAV_RETURN_IF_ERROR(CheckId(spec.episode_set_id(), "spec.episode_set_id"));
  if (spec.agents().empty()) return absl::InvalidArgumentError("spec.agents: at least one agent is required");
  std::set<std::string> names;
  for (int i = 0; i < spec.agents_size(); ++i) {
    if (!names.insert(AgentLabel(spec.agents(i))).second) {
      return absl::InvalidArgumentError(absl::StrCat("spec.agents[", i, "].name: '", AgentLabel(spec.agents(i)),
                                                     "' is used twice; give each agent its own name"));
    }
  }
  if (spec.has_parallelism() && (spec.parallelism() == 0 || spec.parallelism() > kMaxBenchmarkParallelism)) {
    return absl::InvalidArgumentError(absl::StrCat("spec.parallelism: must be 1 to ", kMaxBenchmarkParallelism));
  }
  for (int i = 0; i < spec.tasks_size(); ++i) {
    if (!v1::TaskKind_IsValid(spec.tasks(i)) || spec.tasks(i) == v1::TASK_KIND_UNSPECIFIED) {
      return absl::InvalidArgumentError(absl::StrCat("spec.tasks[", i, "]: not a task"));
    }
  }
  if (spec.shard().count() > 1 && spec.shard().index() >= spec.shard().count()) {
    return absl::InvalidArgumentError("spec.shard.index: must be below spec.shard.count");
  }
  return absl::OkStatus();
}
constexpr uint32_t kMaxGeneratedEpisodes = 10000;

absl::Status ValidateGeneratorConfig(const v1::EpisodeSetGeneratorConfig& config) {
  if (!IsSha256Hex(config.building_id())) {
    return absl::InvalidArgumentError("config.building_id: required, a building id (64 lower-case hex digits)");
  }
  if (config.quotas().empty()) return absl::InvalidArgumentError("config.quotas: at least one task quota is required");
  uint32_t total = 0;
  for (int i = 0; i < config.quotas_size(); ++i) {
    const v1::TaskQuota& quota = config.quotas(i);
    const std::string field = absl::StrCat("config.quotas[", i, "]");
    if (!v1::TaskKind_IsValid(quota.task()) || quota.task() == v1::TASK_KIND_UNSPECIFIED) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".task: required"));
    }
    if (quota.count() == 0) return absl::InvalidArgumentError(absl::StrCat(field, ".count: must be at least 1"));
    SITENAV_RETURN_IF_ERROR(CheckText(quota.robot_profile(), 64, field + ".robot_profile"));
    total += std::min(quota.count(), kMaxGeneratedEpisodes + 1);
  }
  if (total > kMaxGeneratedEpisodes) {
    return absl::InvalidArgumentError(absl::StrCat("config.quotas: at most ", kMaxGeneratedEpisodes, " episodes in all"));
  }
  const double min_d = config.has_min_geodesic_distance_m() ? config.min_geodesic_distance_m() : 1.0;
  const double max_d = config.has_max_geodesic_distance_m() ? config.max_geodesic_distance_m() : 30.0;
  if (!std::isfinite(min_d) || min_d < 0) {
    return absl::InvalidArgumentError("config.min_geodesic_distance_m: must be finite and not negative");
  }
  if (!std::isfinite(max_d) || max_d <= min_d) {
    return absl::InvalidArgumentError("config.max_geodesic_distance_m: must be finite and above min_geodesic_distance_m");
  }
  if (config.has_min_geodesic_ratio() && (!std::isfinite(config.min_geodesic_ratio()) || config.min_geodesic_ratio() < 1)) {
    return absl::InvalidArgumentError("config.min_geodesic_ratio: must be at least 1");
  }
  return absl::OkStatus();
}

// The episodes of a stored set must be runnable by CreateEpisode; the error names the episode.
absl::Status ValidateSetEpisodes(const v1::EpisodeSet& set) {
  for (int i = 0; i < set.episodes_size(); ++i) {
    if (absl::Status s = ValidateSpec(set.episodes(i)); !s.ok()) {
      std::string message(s.message());
      if (message.rfind("spec.", 0) == 0) message = message.substr(5);
      return absl::InvalidArgumentError(absl::StrCat("json: episodes[", i, "].", message));
    }
  }
  return absl::OkStatus();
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
// One benchmark: its record, the runs still to submit and those in the queue, and its event history.
struct OrchestratorServiceImpl::BenchmarkRun {
  std::mutex mutex;
  std::condition_variable changed;
  v1::Benchmark benchmark;                           // guarded by mutex
  std::deque<v1::CreateEpisodeRequest> pending;      // guarded by mutex; not submitted yet
  std::vector<std::string> in_flight;                // guarded by mutex; episode ids queued or running
  std::vector<v1::BenchmarkEvent> finished_events;   // guarded by mutex; one per finished run
  std::atomic<bool> cancel{false};
};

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
  SITENAV_ASSIGN_OR_RETURN(sets_, EpisodeSetStore::Open(options_.data_dir));
  for (const std::string& warning : sets_->warnings()) log::Warning("episode set store", {{"skipped", warning}});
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
  SITENAV_RETURN_IF_ERROR(LoadBenchmarks());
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
  std::vector<std::thread> drivers;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    drivers.swap(drivers_);
  }
  for (std::thread& driver : drivers) driver.join();  // they see stopping_ within a poll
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

absl::Status OrchestratorServiceImpl::Create(const v1::CreateEpisodeRequest& request, v1::Episode* out,
                                             const std::string& episode_set_id, const std::string& benchmark_id) {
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
    do id = NewId("ep");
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
  e.set_episode_set_id(episode_set_id);
  e.set_benchmark_id(benchmark_id);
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
    if (episode.options().record_dataset()) {
      runner.SetRecordingFolder(store_->Folder(episode.episode_id()) / kRecordingFolder);
    }
    result = runner.Run();
    if (runner.recorded_frames() > 0) {
      result.mutable_artifacts()->set_recording_path(
          absl::StrCat(EpisodeStore::RelativeFolder(episode.episode_id()), "/", kRecordingFolder));
    }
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

void OrchestratorServiceImpl::CancelEntry(Entry& e) {
  e.cancel = true;
  std::lock_guard<std::mutex> lock(e.mutex);
  if (e.episode.state() == v1::EPISODE_STATE_QUEUED) {
    // The worker that pops it sees it is no longer queued.
    Finish(e, v1::EPISODE_STATE_CANCELLED, v1::EpisodeResult(), "cancelled by a caller while queued");
  }
}

grpc::Status OrchestratorServiceImpl::CancelEpisode(grpc::ServerContext* context, const v1::CancelEpisodeRequest* request,
                                                    v1::CancelEpisodeResponse* response) {
  absl::StatusOr<std::shared_ptr<Entry>> entry = Find(request->episode_id());
  if (!entry.ok()) return ToGrpcStatus(entry.status());
  Entry& e = **entry;
  CancelEntry(e);
  std::unique_lock<std::mutex> lock(e.mutex);
  // A running episode stops at its next step; wait (bounded) so the answer shows it ended.
  const auto limit = std::min(context->deadline(), std::chrono::system_clock::now() + std::chrono::seconds(20));
  while (!Finished(e.episode.state()) && std::chrono::system_clock::now() < limit && !context->IsCancelled()) {
    e.changed.wait_for(lock, std::chrono::milliseconds(100));
  }
  *response->mutable_episode() = e.episode;
  return grpc::Status::OK;
}

// ---------------------------------------------------------------------------------------------------
// Episode sets
// ---------------------------------------------------------------------------------------------------

grpc::Status OrchestratorServiceImpl::ImportEpisodeSet(grpc::ServerContext*, const v1::ImportEpisodeSetRequest* request,
                                                       v1::ImportEpisodeSetResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (absl::Status s = CheckId(request->episode_set_id(), "episode_set_id"); !s.ok()) return ToGrpcStatus(s);
  if (request->json().empty()) return ToGrpcStatus(absl::InvalidArgumentError("json: required (the episode set file)"));
  if (request->json().size() > kMaxEpisodeSetFileBytes) {
    return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("json: larger than ", kMaxEpisodeSetFileBytes >> 20, " MiB")));
  }
  if (!request->default_building_id().empty() && !IsSha256Hex(request->default_building_id())) {
    return ToGrpcStatus(absl::InvalidArgumentError("default_building_id: not a building id (64 lower-case hex digits)"));
  }
  EpisodeSetReadOptions read;
  read.y_up = request->y_up();
  read.default_building_id = request->default_building_id();
  read.max_bytes = 4 * kMaxEpisodeSetFileBytes;
  absl::StatusOr<v1::EpisodeSet> set = ParseEpisodeSet(request->json(), read);
  if (!set.ok()) {
    return ToGrpcStatus(absl::Status(set.status().code(), absl::StrCat("json: ", set.status().message())));
  }
  if (set->episodes().empty()) return ToGrpcStatus(absl::InvalidArgumentError("json: episodes: the set has no episodes"));
  if (absl::Status s = ValidateSetEpisodes(*set); !s.ok()) return ToGrpcStatus(s);
  set->set_episode_set_id(request->episode_set_id());
  absl::StatusOr<bool> stored = sets_->Put(*set);
  if (!stored.ok()) return ToGrpcStatus(stored.status());
  absl::StatusOr<v1::EpisodeSet> out = sets_->Get(request->episode_set_id());
  if (!out.ok()) return ToGrpcStatus(out.status());
  out->clear_episodes();
  *response->mutable_episode_set() = std::move(*out);
  if (*stored) log::Info("episode set imported", {{"episode_set_id", request->episode_set_id()}, {"episodes", set->episodes_size()}});
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::GenerateEpisodeSet(grpc::ServerContext*, const v1::GenerateEpisodeSetRequest* request,
                                                         v1::GenerateEpisodeSetResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (absl::Status s = CheckId(request->episode_set_id(), "episode_set_id"); !s.ok()) return ToGrpcStatus(s);
  if (absl::Status s = CheckText(request->name(), 256, "name"); !s.ok()) return ToGrpcStatus(s);
  if (absl::Status s = ValidateGeneratorConfig(request->config()); !s.ok()) return ToGrpcStatus(s);
  if (!downstream_.sim) return ToGrpcStatus(absl::FailedPreconditionError("--sim_addr: the simulator is not configured"));
  GeneratorServices services;
  services.sim = downstream_.sim;
  services.bim = downstream_.bim;
  services.call_timeout = options_.call_timeout;
  services.session_timeout = options_.session_timeout;
  absl::StatusOr<GeneratedEpisodeSet> generated =
      orchestrator::GenerateEpisodeSet(services, request->episode_set_id(), request->config());
  if (!generated.ok()) return ToGrpcStatus(generated.status());
  v1::EpisodeSet& set = generated->set;
  set.set_episode_set_id(request->episode_set_id());
  if (!request->name().empty()) set.set_name(request->name());
  *set.mutable_generator() = request->config();
  absl::StatusOr<bool> stored = sets_->Put(set);
  if (!stored.ok()) return ToGrpcStatus(stored.status());
  absl::StatusOr<v1::EpisodeSet> out = sets_->Get(request->episode_set_id());
  if (!out.ok()) return ToGrpcStatus(out.status());
  out->clear_episodes();
  *response->mutable_episode_set() = std::move(*out);
  response->set_rejected_samples(generated->rejected_samples);
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::GetEpisodeSet(grpc::ServerContext*, const v1::GetEpisodeSetRequest* request,
                                                    v1::GetEpisodeSetResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (!v1::ResourceView_IsValid(request->view())) return ToGrpcStatus(absl::InvalidArgumentError("view: not a ResourceView"));
  absl::StatusOr<v1::EpisodeSet> set = sets_->Get(request->episode_set_id());
  if (!set.ok()) return ToGrpcStatus(set.status());
  if (request->view() == v1::RESOURCE_VIEW_BASIC) set->clear_episodes();
  *response->mutable_episode_set() = std::move(*set);
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::ExportEpisodeSet(grpc::ServerContext*, const v1::ExportEpisodeSetRequest* request,
                                                       v1::ExportEpisodeSetResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  absl::StatusOr<v1::EpisodeSet> set = sets_->Get(request->episode_set_id());
  if (!set.ok()) return ToGrpcStatus(set.status());
  EpisodeSetWriteOptions write;
  write.y_up = request->y_up();
  absl::StatusOr<std::string> json = SerializeEpisodeSet(*set, write);
  if (!json.ok()) return ToGrpcStatus(json.status());
  response->set_json(std::move(*json));
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::ListEpisodeSets(grpc::ServerContext*, const v1::ListEpisodeSetsRequest* request,
                                                      v1::ListEpisodeSetsResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (request->page_size() < 0) return ToGrpcStatus(absl::InvalidArgumentError("page_size: must not be negative"));
  const int page_size = request->page_size() == 0 ? 50 : std::min(request->page_size(), 1000);
  absl::StatusOr<int> offset = PageOffset(request->page_token());
  if (!offset.ok()) return ToGrpcStatus(offset.status());
  std::vector<v1::EpisodeSet> sets = sets_->List();
  for (size_t i = *offset; i < sets.size() && i < static_cast<size_t>(*offset + page_size); ++i) {
    *response->add_episode_sets() = std::move(sets[i]);
  }
  if (static_cast<size_t>(*offset + page_size) < sets.size()) response->set_next_page_token(std::to_string(*offset + page_size));
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::DeleteEpisodeSet(grpc::ServerContext*, const v1::DeleteEpisodeSetRequest* request,
                                                       v1::DeleteEpisodeSetResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (absl::Status s = CheckId(request->episode_set_id(), "episode_set_id"); !s.ok()) return ToGrpcStatus(s);
  absl::StatusOr<bool> deleted = sets_->Delete(request->episode_set_id());
  if (!deleted.ok()) return ToGrpcStatus(deleted.status());
  if (!*deleted && !request->allow_missing()) {
    return ToGrpcStatus(absl::NotFoundError(absl::StrCat("episode_set_id: no episode set '", request->episode_set_id(), "'")));
  }
  response->set_deleted(*deleted);
  return grpc::Status::OK;
}

// ---------------------------------------------------------------------------------------------------
// Benchmarks
// ---------------------------------------------------------------------------------------------------

absl::Status OrchestratorServiceImpl::LoadBenchmarks() {
  const std::filesystem::path folder = options_.data_dir / kBenchmarksFolder;
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", folder.string(), ": ", ec.message()));
  for (const auto& file : std::filesystem::directory_iterator(folder, ec)) {
    if (file.path().extension() != ".binpb") continue;
    absl::StatusOr<std::string> bytes = ReadFile(file.path());
    auto run = std::make_shared<BenchmarkRun>();
    if (!bytes.ok() || !run->benchmark.ParseFromString(*bytes) || run->benchmark.benchmark_id() != file.path().stem().string()) {
      log::Warning("benchmark store", {{"skipped", file.path().string()}});
      continue;
    }
    if (!BenchmarkFinished(run->benchmark.state())) {
      log::Warning("benchmark was running when the orchestrator stopped; marked CANCELLED",
                   {{"benchmark_id", run->benchmark.benchmark_id()}});
      run->benchmark.set_state(v1::BENCHMARK_STATE_CANCELLED);
      run->benchmark.set_end_time_unix_s(UnixNow());
      run->benchmark.mutable_progress()->set_running(0);
      run->benchmark.mutable_progress()->set_queued(0);
      run->benchmark.mutable_progress()->set_eta_s(0);
      SaveBenchmark(*run);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    benchmarks_[run->benchmark.benchmark_id()] = run;
  }
  return absl::OkStatus();
}

void OrchestratorServiceImpl::SaveBenchmark(const BenchmarkRun& run) {
  const std::filesystem::path path = options_.data_dir / kBenchmarksFolder / (run.benchmark.benchmark_id() + ".binpb");
  if (absl::Status s = WriteFileAtomically(path, run.benchmark.SerializeAsString()); !s.ok()) {
    log::Error("cannot record a benchmark", {{"benchmark_id", run.benchmark.benchmark_id()}, {"error", s.ToString()}});
  }
}

absl::StatusOr<std::shared_ptr<OrchestratorServiceImpl::BenchmarkRun>> OrchestratorServiceImpl::FindBenchmark(
    const std::string& id) {
  if (!open_) return absl::UnavailableError("the episode store is not open yet");
  if (id.empty()) return absl::InvalidArgumentError("benchmark_id: required");
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = benchmarks_.find(id);
  if (it == benchmarks_.end()) return absl::NotFoundError(absl::StrCat("benchmark_id: no benchmark '", id, "'"));
  return it->second;
}

void OrchestratorServiceImpl::DriveBenchmark(const std::shared_ptr<BenchmarkRun>& run) {
  const std::string id = run->benchmark.benchmark_id();  // immutable once created
  const std::string set_id = run->benchmark.spec().episode_set_id();
  const uint32_t parallelism = run->benchmark.spec().has_parallelism() ? run->benchmark.spec().parallelism() : 4;
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_) return;  // the record stays RUNNING; the next start marks it CANCELLED
    }
    const bool cancel = run->cancel;
    // Submit runs up to the parallelism.
    std::vector<v1::CreateEpisodeRequest> submit;
    {
      std::lock_guard<std::mutex> lock(run->mutex);
      while (!cancel && run->in_flight.size() + submit.size() < parallelism && !run->pending.empty()) {
        submit.push_back(std::move(run->pending.front()));
        run->pending.pop_front();
      }
    }
    std::vector<std::string> created;
    std::vector<v1::CreateEpisodeRequest> retry;
    uint32_t dropped = 0;
    for (v1::CreateEpisodeRequest& request : submit) {
      v1::Episode episode;
      absl::Status s = Create(request, &episode, set_id, id);
      if (s.ok()) {
        created.push_back(episode.episode_id());
      } else {
        if (absl::IsResourceExhausted(s) || absl::IsUnavailable(s)) {
          retry.push_back(std::move(request));  // a full queue or a shutdown: again at the next poll
        } else {
          // E.g. the record cannot be written: the run counts as done and FAILED, without an episode.
          log::Error("benchmark could not create a run", {{"benchmark_id", id}, {"error", s.ToString()}});
          ++dropped;
        }
      }
    }
    // Collect the finished runs and the counts.
    std::vector<std::string> in_flight;
    {
      std::lock_guard<std::mutex> lock(run->mutex);
      for (auto it = retry.rbegin(); it != retry.rend(); ++it) run->pending.push_front(std::move(*it));
      run->in_flight.insert(run->in_flight.end(), created.begin(), created.end());
      in_flight = run->in_flight;
    }
    std::vector<v1::Episode> finished;
    std::vector<std::string> still;
    uint32_t running = 0, queued = 0;
    for (const std::string& episode_id : in_flight) {
      absl::StatusOr<std::shared_ptr<Entry>> entry = Find(episode_id);
      if (!entry.ok()) continue;
      if (cancel) CancelEntry(**entry);
      std::lock_guard<std::mutex> lock((*entry)->mutex);
      const v1::Episode& e = (*entry)->episode;
      if (Finished(e.state())) {
        finished.push_back(e);
        continue;
      }
      still.push_back(episode_id);
      (e.state() == v1::EPISODE_STATE_RUNNING ? running : queued)++;
    }
    bool done;
    {
      std::lock_guard<std::mutex> lock(run->mutex);
      run->in_flight = still;
      v1::BenchmarkProgress& p = *run->benchmark.mutable_progress();
      const double elapsed = UnixNow() - run->benchmark.create_time_unix_s();
      p.set_done(p.done() + dropped);
      p.set_failed(p.failed() + dropped);
      for (v1::Episode& e : finished) {
        p.set_done(p.done() + 1);
        if (e.state() == v1::EPISODE_STATE_FAILED) p.set_failed(p.failed() + 1);
        if (e.state() == v1::EPISODE_STATE_COMPLETED && e.result().metrics().success()) p.set_succeeded(p.succeeded() + 1);
      }
      p.set_running(running);
      p.set_queued(queued + static_cast<uint32_t>(run->pending.size()));
      p.set_elapsed_s(elapsed);
      p.set_eta_s(p.done() == 0 ? -1.0 : elapsed / p.done() * (p.total() - p.done()));
      done = still.empty() && (run->pending.empty() || cancel);
      if (done) {
        run->pending.clear();
        p.set_queued(0);
        p.set_eta_s(0);
        run->benchmark.set_state(cancel ? v1::BENCHMARK_STATE_CANCELLED : v1::BENCHMARK_STATE_COMPLETED);
        run->benchmark.set_end_time_unix_s(UnixNow());
      }
      for (v1::Episode& e : finished) {
        v1::BenchmarkEvent event;
        event.set_benchmark_id(id);
        event.set_state(run->benchmark.state());
        *event.mutable_progress() = p;
        e.mutable_spec()->clear_reference_path();
        *event.mutable_finished_episode() = std::move(e);
        run->finished_events.push_back(std::move(event));
      }
      if (!finished.empty() || done) SaveBenchmark(*run);
    }
    run->changed.notify_all();
    if (done) {
      log::Info("benchmark ended", {{"benchmark_id", id}, {"state", v1::BenchmarkState_Name(run->benchmark.state())}});
      return;
    }
    std::unique_lock<std::mutex> lock(run->mutex);
    if (cancel == run->cancel) run->changed.wait_for(lock, std::chrono::milliseconds(200));  // woken by a cancel
  }
}

grpc::Status OrchestratorServiceImpl::CreateBenchmark(grpc::ServerContext*, const v1::CreateBenchmarkRequest* request,
                                                      v1::CreateBenchmarkResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (!request->benchmark_id().empty()) {
    if (absl::Status s = CheckId(request->benchmark_id(), "benchmark_id"); !s.ok()) return ToGrpcStatus(s);
  }
  if (absl::Status s = ValidateBenchmarkSpec(request->spec()); !s.ok()) return ToGrpcStatus(s);
  absl::StatusOr<v1::EpisodeSet> set = sets_->Get(request->spec().episode_set_id());
  if (!set.ok()) {
    return ToGrpcStatus(absl::Status(set.status().code(), absl::StrCat("spec.", set.status().message())));
  }
  std::vector<v1::SkippedRuns> skipped;
  absl::StatusOr<std::vector<v1::CreateEpisodeRequest>> requests = BenchmarkRequests(request->spec(), *set, &skipped);
  if (!requests.ok()) return ToGrpcStatus(requests.status());
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopping_) return ToGrpcStatus(absl::UnavailableError("the orchestrator is shutting down"));
  std::string id = request->benchmark_id();
  if (!id.empty()) {
    auto it = benchmarks_.find(id);
    if (it != benchmarks_.end()) {
      std::lock_guard<std::mutex> run_lock(it->second->mutex);
      if (!google::protobuf::util::MessageDifferencer::Equals(it->second->benchmark.spec(), request->spec())) {
        return ToGrpcStatus(absl::AlreadyExistsError(absl::StrCat("benchmark_id: '", id, "' exists with a different spec")));
      }
      *response->mutable_benchmark() = it->second->benchmark;
      return grpc::Status::OK;
    }
  } else {
    do id = NewId("bench");
    while (benchmarks_.count(id));
  }
  auto run = std::make_shared<BenchmarkRun>();
  run->benchmark.set_benchmark_id(id);
  *run->benchmark.mutable_spec() = request->spec();
  run->benchmark.set_state(v1::BENCHMARK_STATE_RUNNING);
  run->benchmark.set_create_time_unix_s(UnixNow());
  run->benchmark.mutable_progress()->set_total(static_cast<uint32_t>(requests->size()));
  run->benchmark.mutable_progress()->set_queued(static_cast<uint32_t>(requests->size()));
  run->benchmark.mutable_progress()->set_eta_s(-1);
  for (v1::SkippedRuns& entry : skipped) {
    run->benchmark.set_skipped_run_count(run->benchmark.skipped_run_count() + entry.count());
    *run->benchmark.add_skipped_runs() = std::move(entry);
  }
  run->pending.assign(std::make_move_iterator(requests->begin()), std::make_move_iterator(requests->end()));
  SaveBenchmark(*run);
  benchmarks_[id] = run;
  drivers_.emplace_back([this, run] { DriveBenchmark(run); });
  *response->mutable_benchmark() = run->benchmark;
  log::Info("benchmark created", {{"benchmark_id", id}, {"runs", requests->size()},
                                  {"skipped", run->benchmark.skipped_run_count()}});
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::WatchBenchmark(grpc::ServerContext* context, const v1::WatchBenchmarkRequest* request,
                                                     grpc::ServerWriter<v1::WatchBenchmarkResponse>* writer) {
  absl::StatusOr<std::shared_ptr<BenchmarkRun>> found = FindBenchmark(request->benchmark_id());
  if (!found.ok()) return ToGrpcStatus(found.status());
  if (request->has_min_interval_s() && (!std::isfinite(request->min_interval_s()) || request->min_interval_s() < 0)) {
    return ToGrpcStatus(absl::InvalidArgumentError("min_interval_s: must be finite and not negative"));
  }
  const auto interval = std::chrono::milliseconds(
      static_cast<int64_t>(1000 * (request->has_min_interval_s() ? request->min_interval_s() : 1.0)));
  BenchmarkRun& run = **found;
  size_t next = 0;  // finished events sent so far
  auto last_progress = std::chrono::steady_clock::now() - interval;
  for (;;) {
    std::vector<v1::WatchBenchmarkResponse> batch;
    bool done;
    {
      std::unique_lock<std::mutex> lock(run.mutex);
      auto ready = [&] {
        return run.finished_events.size() > next || BenchmarkFinished(run.benchmark.state()) ||
               std::chrono::steady_clock::now() - last_progress >= interval;
      };
      while (!ready() && !context->IsCancelled()) run.changed.wait_for(lock, std::chrono::milliseconds(100));
      if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away");
      for (; next < run.finished_events.size(); ++next) *batch.emplace_back().mutable_event() = run.finished_events[next];
      done = BenchmarkFinished(run.benchmark.state());
      // A progress-only event at most every interval, and the final state last.
      if (batch.empty() || done) {
        v1::BenchmarkEvent* event = batch.emplace_back().mutable_event();
        event->set_benchmark_id(run.benchmark.benchmark_id());
        event->set_state(run.benchmark.state());
        *event->mutable_progress() = run.benchmark.progress();
        if (!done) {
          event->mutable_progress()->set_elapsed_s(UnixNow() - run.benchmark.create_time_unix_s());
        }
      }
    }
    last_progress = std::chrono::steady_clock::now();
    for (const v1::WatchBenchmarkResponse& message : batch) {
      if (!writer->Write(message)) return grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away");
    }
    if (done) return grpc::Status::OK;
  }
}

grpc::Status OrchestratorServiceImpl::GetBenchmark(grpc::ServerContext*, const v1::GetBenchmarkRequest* request,
                                                   v1::GetBenchmarkResponse* response) {
  absl::StatusOr<std::shared_ptr<BenchmarkRun>> run = FindBenchmark(request->benchmark_id());
  if (!run.ok()) return ToGrpcStatus(run.status());
  std::lock_guard<std::mutex> lock((*run)->mutex);
  *response->mutable_benchmark() = (*run)->benchmark;
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::ListBenchmarks(grpc::ServerContext*, const v1::ListBenchmarksRequest* request,
                                                     v1::ListBenchmarksResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (request->page_size() < 0) return ToGrpcStatus(absl::InvalidArgumentError("page_size: must not be negative"));
  const int page_size = request->page_size() == 0 ? 50 : std::min(request->page_size(), 1000);
  absl::StatusOr<int> offset = PageOffset(request->page_token());
  if (!offset.ok()) return ToGrpcStatus(offset.status());
  std::vector<std::shared_ptr<BenchmarkRun>> runs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, run] : benchmarks_) runs.push_back(run);
  }
  std::vector<v1::Benchmark> all;
  for (const auto& run : runs) {
    std::lock_guard<std::mutex> lock(run->mutex);
    all.push_back(run->benchmark);
  }
  std::stable_sort(all.begin(), all.end(), [](const v1::Benchmark& a, const v1::Benchmark& b) {
    return a.create_time_unix_s() > b.create_time_unix_s();
  });
  for (size_t i = *offset; i < all.size() && i < static_cast<size_t>(*offset + page_size); ++i) {
    *response->add_benchmarks() = std::move(all[i]);
  }
  if (static_cast<size_t>(*offset + page_size) < all.size()) response->set_next_page_token(std::to_string(*offset + page_size));
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::CancelBenchmark(grpc::ServerContext* context, const v1::CancelBenchmarkRequest* request,
                                                      v1::CancelBenchmarkResponse* response) {
  absl::StatusOr<std::shared_ptr<BenchmarkRun>> found = FindBenchmark(request->benchmark_id());
  if (!found.ok()) return ToGrpcStatus(found.status());
  BenchmarkRun& run = **found;
  run.cancel = true;
  run.changed.notify_all();
  // The driver cancels the runs at its next poll; wait (bounded) so the answer shows the end.
  std::unique_lock<std::mutex> lock(run.mutex);
  const auto limit = std::min(context->deadline(), std::chrono::system_clock::now() + std::chrono::seconds(20));
  while (!BenchmarkFinished(run.benchmark.state()) && std::chrono::system_clock::now() < limit && !context->IsCancelled()) {
    run.changed.wait_for(lock, std::chrono::milliseconds(100));
  }
  *response->mutable_benchmark() = run.benchmark;
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::GetBenchmarkReport(grpc::ServerContext*, const v1::GetBenchmarkReportRequest* request,
                                                         v1::GetBenchmarkReportResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (request->benchmark_ids().empty()) return ToGrpcStatus(absl::InvalidArgumentError("benchmark_ids: at least one is required"));
  std::set<std::string> ids;
  bool partial = false;
  for (const std::string& id : request->benchmark_ids()) {
    absl::StatusOr<std::shared_ptr<BenchmarkRun>> run = FindBenchmark(id);
    if (!run.ok()) return ToGrpcStatus(run.status());
    std::lock_guard<std::mutex> lock((*run)->mutex);
    partial |= !BenchmarkFinished((*run)->benchmark.state());
    ids.insert(id);
  }
  std::vector<std::shared_ptr<Entry>> entries;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, entry] : entries_) entries.push_back(entry);
  }
  std::vector<v1::Episode> runs;
  for (const auto& entry : entries) {
    std::lock_guard<std::mutex> lock(entry->mutex);
    if (ids.count(entry->episode.benchmark_id())) runs.push_back(entry->episode);
  }
  BenchmarkReportOptions options;
  options.csv = request->include_csv();
  options.json = request->include_json();
  *response = BuildBenchmarkReport(runs, options);
  response->set_is_partial(partial);
  if (request->include_plots()) {
    absl::StatusOr<std::vector<v1::ReportPlot>> plots = ReportPlots(*response);
    if (!plots.ok()) return ToGrpcStatus(plots.status());
    for (v1::ReportPlot& plot : *plots) *response->add_plots() = std::move(plot);
  }
  return grpc::Status::OK;
}

grpc::Status OrchestratorServiceImpl::ExportDataset(grpc::ServerContext*, const v1::ExportDatasetRequest* request,
                                                    v1::ExportDatasetResponse* response) {
  if (!open_) return ToGrpcStatus(absl::UnavailableError("the episode store is not open yet"));
  if (absl::Status s = CheckId(request->dataset_id(), "dataset_id"); !s.ok()) return ToGrpcStatus(s);
  if (request->episode_ids().empty() && request->benchmark_id().empty()) {
    return ToGrpcStatus(absl::InvalidArgumentError("episode_ids: give episodes or a benchmark_id"));
  }
  std::vector<std::shared_ptr<Entry>> chosen;
  std::set<std::string> seen;
  for (int i = 0; i < request->episode_ids_size(); ++i) {
    const std::string& id = request->episode_ids(i);
    const std::string field = absl::StrCat("episode_ids[", i, "]");
    if (absl::Status s = CheckId(id, field); !s.ok()) return ToGrpcStatus(s);
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(id);
    if (it == entries_.end()) return ToGrpcStatus(absl::NotFoundError(absl::StrCat(field, ": no episode '", id, "'")));
    if (seen.insert(id).second) chosen.push_back(it->second);
  }
  if (!request->benchmark_id().empty()) {
    absl::StatusOr<std::shared_ptr<BenchmarkRun>> run = FindBenchmark(request->benchmark_id());
    if (!run.ok()) return ToGrpcStatus(run.status());
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, entry] : entries_) {
      std::lock_guard<std::mutex> entry_lock(entry->mutex);
      if (entry->episode.benchmark_id() == request->benchmark_id() && seen.insert(id).second) chosen.push_back(entry);
    }
  }
  // Recorded, finished and (unless asked otherwise) successful episodes; their recordings are already in
  // seed 004's layout and are linked (or copied) into a fresh folder that then replaces the dataset's.
  std::vector<std::pair<std::string, std::filesystem::path>> sources;
  uint32_t skipped = 0;
  for (const auto& entry : chosen) {
    std::lock_guard<std::mutex> lock(entry->mutex);
    const v1::Episode& e = entry->episode;
    const bool recorded = Finished(e.state()) && !e.result().artifacts().recording_path().empty();
    const bool wanted = request->include_unsuccessful() ||
                        (e.state() == v1::EPISODE_STATE_COMPLETED && e.result().metrics().success());
    if (!recorded || !wanted) {
      ++skipped;
      continue;
    }
    sources.emplace_back(e.episode_id(), options_.data_dir / e.result().artifacts().recording_path());
  }
  namespace fs = std::filesystem;
  std::lock_guard<std::mutex> export_lock(export_mutex_);
  const fs::path datasets = options_.data_dir / kDatasetsFolder;
  const fs::path target = datasets / request->dataset_id();
  const fs::path staging = datasets / (".staging-" + request->dataset_id());
  std::error_code error;
  fs::remove_all(staging, error);
  fs::create_directories(staging, error);
  if (error) return ToGrpcStatus(absl::InternalError(absl::StrCat("cannot create ", staging.string(), ": ", error.message())));
  uint64_t frames = 0;
  for (const auto& [id, source] : sources) {
    absl::StatusOr<std::string> actions = ReadFile(source / "actions.txt");
    if (!actions.ok()) {  // a recording cut short (the process stopped) has no actions.txt
      ++skipped;
      continue;
    }
    fs::copy(source, staging / id, fs::copy_options::recursive | fs::copy_options::create_hard_links, error);
    if (error) {
      error.clear();
      fs::remove_all(staging / id, error);
      fs::copy(source, staging / id, fs::copy_options::recursive, error);
    }
    if (error) {
      fs::remove_all(staging, error);
      return ToGrpcStatus(absl::InternalError(absl::StrCat("cannot copy the recording of ", id, ": ", error.message())));
    }
    frames += std::count(actions->begin(), actions->end(), '\n');
    response->set_episode_count(response->episode_count() + 1);
  }
  fs::remove_all(target, error);
  fs::rename(staging, target, error);
  if (error) return ToGrpcStatus(absl::InternalError(absl::StrCat("cannot write ", target.string(), ": ", error.message())));
  response->set_path(absl::StrCat(kDatasetsFolder, "/", request->dataset_id()));
  response->set_frame_count(frames);
  response->set_skipped_count(skipped);
  log::Info("dataset exported", {{"dataset_id", request->dataset_id()}, {"episodes", response->episode_count()},
                                 {"frames", frames}, {"skipped", skipped}});
  return grpc::Status::OK;
}

}  // namespace sitenav::orchestrator
