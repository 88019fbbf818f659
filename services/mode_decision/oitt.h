// The Obstacle-Induced Takeoff Trigger's two decisions (seed 002 sections IV-A and IV-B), as pure
// functions over the contract's data messages:
//   - the event e_t of eq. (2): a land-mode candidate trajectory rises above the critical altitude z_h;
//   - the multi-frame consensus on the VLM's votes: A = 0 (stay on land) only when every frame of O_seq
//     says SOFT with C_k >= C_th, else A = 1 (fly); an answer that cannot be trusted is a failure, and
//     the caller flies (the safe choice).
//
//   SITENAV_RETURN_IF_ERROR(ValidateTrajectory(request.candidate(), "candidate"));
//   TakeoffEvent event = DetectTakeoffEvent(request.candidate(), /*critical_altitude_m=*/0.3);
//   TraversabilityVerdict verdict = JudgeVotes(response.assessment(), /*frames_sent=*/3, /*threshold=*/0.85);
//
// Stateless and thread-safe.
#ifndef SITENAV_SERVICES_MODE_DECISION_OITT_H_
#define SITENAV_SERVICES_MODE_DECISION_OITT_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "sitenav/v1/types.pb.h"

namespace sitenav::trigger {

// INVALID_ARGUMENT naming the field (`candidate.segments[1].samples[4].altitude_m: NaN`) when the
// trajectory has no samples or any sample or control point is not finite.
absl::Status ValidateTrajectory(const v1::Trajectory& trajectory, std::string_view field);

// The outcome of eq. (2) on one candidate trajectory.
struct TakeoffEvent {
  // e_t: some sample's altitude above the ground is strictly above z_h.
  bool fired = false;
  // Index of the first such sample in the flattened sample order (segments in order, then samples).
  uint32_t first_sample = 0;
  // Highest sample altitude, in metres.
  double max_altitude_m = 0.0;
};

// Seed 002 eq. (2): e_t = 1 iff there is a sample with altitude_m > critical_altitude_m. The caller applies
// the "land mode only" condition. `trajectory` must have passed ValidateTrajectory.
TakeoffEvent DetectTakeoffEvent(const v1::Trajectory& trajectory, double critical_altitude_m);

// What the trigger makes of one VLM answer.
struct TraversabilityVerdict {
  enum class Kind {
    kTraversable,  // A = 0: every frame soft and confident; stay on land, clear the map, replan
    kRigid,        // A = 1 by the consensus: fly over
    kMalformed,    // the answer cannot be trusted (votes missing, repeated, out of range): fly over
  };
  Kind kind = Kind::kMalformed;
  // Why, naming the first frame that decided it ("frame 2: confidence 0.84 < 0.85").
  std::string reason;
};

// The strict consensus of seed 002 section IV-A over `assessment.votes`, which must hold exactly one vote
// per frame sent (frame_index 0 .. frames_sent - 1, each once, confidence in [0, 1], class set). An
// answer without votes that does not claim traversability is the VLM's "rigid" (the proxy's baseline
// answers so); one that claims it without votes is malformed. The proxy's own `traversable` flag is not
// trusted: the trigger's threshold decides.
TraversabilityVerdict JudgeVotes(const v1::TraversabilityAssessment& assessment, uint32_t frames_sent,
                                 double confidence_threshold);

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_OITT_H_
