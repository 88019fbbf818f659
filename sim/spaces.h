// The spaces of a building world (rooms, hallways, staircases with their Type-Floor-ID codes), as the
// BIM service describes them: for ground truth (which space the robot or an object is in) and for
// placing content by functional area.
//
//   const SpaceArea* space = SpaceAt(world.spaces, robot_position);   // nullptr outside every space
//   if (space != nullptr) state.space_code = space->code;
#ifndef SITENAV_SIM_SPACES_H_
#define SITENAV_SIM_SPACES_H_

#include <string>
#include <vector>

#include "Eigen/Core"

namespace sitenav::sim {

struct SpaceArea {
  std::string code;        // "R230", "H102", "S206"
  char kind = 'R';         // R, H or S
  std::string name;        // IFC Name
  std::string long_name;   // IFC LongName ("MEP room", "Flur" ...)
  int storey = -1;
  std::vector<Eigen::Vector2d> outline;  // footprint, world XY
  std::vector<std::vector<Eigen::Vector2d>> holes;
  double floor_z_m = 0.0;
  double ceiling_z_m = 0.0;
};

// The space whose footprint contains `point` (x, y) and whose height range holds point.z() (within half
// a metre below the floor, for stairs and slabs). nullptr when none does.
const SpaceArea* SpaceAt(const std::vector<SpaceArea>& spaces, const Eigen::Vector3d& point);

}  // namespace sitenav::sim

#endif  // SITENAV_SIM_SPACES_H_
