// Semantic value maps of one floor: a relevance score per observation projected over the visible FOV
// cone with confidence cos^2(theta / (fov/2) * pi/2) and the confidence-weighted fusion of seed 001 eq.
// (1)-(2) (VLFM); VLION's (seed 003) object-target layers with the angular decay of eq. (2)-(3), the
// scene weight from the spatial differentiation of the scene layer around the robot (eq. 8-9) and the
// integrated map of eq. (10).
//
//   ValueLayer scene;
//   UpdateLayer(observation, std::nullopt, 0.05, &scene);
//   SceneWeight w = ComputeSceneWeight(scene, robot_xy, 3.0, 0.5, 0.05);
//   Raster<float> v_int = IntegratedValues(scene, objects, w.w_st, box);
#ifndef SITENAV_SERVICES_MAPPING_VALUE_MAP_H_
#define SITENAV_SERVICES_MAPPING_VALUE_MAP_H_

#include <limits>
#include <optional>
#include <vector>

#include "Eigen/Core"
#include "services/mapping/depth_scan.h"
#include "services/mapping/floor_map.h"

namespace sitenav::mapping {

// Fused value in [0, 1] per cell (NaN = never observed) and its confidence (0 = none).
struct ValueLayer {
  CellGrid<float> value{std::numeric_limits<float>::quiet_NaN()};
  CellGrid<float> confidence{0.0f};
};

// One scored frame on the floor plane.
struct ValueObservation {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();
  ViewCone cone;
  double max_range_m = 5.0;
  // How far the camera saw per sector across the cone (AzimuthReach); empty = max range everywhere.
  std::vector<double> reach_m;
  // Relevance score s in [0, 1].
  double score = 0.0;
};

// VLION's object-target sector: full score within sector_rad / 2 of the object's azimuth phi, angular
// decay beyond.
struct ObjectSector {
  double azimuth_rad = 0.0;
  double sector_rad = 0.0;
  double decay_rate_per_rad = 2.0;
};

// Seed 001 (VLFM) / seed 003 eq. (4): c = cos^2(theta / (fov / 2) * pi / 2), theta the angle to the optical
// axis; 0 outside the FOV.
double ViewConfidence(double theta_rad, double hfov_rad);

// Seed 003 eq. (2): 1 within the sector, exp(-lambda |theta - phi|) beyond it (as written: the weight
// steps from 1 to exp(-lambda alpha / 2) at the sector's edge).
double AngularDecay(double theta_rad, const ObjectSector& sector);

// Seed 001 eq. (1)-(2): v = (c_cur v_cur + c_prev v_prev) / (c_cur + c_prev) and
// c = (c_cur^2 + c_prev^2) / (c_cur + c_prev); nothing changes when both confidences are 0. An unobserved
// cell (NaN value) takes the observation.
void FuseValue(double v_cur, double c_cur, float* value, float* confidence);

// Fuses an observation into every visible cell of its cone (within max range and the per-sector reach);
// `sector` set = an object-target observation (eq. 3: s(i, j) = s w_decay(theta)). Returns the cells
// whose value or confidence changed.
uint64_t UpdateLayer(const ValueObservation& observation, const std::optional<ObjectSector>& sector,
                     double resolution_m, ValueLayer* layer);

struct SceneWeight {
  // Spatial differentiation D in [0, 1] of the scene layer in the window (eq. 8).
  double differentiation = 0.0;
  // w_st = delta + (1 - delta) D (eq. 9).
  double w_st = 0.5;
  // Observed cells N_Omega in the window.
  int cells = 0;
};

// Eq. (8)-(9) over the observed scene cells of the window_m x window_m square around `centre`. The
// paper's text asks for D -> 0 when the values are uniform (w_st -> delta) and D -> 1 when they single out
// a direction (w_st -> 1); its eq. (8) is the normalised Shannon entropy H of the values, which behaves the
// other way round. SiteNav uses D = 1 - H with H = -sum p log p / log N, p = V / sum V, so that both the
// text and the formula's normalisation hold; D = 0 with fewer than 2 observed cells or no value.
SceneWeight ComputeSceneWeight(const ValueLayer& scene, const Eigen::Vector2d& centre, double window_m, double delta,
                               double resolution_m);

// mean_k V_ot^(k) over `box`: cells an object layer never observed count as 0; NaN where none observed.
Raster<float> MeanValues(const std::vector<const ValueLayer*>& layers, const CellBox& box);

// Eq. (10): V_int = w_st V_st + (1 - w_st) mean_k V_ot^(k); with no object layer (K = 0) V_int = V_st.
// An unobserved layer counts as 0 where the other is observed; NaN where neither is.
Raster<float> IntegratedValues(const ValueLayer& scene, const std::vector<const ValueLayer*>& objects, double w_st,
                               const CellBox& box);

// The largest value of `values` within radius_m of `centre` (NaN when none is observed there).
double MaxValueWithin(const Raster<float>& values, const Eigen::Vector2d& centre, double radius_m,
                      double resolution_m);

}  // namespace sitenav::mapping

#endif  // SITENAV_SERVICES_MAPPING_VALUE_MAP_H_
