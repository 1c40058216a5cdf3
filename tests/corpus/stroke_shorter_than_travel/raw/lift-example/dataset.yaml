id: lift-example
kind: lift_test
description: small example lift test
date: 2012-07-02
motor: {model: "maxon EC 45 flat 50 W, 370426", supply_voltage_V: 24}
pump: {model: "Takako TFH-040", displacement_cc_rev: 0.40}
cylinder:
  model: "Bimba H-092-DUZ"
  area_cap_m2: 0.000572
  area_rod_m2: 0.000496
  stroke_mm: 33.5
  piston_mass_kg: 0.06
dead_volume_mL: {cap: 100, rod: 100}
pipe: {inner_diameter_mm: 2.4, length_m: 2.0}
check_valve: {cap_cracking_psi: 125, rod_cracking_psi: 1}
fluid: {name: mineral oil, density_kg_m3: 870, viscosity_cSt: 40, bulk_modulus_Pa: 1.8e9}
calibration:
  position: {volts_at_zero: 0.0, mm_per_volt: 10.16}
  pressure: {volts_at_zero: 0.5, psi_per_volt: 125.0}
sample_rate_Hz: 100
runs:
  - file: s0800_l105.csv
    speed_command_rpm: 800
    load_lbf: 105
    command_start_s: 0.5
