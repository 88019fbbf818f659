#include "services/mapping/value_map.h"

#include <cmath>

namespace sitenav::mapping {
namespace {

double WrapAngle(double a) { return std::remainder(a, 2.0 * M_PI); }

}  // namespace

double ViewConfidence(double theta_rad, double hfov_rad) {
  const double half = 0.5 * hfov_rad;
  if (half <= 0 || std::fabs(theta_rad) > half) return 0.0;
  const double c = std::cos(theta_rad / half * M_PI / 2.0);
  return c * c;
}

double AngularDecay(double theta_rad, const ObjectSector& sector) {
  const double off = std::fabs(WrapAngle(theta_rad - sector.azimuth_rad));
  if (off <= 0.5 * sector.sector_rad) return 1.0;
  return std::exp(-sector.decay_rate_per_rad * off);
}

void FuseValue(double v_cur, double c_cur, float* value, float* confidence) {
  const double c_prev = *confidence;
  if (std::isnan(*value) || c_prev <= 0.0) {
    if (c_cur <= 0.0) return;
    *value = static_cast<float>(v_cur);
    *confidence = static_cast<float>(c_cur);
    return;
  }
  const double sum = c_cur + c_prev;
  *value = static_cast<float>((c_cur * v_cur + c_prev * *value) / sum);
  *confidence = static_cast<float>((c_cur * c_cur + c_prev * c_prev) / sum);
}

uint64_t UpdateLayer(const ValueObservation& obs, const std::optional<ObjectSector>& sector, double resolution_m,
                     ValueLayer* layer) {
  const double range = obs.max_range_m;
  const double half = 0.5 * obs.cone.hfov_rad;
  const CellBox box = CellBox::OfRect(obs.origin.array() - range, obs.origin.array() + range, resolution_m);
  const int sectors = static_cast<int>(obs.reach_m.size());
  uint64_t changed = 0;
  for (int j = box.j_min; j <= box.j_max; ++j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      const Eigen::Vector2d d(CellCentre(i, resolution_m) - obs.origin.x(), CellCentre(j, resolution_m) - obs.origin.y());
      const double distance = d.norm();
      if (distance > range) continue;
      const double theta = distance > 0 ? WrapAngle(std::atan2(d.y(), d.x()) - obs.cone.heading_rad) : 0.0;
      if (std::fabs(theta) > half) continue;
      if (sectors > 0) {
        const int s = std::clamp(static_cast<int>((theta + half) / obs.cone.hfov_rad * sectors), 0, sectors - 1);
        // Half a cell of slack: the cell holding the first obstacle is seen.
        if (distance > obs.reach_m[s] + 0.5 * resolution_m) continue;
      }
      const double c = ViewConfidence(theta, obs.cone.hfov_rad);
      if (c <= 0.0) continue;
      const double s = sector ? obs.score * AngularDecay(theta, *sector) : obs.score;
      float* value = layer->value.Mutable(i, j);
      float* confidence = layer->confidence.Mutable(i, j);
      if (value == nullptr || confidence == nullptr) continue;
      const float v0 = *value, c0 = *confidence;
      FuseValue(s, c, value, confidence);
      if (!(v0 == *value) || c0 != *confidence) ++changed;
    }
  }
  return changed;
}

SceneWeight ComputeSceneWeight(const ValueLayer& scene, const Eigen::Vector2d& centre, double window_m, double delta,
                               double resolution_m) {
  const Eigen::Vector2d half = Eigen::Vector2d::Constant(0.5 * window_m);
  const CellBox box = CellBox::OfRect(centre - half, centre + half, resolution_m);
  std::vector<double> values;
  double sum = 0.0;
  for (int j = box.j_min; j <= box.j_max; ++j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      const float v = scene.value.Get(i, j);
      if (std::isnan(v)) continue;
      values.push_back(std::max(0.0f, v));
      sum += values.back();
    }
  }
  SceneWeight out;
  out.cells = static_cast<int>(values.size());
  if (values.size() >= 2 && sum > 0.0) {
    double entropy = 0.0;
    for (double v : values) {
      const double p = v / sum;
      if (p > 0.0) entropy -= p * std::log(p);
    }
    out.differentiation = std::clamp(1.0 - entropy / std::log(static_cast<double>(values.size())), 0.0, 1.0);
  }
  out.w_st = delta + (1.0 - delta) * out.differentiation;
  return out;
}

Raster<float> MeanValues(const std::vector<const ValueLayer*>& layers, const CellBox& box) {
  Raster<float> out(box, std::numeric_limits<float>::quiet_NaN());
  if (layers.empty()) return out;
  for (int j = box.j_min; j <= box.j_max; ++j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      double sum = 0.0;
      bool observed = false;
      for (const ValueLayer* layer : layers) {
        const float v = layer->value.Get(i, j);
        if (std::isnan(v)) continue;
        observed = true;
        sum += v;
      }
      if (observed) out.at(i, j) = static_cast<float>(sum / layers.size());
    }
  }
  return out;
}

Raster<float> IntegratedValues(const ValueLayer& scene, const std::vector<const ValueLayer*>& objects, double w_st,
                               const CellBox& box) {
  Raster<float> out = MeanValues(objects, box);
  for (int j = box.j_min; j <= box.j_max; ++j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      const float st = scene.value.Get(i, j);
      float& cell = out.at(i, j);
      if (objects.empty()) {
        cell = st;
      } else if (!std::isnan(st) || !std::isnan(cell)) {
        cell = static_cast<float>(w_st * (std::isnan(st) ? 0.0f : st) + (1.0 - w_st) * (std::isnan(cell) ? 0.0f : cell));
      }
    }
  }
  return out;
}

double MaxValueWithin(const Raster<float>& values, const Eigen::Vector2d& centre, double radius_m,
                      double resolution_m) {
  const CellBox box = CellBox::OfRect(centre.array() - radius_m, centre.array() + radius_m, resolution_m)
                          .Intersect(values.box);
  double best = std::numeric_limits<double>::quiet_NaN();
  for (int j = box.j_min; j <= box.j_max; ++j) {
    for (int i = box.i_min; i <= box.i_max; ++i) {
      const Eigen::Vector2d c(CellCentre(i, resolution_m), CellCentre(j, resolution_m));
      const float v = values.at(i, j);
      if ((c - centre).norm() > radius_m || std::isnan(v)) continue;
      if (!(best >= v)) best = v;
    }
  }
  return best;
}

}  // namespace sitenav::mapping
