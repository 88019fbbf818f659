#include "services/mode_decision/trigger_session.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/geometry_proto.h"
#include "common/status.h"
#include "google/protobuf/util/message_differencer.h"
#include "services/mode_decision/oitt.h"

namespace sitenav::trigger {
namespace {

// INVALID_ARGUMENT unless lo <= value <= hi (lo < value when lo_open).
absl::Status CheckRange(double value, double lo, double hi, bool lo_open, const char* field) {
  const bool ok = std::isfinite(value) && (lo_open ? value > lo : value >= lo) && value <= hi;
  if (ok) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", value, " is outside ", lo_open ? "(" : "[", lo, ", ", hi, "]"));
}

absl::Status CheckEpisodeTime(double time_s) {
  if (std::isfinite(time_s) && time_s >= 0) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat("episode_time_s: ", time_s, " is not a finite time >= 0"));
}

absl::Status CheckFrames(const google::protobuf::RepeatedPtrField<v1::Image>& frames, const char* field) {
  for (int i = 0; i < frames.size(); ++i) {
    if (frames[i].data().empty()) return absl::InvalidArgumentError(absl::StrCat(field, "[", i, "]: no image data"));
  }
  return absl::OkStatus();
}

v1::FallbackReason ReasonOf(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kDeadlineExceeded: return v1::FALLBACK_REASON_TIMEOUT;
    case absl::StatusCode::kUnavailable: return v1::FALLBACK_REASON_UNAVAILABLE;
    default: return v1::FALLBACK_REASON_BACKEND_ERROR;
  }
}

}  // namespace

absl::StatusOr<v1::TriggerConfig> EffectiveConfig(const v1::TriggerConfig& config) {
  v1::TriggerConfig out = config;
  switch (config.policy()) {
    case v1::TRIGGER_POLICY_UNSPECIFIED: out.set_policy(v1::TRIGGER_POLICY_EVENT_TRIGGERED); break;
    case v1::TRIGGER_POLICY_GEOMETRIC:
    case v1::TRIGGER_POLICY_CONTINUOUS:
    case v1::TRIGGER_POLICY_EVENT_TRIGGERED: break;
    default: return absl::InvalidArgumentError(absl::StrCat("config.policy: ", config.policy(), " is not a policy"));
  }
  switch (config.initial_mode()) {
    case v1::LOCOMOTION_MODE_UNSPECIFIED: out.set_initial_mode(v1::LOCOMOTION_MODE_LAND); break;
    case v1::LOCOMOTION_MODE_LAND:
    case v1::LOCOMOTION_MODE_AIR: break;
    default:
      return absl::InvalidArgumentError(absl::StrCat("config.initial_mode: ", config.initial_mode(), " is not a mode"));
  }

  v1::OittConfig* oitt = out.mutable_oitt();
  if (!oitt->has_critical_altitude_m()) oitt->set_critical_altitude_m(0.3);
  if (!oitt->has_confidence_threshold()) oitt->set_confidence_threshold(0.85);  // seed 002: C_th
  if (!oitt->has_frame_count()) oitt->set_frame_count(3);                        // seed 002: |O_seq|
  if (!oitt->has_d_clear_m()) oitt->set_d_clear_m(1.5);
  if (!oitt->has_vlm_deadline_s()) oitt->set_vlm_deadline_s(10.0);
  if (!oitt->has_braking_time_s()) oitt->set_braking_time_s(0.3);
  SITENAV_RETURN_IF_ERROR(CheckRange(oitt->critical_altitude_m(), 0, 100, false, "config.oitt.critical_altitude_m"));
  SITENAV_RETURN_IF_ERROR(CheckRange(oitt->confidence_threshold(), 0, 1, true, "config.oitt.confidence_threshold"));
  SITENAV_RETURN_IF_ERROR(CheckRange(oitt->frame_count(), 1, 16, false, "config.oitt.frame_count"));
  SITENAV_RETURN_IF_ERROR(CheckRange(oitt->d_clear_m(), 0, 50, true, "config.oitt.d_clear_m"));
  SITENAV_RETURN_IF_ERROR(CheckRange(oitt->vlm_deadline_s(), 0, 600, true, "config.oitt.vlm_deadline_s"));
  SITENAV_RETURN_IF_ERROR(CheckRange(oitt->braking_time_s(), 0, 60, false, "config.oitt.braking_time_s"));
  if (oitt->vlm_backend().size() > 64) {
    return absl::InvalidArgumentError("config.oitt.vlm_backend: longer than 64 characters");
  }

  v1::VlmQueryPolicy* query = out.mutable_query_policy();
  if (!query->has_at_subtask_start()) query->set_at_subtask_start(true);
  if (!query->has_when_actions_exhausted()) query->set_when_actions_exhausted(true);
  if (!query->has_after_collision()) query->set_after_collision(true);
  if (!query->has_no_progress_steps()) query->set_no_progress_steps(10);
  if (!query->has_min_progress_m()) query->set_min_progress_m(0.1);
  SITENAV_RETURN_IF_ERROR(CheckRange(query->min_progress_m(), 0, 100, false, "config.query_policy.min_progress_m"));

  if (!config.has_energy()) *out.mutable_energy() = Seed002EnergyModel();
  const v1::EnergyModel& energy = out.energy();
  SITENAV_RETURN_IF_ERROR(CheckRange(energy.land_power_w(), 0, 1e6, false, "config.energy.land_power_w"));
  SITENAV_RETURN_IF_ERROR(CheckRange(energy.air_power_w(), 0, 1e6, false, "config.energy.air_power_w"));
  SITENAV_RETURN_IF_ERROR(CheckRange(energy.battery_capacity_wh(), 0, 1e6, false, "config.energy.battery_capacity_wh"));
  SITENAV_RETURN_IF_ERROR(CheckRange(energy.mode_switch_energy_j(), 0, 1e6, false, "config.energy.mode_switch_energy_j"));
  return out;
}

bool IsTriggerSessionId(const std::string& id) {
  if (id.empty() || id.size() > 128) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
           c == '-';
  });
}

// ---- TriggerSession ----

struct TriggerSession::PendingAsk {
  v1::AssessTraversabilityRequest request;
  bool event = false;
  uint32_t frames_sent = 0;
  v1::Point3 camera_position;
};

absl::StatusOr<std::unique_ptr<TriggerSession>> TriggerSession::Create(const std::string& id,
                                                                       const v1::TriggerConfig& config,
                                                                       TraversabilityJudge* judge, Clock* clock) {
  if (!IsTriggerSessionId(id)) {
    return absl::InvalidArgumentError(
        absl::StrCat("session_id: '", id.substr(0, 130), "' is not 1-128 characters of [A-Za-z0-9._-]"));
  }
  SITENAV_ASSIGN_OR_RETURN(v1::TriggerConfig effective, EffectiveConfig(config));
  return std::unique_ptr<TriggerSession>(new TriggerSession(id, std::move(effective), judge, clock));
}

TriggerSession::TriggerSession(std::string id, v1::TriggerConfig config, TraversabilityJudge* judge, Clock* clock)
    : id_(std::move(id)),
      config_(std::move(config)),
      judge_(judge),
      clock_(clock),
      created_(clock->Now()),
      mode_(config_.initial_mode()),
      machine_(0.0),
      energy_(config_.energy()),
      gate_(config_.query_policy()) {}

void TriggerSession::AdvanceLocked(double time_s) {
  if (time_s <= now_s_) return;
  energy_.Charge(mode_, time_s - now_s_, 0.0);
  now_s_ = time_s;
}

void TriggerSession::KeepFramesLocked(const google::protobuf::RepeatedPtrField<v1::Image>& frames) {
  for (const v1::Image& frame : frames) frames_.push_back(frame);
  while (frames_.size() > config_.oitt().frame_count()) frames_.pop_front();
}

v1::TriggerSession TriggerSession::Snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return SnapshotLocked();
}

v1::TriggerSession TriggerSession::SnapshotLocked() const {
  v1::TriggerSession out;
  out.set_session_id(id_);
  *out.mutable_config() = config_;
  out.set_mode(mode_);
  out.set_state(machine_.state());
  for (const StateTime& t : machine_.Durations(now_s_)) {
    v1::StateDuration* d = out.add_state_durations();
    d->set_state(t.state);
    d->set_duration_s(t.duration_s);
    d->set_entries(t.entries);
  }
  *out.mutable_counters() = counters_;
  *out.mutable_energy() = energy_.Account();
  out.set_episode_time_s(now_s_);
  out.set_last_step_index(last_step_.value_or(0));
  out.set_create_time_unix_s(absl::ToDoubleSeconds(created_ - absl::UnixEpoch()));
  return out;
}

absl::StatusOr<v1::EvaluateTrajectoryResponse> TriggerSession::EvaluateTrajectory(
    const v1::EvaluateTrajectoryRequest& request, absl::Duration caller_budget) {
  // Validate everything before anything changes.
  SITENAV_RETURN_IF_ERROR(ValidateTrajectory(request.candidate(), "candidate"));
  SITENAV_RETURN_IF_ERROR(CheckEpisodeTime(request.episode_time_s()));
  SITENAV_RETURN_IF_ERROR(CheckFrames(request.recent_frames(), "recent_frames"));
  if (request.has_camera_position()) SITENAV_RETURN_IF_ERROR(ValidatePoint(request.camera_position(), "camera_position"));
  const v1::OittConfig& oitt = config_.oitt();
  const TakeoffEvent takeoff = DetectTakeoffEvent(request.candidate(), oitt.critical_altitude_m());

  v1::EvaluateTrajectoryResponse out;
  PendingAsk ask;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (pending_) {
      return absl::FailedPreconditionError(absl::StrCat("session ", id_, ": a decision is awaiting the VLM's verdict"));
    }
    const bool on_land = mode_ != v1::LOCOMOTION_MODE_AIR;
    const bool event = on_land && takeoff.fired;  // eq. (2) in land mode only
    const v1::TriggerPolicy policy = config_.policy();
    const bool asks = on_land && (policy == v1::TRIGGER_POLICY_CONTINUOUS ||
                                  (policy == v1::TRIGGER_POLICY_EVENT_TRIGGERED && event));
    if (asks) {
      const size_t available = std::min<size_t>(oitt.frame_count(), frames_.size() + request.recent_frames_size());
      if (available < oitt.frame_count()) {
        return absl::InvalidArgumentError(absl::StrCat("recent_frames: ", request.recent_frames_size(), " passed and ",
                                                       frames_.size(), " kept, the VLM needs ", oitt.frame_count(),
                                                       " (config.oitt.frame_count)"));
      }
      if (!request.has_camera_position()) {
        return absl::InvalidArgumentError("camera_position: required when the VLM is asked (centre of the map update)");
      }
    }

    // The robot drove in its mode until now; the replanned trajectory (if this is one) is being followed.
    AdvanceLocked(request.episode_time_s());
    if (machine_.state() == v1::TRIGGER_STATE_REPLANNING) {
      SITENAV_RETURN_IF_ERROR(machine_.Enter(v1::TRIGGER_STATE_DRIVING, now_s_));
    }
    counters_.set_trajectories_evaluated(counters_.trajectories_evaluated() + 1);
    if (event) counters_.set_events(counters_.events() + 1);
    out.set_event(event);
    if (event) out.set_first_event_sample(takeoff.first_sample);
    KeepFramesLocked(request.recent_frames());

    if (!asks) {
      out.set_cause(v1::VLM_QUERY_CAUSE_NOT_NEEDED);
      if (!on_land) {
        out.set_source(v1::MODE_DECISION_SOURCE_ALREADY_AIRBORNE);
        out.set_decided_mode(v1::LOCOMOTION_MODE_AIR);
      } else if (event) {  // geometric: every obstacle is rigid
        out.set_source(v1::MODE_DECISION_SOURCE_GEOMETRIC_POLICY);
        out.set_decided_mode(v1::LOCOMOTION_MODE_AIR);
      } else {
        out.set_source(v1::MODE_DECISION_SOURCE_NO_EVENT);
        out.set_decided_mode(v1::LOCOMOTION_MODE_LAND);
      }
      out.set_state(machine_.state());
      return out;
    }

    out.set_cause(policy == v1::TRIGGER_POLICY_CONTINUOUS ? v1::VLM_QUERY_CAUSE_CONTINUOUS_POLICY
                                                          : v1::VLM_QUERY_CAUSE_TRAJECTORY_EVENT);
    // Brake, then stand still while the VLM works (seed 002 IV-E).
    SITENAV_RETURN_IF_ERROR(machine_.Enter(v1::TRIGGER_STATE_BRAKING, now_s_));
    AdvanceLocked(now_s_ + oitt.braking_time_s());
    SITENAV_RETURN_IF_ERROR(machine_.Enter(v1::TRIGGER_STATE_AWAITING_VERDICT, now_s_));
    pending_ = true;

    ask.event = event;
    ask.camera_position = request.camera_position();
    ask.frames_sent = oitt.frame_count();
    for (const v1::Image& frame : frames_) *ask.request.add_frames() = frame;
    ask.request.set_confidence_threshold(oitt.confidence_threshold());
    if (request.has_latest_frame()) *ask.request.mutable_context()->mutable_latest_frame() = request.latest_frame();
    v1::VlmCallOptions* options = ask.request.mutable_options();
    options->set_backend(oitt.vlm_backend());
    options->set_episode_id(id_);
    options->set_step_index(request.step_index());
  }

  const absl::Time start = clock_->Now();
  const absl::Duration timeout = std::max(absl::ZeroDuration(), std::min(absl::Seconds(oitt.vlm_deadline_s()), caller_budget));
  absl::StatusOr<v1::AssessTraversabilityResponse> answer = judge_->Assess(ask.request, timeout);
  const absl::Duration latency = std::max(absl::ZeroDuration(), clock_->Now() - start);

  std::lock_guard<std::mutex> lock(mutex_);
  FinishAskLocked(ask, answer, latency, &out);
  pending_ = false;
  return out;
}

void TriggerSession::FinishAskLocked(const PendingAsk& ask,
                                     const absl::StatusOr<v1::AssessTraversabilityResponse>& answer,
                                     absl::Duration latency, v1::EvaluateTrajectoryResponse* out) {
  const v1::OittConfig& oitt = config_.oitt();
  const double latency_s = absl::ToDoubleSeconds(latency);
  AdvanceLocked(now_s_ + latency_s);
  counters_.set_vlm_calls(counters_.vlm_calls() + 1);
  counters_.set_vlm_latency_s(counters_.vlm_latency_s() + latency_s);
  out->set_braked_time_s(oitt.braking_time_s() + latency_s);

  // The verdict: the trigger's own consensus on the votes; anything untrustworthy is a failure.
  TraversabilityVerdict verdict;
  v1::FallbackReason failure = v1::FALLBACK_REASON_UNSPECIFIED;
  if (!answer.ok()) {
    failure = ReasonOf(answer.status());
    verdict = {TraversabilityVerdict::Kind::kMalformed, absl::StrCat("VLM call failed: ", answer.status().ToString())};
    v1::VlmCallInfo* call = out->mutable_vlm_call();
    call->set_task(v1::VLM_TASK_ASSESS_TRAVERSABILITY);
    call->set_start_time_unix_s(absl::ToDoubleSeconds(clock_->Now() - latency - absl::UnixEpoch()));
    call->set_latency_s(latency_s);
    call->set_outcome(v1::VLM_OUTCOME_FALLBACK);
    call->set_fallback_reason(failure);
    call->set_detail(std::string(answer.status().message()));
  } else {
    *out->mutable_assessment() = answer->assessment();
    *out->mutable_vlm_call() = answer->call();
    if (answer->assessment().is_fallback()) {
      failure = answer->call().fallback_reason() != v1::FALLBACK_REASON_UNSPECIFIED ? answer->call().fallback_reason()
                                                                                    : v1::FALLBACK_REASON_BACKEND_ERROR;
      verdict = {TraversabilityVerdict::Kind::kMalformed,
                 absl::StrCat("VLM fallback (", v1::FallbackReason_Name(failure), "): ", answer->assessment().reason())};
    } else {
      verdict = JudgeVotes(answer->assessment(), ask.frames_sent, oitt.confidence_threshold());
      if (verdict.kind == TraversabilityVerdict::Kind::kMalformed) {
        failure = v1::FALLBACK_REASON_SCHEMA_INVALID;
        verdict.reason = absl::StrCat("malformed VLM answer: ", verdict.reason);
      }
    }
  }

  const bool traversable = verdict.kind == TraversabilityVerdict::Kind::kTraversable;
  v1::TraversabilityAssessment* assessment = out->mutable_assessment();
  assessment->set_traversable(traversable);
  assessment->set_mode(traversable ? v1::LOCOMOTION_MODE_LAND : v1::LOCOMOTION_MODE_AIR);
  assessment->set_confidence_threshold(oitt.confidence_threshold());
  assessment->set_reason(verdict.reason);
  assessment->set_is_fallback(failure != v1::FALLBACK_REASON_UNSPECIFIED);
  if (failure != v1::FALLBACK_REASON_UNSPECIFIED) {
    counters_.set_vlm_fallbacks(counters_.vlm_fallbacks() + 1);
    if (!answer.ok() || !answer->assessment().is_fallback()) {
      out->mutable_vlm_call()->set_outcome(v1::VLM_OUTCOME_FALLBACK);
      out->mutable_vlm_call()->set_fallback_reason(failure);
    }
  }
  out->set_source(failure != v1::FALLBACK_REASON_UNSPECIFIED ? v1::MODE_DECISION_SOURCE_VLM_FAILURE
                                                             : v1::MODE_DECISION_SOURCE_VLM_CONSENSUS);

  if (traversable) {
    // A = 0: stay on land; mapping frees the voxels within d_clear of the camera (eq. 4); replan.
    counters_.set_land_verdicts(counters_.land_verdicts() + 1);
    out->set_decided_mode(v1::LOCOMOTION_MODE_LAND);
    out->set_replan_required(true);
    v1::TraversabilityUpdate* update = out->mutable_map_update();
    update->set_update_id(absl::StrCat(id_, "-traversable-", ++updates_issued_));
    *update->mutable_camera_position() = ask.camera_position;
    update->set_d_clear_m(oitt.d_clear_m());
    machine_.Enter(v1::TRIGGER_STATE_REPLANNING, now_s_).IgnoreError();  // AWAITING -> REPLANNING always exists
  } else {
    // A = 1 or no trustworthy answer: fly the candidate that needed it; keep a land candidate as planned.
    counters_.set_air_verdicts(counters_.air_verdicts() + 1);
    out->set_decided_mode(ask.event ? v1::LOCOMOTION_MODE_AIR : v1::LOCOMOTION_MODE_LAND);
    machine_.Enter(v1::TRIGGER_STATE_DRIVING, now_s_).IgnoreError();  // AWAITING -> DRIVING always exists
  }
  out->set_state(machine_.state());
}

absl::StatusOr<v1::ShouldQueryVlmResponse> TriggerSession::ShouldQueryVlm(const v1::ShouldQueryVlmRequest& request) {
  const double distance = request.distance_to_local_goal_m();
  if (!std::isfinite(distance) || distance < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("distance_to_local_goal_m: ", distance, " is not a finite distance >= 0"));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  const QueryDecision decision = gate_.Decide({.subtask_started = request.subtask_started(),
                                               .queued_actions = request.queued_actions(),
                                               .collided = request.collided(),
                                               .distance_to_goal_m = distance});
  if (decision.query) counters_.set_vlm_calls(counters_.vlm_calls() + 1);
  v1::ShouldQueryVlmResponse out;
  out.set_query(decision.query);
  out.set_cause(decision.cause);
  out.set_steps_without_progress(decision.steps_without_progress);
  return out;
}

absl::StatusOr<v1::ReportProgressResponse> TriggerSession::ReportProgress(const v1::ReportProgressRequest& request) {
  SITENAV_RETURN_IF_ERROR(CheckEpisodeTime(request.episode_time_s()));
  if (!std::isfinite(request.distance_m()) || request.distance_m() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("distance_m: ", request.distance_m(), " is not a finite distance >= 0"));
  }
  const v1::LocomotionMode reported = request.mode();
  if (reported != v1::LOCOMOTION_MODE_UNSPECIFIED && reported != v1::LOCOMOTION_MODE_LAND &&
      reported != v1::LOCOMOTION_MODE_AIR) {
    return absl::InvalidArgumentError(absl::StrCat("mode: ", reported, " is not a mode"));
  }
  if (request.has_pose()) SITENAV_RETURN_IF_ERROR(ValidatePose(request.pose(), "pose"));
  SITENAV_RETURN_IF_ERROR(CheckFrames(request.frames(), "frames"));

  v1::ReportProgressResponse out;
  std::lock_guard<std::mutex> lock(mutex_);
  if (pending_) {
    return absl::FailedPreconditionError(absl::StrCat("session ", id_, ": a decision is awaiting the VLM's verdict"));
  }
  if (last_step_.has_value() && request.step_index() <= *last_step_) {
    out.set_ignored(true);
    *out.mutable_session() = SnapshotLocked();
    return out;
  }
  last_step_ = request.step_index();
  const v1::LocomotionMode now_mode = reported == v1::LOCOMOTION_MODE_UNSPECIFIED ? mode_ : reported;
  const bool switched = now_mode != mode_;
  // A take-off or a landing happened in this interval: rotors on, charged as flight.
  const v1::LocomotionMode charged = switched ? v1::LOCOMOTION_MODE_AIR : mode_;
  energy_.Charge(charged, std::max(0.0, request.episode_time_s() - now_s_), request.distance_m());
  now_s_ = std::max(now_s_, request.episode_time_s());
  if (switched) energy_.CountSwitch();
  mode_ = now_mode;
  if (request.resumed_driving() && machine_.state() == v1::TRIGGER_STATE_REPLANNING) {
    SITENAV_RETURN_IF_ERROR(machine_.Enter(v1::TRIGGER_STATE_DRIVING, now_s_));
  }
  KeepFramesLocked(request.frames());
  *out.mutable_session() = SnapshotLocked();
  return out;
}

// ---- TriggerSessionRegistry ----

absl::StatusOr<std::shared_ptr<TriggerSession>> TriggerSessionRegistry::CreateOrGet(const std::string& id,
                                                                                   const v1::TriggerConfig& config) {
  SITENAV_ASSIGN_OR_RETURN(std::unique_ptr<TriggerSession> created, TriggerSession::Create(id, config, judge_, clock_));
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sessions_.find(id);
  if (it != sessions_.end()) {
    if (google::protobuf::util::MessageDifferencer::Equals(it->second->config(), created->config())) return it->second;
    return absl::AlreadyExistsError(absl::StrCat("session_id: session '", id, "' exists with another configuration"));
  }
  if (sessions_.size() >= max_sessions_) {
    return absl::ResourceExhaustedError(
        absl::StrCat(sessions_.size(), " trigger sessions are open, the most allowed (--max_trigger_sessions); delete one"));
  }
  std::shared_ptr<TriggerSession> session(std::move(created));
  sessions_.emplace(id, session);
  return session;
}

absl::StatusOr<std::shared_ptr<TriggerSession>> TriggerSessionRegistry::Get(const std::string& id) const {
  if (id.empty()) return absl::InvalidArgumentError("session_id: required");
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return absl::NotFoundError(absl::StrCat("session_id: no trigger session '", id.substr(0, 130), "'"));
  return it->second;
}

std::shared_ptr<TriggerSession> TriggerSessionRegistry::Remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return nullptr;
  std::shared_ptr<TriggerSession> session = std::move(it->second);
  sessions_.erase(it);
  return session;
}

std::vector<std::shared_ptr<TriggerSession>> TriggerSessionRegistry::Page(const std::string& after_id, size_t limit,
                                                                         bool* more) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::shared_ptr<TriggerSession>> out;
  auto it = after_id.empty() ? sessions_.begin() : sessions_.upper_bound(after_id);
  for (; it != sessions_.end() && (limit == 0 || out.size() < limit); ++it) out.push_back(it->second);
  *more = it != sessions_.end();
  return out;
}

size_t TriggerSessionRegistry::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return sessions_.size();
}

}  // namespace sitenav::trigger
