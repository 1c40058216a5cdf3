# Prototype parameter set of the HAFO power transmission (thesis Table 2.3 and the
# datasheets of Appendix C).  Every value is SI; `source` says where it comes from
# and, where the thesis gives it in other units, the original figure.
# "assumed" marks values the thesis does not give (numerical regularisations and
# quantities of the real hardware that no source in the seed fixes).
name: prototype
description: HAFO prototype (Maxon EC 45 flat 370426, Takako TFH-040, Bimba H-092-DUZ, Swagelok check valves, mineral oil)
parameters:
  supply_voltage_V: {value: 23.0, unit: V, source: "§2.3: 'The battery was a 23V (Thunder Power 2250mAh 22.2V 6 Cell ...)'"}

  motor_resistance_ohm: {value: 0.567, unit: ohm, source: "Table 2.3 internal resistance 0.567 Ohm"}
  motor_inductance_H: {value: 4.13e-4, unit: H, source: "Table 2.3 inductance 0.413 mH"}
  motor_inertia_kg_m2: {value: 1.93e-5, unit: kg m2, source: "Table 2.3 and App. C datasheet line 16: rotor inertia 193 g cm^2"}
  motor_torque_constant_Nm_A: {value: 0.0357, unit: Nm/A, source: "§3.1 (motor comparison): 370426 torque constant 35.7 mNm/A"}
  motor_speed_constant_rad_s_V: {value: 28.064894, unit: rad/s/V, source: "§3.1: 370426 speed constant 268 rpm/V (= 28.06 rad/s/V; K_b = 0.03563 V s/rad). NOT Table 2.3's '600 rpm/V', which is the drive's set-value scale (App. C line 38)"}
  motor_friction_torque_Nm: {value: 6.8544e-3, unit: Nm, source: "App. C line 3: no-load current 192 mA x K_t 35.7 mNm/A"}
  motor_friction_speed_scale_rad_s: {value: 1.0, unit: rad/s, source: "assumed (tanh regularisation of the drag)"}
  motor_friction_viscous_Nm_s_rad: {value: 0.0, unit: Nm s/rad, source: "eq. (2.12): the thesis's motor has Coulomb drag only (the motor stage's friction_viscous sets it)"}
  motor_setpoint_scale_rad_s_V: {value: 62.831853, unit: rad/s/V, source: "App. C line 38: scale speed set value input 600 rpm/V (listed as 'speed constant' in Table 2.3); informational, not used by the model"}

  controller_kp_V_s_rad: {value: 0.09, unit: V s/rad, source: "Table 2.3 / §2.4.1: P constant 0.09 (units not stated; read as V per rad/s)"}
  controller_ki_V_rad: {value: 0.75, unit: V/rad, source: "Table 2.3 / §2.4.1: I constant 0.75 (units not stated; read as V per rad)"}
  controller_antiwindup_gain_1_s: {value: 100.0, unit: 1/s, source: "assumed (back-calculation anti-windup; inactive inside the voltage limits)"}
  controller_saturation_smoothing_V: {value: 0.1, unit: V, source: "assumed (C1 corner width of the supply saturation)"}
  drive_current_mode: {value: 0.0, unit: "1", source: "§2.2.2 / §2.4.1: the thesis's PI acts on the motor voltage (eqs 2.11-2.12); 1 selects the cascaded current-mode drive the thesis does not state (components/motor.py)"}
  controller_kp_A_s_rad: {value: 0.15873016, unit: A s/rad, source: "the voltage-mode K_P 0.09 V s/rad over R 0.567 ohm: the current-mode gain of the same stiffness at stall (a start; used with drive_current_mode 1 only)"}
  controller_ki_A_rad: {value: 1.3227513, unit: A/rad, source: "the voltage-mode K_I 0.75 V/rad over R 0.567 ohm (a start; used with drive_current_mode 1 only)"}

  pump_displacement_m3_rad: {value: 6.3661977e-8, unit: m3/rad, source: "Table 2.3 and App. C (TFH-040): 0.40 cc/rev / (2 pi)"}
  pump_volumetric_efficiency: {value: 0.99, unit: "1", source: "§3.3.1: experimental volumetric efficiency 99 %"}
  pump_total_efficiency: {value: 0.65, unit: "1", source: "§3.3.1: modelled pump efficiency 65 % at the 50 W operating power (eta_mech = 0.657, within the measured 62-76 %)"}
  pump_nominal_speed_rad_s: {value: 209.43951, unit: rad/s, source: "§3.3.1: nominal (maximum) speed 2000 rpm; App. C TFH-040 max 2000 rpm"}
  pump_nominal_pressure_Pa: {value: 1.3789515e7, unit: Pa, source: "§3.3.1: nominal pressure 2000 psi (App. C max 14 MPa)"}
  pump_nominal_viscosity_m2_s: {value: 4.0e-5, unit: m2/s, source: "eq. (2.15) nu_nom = the oil's 40 cSt (Table 2.3)"}
  # the pump's torque law T = T_c tanh(w/w_0) + b_p (nu/nu_nom) w + D_p dp (1/eta_mech + f_s exp(-|w|/w_s));
  # with T_c = b_p = f_s = 0 it is eq. (2.16).  The pump stage's characterisation sets them.
  pump_torque_coulomb_Nm: {value: 0.0, unit: Nm, source: "eq. (2.16): constant mechanical efficiency, no drag term"}
  pump_torque_viscous_Nm_s_rad: {value: 0.0, unit: Nm s/rad, source: "eq. (2.16): constant mechanical efficiency, no drag term"}
  pump_pressure_friction_stribeck: {value: 0.0, unit: "1", source: "eq. (2.16): constant mechanical efficiency"}
  pump_friction_stribeck_speed_rad_s: {value: 50.0, unit: rad/s, source: "assumed (inactive while pump_pressure_friction_stribeck = 0)"}

  pipe_diameter_m: {value: 2.4e-3, unit: m, source: "Table 2.3 pipe ID 2.4 mm"}
  pipe_length_m: {value: 2.0, unit: m, source: "Table 2.3 pipe length 2 m (modelled as the pump-to-rod-port line)"}
  pipe_reynolds_laminar: {value: 2000.0, unit: "1", source: "textbook laminar limit"}
  pipe_reynolds_turbulent: {value: 4000.0, unit: "1", source: "textbook turbulent onset"}

  valve_discharge_coefficient: {value: 0.7, unit: "1", source: "assumed, same as the leakage orifice (§2.4.3 C_d = 0.7)"}
  orifice_transition_pressure_Pa: {value: 1000.0, unit: Pa, source: "assumed (regularisation of sqrt(dp); deviation 2.5e-7 at 1 MPa)"}
  valve_smoothing: {value: 0.05, unit: "1", source: "assumed (C1 corner of the valve opening, fraction of the opening range)"}
  check_valve_cap_cracking_Pa: {value: 861844.66, unit: Pa, source: "Table 2.3 check valve cracking pressure 125 psi (Swagelok B-4CPA2-150, §2.3)"}
  check_valve_cap_range_Pa: {value: 2.0e5, unit: Pa, source: "assumed (cracking to full opening, ~30 psi)"}
  check_valve_cap_area_max_m2: {value: 1.6e-5, unit: m2, source: "assumed (1/4-in poppet check valve, Cv ~ 0.67, C_d 0.7)"}
  check_valve_cap_area_leak_m2: {value: 1.0e-12, unit: m2, source: "assumed (soft seat)"}
  check_valve_rod_cracking_Pa: {value: 6894.757, unit: Pa, source: "§2.3 Swagelok B-4CP2-1: 1 psi cracking (make-up valve)"}
  check_valve_rod_range_Pa: {value: 5.0e4, unit: Pa, source: "assumed"}
  check_valve_rod_area_max_m2: {value: 1.6e-5, unit: m2, source: "assumed (as the cap-side valve)"}
  check_valve_rod_area_leak_m2: {value: 1.0e-12, unit: m2, source: "assumed (soft seat)"}
  tank_pressure_Pa: {value: 0.0, unit: Pa, source: "vented reservoir (gauge)"}
  tank_connection_area_m2: {value: 1.0e-4, unit: m2, source: "assumed ('tank on the cap side without pressure loss', Fig 3.9)"}

  cylinder_area_cap_m2: {value: 5.72e-4, unit: m2, source: "Table 2.3 area of cap 0.000572 m^2 (1-1/16 in bore, App. C)"}
  cylinder_area_rod_m2: {value: 4.96e-4, unit: m2, source: "Table 2.3 area of rod side 0.000496 m^2"}
  cylinder_dead_volume_cap_m3: {value: 1.0e-4, unit: m3, source: "Table 2.3 dead volume cap side 100 mL"}
  cylinder_dead_volume_rod_m3: {value: 1.0e-4, unit: m3, source: "Table 2.3 dead volume rod side 100 mL"}
  cylinder_stroke_m: {value: 0.2032, unit: m, source: "assumed: 8 in (a standard H-09 stroke, App. C; not stated in the thesis)"}
  piston_mass_kg: {value: 0.06, unit: kg, source: "Table 2.3 piston mass 0.06 kg"}
  cylinder_damping_N_s_m: {value: 100.0, unit: N s/m, source: "assumed: D of eq. (2.9) is not given ('a general estimate', §4)"}
  cylinder_leak_area_m2: {value: 1.0e-7, unit: m2, source: "Table 2.4 simulation area at 1400 rpm (1.39e-7 at 2000, 6e-8 at 800 rpm)"}
  cylinder_leak_discharge_coefficient: {value: 0.7, unit: "1", source: "§2.4.3: C_d = 0.7"}
  end_stop_stiffness_N_m: {value: 1.0e8, unit: N/m, source: "assumed (rigid stop)"}
  end_stop_damping_N_s_m: {value: 2.0e3, unit: N s/m, source: "assumed"}
  end_stop_smoothing_m: {value: 1.0e-6, unit: m, source: "assumed (C1 contact over 1 micrometre)"}

  fluid_density_kg_m3: {value: 870.0, unit: kg/m3, source: "Table 2.3 mineral oil density 870 kg/m^3"}
  fluid_viscosity_m2_s: {value: 4.0e-5, unit: m2/s, source: "Table 2.3 viscosity 40 cSt"}
  fluid_bulk_modulus_Pa: {value: 1.8e9, unit: Pa, source: "Table 2.3 bulk modulus 1.8e9 Pa"}
  atmospheric_pressure_Pa: {value: 101325.0, unit: Pa, source: "standard atmosphere (p_a of eq. 2.22)"}
  gravity_m_s2: {value: 9.80665, unit: m/s2, source: "standard gravity"}

# Ratings from the datasheets (Appendix C): not model parameters, kept for checks.
ratings:
  motor_nominal_voltage_V: {value: 24.0, source: "App. C EC 45 flat line 1"}
  motor_max_current_A: {value: 3.8, source: "App. C line 34 (370426)"}
  motor_max_torque_Nm: {value: 0.154, source: "App. C line 33"}
  motor_mass_kg: {value: 0.260, source: "App. C line 31 (370426: 260 g)"}
  motor_max_acceleration_rad_s2: {value: 628.3185, source: "App. C line 40: 6000 rpm/s"}
  pump_max_pressure_Pa: {value: 1.4e7, source: "App. C TFH-040: 14 MPa"}
  pump_max_speed_rad_s: {value: 209.43951, source: "App. C TFH-040: 2000 rpm"}
  cylinder_max_pressure_Pa: {value: 3447378.6, source: "App. C / §2.3: Bimba '500' series, 500 psi"}
