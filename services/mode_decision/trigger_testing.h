// Test and benchmark support for the trigger: candidate trajectories with given altitudes and small
// frames, so that tests say what they check rather than how a Trajectory message is filled.
//
//   v1::Trajectory t = TrajectoryAlongX({{0, 0, 0.1}, {0.9, 1.2, 0.9}}, /*spacing_m=*/0.5);  // two segments
#ifndef SITENAV_SERVICES_MODE_DECISION_TRIGGER_TESTING_H_
#define SITENAV_SERVICES_MODE_DECISION_TRIGGER_TESTING_H_

#include <algorithm>
#include <string>
#include <vector>

#include "sitenav/v1/types.pb.h"

namespace sitenav::trigger::testing {

// One segment per inner vector, samples `spacing_m` apart along +X from `start_x_m`, each with the given
// altitude above flat ground at z = 0 (position z = altitude). A segment whose samples all stay at or
// below `air_above_m` is LAND, the others AIR, as a land-air planner would label them.
inline v1::Trajectory TrajectoryAlongX(const std::vector<std::vector<double>>& altitudes_m, double spacing_m,
                                       double start_x_m = 0.0, double air_above_m = 0.05) {
  v1::Trajectory trajectory;
  double x = start_x_m;
  double time = 0.0;
  double top = 0.0;
  for (const std::vector<double>& segment_altitudes : altitudes_m) {
    v1::TrajectorySegment* segment = trajectory.add_segments();
    bool air = false;
    for (double altitude : segment_altitudes) {
      v1::TrajectorySample* sample = segment->add_samples();
      sample->set_time_s(time);
      sample->mutable_position()->set_x_m(x);
      sample->mutable_position()->set_z_m(altitude);
      sample->set_altitude_m(altitude);
      sample->set_speed_mps(1.0);
      air = air || altitude > air_above_m;
      top = std::max(top, altitude);
      x += spacing_m;
      time += spacing_m;
    }
    segment->set_mode(air ? v1::LOCOMOTION_MODE_AIR : v1::LOCOMOTION_MODE_LAND);
    segment->set_length_m(spacing_m * static_cast<double>(segment_altitudes.size()));
  }
  trajectory.set_length_m(x - start_x_m);
  trajectory.set_duration_s(time);
  trajectory.set_max_altitude_m(top);
  return trajectory;
}

// A frame whose bytes are `data` (tests that do not decode it); JPEG-labelled.
inline v1::Image FrameBytes(const std::string& data) {
  v1::Image image;
  image.set_encoding(v1::IMAGE_ENCODING_JPEG);
  image.set_data(data);
  return image;
}

}  // namespace sitenav::trigger::testing

#endif  // SITENAV_SERVICES_MODE_DECISION_TRIGGER_TESTING_H_
