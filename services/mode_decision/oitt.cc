#include "services/mode_decision/oitt.h"

#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/geometry_proto.h"
#include "common/status.h"

namespace sitenav::trigger {
namespace {

absl::Status CheckFiniteScalar(double value, const std::string& field) {
  if (std::isfinite(value)) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", std::isnan(value) ? "NaN" : "infinite"));
}

}  // namespace

absl::Status ValidateTrajectory(const v1::Trajectory& trajectory, std::string_view field) {
  const std::string base(field);
  int samples = 0;
  for (int s = 0; s < trajectory.segments_size(); ++s) {
    const v1::TrajectorySegment& segment = trajectory.segments(s);
    const std::string seg = absl::StrCat(base, ".segments[", s, "]");
    for (int c = 0; c < segment.control_points_size(); ++c) {
      SITENAV_RETURN_IF_ERROR(ValidatePoint(segment.control_points(c), absl::StrCat(seg, ".control_points[", c, "]")));
    }
    for (int i = 0; i < segment.samples_size(); ++i) {
      const v1::TrajectorySample& sample = segment.samples(i);
      const std::string at = absl::StrCat(seg, ".samples[", i, "]");
      SITENAV_RETURN_IF_ERROR(ValidatePoint(sample.position(), at + ".position"));
      SITENAV_RETURN_IF_ERROR(CheckFiniteScalar(sample.altitude_m(), at + ".altitude_m"));
      SITENAV_RETURN_IF_ERROR(CheckFiniteScalar(sample.time_s(), at + ".time_s"));
      SITENAV_RETURN_IF_ERROR(CheckFiniteScalar(sample.speed_mps(), at + ".speed_mps"));
    }
    samples += segment.samples_size();
  }
  if (samples == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(base, ": no samples (", trajectory.segments_size(), " segment(s)); OITT reads sample altitudes"));
  }
  return absl::OkStatus();
}

TakeoffEvent DetectTakeoffEvent(const v1::Trajectory& trajectory, double critical_altitude_m) {
  TakeoffEvent event;
  uint32_t index = 0;
  bool first = true;
  for (const v1::TrajectorySegment& segment : trajectory.segments()) {
    for (const v1::TrajectorySample& sample : segment.samples()) {
      if (first || sample.altitude_m() > event.max_altitude_m) event.max_altitude_m = sample.altitude_m();
      first = false;
      // Eq. (2): strictly above z_h; a sample exactly at z_h does not fire.
      if (!event.fired && sample.altitude_m() > critical_altitude_m) {
        event.fired = true;
        event.first_sample = index;
      }
      ++index;
    }
  }
  return event;
}

TraversabilityVerdict JudgeVotes(const v1::TraversabilityAssessment& assessment, uint32_t frames_sent,
                                 double confidence_threshold) {
  using Kind = TraversabilityVerdict::Kind;
  if (assessment.votes_size() == 0) {
    if (assessment.traversable()) return {Kind::kMalformed, "the answer claims traversable without any frame vote"};
    return {Kind::kRigid, absl::StrCat("no frame votes, not traversable: ", assessment.reason())};
  }
  if (static_cast<uint32_t>(assessment.votes_size()) != frames_sent) {
    return {Kind::kMalformed, absl::StrCat(assessment.votes_size(), " vote(s) for ", frames_sent, " frame(s) sent")};
  }
  // Validate the whole answer before judging, so that a malformed vote after a rigid one is still named.
  std::vector<bool> seen(frames_sent, false);
  for (const v1::TraversabilityVote& vote : assessment.votes()) {
    if (vote.frame_index() >= frames_sent) {
      return {Kind::kMalformed, absl::StrCat("vote for frame ", vote.frame_index(), " of ", frames_sent, " sent")};
    }
    if (seen[vote.frame_index()]) return {Kind::kMalformed, absl::StrCat("frame ", vote.frame_index(), " voted twice")};
    seen[vote.frame_index()] = true;
    if (!(vote.confidence() >= 0.0 && vote.confidence() <= 1.0)) {
      return {Kind::kMalformed, absl::StrCat("frame ", vote.frame_index(), ": confidence ", vote.confidence(),
                                             " is outside [0, 1]")};
    }
    if (vote.obstacle_class() == v1::TRAVERSABILITY_CLASS_UNSPECIFIED) {
      return {Kind::kMalformed, absl::StrCat("frame ", vote.frame_index(), ": no obstacle class")};
    }
  }
  // Seed 002 IV-A: A = 0 only if every frame says soft with C_k >= C_th; any other frame makes it A = 1.
  for (const v1::TraversabilityVote& vote : assessment.votes()) {
    if (vote.obstacle_class() != v1::TRAVERSABILITY_CLASS_SOFT) {
      return {Kind::kRigid, absl::StrCat("frame ", vote.frame_index(), ": ",
                                         vote.obstacle_class() == v1::TRAVERSABILITY_CLASS_RIGID ? "rigid" : "unknown")};
    }
    if (vote.confidence() < confidence_threshold) {
      return {Kind::kRigid, absl::StrCat("frame ", vote.frame_index(), ": confidence ", vote.confidence(), " < ",
                                         confidence_threshold)};
    }
  }
  return {Kind::kTraversable,
          absl::StrCat("all ", frames_sent, " frames soft with confidence >= ", confidence_threshold)};
}

}  // namespace sitenav::trigger
