# The plant's mechanisms in the registry's terms (docs/plant-truth.md explains each
# row).  The Monte-Carlo benchmark of the diagnosis scores by this table only.
#
# For each plant mechanism:
#   registry:   the registry effect(s) whose selection counts as naming it ([] = none:
#               outside the registry; selecting an effect for it is a false claim
#               unless the effect is neutral in that scenario)
#   parameters: registry parameter -> how the plant's value maps (a formula name of
#               hafo_id.bench.mapping.MAPPINGS); coverage of the 95 % intervals is
#               scored on these
#   magnitude:  the physical fraction the floor is stated in (MAPPINGS computes it)
#   floor:      the frozen detectability floor of that fraction; below it, or at the
#               plant's always-present nominal level, the mechanism is neutral
#   balance:    where the mechanism enters the equations (for locating missing terms)
plant_version: "1.1"
mechanisms:
  seal_friction:
    plant: "seal preload + pressure-proportional piston/rod seal parts + Stribeck breakaway + viscous (LiftRigTruth.friction_*)"
    registry: [seal_friction]
    parameters:
      seal_friction.F_coulomb_N: friction_coulomb_projected_N
      seal_friction.pressure_coefficient_m2: friction_pressure_coefficient_projected_m2
      seal_friction.viscous_N_s_m: friction_viscous_projected_N_s_m
    magnitude: steady friction at the session's mean steady lifting point / mean load force
    floor: 0.04
    balance: piston_force
  free_gas:
    plant: "free gas in every volume, line included, dissolving along the session (LiftRigTruth.free_gas_fraction, gas_absorption_time_s)"
    registry: [entrained_air, entrained_air_by_load]
    parameters:
      entrained_air.alpha: mean_gas_fraction
    magnitude: free gas volume / oil volume at atmospheric pressure, mean over the session's runs
    floor: 0.0005
    balance: rod_flow
  bypass_leak:
    plant: "scored-bore by-pass across the piston, plane Poiseuille (LiftRigTruth.bypass_gap_m)"
    registry: [laminar_leakage]
    parameters:
      laminar_leakage.coefficient_m3_s_Pa: bypass_conductance_m3_s_Pa
    magnitude: by-pass flow at the mean steady point / D w at the middle commanded speed
    floor: 0.02
    balance: rod_flow
  manifold_carryover:
    plant: "fraction of the displaced volume swept back to the inlet by the orthosis manifold (LiftRigTruth.manifold_carryover)"
    registry: [speed_proportional_flow_loss]
    parameters:
      speed_proportional_flow_loss.loss_fraction: carryover_fraction
    magnitude: lost flow / D w
    floor: 0.02
    balance: rod_flow
  cracking_shift:
    plant: "cap-side check valve's true cracking pressure (spring preload / seat) other than the datasheet's (LiftRigTruth.cap_valve_cracking_Pa)"
    registry: [check_valve_cracking]
    parameters:
      check_valve_cracking.cracking_pressure_Pa: cap_cracking_Pa
    magnitude: "|true cracking - declared| / declared"
    floor: 0.08
    balance: cap_flow
  drive_current_limit:
    plant: "drive's motor-current limit (MotorTruth.current_limit) or supply-current limit (LiftRigTruth.supply_current_limit_A) that clamps the start transient"
    registry: [motor_torque_limit]
    parameters:
      motor_torque_limit.current_limit_A: motor_current_limit_A
    magnitude: longest time any run spends with the current clamped by a limit, s
    floor: 0.05
    balance: motor_torque
  seal_film_leakage:
    plant: "piston-seal film leakage, gap growing with sliding speed and viscosity (LiftRigTruth.seal_film_m, seal_film_exponent)"
    registry: [speed_dependent_seal_leakage]
    parameters:
      speed_dependent_seal_leakage.coefficient_m3_s_Pa_per_m_s: film_conductance_per_speed
    magnitude: film leakage at the mean steady point / D w at the middle commanded speed
    floor: 0.05
    balance: rod_flow
  weight_inertia:
    plant: "the hanging weight moves with the piston (always present)"
    registry: [load_inertia]
    parameters: {}
    magnitude: always present
    floor: null
    balance: piston_force
  # outside the registry: no effect names them
  pressure_transducer_lag:
    plant: "first-order lag of the rod-side pressure transducer and its amplifier (LiftProtocol.pressure_lag_s)"
    registry: []
    parameters: {}
    magnitude: time constant, s
    floor: 0.015
    balance: pressure_measurement
  oil_warming:
    plant: "oil warming from outside during the session (LiftRigTruth.external_warming_K_per_run): viscosity falls run by run"
    registry: []
    parameters: {}
    magnitude: temperature rise over the session, K
    floor: 5.0
    balance: rod_flow
