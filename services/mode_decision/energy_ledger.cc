#include "services/mode_decision/energy_ledger.h"

#include <algorithm>

namespace sitenav::trigger {

v1::EnergyModel Seed002EnergyModel() {
  v1::EnergyModel model;
  model.set_land_power_w(87.7);
  model.set_air_power_w(504.3);
  model.set_battery_capacity_wh(98.1);
  return model;
}

void EnergyLedger::Charge(v1::LocomotionMode mode, double time_s, double distance_m) {
  Usage& usage = mode == v1::LOCOMOTION_MODE_AIR ? air_ : land_;
  usage.time_s += std::max(0.0, time_s);
  usage.distance_m += std::max(0.0, distance_m);
}

double EnergyLedger::total_energy_j() const {
  return land_.time_s * model_.land_power_w() + air_.time_s * model_.air_power_w() +
         switches_ * model_.mode_switch_energy_j();
}

v1::EnergyAccount EnergyLedger::Account() const {
  v1::EnergyAccount account;
  auto add = [&account](v1::LocomotionMode mode, const Usage& usage, double power_w) {
    if (usage.time_s == 0.0 && usage.distance_m == 0.0) return;
    v1::ModeUsage* out = account.add_modes();
    out->set_mode(mode);
    out->set_time_s(usage.time_s);
    out->set_distance_m(usage.distance_m);
    out->set_energy_j(usage.time_s * power_w);
  };
  add(v1::LOCOMOTION_MODE_LAND, land_, model_.land_power_w());
  add(v1::LOCOMOTION_MODE_AIR, air_, model_.air_power_w());
  account.set_total_energy_j(total_energy_j());
  account.set_mode_switches(switches_);
  if (model_.battery_capacity_wh() > 0) {
    account.set_battery_used_fraction(std::min(1.0, total_energy_j() / (model_.battery_capacity_wh() * 3600.0)));
  }
  return account;
}

}  // namespace sitenav::trigger
