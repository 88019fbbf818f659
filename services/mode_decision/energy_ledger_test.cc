#include "services/mode_decision/energy_ledger.h"

#include "gtest/gtest.h"

namespace sitenav::trigger {
namespace {

TEST(EnergyLedgerTest, ChargesEachModeAtItsPowerFromSeed002TableTwo) {
  EnergyLedger ledger(Seed002EnergyModel());
  ledger.Charge(v1::LOCOMOTION_MODE_LAND, 6.5, 6.1);
  ledger.Charge(v1::LOCOMOTION_MODE_AIR, 2.25, 2.7);
  ledger.Charge(v1::LOCOMOTION_MODE_LAND, 1.5, 1.4);
  ledger.CountSwitch();
  ledger.CountSwitch();
  const v1::EnergyAccount a = ledger.Account();
  ASSERT_EQ(a.modes_size(), 2);
  EXPECT_EQ(a.modes(0).mode(), v1::LOCOMOTION_MODE_LAND);
  EXPECT_DOUBLE_EQ(a.modes(0).time_s(), 8.0);
  EXPECT_DOUBLE_EQ(a.modes(0).distance_m(), 7.5);
  EXPECT_DOUBLE_EQ(a.modes(0).energy_j(), 8.0 * 87.7);
  EXPECT_EQ(a.modes(1).mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_DOUBLE_EQ(a.modes(1).energy_j(), 2.25 * 504.3);
  EXPECT_DOUBLE_EQ(a.total_energy_j(), 8.0 * 87.7 + 2.25 * 504.3);
  EXPECT_EQ(a.mode_switches(), 2u);
  EXPECT_DOUBLE_EQ(a.battery_used_fraction(), a.total_energy_j() / (98.1 * 3600));
}

TEST(EnergyLedgerTest, SwitchEnergyAndUnusedModes) {
  v1::EnergyModel model;
  model.set_land_power_w(40);
  model.set_air_power_w(300);
  model.set_mode_switch_energy_j(55);
  EnergyLedger ledger(model);
  ledger.Charge(v1::LOCOMOTION_MODE_AIR, 3, 1);
  ledger.Charge(v1::LOCOMOTION_MODE_AIR, -2, -1);  // negative amounts count as zero
  ledger.CountSwitch();
  const v1::EnergyAccount a = ledger.Account();
  ASSERT_EQ(a.modes_size(), 1);  // LAND never used
  EXPECT_EQ(a.modes(0).mode(), v1::LOCOMOTION_MODE_AIR);
  EXPECT_DOUBLE_EQ(a.total_energy_j(), 3 * 300 + 55);
  EXPECT_DOUBLE_EQ(a.battery_used_fraction(), 0.0);  // no battery given
}

}  // namespace
}  // namespace sitenav::trigger
