// Energy and time per locomotion mode over an episode (seed 002 tables I-III): each interval is charged
// at its mode's power (table II: 87.7 J/s on land, 504.3 J/s in the air), each LAND <-> AIR switch adds
// the model's switch energy, and the total is compared with the battery (98.1 Wh).
//
//   EnergyLedger ledger(EffectiveEnergyModel(config));
//   ledger.Charge(v1::LOCOMOTION_MODE_LAND, /*time_s=*/3.5, /*distance_m=*/3.5);
//   ledger.CountSwitch();
//   v1::EnergyAccount account = ledger.Account();
//
// Not thread-safe: the session serialises its calls.
#ifndef SITENAV_SERVICES_MODE_DECISION_ENERGY_LEDGER_H_
#define SITENAV_SERVICES_MODE_DECISION_ENERGY_LEDGER_H_

#include <cstdint>

#include "sitenav/v1/types.pb.h"

namespace sitenav::trigger {

// Seed 002 table II: land 87.7 J/s, air 504.3 J/s, battery 98.1 Wh, no measured switch energy.
v1::EnergyModel Seed002EnergyModel();

class EnergyLedger {
 public:
  explicit EnergyLedger(const v1::EnergyModel& model) : model_(model) {}

  // Adds `time_s` and `distance_m` spent in `mode` (LAND or AIR; other values are charged as LAND, the
  // robot on the ground). Negative amounts count as zero.
  void Charge(v1::LocomotionMode mode, double time_s, double distance_m);
  // Adds one LAND <-> AIR switch.
  void CountSwitch() { ++switches_; }

  // One ModeUsage per mode used (LAND first), the total with switch energy, the battery fraction.
  v1::EnergyAccount Account() const;
  double total_energy_j() const;

 private:
  struct Usage {
    double time_s = 0.0;
    double distance_m = 0.0;
  };

  const v1::EnergyModel model_;
  Usage land_;
  Usage air_;
  uint32_t switches_ = 0;
};

}  // namespace sitenav::trigger

#endif  // SITENAV_SERVICES_MODE_DECISION_ENERGY_LEDGER_H_
