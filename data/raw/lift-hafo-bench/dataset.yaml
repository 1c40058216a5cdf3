id: lift-hafo-bench
kind: lift_test
description: 'Lift tests of the HAFO transmission on the project''s emulated lift rig (the plant, hafo_id.bench.lift_rig):
  retraction against a hanging weight; potentiometer and pressure voltages at 100 Hz, drive speed monitor,
  supply current and oil temperature. Emulated, not measured.'
date: '2012-07-02'
source: hafo-id plant 1.1, seed 2013; truth in its truth document
generator: {name: hafo_id.bench.lift_test, version: '1.1', source_sha256: ae8efa2efaa4344157451a2a29b33c52fd05b86d1105a8a5a5bfba1f1dd214a0}
characterization: {motor: dyno-maxon-370426-bench, pump: pump-tfh040-bench}
motor: {model: 'maxon EC 45 flat 50 W, 370426', supply_voltage_V: 23}
pump: {model: Takako TFH-040, displacement_cc_rev: 0.4}
cylinder: {model: Bimba H-092-DUZ, area_cap_m2: 0.000572, area_rod_m2: 0.000496, stroke_mm: 50.8, piston_mass_kg: 0.06}
dead_volume_mL: {cap: 100, rod: 100}
pipe: {inner_diameter_mm: 2.4, length_m: 0.3}
check_valve: {cap_cracking_psi: 125, rod_cracking_psi: 1, cracking_tolerance_rel: 0.1}
fluid: {name: mineral oil, density_kg_m3: 870, viscosity_cSt: 40, bulk_modulus_Pa: 1800000000.0, reference_temperature_degC: 40,
  viscosity_temperature_coeff_per_K: 0.03}
calibration:
  position: {volts_at_zero: 0.0, mm_per_volt: 10.16, accuracy_rel: 0.005}
  pressure: {volts_at_zero: 0.5, psi_per_volt: 125.0, accuracy_rel: 0.005}
  motor_speed: {accuracy_rel: 0.002}
  current: {accuracy_rel: 0.01}
sample_rate_Hz: 100
runs:
- {file: s0800_l055.csv, speed_command_rpm: 800, load_lbf: 55, command_start_s: 0.5}
- {file: s0800_l080.csv, speed_command_rpm: 800, load_lbf: 80, command_start_s: 0.5}
- {file: s0800_l105.csv, speed_command_rpm: 800, load_lbf: 105, command_start_s: 0.5}
- {file: s1400_l055.csv, speed_command_rpm: 1400, load_lbf: 55, command_start_s: 0.5}
- {file: s1400_l080.csv, speed_command_rpm: 1400, load_lbf: 80, command_start_s: 0.5}
- {file: s1400_l105.csv, speed_command_rpm: 1400, load_lbf: 105, command_start_s: 0.5}
- {file: s2000_l055.csv, speed_command_rpm: 2000, load_lbf: 55, command_start_s: 0.5}
- {file: s2000_l080.csv, speed_command_rpm: 2000, load_lbf: 80, command_start_s: 0.5}
- {file: s2000_l105.csv, speed_command_rpm: 2000, load_lbf: 105, command_start_s: 0.5}
